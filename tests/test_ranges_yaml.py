"""One range table and one strict reader: every bad input file is refused
with one line "FILE:LINE:COLUMN: message" (the command line exits 2, no
traceback), every reader refuses the same things, YAML 1.1 surprises are
read one way or refused, and every range refusal names the value."""

import json
import math
import re
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis.monte_carlo import read_results_file
from ballbot_drake.cli import main
from ballbot_drake.control import ControllerGains
from ballbot_drake.model import (
    RANGES, MultibodyParameters, YamlInputError, strict_yaml_load)
from ballbot_drake.model.ranges import check, number, refusals_table
from ballbot_drake.planning import MapError, load_map
from ballbot_drake.planning.maps import MAX_MAP_BYTES, MapFile
from ballbot_drake.simulation import ClosedLoopConfig, load_scenarios
from ballbot_drake.simulation.scenarios import Scenario

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


#: (file text, line, column, what the message says) of bad parameter files.
BAD_FILES = [
    ("m_body: 50.0\nm_body: 60.0\n", 2, 1, "duplicate key 'm_body'"),
    ('m_body: "51.6"\n', 1, 9, "'51.6' is a quoted string"),
    ("m_body: '5e1'\n", 1, 9, "'5e1' is a quoted string"),
    ("m_body: 1:30\n", 1, 9, "'1:30' reads differently in YAML 1.1"),
    ("m_body: 0x33\n", 1, 9, "'0x33' reads differently"),
    ("m_body: 010\n", 1, 9, "'010' reads differently"),
    ("m_body: 1_000\n", 1, 9, "'1_000' reads differently"),
    ("r: 0.1\nm_body: yes\n", 2, 9, "'yes' reads differently"),
    ("m_body: !Mass 3.0\n", 1, 9, "the tag '!Mass' is not allowed"),
    ("m_body: !!python/object:os.system x\n", 1, 9,
     "the tag 'tag:yaml.org,2002:python/object:os.system' is not allowed"),
    ("!!python/object/apply:os.system [ls]\n", 1, 1, "is not allowed"),
    ("m_body: *heavy\n", 1, 9, "the alias *heavy is not allowed"),
    ("m_ball: &m 3.0\nm_body: *m\n", 2, 9, "the alias *m is not allowed"),
    ("m_body: 3.0\n---\nm_body: 4.0\n", 2, 1,
     "expected a single document in the stream"),
    ("m_body: [1,\n", 2, 1, "expected the node content"),
    ("r: 0.1\nmass: 3.0\n", 2, 1, "unknown key 'mass' in BallbotParameters"),
    ("m_body: heavy\n", 1, 9, "m_body must be a number, got heavy"),
    ("m_body: [50.0]\n", 1, 9, "m_body must be a single value, got a list"),
    ("- 50.0\n", 1, 1, "expected a mapping of names to values, got a list"),
    ("", 1, 1, "the document is empty"),
    ("m_body: 3\x00\n", 1, 10, "the character #x0000 is not allowed"),
    ("r: 0.1\nm_body: 1e308\n", 2, 1,
     "BallbotParameters.m_body must be in [0.001, 10000] kg, got 1e+308"),
]


@pytest.mark.parametrize("text, line, column, message", BAD_FILES)
def test_a_bad_file_is_one_line_with_line_and_column(
        tmp_path, capsys, text, line, column, message):
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    with pytest.raises(YamlInputError) as error:
        BallbotParameters.load_yaml(path)
    assert str(error.value).startswith(f"{path}:{line}:{column}: ")
    assert message in str(error.value)
    code, out, err = _run(capsys, "plan", "--params", str(path))
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"ballbot-drake plan: error: --params: {error.value}"]


@pytest.mark.parametrize("text, value", [
    ("m_body: 1e1\n", 10.0), ("m_body: 5.\n", 5.0), ("m_body: .5e2\n", 50.0),
    ("m_body: +40\n", 40.0), ('"m_body": 40\n', 40.0)])
def test_numbers_read_one_way(text, value):
    """YAML 1.2's numbers (PyYAML reads 1e1 as a string)."""
    assert BallbotParameters.load_yaml(data=text).m_body == value


@pytest.mark.parametrize("text, message", [
    ("tracking: yes\n", "'yes' reads differently"),
    ("tracking: 1\n", "tracking must be true or false, got 1"),
    ("controller: 3\n", "controller must be a string, got 3"),
    ("torque_limit_Nm: null\ncontrol_period_s: 0.01\n", None),
    ("push: {y: {start_s: 1.0, duration_s: 0.5, force_N: 2.0}}\n", None),
    ("push: {y: [1.0, 0.5, 2.0]}\n", "push.y must be a mapping"),
])
def test_closed_loop_config_types(tmp_path, text, message):
    path = tmp_path / "loop.yaml"
    path.write_text(text)
    if message is None:
        config = ClosedLoopConfig.load_yaml(path)
        assert config.torque_limit_Nm is None or config.push == {
            "y": {"start_s": 1.0, "duration_s": 0.5, "force_N": 2.0}}
        return
    with pytest.raises(YamlInputError, match=re.escape(message)):
        ClosedLoopConfig.load_yaml(path)


def _results(path, text):
    path.write_text(text)
    return read_results_file(path)


#: Every reader of an input file, on a file whose line 2 repeats a key.
READERS = {
    "parameters": (BallbotParameters.load_yaml, "m_ball: 2.0\nm_ball: 3.0\n"),
    "gains": (ControllerGains.load_yaml, "lqr_r: 1.0\nlqr_r: 2.0\n"),
    "scenarios": (load_scenarios, "a: {}\na: {}\n"),
    "loop": (ClosedLoopConfig.load_yaml, "plant: python\nplant: python\n"),
    "map": (load_map, "clearance: 0.2\nclearance: 0.3\n"),
    "results": (read_results_file,
                '{"index": 0, "fell": false}\n{"index": 1, "index": 2}\n'),
}


@pytest.mark.parametrize("name", list(READERS))
def test_every_reader_refuses_a_duplicate_key_at_its_line(tmp_path, name):
    read, text = READERS[name]
    path = tmp_path / "input.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:2:\d+: "
                       r".*duplicate key"):
        read(path)


@pytest.mark.parametrize("name", list(READERS))
def test_every_reader_refuses_a_large_file(tmp_path, name):
    read, _ = READERS[name]
    path = tmp_path / "input.yaml"
    limit = {"results": 64 << 20, "map": MAX_MAP_BYTES}.get(name, 1 << 20)
    with open(path, "wb") as f:
        f.truncate(limit + 1)
    with pytest.raises(ValueError, match=rf"larger than {limit} bytes"):
        read(path)


def test_dev_zero_is_refused_at_once(capsys):
    start = time.perf_counter()
    code, out, err = _run(capsys, "simulate", "--gains", "/dev/zero")
    assert code == 2 and out == ""
    assert err.splitlines() == ["ballbot-drake simulate: error: --gains: "
                                "/dev/zero: cannot read ControllerGains: "
                                "larger than 1048576 bytes; refused"]
    assert time.perf_counter() - start < 30.0


_RUN_LINE = '{"run": {"samples": 2}}\n'
_DRAWN = ', "parameters": {}, "initial_lean_deg": [0, 0], "noise_seed": 1'


@pytest.mark.parametrize("line, message", [
    ('{"index": "3", "fell": false}', "index must be int, got '3'"),
    ('{"index": 0, "fell": "no"}', "fell must be bool, got 'no'"),
    ('{"index": true}', "index must be int, got True"),
    ('{"index": 0, "error_m": [1]}', "error_m must be float"),
    ('{"index": 0, "colour": 1}', "expected an object of index, error_m"),
    ('{"fell": false}', "index must be an integer in [0, samples), got "
     "null"),
    ('{"index": 0}', "a row holds error_m and fell, or failed"),
    ('{"index": 0, "error_m": 0.1, "fell": false}', "parameters of "
     "sample 0 is null"),
    ('[0, 0.1]', "expected an object"),
    ('{"index": 0', "not a JSON line"),
])
def test_results_rows_are_typed(tmp_path, line, message):
    path = tmp_path / "r.jsonl"
    with pytest.raises(YamlInputError, match=rf"^{re.escape(str(path))}:2"
                       rf"(:\d+)?: .*{re.escape(message)}"):
        _results(path, f"{_RUN_LINE}{line}\n")
    assert _results(path, _RUN_LINE + '{"index": 0, "error_m": 1, "fell": '
                    'true' + _DRAWN + '}\n\n{"index": 1, "failed": "timed '
                    'out"' + _DRAWN + '}\n') == {
        0: {"index": 0, "error_m": 1, "fell": True, "parameters": {},
            "initial_lean_deg": [0, 0], "noise_seed": 1},
        1: {"index": 1, "failed": "timed out", "parameters": {},
            "initial_lean_deg": [0, 0], "noise_seed": 1}}


def test_a_loop_file_names_itself_in_its_refusal(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text("break_loop: plant\n")
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:1:1: "
                       r"unknown break_loop 'plant'"):
        ClosedLoopConfig.load_yaml(path)


@pytest.mark.parametrize("multibody, message", [
    ("{time_step_s: 1e-9}", "MultibodyParameters.time_step_s must be in "
     "[1e-05, 0.002] s, got 1e-09"),
    ("{time_step_s: 10}", "MultibodyParameters.time_step_s must be in "
     "[1e-05, 0.002] s, got 10.0"),
    ("{contact_stiffness_N_per_m: 10.0}",
     "MultibodyParameters.contact_stiffness_N_per_m must be in "
     "[100000, 1e+10] N/m, got 10.0"),
    ("{contact_dissipation_s_per_m: -1.0}", "contact_dissipation_s_per_m "
     "must be > 0, got -1.0 (accepted: (0, 1000] s/m)"),
    ("{body_radius_m: 5.0}", "body_radius_m must be in [0.01, 2] m, got "
     "5.0"),
    ("{body_yaw_inertia_kg_m2: .inf}", "body_yaw_inertia_kg_m2 must be "
     "finite, got inf"),
    ("{time_step: 1e-3}", "multibody parameter 'time_step' is now "
     "'time_step_s'"),
])
def test_multibody_ranges_are_refused_by_name(tmp_path, multibody, message):
    path = tmp_path / "loop.yaml"
    path.write_text(f"plant: multibody\nmultibody: {multibody}\n")
    with pytest.raises(ValueError, match=re.escape(message)):
        ClosedLoopConfig.load_yaml(path)


_OWNERS = {"BallbotParameters": BallbotParameters,
           "MultibodyParameters": MultibodyParameters,
           "ControllerGains": ControllerGains}


@pytest.mark.parametrize("name", [n for n in RANGES if n.split(".")[0]
                                  in _OWNERS and n != "ControllerGains.lqr_q"])
def test_each_dataclass_range_refuses_outside_values_by_name(name):
    owner, field = name.split(".")
    entry = RANGES[name]
    outside = [entry.low - 1.0 if entry.low > 0 else -1.0]
    if math.isfinite(entry.high):
        outside.append(entry.high * 2 + 1.0)
    for value in outside:
        with pytest.raises(ValueError) as error:
            _OWNERS[owner](**{field: value})
        assert f"{name} must be" in str(error.value)
        assert repr(float(value)) in str(error.value)
    ends = [entry.low] * (not entry.low_open) + [entry.high] * (
        not entry.high_open and math.isfinite(entry.high))
    for value in ends + [getattr(_OWNERS[owner](), field)]:
        assert check(name, value) == value  # the closed ends are accepted
    if entry.low_open:
        with pytest.raises(ValueError, match="must be > 0"):
            check(name, entry.low)


def test_scenario_ranges_name_the_scenario_and_the_value(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("far:\n  target_x_m: 5000.0\n")
    with pytest.raises(ValueError, match=re.escape(
            f"{path}:2:3: far: target_x_m must be in [-1000, 1000] m, got "
            f"5000.0")):
        load_scenarios(path)
    assert Scenario().check() == Scenario()


@pytest.mark.parametrize("argv, message", [
    (["montecarlo", "--samples", "1.5"], "--samples: not an integer: '1.5'"),
    (["montecarlo", "--samples", "200000"], "--samples: must be in [1, "
     "100000], got '200000'"),
    (["simulate", "--floor-friction", "11"], "--floor-friction: must be in "
     "(0, 10], got '11'"),
    (["plan", "--max-lean-deg", "inf"], "--max-lean-deg: must be finite"),
])
def test_one_number_type(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_an_integer_entry_parses_integers():
    assert number("--seed")("12") == 12 and number("--seed")("0") == 0


def test_refusals_doc_holds_the_table():
    assert refusals_table() in (DOCS / "refusals.md").read_text()


# -- Generated documents: every one loads or is refused with one line. ------

_WORDS = st.sampled_from([
    "m_body", "r", "l", "g", "D_c", "x", "y", "a", "1", "1e1", "1:30",
    "0x33", "010", "yes", "no", "null", "~", "true", "-3", ".inf", ".nan",
    "5.", "'2.0'", '"x"', "!!str 1", "!Tag 2", "*a", "&a 3", "?", "-", ":",
    "[", "]", "{", "}", ",", "#", "%", "---", "...", "|", ">", "\t", "@"])
_SCALAR = st.one_of(_WORDS, st.floats(allow_nan=True).map(repr),
                    st.integers(-10**30, 10**30).map(str),
                    st.sampled_from(["9" * 5000, "1" + "0" * 400, "1e400"]))
_VALUE = st.recursive(
    _SCALAR, lambda inner: st.one_of(
        st.lists(inner, max_size=3).map(lambda v: f"[{', '.join(v)}]"),
        st.dictionaries(_WORDS, inner, max_size=3).map(
            lambda d: "{" + ", ".join(f"{k}: {v}" for k, v in d.items())
            + "}")), max_leaves=8)
_DOCUMENT = st.one_of(
    st.lists(st.tuples(_WORDS, _VALUE, st.sampled_from(["", "  "])),
             max_size=5).map(lambda rows: "".join(
                 f"{indent}{key}: {value}\n" for key, value, indent in rows)),
    st.text(max_size=60))


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(text=_DOCUMENT)
def test_any_document_loads_or_is_one_line(text):
    for schema in (BallbotParameters, ClosedLoopConfig, Scenario, MapFile,
                   dict[str, Scenario]):
        try:
            strict_yaml_load(schema, data=text)
        except YamlInputError as e:
            message = str(e)
            assert "\n" not in message and re.match(
                r"<string>(:\d+:\d+)?: cannot read ", message), message


def test_map_errors_are_map_errors(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("free: 3\n")
    with pytest.raises(MapError, match=rf"^{re.escape(str(path))}:1:7: not "
                       r"a map file: free must be a list, got 3"):
        load_map(path)
    path.write_text("free: [[[0, 0], [1, 0], [1, 1]]]\nclearance: -1.0\n")
    with pytest.raises(MapError, match=r"clearance must be >= 0, got -1.0"):
        load_map(path)


def test_a_json_file_is_yaml(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(json.dumps({"a": {"target_x_m": 0.5}}) + "\n")
    assert load_scenarios(path)["a"].target_x_m == 0.5


@pytest.mark.parametrize("argv, text", [
    (["simulate", "--gains", "{}"], "lqr_r: 1.0\nlqr_r: 2.0\n"),
    (["simulate", "--scenario", "{}"], "a: {}\na: {}\n"),
    (["scenarios", "--file", "{}"], "a: {}\na: {}\n"),
    (["navigate", "--start", "0,0", "--goal", "1,1", "--map", "{}"],
     "clearance: 0.2\nclearance: 0.3\n"),
    (["montecarlo", "--samples", "2", "--resume", "{}"],
     '{"index": 0, "fell": false}\n{"index": 1, "index": 1}\n'),
])
def test_every_file_flag_is_one_line_with_the_location(
        tmp_path, capsys, argv, text):
    path = tmp_path / "input.yaml"
    path.write_text(text)
    code, out, err = _run(capsys, *[a.format(path) for a in argv])
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{path}:2:" in err and "duplicate key" in err


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(name=st.sampled_from(sorted(RANGES)), value=st.floats())
def test_check_returns_a_value_inside_or_names_it(name, value):
    entry = RANGES[name]
    try:
        result = check(name, value)
    except ValueError as e:
        assert not (math.isfinite(value) and entry.holds(value))
        assert str(e).startswith(f"{name} must be ") and repr(value) in str(e)
        return
    assert result == value and entry.holds(value)



@pytest.mark.parametrize("text, load, new", [
    ("torque_limit: 20.0\n", ClosedLoopConfig.load_yaml, "torque_limit_Nm"),
    ("a:\n  target_x: 0.5\n", load_scenarios, "target_x_m"),
    ("a:\n  log_period: 0.1\n", load_scenarios, "log_period_s")])
def test_a_key_without_its_unit_is_refused_naming_the_new_key(
        tmp_path, text, load, new):
    path = tmp_path / "old.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"old\.yaml:\d+:\d+: .*is now "
                                         rf"'{new}'"):
        load(path)


def test_an_option_without_its_unit_is_refused_naming_the_field():
    with pytest.raises(TypeError, match="'sensor_noise' is now "
                                        "'sensor_noise_rad'"):
        ClosedLoopConfig().replace(sensor_noise=[0.1, 0.1])
