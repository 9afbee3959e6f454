"""Property tests (hypothesis) over the planners' public functions with
physical inputs: each result is finite and meets its stated terminal
tolerance, or a clear ValueError / PlanningError is raised; never NaN,
never a silent miss."""

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402

from ballbot_drake import BallbotParameters  # noqa: E402
from ballbot_drake.planning import (  # noqa: E402
    PlanningError, plan_freeform_move, plan_static_move,
    plan_static_move_3d)

P = BallbotParameters()
FAST = settings(max_examples=4, deadline=None, derandomize=True,
                database=None)
TOLERANCE = 1e-6


def _assert_plane_exact(plane):
    errors = (plane.terminal_position_error, plane.terminal_velocity_error)
    assert np.all(np.isfinite(errors)) and np.isfinite(plane.peak_lean)
    assert max(abs(e) for e in errors) <= TOLERANCE


def _clear(error):
    """A refusal must explain itself: a message, no numpy repr."""
    text = str(error)
    assert len(text) > 20 and "np.float64" not in text


@FAST
@given(distance=st.floats(-5.0, 5.0).filter(lambda d: abs(d) > 0.05),
       lean_deg=st.floats(0.2, 20.0))
def test_static_move_is_exact_or_refused(distance, lean_deg):
    try:
        plan = plan_static_move(P, 0.0, distance / P.r,
                                max_lean=np.radians(lean_deg))
    except (ValueError, PlanningError) as e:
        _clear(e)
        return
    _assert_plane_exact(plan.plane)
    assert plan.peak_lean <= np.radians(lean_deg) * (1 + 1e-5)
    assert np.isfinite(plan.tf) and plan.tf > 0


@FAST
@given(x=st.floats(-4.0, 4.0), y=st.floats(-4.0, 4.0),
       lean_deg=st.sampled_from([0.41, 2.0, 10.0]))
def test_static_move_3d_is_exact_or_refused(x, y, lean_deg):
    if np.hypot(x, y) < 0.05:
        return
    try:
        plan = plan_static_move_3d(P, (0.0, 0.0), (x, y),
                                   max_lean=np.radians(lean_deg))
    except (ValueError, PlanningError) as e:
        _clear(e)
        return
    for plane in (plan.x, plan.y):
        _assert_plane_exact(plane)


@settings(max_examples=3, deadline=None, derandomize=True, database=None)
@given(distance=st.sampled_from([0.3, 1.0, 2.5]))
def test_freeform_move_is_exact_or_refused(distance):
    try:
        plan = plan_freeform_move(P, 0.0, distance / P.r,
                                  max_solve_time_s=20.0)
    except PlanningError as e:
        _clear(e)
        return
    _assert_plane_exact(plan.plane)
    assert all(np.isfinite(v) for v in plan.worst_violation.values())


_FACTORS = st.fixed_dictionaries({
    "m_body": st.floats(0.5, 2.0), "l": st.floats(0.5, 1.5),
    "I_body": st.floats(0.5, 1.5), "m_ball": st.floats(0.5, 2.0),
    "D_c": st.floats(0.0, 2.0)})


@FAST
@given(factors=_FACTORS, distance=st.floats(0.2, 3.0))
def test_static_move_on_physical_robots(factors, distance):
    p = P.scaled(**factors)
    try:
        plan = plan_static_move(p, 0.0, distance / p.r,
                                max_lean=np.radians(1.0))
    except (ValueError, PlanningError) as e:
        _clear(e)
        return
    _assert_plane_exact(plan.plane)


@FAST
@given(value=st.one_of(st.just(np.nan), st.just(np.inf),
                       st.floats(1e5, 1e300), st.just(10**400)))
def test_absurd_targets_are_refused_with_a_message(value):
    with pytest.raises(ValueError, match=r"theta_target must be (finite|"
                       r"within)"):
        plan_static_move(P, 0.0, value, max_lean=np.radians(1.0))


# Files: every map, scenario and results file the tool reads is either
# read or refused in one line naming the file; never a traceback of
# another kind, never a silent wrong value.

import json  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import yaml  # noqa: E402

FILES = settings(max_examples=25, deadline=None, derandomize=True,
                 database=None)
_NUMBER = st.one_of(st.floats(-1e3, 1e3), st.integers(-100, 100),
                    st.sampled_from([1e300, -1e300, float("nan"),
                                     float("inf")]))
_VALUE = st.one_of(_NUMBER, st.booleans(), st.none(), st.text(max_size=4))
_VERTEX = st.one_of(st.lists(st.floats(-5.0, 5.0), min_size=2,
                             max_size=2),
                    st.lists(_VALUE, max_size=3), _VALUE)


def _one_line_naming(error, path):
    text = str(error)
    assert "\n" not in text and str(path) in text, text


def _in_file(text, suffix, read):
    """read(path) of ``text`` in a new file; (path, result or error)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"input{suffix}"
        path.write_text(text)
        try:
            return path, read(path)
        except ValueError as e:
            return path, e


_SQUARE = st.builds(lambda x, y, size: [[x, y], [x + size, y],
                                         [x + size, y + size],
                                         [x, y + size]],
                    st.floats(-5.0, 5.0), st.floats(-5.0, 5.0),
                    st.floats(0.6, 5.0))


@FILES
@given(free=st.lists(st.one_of(_SQUARE, _SQUARE, _SQUARE,
                               st.lists(_VERTEX, max_size=5)), max_size=3),
       clearance=st.one_of(st.floats(0.0, 0.25), st.floats(0.0, 0.25),
                           _VALUE),
       extra=st.sampled_from([False, False, False, True]))
def test_a_map_file_is_read_or_refused_in_one_line(free, clearance, extra):
    from ballbot_drake.planning.maps import MapError, load_map
    document = {"free": free, "clearance": clearance}
    if extra:
        document["walls"] = 1
    path, out = _in_file(yaml.safe_dump(document), ".yaml", load_map)
    hypothesis.event(type(out).__name__)
    if isinstance(out, ValueError):
        assert isinstance(out, MapError)
        assert "\n" not in str(out) and len(str(out)) > 10
        return
    assert not extra and len(out.regions) >= 1
    for region in out.regions:
        assert np.all(np.isfinite(region.vertices))


_SCENARIO_FIELDS = {"target_x_m": _NUMBER, "target_y_m": _NUMBER,
                    "controller": st.sampled_from(["pid", "lqr", "x"]),
                    "max_lean_deg": _NUMBER, "settle_s": _NUMBER,
                    "torque_limit_Nm": st.one_of(_NUMBER, st.none()),
                    "plant": st.sampled_from(["python", "multibody", 3]),
                    "plant_scale": st.dictionaries(
                        st.sampled_from(["m_body", "l", "x"]), _NUMBER,
                        max_size=2),
                    "multibody": st.dictionaries(
                        st.sampled_from(["time_step_s", "floor_friction"]),
                        _NUMBER, max_size=2),
                    "bogus": _VALUE}


@FILES
@given(fields=st.dictionaries(st.sampled_from(list(_SCENARIO_FIELDS)),
                              st.none(), max_size=4).flatmap(
    lambda keys: st.fixed_dictionaries(
        {key: _SCENARIO_FIELDS[key] for key in keys})))
def test_a_scenario_file_is_read_or_refused_in_one_line(fields):
    from ballbot_drake.simulation import load_scenarios
    path, out = _in_file(yaml.safe_dump({"s": fields}), ".yaml",
                         load_scenarios)
    hypothesis.event(type(out).__name__)
    if isinstance(out, ValueError):
        _one_line_naming(out, path)
        return
    scenario = out["s"]
    for key, value in fields.items():
        if key in ("target_x_m", "target_y_m", "max_lean_deg", "settle_s"):
            assert getattr(scenario, key) == value


_RUN = dict(samples=3, seed=2)


def _record_sample(args):
    return float(abs(args[1][0])), False


def _results_lines():
    from ballbot_drake.analysis import montecarlo
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "r.jsonl"
        montecarlo(results_file=path, sample_function=_record_sample,
                   **_RUN)
        return path.read_text().splitlines()


_LINES = _results_lines()
_JSON = st.recursive(_VALUE, lambda inner: st.lists(inner, max_size=2)
                     | st.dictionaries(st.text(max_size=3), inner,
                                       max_size=2), max_leaves=4)


@FILES
@given(line=st.integers(0, len(_LINES) - 1),
       key=st.sampled_from(["index", "error_m", "fell", "failed",
                            "parameters", "initial_lean_deg", "noise_seed",
                            "run", "other"]),
       value=_JSON, delete=st.booleans())
def test_a_resumed_results_file_is_its_run_or_refused(line, key, value,
                                                      delete):
    """One field of one line changed or deleted: the resume reads the
    very rows written, or refuses the file at that line."""
    from ballbot_drake.analysis import montecarlo
    record = json.loads(_LINES[line])
    if delete:
        record.pop(key, None)
    else:
        record[key] = value
    lines = list(_LINES)
    lines[line] = json.dumps(record)

    def resume(path):
        return montecarlo(results_file=path, resume=True,
                          sample_function=_record_sample, **_RUN)
    path, out = _in_file("\n".join(lines) + "\n", ".jsonl", resume)
    hypothesis.event(type(out).__name__)
    if isinstance(out, ValueError):
        assert str(out).startswith(f"{path}:{line + 1}:"), str(out)
        assert "\n" not in str(out)
        return
    assert lines[line] == _LINES[line] or record == json.loads(
        _LINES[line])
    expected = [json.loads(text)["error_m"] for text in _LINES[1:]]
    np.testing.assert_array_equal(out["errors"], expected)


@FILES
@given(text=st.text(alphabet="free:clearance[]{},-0.5 1\n!&*|>'\"#@%\t",
                    max_size=60))
def test_any_text_as_a_map_file_is_refused_in_one_line(text):
    """Malformed YAML, tags, aliases, anchors, tabs: a map or one line
    naming the file (MapError), never a traceback."""
    from ballbot_drake.planning.maps import MapError, load_map
    path, out = _in_file(text, ".yaml", load_map)
    if isinstance(out, ValueError):
        assert isinstance(out, MapError)
        _one_line_naming(out, path)
    else:
        assert len(out.regions) >= 1
