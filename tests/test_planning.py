"""The planners (paper Sec. IV-V) against the paper's numbers, the
dynamics, and each other."""

import numpy as np
import pytest

from scipy.integrate import solve_ivp

from ballbot_drake import BallbotParameters
from ballbot_drake.model import dynamics
from ballbot_drake.model import PAPER_MAX_LEAN, PLANES
from ballbot_drake.planning import (
    PlaneState, PlanningError, QuadratureGrid, SechBodyTrajectory, Waypoint,
    circular_arc_waypoints, make_planar_plan, plan_general_move,
    plan_static_move, plan_static_move_3d, plan_waypoints, planned_torque,
    solve_ball_trajectory)
from ballbot_drake.planning import complex_step, toolkit
from ballbot_drake.planning.ball import (
    ball_quintic, piecewise_values, planner_grid)
from ballbot_drake.planning.body import DEFAULT_K
from ballbot_drake.planning.toolkit import peak_rows, sparse_peak_rows
from ballbot_drake.planning.waypoint_rows import Layout, WaypointRows
from ballbot_drake.planning.waypoints import WaypointSettings

DEG = np.pi / 180
P = BallbotParameters()
ONE_METRE = 1 / P.r  # 9.45 rad


def test_min_time_plan_ends_one_metre_away_at_rest(one_metre_plan):
    """The planned floor position x = r (theta + phi) reaches 1 m at tf
    and stays there (the body is upright again, to Eq. 9's sech(3k))."""
    plan = one_metre_plan
    end = plan.plane.floor_position(np.array([plan.tf, plan.tf + 5.0]))
    np.testing.assert_allclose(end, 1.0, rtol=0, atol=1e-6)
    start = plan.plane.floor_position(np.array([plan.t0]))
    np.testing.assert_allclose(start, 0.0, atol=1e-6)


def test_quadrature_is_exact_for_polynomials():
    grid = QuadratureGrid(3, 4)
    s = grid.s
    np.testing.assert_allclose(grid.integral(s**7), 1 / 8, rtol=1e-14)
    np.testing.assert_allclose(grid.cumulative(s**3), s**4 / 4, rtol=0,
                               atol=1e-16)
    # One panel's single and double integrals at arbitrary fractions.
    one = QuadratureGrid(1, 4)
    u = np.array([0.0, 0.3, 0.75, 1.0])
    C1, C2 = one.antiderivatives(u)
    np.testing.assert_allclose(one.s**3 @ C1.T, u**4 / 4, rtol=0,
                               atol=1e-16)
    np.testing.assert_allclose(one.s**3 @ C2.T, u**5 / 20, rtol=0,
                               atol=1e-16)


def test_ball_trajectory_matches_a_tight_ode_solve():
    body = SechBodyTrajectory(0.4062 * DEG, -0.4087 * DEG, 19.54)
    ball = solve_ball_trajectory(P, body)

    def rhs(t, y):
        phi, phidot, phiddot = body.evaluate(t)
        return [y[1], dynamics.ball_acceleration(P, phi, phidot, phiddot)]
    reference = solve_ivp(rhs, (0, 19.54), [0.0, 0.0], method="DOP853",
                          rtol=1e-13, atol=1e-13, dense_output=True)
    for t in (3.0, 9.77, 15.2, 19.54):
        np.testing.assert_allclose(ball.value(t).ravel(),
                                   reference.sol(t), rtol=0, atol=2e-10)


def test_ball_trajectory_converges_to_round_off():
    body = SechBodyTrajectory(0.4062 * DEG, -0.4087 * DEG, 19.54)
    default = solve_ball_trajectory(P, body).value(19.54).ravel()
    fine = solve_ball_trajectory(P, body, num_segments=1600).value(
        19.54).ravel()
    np.testing.assert_allclose(default, fine, rtol=0, atol=1e-11)


def test_ball_trajectory_satisfies_equation_eight():
    body = SechBodyTrajectory(0.5 * DEG, -0.5 * DEG, 10.0)
    ball = solve_ball_trajectory(P, body, theta0=1.0, thetadot0=0.2)
    np.testing.assert_allclose(ball.value(0.0).ravel(), [1.0, 0.2],
                               atol=1e-15)
    # At the breaks the interpolant's second derivative is f exactly.
    t = np.array(ball.get_segment_times())
    thetaddot = ball.MakeDerivative(1).vector_values(t)[1]
    phi, phidot, phiddot = body.evaluate(t)
    np.testing.assert_allclose(
        thetaddot, dynamics.ball_acceleration(P, phi, phidot, phiddot),
        rtol=1e-9, atol=1e-12)


def test_paper_parameters_replayed():
    """The paper's printed (rounded) plan lands 0.08 rad (8.7 mm) short of
    9.45 rad and not quite at rest: its a1 != -a2 breaks the symmetry that
    makes thetadot(tf) vanish."""
    body = SechBodyTrajectory(0.4062 * DEG, -0.4087 * DEG, 19.54)
    end = solve_ball_trajectory(P, body).value(19.54).ravel()
    np.testing.assert_allclose(end[0] - ONE_METRE, -0.0823, atol=5e-4)
    np.testing.assert_allclose(end[1], -0.00592, atol=5e-5)


def test_fixed_tf_reproduces_the_papers_amplitudes():
    plan = plan_static_move(P, 0.0, ONE_METRE, tf=19.54)
    # Antisymmetric optimum, within the paper's rounding of 0.4062/-0.4087.
    np.testing.assert_allclose(plan.a1, -plan.a2, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(plan.a1), 0.4075, atol=0.0015)
    assert abs(plan.terminal_position_error) < 1e-9
    assert abs(plan.terminal_velocity_error) < 1e-9


@pytest.mark.parametrize("method", ["snopt", "ipopt"])
def test_min_time_under_the_papers_lean(method):
    plan = plan_static_move(P, 0.0, ONE_METRE, max_lean=PAPER_MAX_LEAN,
                            method=method)
    # The paper's 19.54 s is (to its rounding) the shortest sech move whose
    # lean stays under its 0.41 deg peak.
    np.testing.assert_allclose(plan.tf, 19.50, atol=0.01)
    np.testing.assert_allclose(plan.a1, -plan.a2, rtol=1e-8)
    assert plan.peak_lean <= PAPER_MAX_LEAN * (1 + 1e-7)
    assert abs(plan.terminal_position_error) < 1e-9
    assert abs(plan.terminal_velocity_error) < 1e-9
    assert plan.info.solver == method


def test_plan_replayed_hits_its_terminal_conditions():
    plan = plan_static_move(P, 2.0, 2.0 - 5.0, max_lean=1.0 * DEG)
    end = solve_ball_trajectory(P, plan.body, 2.0, 0.0).value(
        plan.tf).ravel()
    np.testing.assert_allclose(end, [-3.0, 0.0], atol=1e-9)
    assert plan.a1 < 0 < plan.a2  # a backwards move leans back first


def test_torque_limit_is_respected():
    plan = plan_static_move(P, 0.0, ONE_METRE, max_torque=5.0,
                            max_lean=2 * DEG)
    t = np.linspace(plan.t0, plan.tf, 20001)
    assert np.max(np.abs(plan.plane.torque(t))) <= 5.0 * (1 + 1e-6)
    assert plan.tf < 19.50  # faster than under the 0.41 deg lean bound


def test_penalty_objective_eq10():
    plan = plan_static_move(P, 0.0, ONE_METRE, objective="penalty",
                            max_lean=PAPER_MAX_LEAN,
                            weights=(1e4, 1e4, 1e-3, 0.0))
    assert abs(plan.terminal_position_error) < 1e-3
    np.testing.assert_allclose(plan.tf, 19.50, atol=0.05)


def test_nelder_mead_reference():
    plan = plan_static_move(P, 0.0, ONE_METRE, tf=19.54,
                            method="nelder-mead")
    np.testing.assert_allclose(np.degrees(plan.a1), 0.40851, atol=2e-4)
    np.testing.assert_allclose(np.degrees(plan.a2), -0.40851, atol=2e-4)
    assert abs(plan.terminal_position_error) < 1e-3
    # The same optimum as the exact MathematicalProgram solve, to the
    # ODE tolerance.
    exact = plan_static_move(P, 0.0, ONE_METRE, tf=19.54)
    np.testing.assert_allclose([plan.a1, plan.a2], [exact.a1, exact.a2],
                               rtol=0, atol=2e-4 * DEG)


def test_nelder_mead_budget_and_terminal_tolerance():
    """Stopped after a few evaluations it is far from the target: the
    terminal check refuses the plan, naming the tolerance."""
    from ballbot_drake.planning import plan_static_move_nelder_mead
    with pytest.raises(PlanningError, match="exceed the tolerance 0.001"):
        plan_static_move_nelder_mead(P, 0.0, ONE_METRE, tf=19.54,
                                     max_evaluations=5)
    plan = plan_static_move_nelder_mead(
        P, 0.0, ONE_METRE, tf=19.54, max_evaluations=5,
        terminal_tolerance=10.0)
    assert plan.info.iterations <= 6  # scipy may finish its last step


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(theta_target=np.nan), ValueError, "theta_target must be finite"),
    (dict(theta_target=np.inf), ValueError, "theta_target must be finite"),
    (dict(theta_target=1.0, tf=0.0), ValueError, "tf must be > 0"),
    (dict(theta_target=1.0, tf=-2.0), ValueError, "tf must be > 0"),
    (dict(theta_target=1.0, max_lean=0.0), ValueError, "max_lean must be"),
    (dict(theta_target=1.0, max_torque=-1.0), ValueError, "max_torque"),
    (dict(theta_target=1.0), ValueError, "needs max_lean or max_torque"),
    (dict(theta_target=1.0, method="bfgs"), ValueError, "'bfgs'"),
    (dict(theta_target=1.0, objective="fast"), ValueError, "'fast'"),
    (dict(theta_target=1.0, friction="dry", tf=3.0), ValueError, "'dry'"),
    (dict(theta_target=0.0, max_lean=0.01), ValueError, "nothing to plan"),
    (dict(theta_target=ONE_METRE, max_lean=0.01 * DEG,
          tf_bounds=(1.0, 30.0)), PlanningError, "max_lean = 0.01 deg"),
])
def test_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        plan_static_move(P, 0.0, **kwargs)


def test_rotated_and_joint_3d_plans_agree(one_one_plan_3d):
    rotated = one_one_plan_3d  # approach="rotate", the default
    joint = plan_static_move_3d(P, (0.0, 0.0), (1.0, 1.0), approach="joint")
    np.testing.assert_allclose(rotated.tf, joint.tf, rtol=1e-5)
    for plane in PLANES:
        np.testing.assert_allclose(
            rotated.planes[plane].body.a1, joint.planes[plane].body.a1,
            rtol=1e-4)
        # The rotation is exact only for small angles: it misses by ~5 um.
        assert abs(P.r * rotated.planes[plane].terminal_position_error) \
            < 1e-5
        assert abs(joint.planes[plane].terminal_position_error) < 1e-9
    assert joint.peak_lean <= PAPER_MAX_LEAN * (1 + 1e-6)


def test_general_move_from_a_moving_start():
    start = {"x": PlaneState(theta=0.5, thetadot=0.3, phi=0.2 * DEG,
                             phidot=0.1 * DEG),
             "y": PlaneState()}
    plan = plan_general_move(P, start=start, target_position=(0.6, -0.3),
                             target_velocity=(0.05, 0.0))
    for plane, goal_x, goal_v in (("x", 0.6, 0.05), ("y", -0.3, 0.0)):
        end = plan.end_state(plane)
        np.testing.assert_allclose(end.floor(P.r), (goal_x, goal_v),
                                   atol=1e-9)
        phi0, phidot0, _ = plan.planes[plane].body.evaluate(np.array(0.0))
        np.testing.assert_allclose([phi0, phidot0],
                                   [start[plane].phi, start[plane].phidot],
                                   atol=1e-15)
    assert plan.peak_lean <= 1.0 * DEG * (1 + 1e-5)


def test_circular_arc_waypoints_are_continuous():
    plan = plan_waypoints(P, circular_arc_waypoints(), max_lean=0.5 * DEG)
    assert len(plan.segments) == 2
    first, second = plan.segments
    np.testing.assert_allclose(first.tf, second.t0)
    for plane in PLANES:
        end = first.planes[plane].body.evaluate(np.array(first.tf))
        begin = second.planes[plane].body.evaluate(np.array(second.t0))
        np.testing.assert_allclose(end[:2], begin[:2], atol=1e-15)
        np.testing.assert_allclose(
            first.planes[plane].ball.value(first.tf),
            second.planes[plane].ball.value(second.t0), atol=1e-12)
    middle = circular_arc_waypoints()[0]
    np.testing.assert_allclose(first.floor_path(np.array([first.tf]))[:, 0],
                               middle.position, atol=1e-9)
    np.testing.assert_allclose(
        plan.floor_path(np.array([plan.tf]))[:, 0], (1.0, 1.0), atol=1e-9)
    # The middle point lies on the quarter circle about (1, 0).
    np.testing.assert_allclose(np.hypot(middle.position[0] - 1.0,
                                        middle.position[1]), 1.0)
    assert plan.peak_lean <= 0.5 * DEG * (1 + 1e-5)


@pytest.mark.parametrize("kwargs, match", [
    (dict(waypoints=[]), "at least one waypoint"),
    (dict(waypoints=[(1.0, 1.0)]), "must be a Waypoint"),
    (dict(waypoints=[Waypoint((1.0, 0.0))], max_lean=-1.0), "max_lean"),
    (dict(waypoints=[Waypoint((1.0, 0.0))], weights={"W9": 1.0}), "W9"),
    (dict(waypoints=[Waypoint((1.0, 0.0))], start={"x": PlaneState()}),
     "start must be"),
])
def test_waypoint_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        plan_waypoints(P, **kwargs)


def test_waypoint_rejects_non_finite_positions():
    with pytest.raises(ValueError, match="position"):
        Waypoint((np.nan, 0.0))
    with pytest.raises(ValueError, match="theta must be finite"):
        PlaneState(theta=np.inf)


def test_sparse_peak_rows_equal_the_dense_ones():
    """The lean bound evaluates a complex-step batch only at the chosen
    maxima and their neighbours; it must give exactly what the whole batch
    gives."""
    s = np.linspace(0.0, 1.0, 401)
    rng = np.random.default_rng(5)
    base = np.sin(7 * s) + 0.3 * np.cos(23 * s) + 0.1 * rng.standard_normal()
    values = np.tile(base, (5, 1)).astype(complex)
    values[1:] += 1e-30j * rng.standard_normal((4, s.size))
    dense = peak_rows(values, 8)
    calls = []

    def at(columns):
        calls.append(columns.size)
        return values[:, columns]
    sparse = sparse_peak_rows(values[0].real, at, 8)
    np.testing.assert_array_equal(sparse, dense)
    assert calls[0] <= 3 * 8 < s.size


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan"), None])
def test_waypoint_optimality_must_be_positive(bad):
    with pytest.raises(ValueError, match="optimality_tolerance"):
        plan_waypoints(BallbotParameters(), [Waypoint(position=(0.2, 0.0))],
                       optimality_tolerance=bad)


def test_waypoint_optimality_changes_cost_only_slightly():
    """The final solve's optimality tolerance (1e-3 by default) against a
    tight 1e-7: the same terminal conditions, nearly the same cost."""
    p = BallbotParameters()
    target = [Waypoint(position=(0.5, 0.5), velocity=(0.1, 0.0))]
    loose = plan_waypoints(p, target).segments[0]
    tight = plan_waypoints(p, target,
                           optimality_tolerance=1e-7).segments[0]
    assert abs(loose.tf - tight.tf) < 1e-3 * tight.tf
    for plane in PLANES:
        a = loose.planes[plane].body_trajectory()
        b = tight.planes[plane].body_trajectory()
        t = np.linspace(0.0, min(loose.tf, tight.tf), 50)
        assert np.max(np.abs([a.value(s)[0, 0] - b.value(s)[0, 0]
                              for s in t])) < np.radians(0.01)


def _arc_solution(plan, waypoints):
    """The waypoint program's z (Layout order, deg and s) of a plan."""
    z = []
    for segment, waypoint in zip(plan.segments, waypoints):
        d = segment.decision
        for plane in PLANES:
            names = [f"a_{plane}1_rad", f"a_{plane}2_rad"]
            if not waypoint.static:
                names += [f"phi_{plane}f_rad", f"phidot_{plane}f_rad_per_s"]
            z += [d[name] / DEG for name in names]
        z.append(segment.tf - segment.t0)
    return np.array(z)


def test_waypoint_jacobian_matches_finite_differences():
    """The waypoint planner's complex-step Jacobian (both planes in one
    batch, each plane on only the rows that perturb its own variables)
    against central differences of its values, at the arc's solution."""
    waypoints = circular_arc_waypoints()
    z = _arc_solution(plan_waypoints(P, waypoints), waypoints)
    start = {plane: PlaneState() for plane in PLANES}
    function = complex_step.SmoothFunction(WaypointRows(
        P, planner_grid(DEFAULT_K), WaypointSettings(),
        Layout(waypoints, None), start, waypoints))
    y, J = (a.copy() for a in function.value_and_jacobian(z))
    # The arc ends where it should: the terminal rows vanish there.
    np.testing.assert_allclose(y[:8], 0.0, atol=1e-9)
    for i in range(z.size):
        step = 1e-6 * max(1.0, abs(z[i]))
        e = np.zeros(z.size)
        e[i] = step
        up = function.value_and_jacobian(z + e)[0].copy()
        down = function.value_and_jacobian(z - e)[0].copy()
        central = (up - down) / (2 * step)
        error = np.abs(J[:, i] - central)
        allowed = 1e-5 * np.abs(central) + 1e-6 * (1 + np.abs(y))
        assert np.all(error <= allowed), (i, np.max(error - allowed))


@pytest.mark.parametrize("name", ["sin", "cos", "tanh"])
def test_complex_step_batch_functions_match_numpy(name):
    """The planners' complex-step batches (rows sharing a real part, tiny
    imaginary parts) evaluate sin, cos and the friction's tanh once per
    block; the result must equal numpy's on every row."""
    rng = np.random.default_rng(3)
    x = np.tile(rng.uniform(-40, 40, 50), (4, 1)).astype(complex)
    x[np.arange(4), np.arange(4)] += 1e-30j

    def ours(batch, model=complex_step):
        if name == "tanh":  # Eq. 14's Coulomb term D_c tanh(v / v_s)
            zero = 0 * batch
            return model.feedforward_torque(
                P, zero, zero, zero, batch, zero, "coulomb", 1.0,
                trig=(zero, 1 + zero))
        return complex_step.sin_cos(batch)[name == "cos"]

    def exact(batch):
        if name == "tanh":
            return ours(batch, dynamics)
        return getattr(np, name)(batch)
    # One block of rows, and two (the planners' two planes in one batch).
    for batch in (x, np.vstack([x, x + 0.5])):
        value, reference = ours(batch), exact(batch)
        assert type(value) is np.ndarray
        np.testing.assert_allclose(value.real, reference.real, rtol=1e-15,
                                   atol=1e-300)
        np.testing.assert_allclose(value.imag, reference.imag, rtol=1e-12,
                                   atol=1e-300)
    # Not a batch (rows differ): numpy's.
    y = x + np.arange(4)[:, None]
    np.testing.assert_allclose(ours(y), exact(y), rtol=1e-14, atol=1e-15)


def test_peak_rows_are_the_refined_local_maxima():
    """Four interior maxima of different heights and the two end points:
    the largest come first, each refined to its parabola's vertex."""
    s = np.linspace(0.0, 1.0, 801)
    heights = np.array([1.0, 0.8, 0.6, 0.4])
    centres = np.array([0.3, 0.13, 0.55, 0.81])
    values = np.zeros_like(s)
    for h, c in zip(heights, centres):
        values = np.maximum(values, h - 50.0 * (s - c - 0.0003)**2)
    peaks = peak_rows(values[None, :].astype(complex), 6)[0].real
    # The vertex of a sampled parabola is exact; the end points are not
    # maxima of the parabolas but count as candidates (value 0 here).
    np.testing.assert_allclose(peaks[:4], heights, rtol=0, atol=1e-12)
    np.testing.assert_allclose(peaks[4:], 0.0, atol=1e-12)


def test_piecewise_values_match_the_drake_trajectory():
    """The dense torque of a plan uses Horner's rule on the ball
    trajectory's coefficients; it must agree with the PiecewisePolynomial
    the plan returns."""
    p = BallbotParameters()
    body = SechBodyTrajectory(np.radians(0.4), np.radians(-0.4), 19.5)
    _, breaks, c, dc = ball_quintic(p, body, 0.3, 0.1)
    ball = solve_ball_trajectory(p, body, 0.3, 0.1)
    t = np.linspace(body.t0, body.tf, 1001)
    values = ball.vector_values(t)
    np.testing.assert_allclose(piecewise_values(breaks, c, t), values[0],
                               rtol=1e-14, atol=1e-13)
    np.testing.assert_allclose(piecewise_values(breaks, dc, t), values[1],
                               rtol=1e-14, atol=1e-13)


@pytest.mark.parametrize("velocity_scale", [0.1, 0.002])
def test_plan_feedforward_uses_its_friction_velocity_scale(velocity_scale):
    """A plan made for another friction v_s plays Eq. 14 with that v_s
    (before, PlanarPlan.torque and torque_trajectory always used 0.01)."""
    plan = plan_static_move(P, 0.0, ONE_METRE, max_lean=PAPER_MAX_LEAN,
                            friction_velocity_scale=velocity_scale).plane
    assert plan.velocity_scale == velocity_scale
    t = np.linspace(plan.t0, plan.tf, 401)
    expected = planned_torque(P, plan.body, plan.ball, t, "coulomb",
                              velocity_scale)
    default = planned_torque(P, plan.body, plan.ball, t, "coulomb")
    assert np.max(np.abs(expected - default)) > 1e-3  # v_s matters here
    np.testing.assert_allclose(plan.torque(t), expected, rtol=0,
                               atol=1e-12)
    feedforward = plan.plane_trajectories()["x"].torque
    np.testing.assert_allclose(feedforward.vector_values(t)[0], expected,
                               rtol=0, atol=2e-3 * np.max(np.abs(expected)))
    np.testing.assert_allclose(plan.peak_torque,
                               np.max(np.abs(expected)), rtol=1e-3)


def test_replayed_plan_keeps_the_velocity_scale_it_was_made_for():
    body = SechBodyTrajectory(0.4 * DEG, -0.4 * DEG, 19.5)
    plan = make_planar_plan(P, body, 0.0, 0.0, ONE_METRE, 0.0,
                            velocity_scale=0.05)
    t = np.linspace(0.0, 19.5, 101)
    np.testing.assert_allclose(
        plan.torque(t), planned_torque(P, body, plan.ball, t, "coulomb",
                                       0.05), rtol=0, atol=1e-12)


def test_every_planner_checks_its_terminal_error():
    from ballbot_drake.planning import (
        PlanningError, Waypoint, plan_static_move, plan_waypoints)
    from ballbot_drake import BallbotParameters
    p = BallbotParameters()
    miss = r"terminal errors .* exceed the tolerance 1e-16"
    with pytest.raises(PlanningError, match=miss):
        plan_static_move(p, 0.0, 1 / p.r, max_lean=np.radians(1.0),
                         terminal_tolerance=1e-16)
    # Nelder-Mead: test_nelder_mead_budget_and_terminal_tolerance.
    with pytest.raises(PlanningError, match=miss):
        plan_waypoints(p, [Waypoint(position=(1.0, 0.5))],
                       max_lean=np.radians(1.0), terminal_tolerance=1e-16)


def test_solver_chatter_is_silenced_and_folded_into_the_error(capfd,
                                                              caplog):
    from ballbot_drake.planning import PlanningError, plan_freeform_move
    from ballbot_drake import BallbotParameters
    p = BallbotParameters()
    with pytest.raises(PlanningError, match=r"maximum iteration limit"):
        plan_freeform_move(p, 0.0, 1 / p.r, max_iterations=1,
                           warm_start=False)
    with pytest.raises(PlanningError, match="no static plan"):
        toolkit_infeasible = dict(max_lean=np.radians(0.01), tf_bounds=(
            0.5, 2.0))
        from ballbot_drake.planning import plan_static_move
        plan_static_move(p, 0.0, 10 / p.r, **toolkit_infeasible)
    out, err = capfd.readouterr()
    assert out == "" and "WARNING" not in err and "XXX" not in err
    assert not [r for r in caplog.records if r.name == "drake"]


def _floor_paths(plan):
    """Each plane's planned floor position on 101 times of a plan."""
    planes = plan.planes if hasattr(plan, "planes") else {"x": plan.plane}
    t = np.linspace(plan.t0, plan.tf, 101)
    return np.array([planes[q].floor_position(t) for q in sorted(planes)])


def test_plans_on_two_threads_match_serial_plans(capfd):
    """The solves are thread-safe: plans solved at the same time on
    threads (SNOPT and IPOPT, silenced together) equal the serial ones,
    and stdout works again afterwards."""
    import os
    import threading
    jobs = [lambda: plan_static_move(P, 0.0, ONE_METRE,
                                     max_lean=PAPER_MAX_LEAN),
            lambda: plan_static_move(P, 0.0, 2 * ONE_METRE,
                                     max_lean=PAPER_MAX_LEAN,
                                     method="ipopt"),
            lambda: plan_waypoints(P, circular_arc_waypoints()).segments[0]]
    serial = [job() for job in jobs]
    threaded = [None] * len(jobs)

    def run(i):
        threaded[i] = jobs[i]()
    threads = [threading.Thread(target=run, args=(i,))
               for i in range(len(jobs))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for a, b in zip(serial, threaded):
        assert abs(a.tf - b.tf) < 1e-9
        np.testing.assert_allclose(_floor_paths(b), _floor_paths(a),
                                   rtol=0, atol=1e-6)
    os.write(1, b"after\n")
    assert capfd.readouterr().out == "after\n"


@pytest.mark.parametrize("method", ["snopt", "ipopt"])
def test_interrupted_solve_raises_keyboard_interrupt(method):
    """Ctrl-C during an evaluation comes out of the solve as
    KeyboardInterrupt (Drake's SNOPT wraps it in a RuntimeError)."""
    from pydrake.solvers import MathematicalProgram
    calls = []

    def F(Z):
        calls.append(1)
        if len(calls) > 2:
            raise KeyboardInterrupt
        return (Z - 1.0)**2
    function = complex_step.SmoothFunction(F)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(2, "z")
    prog.AddCost(lambda zz: function.view(slice(0, 2))(zz).sum(), z)
    with pytest.raises(KeyboardInterrupt):
        toolkit.solve(prog, method, np.zeros(2))


@pytest.mark.parametrize("method", ["snopt", "ipopt"])
def test_a_spent_budget_stops_the_solve_naming_it(method):
    from pydrake.solvers import MathematicalProgram
    budget = toolkit.SolveBudget(1e-6, what="the test plan")
    function = complex_step.SmoothFunction(lambda Z: (Z - 1.0)**4, budget)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(2, "z")
    prog.AddCost(lambda zz: function.view(slice(0, 2))(zz).sum(), z)
    with pytest.raises(PlanningError, match=r"the test plan \(.*\) "
                       r"exceeded its time budget max_solve_time_s = "
                       r"1e-06 s"):
        toolkit.solve(prog, method, np.zeros(2), budget=budget)


def _rosenbrock():
    from pydrake.solvers import MathematicalProgram
    function = complex_step.SmoothFunction(
        lambda Z: (1.0 - Z[:, :1])**2 + 100.0 * (Z[:, 1:] - Z[:, :1]**2)**2)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(2, "z")
    prog.AddCost(lambda zz: function.view(slice(0, 1))(zz)[0], z)
    return prog


def test_snopt_major_iteration_cap_returns_its_last_iterate():
    """major_iterations caps SNOPT's majors below the budget's limit: the
    capped solve (info 32) returns its last iterate, not IPOPT's solve
    from it, even with ipopt_after="failure"; with the derivative line
    search and unbounded QP iterations (options SNOPT would refuse by
    name if misspelt) the uncapped solve reaches the minimum (1, 1)."""
    start = np.array([-1.2, 1.0])
    capped, _, status = toolkit.solve(
        _rosenbrock(), "snopt", start, major_iterations=3,
        ipopt_after="failure")
    assert capped.get_solver_details().info == 32
    assert "ipopt" not in status
    assert np.any(capped.GetSolution() != start)
    full, _, status = toolkit.solve(
        _rosenbrock(), "snopt", start, ipopt_after="failure",
        qp_iterations=2**31 - 1, derivative_linesearch=True)
    assert full.is_success(), status
    np.testing.assert_allclose(full.GetSolution(), [1.0, 1.0], atol=1e-4)


def test_planning_imports_no_process_pools_and_no_cycles():
    """planning/ is below the process pools (a caller passes its map) and
    freeform_3d builds on freeform, not the other way round (function-
    level imports count)."""
    import ast
    import pathlib
    folder = pathlib.Path(toolkit.__file__).parent
    imported = {}
    for path in folder.glob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
            elif isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
        imported[path.stem] = names
    for module, names in imported.items():
        assert not any(n.startswith("ballbot_drake.parallel")
                       for n in names), module
    assert "ballbot_drake.planning.freeform_3d" not in imported["freeform"]
    assert not (folder / "knots.py").exists()
