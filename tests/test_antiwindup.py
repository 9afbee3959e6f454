"""Anti-windup by back-calculation (control/antiwindup.py): the law of
every saturated integral against its formula by hand (continuous,
sampled, symbolic), and the closed loop that it fixes: from a lean the
balancing loop survives, the robot comes back to its goal; and station
keeping, the target at the start (a constant plan)."""

import json

import numpy as np
import pytest

from pydrake.symbolic import Expression

from ballbot_drake import BallbotParameters
from ballbot_drake.cli import main
from ballbot_drake.cli_run import GOAL_TOLERANCE, SPEED_TOLERANCE
from ballbot_drake.control import (
    BalancingController, ControllerGains, LqrController, TrackingController,
    lqr_gain)
from ballbot_drake.control.antiwindup import tracking_time
from ballbot_drake.control.pid import BrakingCurve, braking_acceleration
from ballbot_drake.model.dynamics import ball_acceleration
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import ClosedLoopConfig, build_loop, simulate
from ballbot_drake.simulation.scenarios import run_plan

G = ControllerGains()
LIMIT = ClosedLoopConfig.torque_limit_Nm


def _fixed(system, context, **values):
    for name, value in values.items():
        system.GetInputPort(name).FixValue(context, value)


def _balancing_integrand(phi_d, phi, phidot, z):
    """z' of the balancing PID at +-LIMIT by hand (Drake's convention:
    kp = -Kp, ...; u = kp e + ki z + kd edot, v = sat(u),
    z' = e + (v - u) / (ki T_t))."""
    kp, ki, kd = -G.balance_kp, -G.balance_ki, -G.balance_kd
    e = phi_d - phi
    u = kp * e + ki * z + kd * (0.0 - phidot)
    v = np.clip(u, -LIMIT, LIMIT)
    return e + (v - u) / (ki * tracking_time(kp, ki, kd)), v


@pytest.mark.parametrize("phi, z", [(0.001, 0.0), (0.1, 0.0),
                                    (-0.1, 0.3), (0.001, -0.05)])
def test_balancing_integral_is_back_calculated(phi, z):
    """Inside the drive limit z' = phi_d - phi, the plain PID; outside,
    the excess drives z back (by hand, to 1e-12)."""
    controller = BalancingController(G, torque_limit=LIMIT)
    context = controller.CreateDefaultContext()
    _fixed(controller, context, phi_desired=[0.0, 0.0],
           state=[0.3, phi, 0.0, 0.01])
    context.SetContinuousState([z])
    expected, torque = _balancing_integrand(0.0, phi, 0.01, z)
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(), [expected],
        rtol=1e-12)
    np.testing.assert_allclose(
        controller.get_torque_output_port().Eval(context), [torque],
        rtol=1e-12)
    if abs(torque) < LIMIT:
        np.testing.assert_allclose(expected, -phi, rtol=1e-12)


def test_sampled_integral_sums_the_same_integrand():
    """The digital PID (time_period h): z[n+1] = z[n] + h z'[n] with the
    continuous law's integrand, saturated or not."""
    h = 1e-3
    controller = BalancingController(G, time_period=h, torque_limit=LIMIT)
    context = controller.CreateDefaultContext()
    for phi in (0.001, 0.1):
        _fixed(controller, context, phi_desired=[0.0, 0.0],
               state=[0.0, phi, 0.0, 0.01])
        context.SetDiscreteState([0.02])
        update = controller.EvalUniquePeriodicDiscreteUpdate(context)
        expected, _ = _balancing_integrand(0.0, phi, 0.01, 0.02)
        np.testing.assert_allclose(update.get_vector().CopyToVector(),
                                   [0.02 + h * expected], rtol=1e-12)


def test_tracking_integral_is_back_calculated_from_the_compensation():
    """The paper's linear tracking law (braking_share 0): a 5 rad ball
    error saturates phi_c at the compensation limit: z' = e + (phi_c -
    u) / (Ki_t T_t)."""
    controller = TrackingController(ControllerGains(braking_share=0.0))
    context = controller.CreateDefaultContext()
    _fixed(controller, context, theta_plan=[5.0, 0.0],
           phi_plan=[0.0, 0.0], state=[0.0, 0.0, 0.0, 0.0])
    context.SetContinuousState([0.1])
    u = G.track_kp * 5.0 + G.track_ki * 0.1
    t_t = np.sqrt(G.track_kd / G.track_ki)
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(),
        [5.0 + (G.compensation_limit - u) / (G.track_ki * t_t)],
        rtol=1e-12)


def _braking_curve_by_hand(e, a):
    """g(e) and h(e) of BrakingCurve (slope Kp_t / Kd_t, deceleration
    a) by hand."""
    near = a / (2 * (G.track_kp / G.track_kd) ** 2)
    return (e / (1 + (e / (4 * near)) ** 2) ** 0.25,
            e / (1 + (e / near) ** 2))


@pytest.mark.parametrize("e", [1e-3, 0.3, 5.0, -40.0])
def test_tracking_law_with_its_braking_curve(e):
    """With the default braking curve: phi_c = sat(Kp_t g(e) + Ki_t z +
    Kd_t edot), z' = h(e) (not back-calculated), a from Eq. 8 at the
    compensation limit on Table I's robot."""
    a = braking_acceleration(G)
    np.testing.assert_allclose(a, G.braking_share * abs(ball_acceleration(
        BallbotParameters(), G.compensation_limit, 0.0, 0.0)), rtol=1e-15)
    controller = TrackingController(G)
    context = controller.CreateDefaultContext()
    _fixed(controller, context, theta_plan=[e, 0.5],
           phi_plan=[0.0, 0.0], state=[0.0, 0.0, 0.0, 0.0])
    context.SetContinuousState([0.1])
    g, h = _braking_curve_by_hand(e, a)
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(), [h],
        rtol=1e-12)
    u = G.track_kp * g + G.track_ki * 0.1 + G.track_kd * 0.5
    np.testing.assert_allclose(
        controller.get_phi_compensation_output_port().Eval(context),
        [np.clip(u, -G.compensation_limit, G.compensation_limit)],
        rtol=1e-12)


def test_braking_curve_is_the_linear_law_near_zero_and_inside_the_parabola():
    """The BrakingCurve System, on errors of both signs from 1e-4 to 1e4:
    g and h as by hand, odd, g(e) = e + O(e^3) and h(e) = e + O(e^3)
    (the linearization is the PD's), and k |g(e)| <= sqrt(2 a |e|) (the
    PD brakes on or before the constant-deceleration curve); edot passes
    through."""
    a = braking_acceleration(G)
    k = G.track_kp / G.track_kd
    near = a / (2 * k ** 2)
    curve = BrakingCurve(k, a)
    context = curve.CreateDefaultContext()
    magnitudes = np.geomspace(1e-4, 1e4, 60)
    for e in np.concatenate([magnitudes, -magnitudes]):
        curve.get_input_port().FixValue(context, [e, 2.0])
        g, edot, h = curve.get_output_port().Eval(context)
        np.testing.assert_allclose([g, h], _braking_curve_by_hand(e, a),
                                   rtol=1e-12)
        assert edot == 2.0 and np.sign(g) == np.sign(h) == np.sign(e)
        assert k * abs(g) <= np.sqrt(2 * a * abs(e)) * (1 + 1e-12)
        if abs(e) < 1e-2:
            # The leading terms: g = e - e^3 / (64 near^2), h = e - e^3 /
            # near^2.
            assert abs(g - e) <= 1.01 * abs(e) ** 3 / (64 * near ** 2)
            assert abs(h - e) <= 1.01 * abs(e) ** 3 / near ** 2
    for slope, acceleration in ((0.0, a), (k, np.inf)):
        with pytest.raises(ValueError, match="finite slope > 0"):
            BrakingCurve(slope, acceleration)


def test_lqr_integral_is_back_calculated():
    """tau = sat(-K [x - x_p, z]), z' = theta_p - theta + (v - u) /
    (-K_z T_t), T_t = sqrt(K_thetadot / K_z)."""
    K, _ = lqr_gain(None, G)
    controller = LqrController(None, G, torque_limit=LIMIT)
    context = controller.CreateDefaultContext()
    x = np.array([0.2, 0.05, 0.0, 0.0])
    _fixed(controller, context, plan_state=np.zeros(4), state=x)
    context.SetContinuousState([0.1])
    u = -K[0] @ np.append(x, 0.1)
    v = np.clip(u, -LIMIT, LIMIT)
    t_t = np.sqrt(abs(K[0, 2] / K[0, 4]))
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(),
        [-0.2 + (v - u) / (-K[0, 4] * t_t)], rtol=1e-12)
    np.testing.assert_allclose(
        controller.get_torque_output_port().Eval(context), [v], rtol=1e-12)


def test_saturation_aware_lqr_limits_the_ball_terms():
    """A 5 rad ball error: the ball's terms -K [theta, thetadot, z] are
    held at |K_phi| compensation_limit before the lean's are added; z'
    takes both saturations' excesses; position_limit=False is the plain
    LQR."""
    K, _ = lqr_gain(None, G)
    k = -K[0]
    controller = LqrController(None, G, torque_limit=LIMIT)
    context = controller.CreateDefaultContext()
    x = np.array([5.0, -0.0357, 0.0, 0.0])  # the lean term: -426 N m
    _fixed(controller, context, plan_state=np.zeros(4), state=x)
    context.SetContinuousState([0.1])
    limit = abs(k[1]) * G.compensation_limit
    u_p = k[0] * 5.0 + k[4] * 0.1
    v_p = np.clip(u_p, -limit, limit)
    u = v_p + k[1] * x[1]
    v = np.clip(u, -LIMIT, LIMIT)
    t_t = np.sqrt(abs(K[0, 2] / K[0, 4]))
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(),
        [-5.0 + (v_p - u_p + v - u) / (k[4] * t_t)], rtol=1e-12)
    np.testing.assert_allclose(
        controller.get_torque_output_port().Eval(context), [v], rtol=1e-12)
    assert abs(v) < LIMIT  # inside the drive limit: the ball terms held
    plain = LqrController(None, G, torque_limit=LIMIT, position_limit=False)
    context = plain.CreateDefaultContext()
    _fixed(plain, context, plan_state=np.zeros(4), state=x)
    context.SetContinuousState([0.1])
    np.testing.assert_allclose(
        plain.get_torque_output_port().Eval(context),
        [np.clip(k @ np.append(x, 0.1), -LIMIT, LIMIT)], rtol=1e-12)
    assert plain.get_torque_output_port().Eval(context)[0] == LIMIT


def test_back_calculation_converts_to_symbolic():
    """The symbolic copy (the generated path's source) gives the float
    derivative at a saturated state."""
    controller = BalancingController(G, torque_limit=LIMIT)
    symbolic = controller.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    _fixed(symbolic, context, phi_desired=[Expression(0.0)] * 2,
           state=[Expression(v) for v in (0.3, 0.1, 0.0, 0.01)])
    context.SetContinuousState([Expression(0.2)])
    derivative = symbolic.EvalTimeDerivatives(context).CopyToVector()[0]
    expected, _ = _balancing_integrand(0.0, 0.1, 0.01, 0.2)
    np.testing.assert_allclose(derivative.Evaluate(), expected, rtol=1e-12)


@pytest.mark.parametrize("lean_deg", [7.0, 8.0, 15.0])
def test_the_robot_returns_to_its_goal_after_a_large_lean(one_metre_plan,
                                                          lean_deg):
    """The 1 m move from a lean past the 6 deg that the loop without
    anti-windup came back from (the compensation limit held the tracking
    PID's output while its integral wound up, and the robot ran away:
    docs/control.md): back within the goal tolerance, at rest, in the
    plan's time and simulate's default 8 s."""
    metrics, _, _ = run_plan(one_metre_plan, (1.0, 0.0), initial_states={
        "x": [0.0, np.radians(lean_deg), 0.0, 0.0]})
    assert metrics["peak_torque_Nm"] <= LIMIT + 1e-9
    assert _reached(metrics)


def _home_at_rest(gains, lean_deg=0.0, impulse_Ns=0.0, t_final=90.0):
    """Whether the robot, at rest at the origin from a lean or a push
    (N s over 0.1 s at t = 1 s), is back within the goal tolerance and
    slower than the speed tolerance at t_final (and never fell)."""
    push = {"x": {"start_s": 1.0, "duration_s": 0.1,
                  "force_N": impulse_Ns / 0.1}} if impulse_Ns else {}
    loop = build_loop(None, gains=gains, push=push)
    m = simulate(loop, t_final=t_final, initial_states={
        "x": [0.0, np.radians(lean_deg), 0.0, 0.0]}).metrics
    return (not m["fell"]
            and abs(m["final_position_m"][0]) < GOAL_TOLERANCE
            and abs(m["final_velocity_m_per_s"][0]) < SPEED_TOLERANCE)


@pytest.mark.parametrize("start", [{"lean_deg": 20.5}, {"impulse_Ns": 400.0}])
def test_the_braking_curve_brings_the_robot_home_from_far(start):
    """From a 20.5 deg lean (the ball runs about 30 m out) or a 400 N s
    push (6 m/s) the default tracking law is home and at rest within
    90 s; the paper's linear law (braking_share 0) brakes too late,
    overshoots and is still swinging then."""
    assert _home_at_rest(G, **start)
    assert not _home_at_rest(ControllerGains(braking_share=0.0), **start)


def test_both_planes_return_after_a_large_lean(one_one_plan_3d):
    """The (1, 1) m move of the planar plants in both planes, 8 deg of
    lean in x: back within the goal tolerance."""
    metrics, _, _ = run_plan(one_one_plan_3d, (1.0, 1.0), initial_states={
        "x": [0.0, np.radians(8.0), 0.0, 0.0]})
    assert _reached(metrics)


def test_the_3d_robot_keeps_station_after_a_large_lean():
    """The multibody plant (its digital cascade) holding its place from
    8 deg: the ball runs out, the tracking PID's output held at the
    compensation limit; back within the goal tolerance, at rest, 7 s on
    (without the back-calculation the loop swings past the start and
    out again: docs/control.md)."""
    plan = plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (0.0, 0.0))
    metrics, _, _ = run_plan(
        plan, (0.0, 0.0), settle=6.5,
        config=ClosedLoopConfig(plant="multibody"),
        initial_states={"x": [0.0, np.radians(8.0), 0.0, 0.0]})
    assert metrics["peak_compensation_deg"] == pytest.approx(
        np.degrees(G.compensation_limit), rel=1e-9)
    assert metrics["peak_torque_Nm"] <= LIMIT + 1e-9
    assert _reached(metrics)


def _reached(metrics):
    return (not metrics["fell"] and metrics["final_error_m"] < GOAL_TOLERANCE
            and np.hypot(*metrics["final_velocity_m_per_s"]) < SPEED_TOLERANCE)


def test_station_keeping_plans_upright_rest_at_the_start():
    plan = plan_static_move_3d(BallbotParameters(), (0.5, -0.2), (0.5, -0.2))
    t = np.linspace(plan.t0, plan.tf, 7)
    np.testing.assert_array_equal(plan.floor_path(t),
                                  np.tile([[0.5], [-0.2]], (1, 7)))
    assert plan.peak_lean == 0.0 and plan.tf > plan.t0


def test_station_keeping_recovers_a_push_in_place():
    """A 150 N, 0.1 s push (15 N s) on the robot holding its place: it is
    back within the goal tolerance of the start, at rest, 10 s on."""
    plan = plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (0.0, 0.0))
    metrics, _, _ = run_plan(
        plan, (0.0, 0.0), settle=10.0,
        config=ClosedLoopConfig(push={"x": {
            "start_s": 1.0, "duration_s": 0.1, "force_N": 150.0}}))
    assert metrics["peak_lean_deg"] > 2.0  # the push did lean it
    assert _reached(metrics)


def test_simulate_keeps_station_from_a_lean(capsys):
    """simulate --x 0 --y 0: no refusal, the same verdict and summary."""
    code = main(["simulate", "--x", "0", "--y", "0", "--initial-lean-deg",
                 "8", "--json"])
    metrics = json.loads(capsys.readouterr().out)
    assert code == 0 and metrics["reached_goal"]
    assert metrics["target_m"] == [0.0, 0.0]
    assert metrics["peak_lean_deg"] == pytest.approx(8.0, abs=1e-9)


@pytest.mark.parametrize("limit", [0, 0.0, -1.0, float("nan")])
def test_a_position_limit_that_is_not_positive_is_refused(limit):
    with pytest.raises(ValueError, match="position_limit must be > 0"):
        LqrController(None, G, torque_limit=LIMIT, position_limit=limit)
