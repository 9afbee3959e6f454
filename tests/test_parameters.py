import math

import numpy as np
import pytest

from ballbot_drake import BallbotParameters, PARAMETER_NAMES


def test_table_one_defaults_and_derived():
    p = BallbotParameters()
    assert (p.m_body, p.m_ball, p.r, p.l) == (51.663, 2.437, 0.1058, 0.69)
    assert (p.I_body, p.I_ball, p.D_c, p.D_v) == (37.1873, 0.0174, 4.39,
                                                  0.1772)
    # Eq. 2's coefficients, by hand from Table I.
    np.testing.assert_allclose(
        p.alpha, 0.0174 + (2.437 + 51.663) * 0.1058**2, rtol=1e-15)
    np.testing.assert_allclose(p.beta, 51.663 * 0.1058 * 0.69, rtol=1e-15)
    np.testing.assert_allclose(p.gamma, 37.1873 + 51.663 * 0.69**2,
                               rtol=1e-15)


@pytest.mark.parametrize("name", ["m_body", "m_ball", "r", "l", "I_body",
                                  "I_ball", "g"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_positive_fields_reject_bad_values(name, value):
    with pytest.raises(ValueError, match=rf"{name} .*{value}"):
        BallbotParameters(**{name: value})


@pytest.mark.parametrize("name", ["D_c", "D_v"])
@pytest.mark.parametrize("value", [-0.1, math.nan, -math.inf])
def test_friction_rejects_bad_values(name, value):
    with pytest.raises(ValueError, match=rf"{name} .*{value}"):
        BallbotParameters(**{name: value})


def test_zero_friction_is_allowed():
    assert BallbotParameters(D_c=0.0, D_v=0.0).D_c == 0.0


@pytest.mark.parametrize("value", ["1.0", None, True])
def test_non_numbers_rejected(value):
    with pytest.raises(ValueError, match="m_body must be a real number"):
        BallbotParameters(m_body=value)


def test_vector_round_trip_and_order():
    p = BallbotParameters(m_body=40.0)
    v = p.to_vector()
    assert v[PARAMETER_NAMES.index("m_body")] == 40.0
    assert BallbotParameters.from_vector(v) == p
    with pytest.raises(ValueError, match="expected 9"):
        BallbotParameters.from_vector(v[:-1])


def test_yaml_round_trip(tmp_path):
    p = BallbotParameters().scaled(m_body=1.2, D_c=0.5)
    filename = tmp_path / "robot.yaml"
    p.save_yaml(filename)
    assert BallbotParameters.load_yaml(filename) == p


def test_yaml_partial_keeps_defaults():
    p = BallbotParameters.load_yaml(data="l: 0.5\n")
    assert p.l == 0.5 and p.m_body == BallbotParameters().m_body


@pytest.mark.parametrize("text, match", [
    ("m_body: -4.0\n", r"m_body must be > 0, got -4.0 \(accepted: "
     r"\[0.001, 10000\] kg\)"),
    ("D_v: .nan\n", "D_v must be finite"),
    ("mass: 3.0\n", "mass"),
    ("m_body: [\n", "cannot read BallbotParameters"),
    ("m_body: heavy\n", "heavy"),
])
def test_yaml_bad_input(text, match):
    with pytest.raises(ValueError, match=match):
        BallbotParameters.load_yaml(data=text)


def test_frozen():
    with pytest.raises(AttributeError):
        BallbotParameters().m_body = 3.0


@pytest.mark.parametrize("field, value, match", [
    ("m_body", 1e308, r"m_body must be in \[0.001, 10000\] kg, got 1e\+308"),
    ("m_body", 1e20, "m_body must be in"),
    ("l", 1e6, r"l must be in \[0.001, 10\] m, got 1000000.0"),
    ("r", 1e-9, r"r must be in \[0.001, 10\] m"),
    ("g", 1e3, r"g must be in \[0.1, 100\]"),
    ("D_c", 1e4, r"D_c must be in \[0, 1000\] N m"),
    ("I_ball", 1.0, r"I_ball must be <= 4 m_ball r\^2"),
    ("I_body", 1e6, r"I_body must be <= m_body \(10 m\)\^2"),
])
def test_physical_ranges(field, value, match):
    with pytest.raises(ValueError, match=match):
        BallbotParameters(**{field: value})


def test_ranges_checked_on_load(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("m_body: 1e308\n")
    with pytest.raises(ValueError, match=r"m\.yaml:1:1: cannot read "
                       r"BallbotParameters: BallbotParameters\.m_body must "
                       r"be in"):
        BallbotParameters.load_yaml(path)


def test_numpy_reals_accepted():
    p = BallbotParameters(m_body=np.float32(5), l=np.int64(1),
                          r=np.float64(0.1))
    assert (p.m_body, p.l, p.r) == (5.0, 1.0, 0.1)
    assert type(p.m_body) is float
    with pytest.raises(ValueError, match="m_body must be a real number"):
        BallbotParameters(m_body=np.bool_(True))


def test_scaled_rejects_unknown_field_and_bad_factor():
    with pytest.raises(ValueError, match="unknown BallbotParameters "
                       "field.*bogus"):
        BallbotParameters().scaled(bogus=2)
    with pytest.raises(ValueError, match="unknown .*bogus"):
        BallbotParameters().replace(bogus=2)
    with pytest.raises(ValueError, match="scaled.m_body must be finite"):
        BallbotParameters().scaled(m_body=math.inf)


@pytest.mark.parametrize("text, match", [
    ("m_body: 50.0\nm_body: 60.0\n",
     r"<string>:2:1: cannot read BallbotParameters: duplicate key 'm_body' "
     r"\(first at line 1\)"),
    ('m_body: "51.6"\n', r"<string>:1:9: .*'51.6' is a quoted string"),
    ("m_body: [1,\n", r"<string>:2:1: "),
    ("m_body: !!python/object:os.system x\n",
     r"<string>:1:9: .*the tag 'tag:yaml.org,2002:python/object:os.system'"
     r" is not allowed"),
    ("!!python/object/apply:os.system [ls]\n", "is not allowed"),
    ("", "the document is empty"),
])
def test_strict_yaml(text, match):
    with pytest.raises(ValueError, match=match):
        BallbotParameters.load_yaml(data=text)


def test_strict_yaml_names_the_file(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("m_ball: 2.0\nD_c: 1.0\nD_c: 2.0\n")
    with pytest.raises(ValueError, match=r"p\.yaml:3:1: .*duplicate key"):
        BallbotParameters.load_yaml(path)


def test_strict_yaml_gains_and_scenarios(tmp_path):
    from ballbot_drake.control import ControllerGains
    from ballbot_drake.simulation import load_scenarios
    with pytest.raises(ValueError, match="duplicate key 'lqr_r'"):
        ControllerGains.load_yaml(data="lqr_r: 1.0\nlqr_r: 2.0\n")
    with pytest.raises(ValueError, match="'8000' is a quoted string"):
        ControllerGains.load_yaml(data="balance_kp: '8000'\n")
    path = tmp_path / "s.yaml"
    path.write_text("a:\n  target: [1.0, 0.0]\na:\n  target: [2.0, 0.0]\n")
    with pytest.raises(ValueError, match=r"s\.yaml:3:1: .*duplicate key 'a'"):
        load_scenarios(path)
    path.write_text("a:\n  sensor_noise_rad: [1.0, '0.5']\n")
    with pytest.raises(ValueError, match=r"s\.yaml:2:27: .*'0.5' is a quoted"):
        load_scenarios(path)
