"""Free-form minimum-time lean profiles (beyond the sech class)."""

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.model import PAPER_MAX_LEAN
from ballbot_drake.simulation import build_loop, simulate
from ballbot_drake.planning import (
    FreeformBodyTrajectory, plan_freeform_move, plan_freeform_move_3d)
from ballbot_drake.planning import (
    PlanningError, planned_torque, solve_ball_trajectory)
from ballbot_drake.analysis import matched_limits

DEG = np.pi / 180
P = BallbotParameters()


@pytest.fixture(scope="module")
def one_metre(one_metre_plan):
    sech = one_metre_plan
    rate, accel = matched_limits(sech)
    free = plan_freeform_move(P, 0.0, 1 / P.r, max_lean=PAPER_MAX_LEAN,
                              max_lean_rate=rate, max_lean_accel=accel,
                              max_torque=6.0)
    return sech, free, (rate, accel)


@pytest.fixture(scope="module")
def tilted():
    """(3D free-form plan, planar free-form plan) of the (3, 3) m move
    under a 3 deg lean limit."""
    return (plan_freeform_move_3d(P, (0.0, 0.0), (3.0, 3.0),
                                  max_lean=3 * DEG),
            plan_freeform_move(P, 0.0, np.hypot(3.0, 3.0) / P.r,
                               max_lean=3 * DEG))


@pytest.mark.parametrize("breaks", [None, [1.0, 1.5, 3.2, 4.0]])
def test_piecewise_cubic_body_is_exact(breaks):
    """Uniform knots (the free-form planner's) and non-uniform ones (the
    corridor planner's phases)."""
    body = FreeformBodyTrajectory([1.0, -2.0, 0.5, 3.0], 4.0, t0=1.0,
                                  phi0=0.1, phidot0=0.2, breaks=breaks)
    t = np.linspace(1.05, 3.95, 31)
    h = 1e-6
    for order in (1, 2):
        np.testing.assert_allclose(
            body.derivative(t, order),
            (body.derivative(t + h, order - 1)
             - body.derivative(t - h, order - 1)) / (2 * h),
            rtol=1e-7, atol=1e-8)
    # phi'' is the piecewise-linear interpolant of the knot accelerations.
    knots = np.array(breaks or [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(body.derivative(knots, 2),
                               [1.0, -2.0, 0.5, 3.0], atol=1e-12)
    pp = body.to_piecewise_polynomial()
    np.testing.assert_allclose(pp.vector_values(t)[0], body.value(t),
                               atol=1e-14)
    np.testing.assert_allclose(pp.MakeDerivative(1).vector_values(t)[0],
                               body.derivative(t, 1), atol=1e-13)
    np.testing.assert_allclose(body.evaluate(np.array(1.0))[:2], [0.1, 0.2])


@pytest.mark.parametrize("breaks", [[1.0, 2.0, 4.0], [1.0, 3.0, 2.0, 4.0],
                                    [0.0, 2.0, 3.0, 4.0]])
def test_piecewise_cubic_body_needs_increasing_breaks_from_t0_to_tf(
        breaks):
    with pytest.raises(ValueError, match="breaks must be 4 increasing "
                       "times from t0 to tf"):
        FreeformBodyTrajectory([1.0, -2.0, 0.5, 3.0], 4.0, t0=1.0,
                               breaks=breaks)


def test_free_form_limits_hold_on_a_dense_grid(one_metre):
    _, free, (rate, accel) = one_metre
    t = np.linspace(free.t0, free.tf, 100001)
    phi, phidot, phiddot = free.body.evaluate(t)
    assert np.max(np.abs(phi)) <= PAPER_MAX_LEAN * (1 + 1e-6)
    assert np.max(np.abs(phidot)) <= rate * (1 + 1e-6)
    assert np.max(np.abs(phiddot)) <= accel * (1 + 1e-9)
    tau = planned_torque(P, free.body, free.ball, t)
    assert np.max(np.abs(tau)) <= 6.0 * (1 + 1e-5)
    assert all(v == 0.0 for v in free.worst_violation.values())


def test_free_form_terminal_conditions_exact(one_metre):
    _, free, _ = one_metre
    end = solve_ball_trajectory(P, free.body).value(free.tf).ravel()
    np.testing.assert_allclose(end, [1 / P.r, 0.0], atol=1e-9)
    phi, phidot, _ = free.body.evaluate(np.array(free.tf))
    np.testing.assert_allclose([phi, phidot], 0.0, atol=1e-12)


def test_free_form_is_never_slower_than_sech(one_metre):
    sech, free, _ = one_metre
    assert free.tf <= sech.tf
    # The free-form move is much faster (docs/fast_motion.md gives both).
    assert free.tf < 0.6 * sech.tf


def test_free_form_in_closed_loop(tilted):
    """The 3D free-form plan (the tilt test's, planned again under a
    tightened limit) played in closed loop reaches its goal."""
    plan, _ = tilted
    m = simulate(build_loop(plan)).metrics
    assert not m["fell"]
    for i in range(2):
        assert abs(m["final_position_m"][i] - 3.0) < 0.01


def test_free_form_bad_input():
    with pytest.raises(ValueError, match="theta_target must be finite"):
        plan_freeform_move(P, 0.0, np.nan)
    with pytest.raises(ValueError, match="max_lean must be > 0"):
        plan_freeform_move(P, 0.0, 1.0, max_lean=-1.0)
    with pytest.raises(ValueError, match="max_lean_rate"):
        plan_freeform_move(P, 0.0, 1.0, max_lean_rate=None)
    with pytest.raises(ValueError, match="num_segments must be >= 4"):
        plan_freeform_move(P, 0.0, 1.0, num_segments=2)
    # 10 m in 5 s at 0.01 deg is infeasible at any knot count; the
    # fewest knots allowed refuse it soonest.
    with pytest.raises(PlanningError, match="no free-form plan"):
        plan_freeform_move(P, 0.0, 10 / P.r, max_lean=0.01 * DEG,
                           tf_bounds=(0.5, 5.0), num_segments=4)
    with pytest.raises(ValueError, match="accelerations must be finite"):
        FreeformBodyTrajectory([0.0, np.inf], 1.0)


def test_free_form_time_budget_is_enforced():
    import time
    for method in ("ipopt", "snopt"):
        start = time.perf_counter()
        with pytest.raises(PlanningError, match=r"the free-form plan \(.*\) "
                           r"exceeded "
                           r"its time budget max_solve_time_s = 0.01 s"):
            plan_freeform_move(P, 0.0, 1 / P.r, max_solve_time_s=0.01,
                               method=method, warm_start=False)
        assert time.perf_counter() - start < 5.0
    with pytest.raises(ValueError, match="max_solve_time_s must be > 0"):
        plan_freeform_move(P, 0.0, 1.0, max_solve_time_s=0.0)
    with pytest.raises(ValueError, match="max_iterations must be an "
                       "integer >= 1"):
        plan_freeform_move(P, 0.0, 1.0, max_iterations=2.5)


def test_free_form_iteration_limit_is_passed_to_the_solver():
    with pytest.raises(PlanningError, match="(Maximum_Iterations|"
                       "Maximum Number of Iterations|info 3[12])"):
        plan_freeform_move(P, 0.0, 1 / P.r, max_iterations=1,
                           warm_start=False)


def test_free_form_3d_is_exact_at_a_large_lean():
    limits = dict(max_lean=10 * DEG, max_lean_rate=10 * DEG,
                  max_lean_accel=20 * DEG)
    plan = plan_freeform_move_3d(P, (0.0, 0.0), (3.0, 3.0), **limits)
    for plane in (plan.x, plan.y):
        assert abs(plane.terminal_position_error) < 1e-6
        assert abs(plane.terminal_velocity_error) < 1e-6
    assert plan.peak_lean <= 10 * DEG * (1 + 1e-9)
    # The planar plan merely rotated into the planes misses by about 1 cm
    # per plane: the correction is what makes the plan exact.
    planar = plan_freeform_move(P, 0.0, np.hypot(3.0, 3.0) / P.r, **limits)
    rotated = FreeformBodyTrajectory(planar.body.accelerations / np.sqrt(2),
                                     planar.tf, t0=planar.t0)
    end = solve_ball_trajectory(P, rotated).value(rotated.tf)[0, 0]
    assert abs(P.r * end - 3.0) > 1e-3


def test_free_form_3d_tilt_holds_the_lean_limit(tilted):
    """At 3 deg on the diagonal the per-plane correction leans past the
    limit; the planner plans again under a tightened limit, so the plan
    holds 3 deg and takes longer than the planar plan at 3 deg."""
    plan, planar = tilted
    assert plan.peak_lean <= 3 * DEG * (1 + 1e-9)
    assert plan.peak_lean > 3 * DEG * (1 - 1e-4)
    assert plan.tf - plan.t0 > (planar.tf - planar.t0) * (1 + 1e-6)
