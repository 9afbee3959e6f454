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
    ("m_body: -4.0\n", "m_body must be > 0, got -4.0"),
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
