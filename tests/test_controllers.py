import dataclasses

import numpy as np
import pytest

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import (
    InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import Linearize

from ballbot_drake import BallbotParameters
from ballbot_drake.simulation import (
    PlanSource, build_closed_loop, plane_trajectories)
from ballbot_drake.control.controllers import (
    DEFAULT_BALANCE_POLES, DEFAULT_TRACK_POLES, BalancingController,
    ControllerGains, LqrController, TrackingController, _inner_gains,
    closed_loop_poles, design_gains, lqr_gain, pid_closed_loop_matrix,
    upright_linearization)
from ballbot_drake.planning import plan_static_move

G = ControllerGains()


def test_default_gains_are_the_design():
    designed = design_gains()
    for field in ("balance_kp", "balance_ki", "balance_kd", "track_kp",
                  "track_ki", "track_kd"):
        np.testing.assert_allclose(getattr(G, field),
                                   getattr(designed, field), rtol=1e-5)
    assert DEFAULT_BALANCE_POLES == (3.0, 10.0, 40.0)
    assert DEFAULT_TRACK_POLES == (0.8, 0.8, 0.8)


def test_documented_closed_loop_poles():
    poles = closed_loop_poles(G)
    np.testing.assert_allclose(
        poles, np.sort_complex([-40.0287, -9.8691, -3.2918,
                                -0.86855 - 0.48765j, -0.86855 + 0.48765j,
                                -0.47336]), atol=2e-3)
    assert np.max(poles.real) < -0.4


def test_inner_loop_pole_placement_is_exact_on_the_reduced_model():
    p = BallbotParameters()
    kp, ki, kd = _inner_gains(p, (3.0, 10.0, 40.0))
    det = p.alpha * p.gamma - p.beta**2
    b = (p.alpha + p.beta) / det
    lam2 = p.alpha * p.beta * p.g / (p.r * det)
    np.testing.assert_allclose(
        np.roots([1, b * kd, b * kp - lam2, b * ki]).real.min(), -40.0,
        rtol=1e-9)


def test_separately_designed_loops_are_unstable_together():
    """Why design_gains works on the full loop: triple poles designed for
    each loop alone (inner at -6, outer at -0.8 on theta'' = c phi) give an
    unstable cascade, through the tracking D term's coupling."""
    p = BallbotParameters()
    kp, ki, kd = _inner_gains(p, (6.0, 6.0, 6.0))
    c = p.beta * p.g / (p.r * (p.alpha + p.beta))
    w = 0.8
    gains = ControllerGains(balance_kp=kp, balance_ki=ki, balance_kd=kd,
                            track_kp=3 * w**2 / c, track_ki=w**3 / c,
                            track_kd=3 * w / c)
    assert np.max(closed_loop_poles(gains).real) > 1.0


def _linearized_poles(loop):
    context = loop.diagram.CreateDefaultContext()
    linear = Linearize(loop.diagram, context,
                       input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput)
    return np.sort_complex(np.linalg.eigvals(linear.A()))


@pytest.mark.parametrize("plant", ["python", "symbolic"])
def test_diagram_linearization_matches_hand_computed_poles(plant):
    """Drake's Linearize of the wired Diagram (plant + PidControllers +
    saturation + sums) against the poles from the plant's A, B and the
    gains by hand."""
    loop = build_closed_loop(None, friction="viscous", plant=plant)
    np.testing.assert_allclose(_linearized_poles(loop),
                               closed_loop_poles(G), rtol=1e-6, atol=1e-9)
    no_tracking = build_closed_loop(None, friction="viscous", plant=plant,
                                    tracking=False)
    np.testing.assert_allclose(
        _linearized_poles(no_tracking),
        closed_loop_poles(G, tracking=False), rtol=1e-6, atol=1e-8)


def test_balancing_controller_known_output():
    controller = BalancingController(G)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("phi_desired").FixValue(context, [0.01, 0.002])
    controller.GetInputPort("state").FixValue(context, [3.0, 0.02, 1.0, 0.1])
    tau = controller.GetOutputPort("torque").Eval(context)[0]
    np.testing.assert_allclose(
        tau, G.balance_kp * (0.02 - 0.01) + G.balance_kd * (0.1 - 0.002),
        rtol=1e-12)
    # The integral of phi_d - phi is a continuous state.
    context.SetContinuousState([0.5])
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(), [-0.01])
    np.testing.assert_allclose(
        controller.GetOutputPort("torque").Eval(context)[0],
        tau - G.balance_ki * 0.5, rtol=1e-12)


def test_tracking_controller_eq15_and_saturation():
    controller = TrackingController(G)
    context = controller.CreateDefaultContext()
    controller.GetInputPort("theta_plan").FixValue(context, [1.0, 0.5])
    controller.GetInputPort("phi_plan").FixValue(context, [0.003, 0.001])
    controller.GetInputPort("state").FixValue(context, [0.9, 0.0, 0.4, 0.0])
    phi_c = G.track_kp * 0.1 + G.track_kd * 0.1
    np.testing.assert_allclose(
        controller.GetOutputPort("phi_compensation").Eval(context), [phi_c],
        rtol=1e-12)
    np.testing.assert_allclose(
        controller.GetOutputPort("phi_desired").Eval(context),
        [0.003 + phi_c, 0.001], rtol=1e-12)
    controller.GetInputPort("theta_plan").FixValue(context, [100.0, 0.0])
    np.testing.assert_allclose(
        controller.GetOutputPort("phi_compensation").Eval(context),
        [G.compensation_limit])


@pytest.mark.parametrize("make", [lambda: BalancingController(G),
                                  lambda: TrackingController(G),
                                  lambda: LqrController()])
def test_controllers_convert_to_autodiff(make):
    """The AutoDiffXd copy gives the float outputs and their derivative
    with respect to the measured state (the gains, by hand for the PID)."""
    system = make()
    converted = system.ToAutoDiffXd()
    context = system.CreateDefaultContext()
    ad_context = converted.CreateDefaultContext()
    state = np.array([0.9, 0.01, 0.4, -0.02])
    for i in range(system.num_input_ports()):
        port = system.get_input_port(i)
        value = state if port.get_name() == "state" else \
            np.linspace(0.1, 0.2, port.size())
        port.FixValue(context, value)
        if port.get_name() == "state":
            ad_value = [AutoDiffXd(v, np.eye(4)[k])
                        for k, v in enumerate(value)]
        else:
            ad_value = [AutoDiffXd(v, np.zeros(4)) for v in value]
        converted.get_input_port(i).FixValue(ad_context, ad_value)
    out = system.get_output_port(0).Eval(context)
    ad_out = converted.get_output_port(0).Eval(ad_context)
    np.testing.assert_allclose([v.value() for v in ad_out], out,
                               rtol=1e-14)
    if system.get_name() == "balancing_controller":
        np.testing.assert_allclose(ad_out[0].derivatives(),
                                   [0, G.balance_kp, 0, G.balance_kd],
                                   rtol=1e-12)


def test_lqr_gain_solves_the_riccati_equation():
    A, B = upright_linearization()
    Aa = np.zeros((5, 5))
    Aa[:4, :4] = A
    Aa[4, 0] = -1.0
    Ba = np.vstack([B, [[0.0]]])
    K, S = lqr_gain()
    Q, R = np.diag(G.lqr_q), np.array([[G.lqr_r]])
    residual = Aa.T @ S + S @ Aa - S @ Ba @ np.linalg.solve(R, Ba.T @ S) + Q
    np.testing.assert_allclose(residual, 0.0, atol=1e-6 * np.abs(S).max())
    np.testing.assert_allclose(K, np.linalg.solve(R, Ba.T @ S), rtol=1e-9)
    assert np.max(np.linalg.eigvals(Aa - Ba @ K).real) < 0


def test_plan_source_plays_the_plan():
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=np.radians(0.41))
    source = PlanSource(plan.plane_trajectories()["x"])
    context = source.CreateDefaultContext()
    for t in (0.0, 4.9, 12.0, plan.tf, plan.tf + 5):
        context.SetTime(t)
        tc = min(t, plan.tf)
        phi, phidot, _ = plan.body.evaluate(np.array(tc))
        ball = plan.ball.value(tc).ravel()
        # The rate is the derivative of the quintic Hermite conversion.
        np.testing.assert_allclose(
            source.GetOutputPort("phi_plan").Eval(context),
            [phi, phidot if t <= plan.tf else 0.0], atol=1e-9)
        np.testing.assert_allclose(
            source.GetOutputPort("theta_plan").Eval(context), ball,
            atol=1e-10)
        np.testing.assert_allclose(
            source.GetOutputPort("plan_state").Eval(context),
            [ball[0], phi, ball[1], phidot if t <= plan.tf else 0.0],
            atol=1e-9)
    context.SetTime(4.9)
    np.testing.assert_allclose(
        source.GetOutputPort("feedforward_torque").Eval(context),
        plan.plane.torque(np.array([4.9])), rtol=1e-6)


def test_gains_yaml_round_trip(tmp_path):
    gains = dataclasses.replace(G, track_kp=0.5, lqr_q=(1, 2, 3, 4, 5))
    filename = tmp_path / "gains.yaml"
    gains.save_yaml(filename)
    assert ControllerGains.load_yaml(filename) == gains


@pytest.mark.parametrize("kwargs, match", [
    (dict(balance_kp=-1.0), "balance_kp must be > 0"),
    (dict(track_ki=-0.1), "track_ki must be >= 0"),
    (dict(compensation_limit=0.0), "compensation_limit must be > 0"),
    (dict(balance_kd=np.nan), "balance_kd must be finite"),
    (dict(lqr_q=(1.0, 2.0)), "lqr_q must be 5 numbers"),
])
def test_bad_gains(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ControllerGains(**kwargs)


def test_bad_gains_yaml():
    with pytest.raises(ValueError, match="cannot read ControllerGains"):
        ControllerGains.load_yaml(data="balance_kp: [")
    with pytest.raises(ValueError, match="balance_kp must be > 0"):
        ControllerGains.load_yaml(data="balance_kp: -3.0")


def test_bad_design_poles():
    with pytest.raises(ValueError, match="poles > 0"):
        design_gains(balance_poles=(1.0, -2.0, 3.0))
    A, B = upright_linearization()
    assert pid_closed_loop_matrix(A, B, G).shape == (6, 6)
