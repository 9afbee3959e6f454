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
