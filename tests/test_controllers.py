"""The controllers and their design against independent computations:
Drake's Linearize of the wired Diagrams, Drake's LQR solution, the
equations in the controllers' docstrings evaluated by hand."""

import dataclasses

import numpy as np
import pytest

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import (
    Diagram, DiagramBuilder, InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from ballbot_drake import BallbotParameters, BallbotPlant
from ballbot_drake.simulation import build_closed_loop
from ballbot_drake.control import (
    DEFAULT_BALANCE_POLES, DEFAULT_TRACK_POLES, BalancingController,
    ControllerGains, LqrController, PidCascade, TrackingController,
    closed_loop_matrix, closed_loop_poles, design_gains, inner_loop_gains,
    lqr_gain, pid_closed_loop_matrix, upright_linearization)
from ballbot_drake.planning import plan_static_move

G = ControllerGains()
GAIN_FIELDS = ("balance_kp", "balance_ki", "balance_kd", "track_kp",
               "track_ki", "track_kd")


def test_default_gains_are_the_design():
    designed = design_gains()
    for field in GAIN_FIELDS:
        np.testing.assert_allclose(getattr(G, field),
                                   getattr(designed, field), rtol=1e-5)
    assert DEFAULT_BALANCE_POLES == (3.0, 10.0, 40.0)
    assert DEFAULT_TRACK_POLES == (0.8, 0.8, 0.8)


def test_documented_closed_loop_poles():
    """All six achieved poles of the default (unreachable) pole set, as
    ControllerGains' docstring states them."""
    poles = closed_loop_poles(G)
    np.testing.assert_allclose(
        poles, np.sort_complex([-40.0287, -9.8691, -3.2918,
                                -0.86855 - 0.48765j, -0.86855 + 0.48765j,
                                -0.47336]), atol=2e-3)


def _linearized_poles(loop):
    context = loop.diagram.CreateDefaultContext()
    linear = Linearize(loop.diagram, context,
                       input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput)
    return np.sort_complex(np.linalg.eigvals(linear.A()))


@pytest.mark.parametrize("balance_poles, track_poles", [
    ((3.0, 10.0, 40.0), (0.2, 0.3, 0.4)),
    ((2.0, 5.0, 20.0), (0.2, 0.3, 0.4)),
    ((8.0, 20.0, 60.0), (0.2, 0.3, 0.4)),
])
def test_design_places_every_pole_of_a_reachable_set(balance_poles,
                                                     track_poles):
    """Each of the six requested poles is a pole of the wired closed loop
    (Drake's Linearize of build_closed_loop's Diagram with the designed
    gains), not only of the design's own matrix."""
    gains = design_gains(balance_poles=balance_poles,
                         track_poles=track_poles)
    requested = np.sort_complex(-np.array(balance_poles + track_poles,
                                          dtype=complex))
    np.testing.assert_allclose(closed_loop_poles(gains), requested,
                               rtol=1e-9)
    loop = build_closed_loop(None, friction="viscous", gains=gains)
    np.testing.assert_allclose(_linearized_poles(loop), requested,
                               rtol=1e-6)


def test_design_fits_a_repeated_pole_through_the_polynomial():
    """A triple track pole (reachable): the closed loop's characteristic
    polynomial is prod(s + pole) coefficient by coefficient (eigenvalues
    of a triple root are ill-conditioned, the polynomial is not)."""
    poles = (3.0, 10.0, 40.0, 0.3, 0.3, 0.3)
    gains = design_gains(balance_poles=poles[:3], track_poles=poles[3:])
    np.testing.assert_allclose(np.poly(pid_closed_loop_matrix(gains)),
                               np.poly([-w for w in poles]), rtol=1e-9)


def test_inner_loop_gains_place_the_poles_exactly_without_friction():
    """On the frictionless upright linearization the phi row does not see
    theta, so the five-state balancing loop has the three requested poles
    and the ball's double integrator: s^2 prod(s + pole)."""
    p = BallbotParameters()
    poles = (3.0, 10.0, 40.0)
    kp, ki, kd = inner_loop_gains(p, poles)
    gains = ControllerGains(balance_kp=kp, balance_ki=ki, balance_kd=kd)
    characteristic = np.poly(pid_closed_loop_matrix(
        gains, p, tracking=False, friction="none"))
    expected = np.poly([-3.0, -10.0, -40.0, 0.0, 0.0])
    np.testing.assert_allclose(characteristic, expected, rtol=1e-9,
                               atol=1e-9 * np.abs(expected).max())


def test_separately_designed_loops_are_unstable_together():
    """Why design_gains works on the full loop: triple poles designed for
    each loop alone (inner at -6, outer at -0.8 on theta'' = c phi) give an
    unstable cascade, through the tracking D term's coupling."""
    p = BallbotParameters()
    kp, ki, kd = inner_loop_gains(p, (6.0, 6.0, 6.0))
    c = p.beta * p.g / (p.r * (p.alpha + p.beta))
    w = 0.8
    gains = ControllerGains(balance_kp=kp, balance_ki=ki, balance_kd=kd,
                            track_kp=3 * w**2 / c, track_ki=w**3 / c,
                            track_kd=3 * w / c)
    assert np.max(closed_loop_poles(gains).real) > 1.0


def _closed_loop_by_hand(A, B, g, tracking):
    """The cascade's closed-loop A at upright from the controllers'
    docstring equations with the plan at rest and the compensation limit
    inactive, on [x, z_b = int(phi_d - phi), z_t = int(theta_p - theta)]:
        phi_d = -Kp_t theta - Kd_t thetadot + Ki_t z_t,
        tau = Kp (phi - phi_d) - Ki z_b + Kd phidot."""
    n = 6 if tracking else 5
    phi_d = np.zeros(n)
    if tracking:
        phi_d[[0, 2, 5]] = -g.track_kp, -g.track_kd, g.track_ki
    tau = -g.balance_kp * phi_d
    tau[[1, 3, 4]] += g.balance_kp, g.balance_kd, -g.balance_ki
    Acl = np.zeros((n, n))
    Acl[:4, :4] = A
    Acl[:4] += np.outer(B[:, 0], tau)
    Acl[4] = phi_d - np.eye(n)[1]
    if tracking:
        Acl[5, 0] = -1.0
    return Acl


@pytest.mark.parametrize("friction, tracking", [
    ("viscous", True), ("viscous", False), ("none", True)])
@pytest.mark.parametrize("gains", [G, ControllerGains(
    balance_kp=300.0, balance_ki=20.0, balance_kd=90.0, track_kp=0.3,
    track_ki=0.05, track_kd=0.4)])
def test_closed_loop_matrix_is_the_docstring_equations(friction, tracking,
                                                       gains):
    """The design's closed-loop matrix (Drake's Linearize of plant +
    PidCascade) entry by entry against the equations by hand on the
    plant's A, B; the LQR's against A_a - B_a K."""
    A, B = upright_linearization(None, friction)
    np.testing.assert_allclose(
        pid_closed_loop_matrix(gains, None, tracking, friction),
        _closed_loop_by_hand(A, B, gains, tracking), rtol=1e-12,
        atol=1e-12)
    K, _ = lqr_gain(None, G)
    Aa = np.block([[A, np.zeros((4, 1))], [-np.eye(5)[0]]])
    Ba = np.vstack([B, [[0.0]]])
    np.testing.assert_allclose(closed_loop_matrix(LqrController(), None,
                                                  friction),
                               Aa - Ba @ K, rtol=1e-12, atol=1e-9)


def test_diagram_linearization_matches_the_design_poles():
    """Drake's Linearize of build_closed_loop's Diagram (its own wiring
    of the controllers, saturation and sums) has the design's poles."""
    loop = build_closed_loop(None, friction="viscous")
    np.testing.assert_allclose(_linearized_poles(loop),
                               closed_loop_poles(G), rtol=1e-6, atol=1e-9)
    no_tracking = build_closed_loop(None, friction="viscous",
                                    tracking=False)
    np.testing.assert_allclose(
        _linearized_poles(no_tracking),
        closed_loop_poles(G, tracking=False), rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("make, name, inputs, outputs", [
    (lambda: BalancingController(G), "balancing_controller",
     ["phi_desired", "state"], ["torque"]),
    (lambda: TrackingController(G), "tracking_controller",
     ["theta_plan", "phi_plan", "state"],
     ["phi_desired", "phi_compensation"]),
    (lambda: LqrController(None, G), "lqr_controller",
     ["plan_state", "state"], ["torque"]),
])
def test_controllers_are_named_diagrams(make, name, inputs, outputs):
    """Diagram subclasses with the documented names and ports, each port
    also reachable through its get_<name>_{input,output}_port accessor."""
    system = make()
    assert isinstance(system, Diagram)
    assert system.get_name() == name
    assert [system.get_input_port(i).get_name()
            for i in range(system.num_input_ports())] == inputs
    assert [system.get_output_port(i).get_name()
            for i in range(system.num_output_ports())] == outputs
    for port in inputs:
        accessor = getattr(system, f"get_{port}_input_port")
        assert accessor().get_index() == \
            system.GetInputPort(port).get_index()
    for port in outputs:
        accessor = getattr(system, f"get_{port}_output_port")
        assert accessor().get_index() == \
            system.GetOutputPort(port).get_index()


@pytest.mark.parametrize("kwargs, inputs, outputs", [
    (dict(), ["theta_plan", "phi_plan", "state"],
     ["torque", "phi_desired", "phi_compensation"]),
    (dict(tracking=False, time_period=1e-3), ["phi_plan", "state"],
     ["torque", "phi_desired"]),
])
def test_pid_cascade_ports(kwargs, inputs, outputs):
    system = PidCascade(G, **kwargs)
    assert system.get_name() == "pid_cascade"
    assert [system.get_input_port(i).get_name()
            for i in range(system.num_input_ports())] == inputs
    assert [system.get_output_port(i).get_name()
            for i in range(system.num_output_ports())] == outputs


def test_pid_cascade_opened_at_the_compensation():
    """With break_compensation the balancing PID follows the input phi_c,
    tau = Kp (0 - phi_c) at rest, while the output phi_c is the tracking
    PID's (here saturated by a 5 rad ball error)."""
    cascade = PidCascade(G, break_compensation=True)
    context = cascade.CreateDefaultContext()
    for name, value in (("theta_plan", [0.0, 0.0]), ("phi_plan", [0.0, 0.0]),
                        ("state", [5.0, 0.0, 0.0, 0.0]),
                        ("phi_compensation_in", [1e-3])):
        cascade.GetInputPort(name).FixValue(context, value)
    np.testing.assert_allclose(
        cascade.GetOutputPort("torque").Eval(context), [-G.balance_kp * 1e-3],
        rtol=1e-12)
    np.testing.assert_allclose(
        cascade.GetOutputPort("phi_compensation").Eval(context),
        [-G.compensation_limit])
    with pytest.raises(ValueError, match="needs tracking=True"):
        PidCascade(G, tracking=False, break_compensation=True)


@pytest.mark.parametrize("make", [BalancingController, TrackingController,
                                  PidCascade])
@pytest.mark.parametrize("time_period", [0.0, -1e-3, float("nan")])
def test_a_sampled_pid_needs_a_positive_period(make, time_period):
    with pytest.raises(ValueError, match=r"time_period must be > 0 s .*"
                       rf"got {time_period!r}"):
        make(G, time_period=time_period)


@pytest.mark.parametrize("make", [BalancingController, TrackingController,
                                  PidCascade,
                                  lambda g: LqrController(None, g)])
def test_controllers_refuse_what_is_not_gains(make):
    with pytest.raises(TypeError, match="gains must be ControllerGains, "
                                        "got dict"):
        make({"balance_kp": 1.0})


def test_balancing_controller_known_output():
    controller = BalancingController(G)
    context = controller.CreateDefaultContext()
    controller.get_phi_desired_input_port().FixValue(context, [0.01, 0.002])
    controller.get_state_input_port().FixValue(context,
                                               [3.0, 0.02, 1.0, 0.1])
    tau = controller.get_torque_output_port().Eval(context)[0]
    np.testing.assert_allclose(
        tau, G.balance_kp * (0.02 - 0.01) + G.balance_kd * (0.1 - 0.002),
        rtol=1e-12)
    # The integral of phi_d - phi is a continuous state.
    context.SetContinuousState([0.5])
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(), [-0.01])
    np.testing.assert_allclose(
        controller.get_torque_output_port().Eval(context)[0],
        tau - G.balance_ki * 0.5, rtol=1e-12)


def test_tracking_controller_eq15_and_saturation():
    """The paper's linear law (braking_share 0; test_antiwindup.py
    checks the braking curve's)."""
    controller = TrackingController(ControllerGains(braking_share=0.0))
    context = controller.CreateDefaultContext()
    controller.get_theta_plan_input_port().FixValue(context, [1.0, 0.5])
    controller.get_phi_plan_input_port().FixValue(context, [0.003, 0.001])
    controller.get_state_input_port().FixValue(context,
                                               [0.9, 0.0, 0.4, 0.0])
    context.SetContinuousState([0.2])
    phi_c = G.track_kp * 0.1 + G.track_ki * 0.2 + G.track_kd * 0.1
    np.testing.assert_allclose(
        controller.get_phi_compensation_output_port().Eval(context),
        [phi_c], rtol=1e-12)
    np.testing.assert_allclose(
        controller.get_phi_desired_output_port().Eval(context),
        [0.003 + phi_c, 0.001], rtol=1e-12)
    # The integral of e = theta_p - theta is the continuous state.
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(), [0.1],
        rtol=1e-12)
    for theta_p, limit in ((100.0, G.compensation_limit),
                           (-100.0, -G.compensation_limit)):
        controller.get_theta_plan_input_port().FixValue(context,
                                                        [theta_p, 0.0])
        np.testing.assert_allclose(
            controller.get_phi_compensation_output_port().Eval(context),
            [limit])
        np.testing.assert_allclose(
            controller.get_phi_desired_output_port().Eval(context),
            [0.003 + limit, 0.001])


def test_lqr_controller_known_output():
    """tau = -K [x - x_p, z] with the documented K."""
    controller = LqrController(None, G)
    K, _ = lqr_gain(None, G)
    np.testing.assert_array_equal(controller.K, K)
    context = controller.CreateDefaultContext()
    x = np.array([0.9, 0.01, 0.4, -0.02])
    x_p = np.array([1.0, 0.003, 0.5, 0.001])
    controller.get_state_input_port().FixValue(context, x)
    controller.get_plan_state_input_port().FixValue(context, x_p)
    context.SetContinuousState([0.3])
    np.testing.assert_allclose(
        controller.get_torque_output_port().Eval(context),
        -K @ np.concatenate([x - x_p, [0.3]]), rtol=1e-12)
    np.testing.assert_allclose(
        controller.EvalTimeDerivatives(context).CopyToVector(),
        [x_p[0] - x[0]], rtol=1e-12)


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
        name = port.get_name()
        value = state if name == "state" else \
            np.linspace(0.1, 0.2, port.size())
        port.FixValue(context, value)
        if name == "state":
            ad_value = [AutoDiffXd(v, np.eye(4)[k])
                        for k, v in enumerate(value)]
        else:
            ad_value = [AutoDiffXd(v, np.zeros(4)) for v in value]
        converted.GetInputPort(name).FixValue(ad_context, ad_value)
    output = system.get_output_port(0).get_name()
    out = system.GetOutputPort(output).Eval(context)
    ad_out = converted.GetOutputPort(output).Eval(ad_context)
    np.testing.assert_allclose([v.value() for v in ad_out], out,
                               rtol=1e-14)
    if system.get_name() == "balancing_controller":
        np.testing.assert_allclose(ad_out[0].derivatives(),
                                   [0, G.balance_kp, 0, G.balance_kd],
                                   rtol=1e-12)


def _wired_open_loop():
    """The viscous plant and LqrController regulating to rest, the loop
    open at the torque: Drake's Linearize gives the augmented plant
    (state [x, z]) as A, B and the controller's gain as C = -K."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", BallbotPlant(friction="viscous"))
    lqr = builder.AddNamedSystem("lqr", LqrController(None, G))
    force = builder.AddNamedSystem("force", ConstantVectorSource([0.0]))
    plan = builder.AddNamedSystem("plan", ConstantVectorSource(np.zeros(4)))
    builder.Connect(force.get_output_port(),
                    plant.get_body_force_input_port())
    builder.Connect(plan.get_output_port(), lqr.get_plan_state_input_port())
    builder.Connect(plant.get_state_output_port(),
                    lqr.get_state_input_port())
    builder.ExportInput(plant.get_torque_input_port(), "torque")
    builder.ExportOutput(lqr.get_torque_output_port(), "command")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("torque").FixValue(context, [0.0])
    return Linearize(diagram, context)


def test_lqr_gain_solves_the_riccati_equation_of_the_wired_loop():
    """S from Drake's LinearQuadraticRegulator solves the algebraic
    Riccati equation of the augmented plant as the wired Diagram
    linearizes, and the controller applies K = R^-1 B' S of it."""
    linear = _wired_open_loop()
    A, B = linear.A(), linear.B()
    K, S = lqr_gain(None, G)
    Q, R = np.diag(G.lqr_q), np.array([[G.lqr_r]])
    residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T @ S) + Q
    np.testing.assert_allclose(residual, 0.0, atol=1e-9 * np.abs(S).max())
    np.testing.assert_allclose(S, S.T, rtol=1e-12, atol=1e-9)
    assert np.min(np.linalg.eigvalsh(S)) > 0
    np.testing.assert_allclose(linear.C(), -K, rtol=1e-12)
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ S), rtol=1e-9)
    drake_K, _ = LinearQuadraticRegulator(A, B, Q, R)
    np.testing.assert_allclose(K, drake_K, rtol=1e-9)


def test_lqr_closed_loop_is_the_riccati_design():
    """The wired LQR loop (build_closed_loop) has the eigenvalues of
    A - B K of the open-loop linearization, all stable."""
    linear = _wired_open_loop()
    K, _ = lqr_gain(None, G)
    expected = np.sort_complex(np.linalg.eigvals(linear.A() - linear.B() @ K))
    loop = build_closed_loop(None, friction="viscous", controller="lqr")
    np.testing.assert_allclose(_linearized_poles(loop), expected, rtol=1e-6)
    assert np.max(expected.real) < 0


def test_the_loop_is_fed_the_plan():
    """The loop's input plays the plan: [phi_p, phidot_p, theta_p,
    thetadot_p] held past its end (the rate zero), then Eq. 14."""
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=np.radians(0.41))
    loop = build_closed_loop(plan, feedforward=True)
    assert [name for _, name, _ in loop.inputs] == ["plan",
                                                    "feedforward_torque"]
    context = loop.diagram.CreateDefaultContext()
    inputs = loop.loop.GetInputPort("inputs")
    for t in (0.0, 4.9, 12.0, plan.tf, plan.tf + 5):
        context.SetTime(t)
        u = inputs.Eval(loop.loop.GetMyContextFromRoot(context))
        tc = min(t, plan.tf)
        phi, phidot, _ = plan.body.evaluate(np.array(tc))
        ball = plan.ball.value(tc).ravel()
        # The rate is the derivative of the quintic Hermite conversion.
        np.testing.assert_allclose(
            u[:4], [phi, phidot if t <= plan.tf else 0.0, *ball], atol=1e-9)
        if t == 4.9:
            np.testing.assert_allclose(
                u[4], plan.plane.torque(np.array([4.9])), rtol=1e-6)


def test_gains_yaml_round_trip(tmp_path):
    gains = dataclasses.replace(G, track_kp=0.5, lqr_q=(1, 2, 3, 4, 5))
    filename = tmp_path / "gains.yaml"
    gains.save_yaml(filename)
    assert ControllerGains.load_yaml(filename) == gains


@pytest.mark.parametrize("kwargs, match", [
    (dict(balance_kp=-1.0), "balance_kp must be > 0"),
    (dict(track_ki=-0.1), "track_ki must be >= 0"),
    (dict(compensation_limit_deg=0.0), "compensation_limit_deg must be > 0"),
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
    with pytest.raises(ValueError, match="three balance and three track"):
        design_gains(track_poles=(1.0, 2.0))


@pytest.mark.parametrize("lqr_r, match", [
    (1e-16, r"lqr_r = 1e-16, .*gives K = \[0, 0, 0, 0, 0\], whose "
            r"linearized closed loop is not stable"),
    (1e-30, r"lqr_r = 1e-30, .*not stable"),
])
def test_degenerate_lqr_refused(lqr_r, match):
    from ballbot_drake.control import ControllerGains, lqr_gain
    with pytest.raises(ValueError, match=match):
        lqr_gain(None, ControllerGains(lqr_r=lqr_r))


def test_check_closed_loop_stable():
    from ballbot_drake.control import (
        ControllerGains, check_closed_loop_stable)
    eigenvalues = check_closed_loop_stable(ControllerGains())
    assert np.all(eigenvalues.real < 0) and len(eigenvalues) == 6
    assert np.all(check_closed_loop_stable(
        ControllerGains(), controller="lqr").real < 0)
    check_closed_loop_stable(ControllerGains(
        track_kp=0.0, track_ki=0.0, track_kd=0.0))
    with pytest.raises(ValueError, match=r"g\.yaml: the PID gains "
                       r"balance_kp = 10, .*do not stabilize"):
        check_closed_loop_stable(ControllerGains(balance_kp=10.0),
                                 source="g.yaml")
    with pytest.raises(ValueError, match=r"g\.yaml: the LQR design with "
                       r"lqr_r = 1e-16"):
        check_closed_loop_stable(ControllerGains(lqr_r=1e-16),
                                 controller="lqr", source="g.yaml")
    with pytest.raises(ValueError, match="unknown controller 'pd'"):
        check_closed_loop_stable(ControllerGains(), controller="pd")


def test_gains_yaml_holds_angles_in_degrees(tmp_path):
    path = tmp_path / "gains.yaml"
    ControllerGains(compensation_limit_deg=3.0).save_yaml(path)
    text = path.read_text()
    assert "compensation_limit_deg: 3.0" in text
    assert "compensation_limit:" not in text
    path.write_text("compensation_limit_deg: 1.5\n")
    np.testing.assert_allclose(
        ControllerGains.load_yaml(path).compensation_limit,
        np.radians(1.5), rtol=1e-15)
