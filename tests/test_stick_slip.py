"""Exact Coulomb friction with stiction (the hybrid plant)."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator, SimulatorConfig

from ballbot_drake import BallbotParameters, BallbotPlant
from ballbot_drake.model import dynamics
from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.model.stick_slip import (
    BallbotPlantStickSlip, stuck_motion)

P = BallbotParameters()


def _run(plant, x0, tau, t_final=1.0, accuracy=1e-8):
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    context.SetAccuracy(accuracy)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    plant.get_torque_input_port().FixValue(context, [tau])
    plant.get_body_force_input_port().FixValue(context, [0.0])
    context.SetContinuousState(x0)
    simulator.AdvanceTo(t_final)
    return context


def test_a_torque_below_stiction_holds_the_ball_exactly():
    plant = BallbotPlantStickSlip(P)
    context = _run(plant, [0.0, 0.01, 0.0, 0.0], tau=0.5 * P.D_c)
    x = context.get_continuous_state_vector().CopyToVector()
    assert x[0] == 0.0 and x[2] == 0.0  # no creep at all
    assert plant.mode(context) == 0.0
    assert x[1] > 0.04  # the locked robot tips over as one body
    # The smoothed sgn creeps instead (within a quarter second already).
    smooth = _run(BallbotPlant(P, friction_velocity_scale=1e-3),
                  [0.0, 0.01, 0.0, 0.0], tau=0.5 * P.D_c, t_final=0.25)
    assert abs(smooth.get_continuous_state_vector()[0]) > 1e-5


def test_stuck_motion_is_the_locked_rigid_body():
    """With the joint locked, phi obeys the unactuated row with
    thetaddot = 0, and the needed friction closes the actuated row."""
    x = np.array([0.0, 0.2, 0.0, 0.3])
    phiddot, needed = stuck_motion(P, x, 1.5, 0.0)
    M = dynamics.mass_matrix(P, x[1])
    residual = (M @ [0.0, phiddot] + dynamics.coriolis_vector(P, x[1], x[3])
                + dynamics.gravity_vector(P, x[1]) + [needed, 0.0]
                - [1.5, 0.0])
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)


def _hand_derivative(x, tau, force, mode):
    """xdot in a mode, written out from the paper's Eq. 2-5 (not from
    ballbot_drake.model.dynamics): slipping (mode +-1) solves
    M qddot = [tau - D_c mode - D_v thetadot, 0] + J^T F - C - G with
    numpy; stuck (0) has thetaddot = 0 and phiddot from the second row."""
    _, phi, thetadot, phidot = x
    a, b, g = P.alpha, P.beta, P.gamma
    s, c = np.sin(phi), np.cos(phi)
    M = np.array([[a, a + b * c], [a + b * c, a + g + 2 * b * c]])
    C = -b * s * phidot**2 * np.ones(2)
    G = np.array([0.0, -b * P.g * s / P.r])
    push = force * np.array([P.r, P.r + P.l * c])
    if mode == 0.0:
        qdd = [0.0, (push[1] - C[1] - G[1]) / M[1, 1]]
    else:
        D = np.array([P.D_c * mode + P.D_v * thetadot, 0.0])
        qdd = np.linalg.solve(M, np.array([tau, 0.0]) + push - C - G - D)
    return np.array([thetadot, phidot, *qdd])


@pytest.mark.parametrize("mode", [1.0, -1.0, 0.0])
@pytest.mark.parametrize("x, tau, force", [
    ([0.3, 0.2, 1.5, -0.4], 2.0, 0.0),
    ([-1.0, -0.6, -0.8, 2.0], -7.5, 15.0),
    ([0.0, 0.05, 0.0, 0.0], 0.5, -30.0),
])
def test_time_derivative_in_each_mode(mode, x, tau, force):
    """The hybrid plant's own EvalTimeDerivatives, with its mode set in
    the context, against the written-out equations of that mode."""
    plant = BallbotPlantStickSlip(P)
    context = plant.CreateDefaultContext()
    plant.set_state(context, x)
    plant.get_torque_input_port().FixValue(context, [tau])
    plant.get_body_force_input_port().FixValue(context, [force])
    mode_system = plant.GetSubsystemByName("stick_slip_mode")
    plant.GetMutableSubsystemContext(mode_system, context).SetDiscreteState(
        [mode])
    assert plant.mode(context) == mode
    np.testing.assert_allclose(
        plant.EvalTimeDerivatives(context).CopyToVector(),
        _hand_derivative(np.array(x), tau, force, mode),
        rtol=1e-12, atol=1e-12)


def test_energy_never_increases_without_torque():
    plant = BallbotPlantStickSlip(P)
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    context.SetAccuracy(1e-8)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    plant.get_torque_input_port().FixValue(context, [0.0])
    plant.get_body_force_input_port().FixValue(context, [0.0])
    context.SetContinuousState([0.0, 0.3, 3.0, 0.0])
    energies = []
    for t in np.linspace(0.05, 3.0, 60):
        simulator.AdvanceTo(t)
        energies.append(plant.total_energy(context))
    assert np.all(np.diff(energies) <= 1e-7 * abs(energies[0]))


def test_closed_loop_agrees_with_the_smoothed_model(one_metre_plan):
    plan = one_metre_plan
    times = np.linspace(0.0, plan.tf, 200)
    paths = []
    for kwargs in (dict(plant="stick_slip"),
                   dict(friction_velocity_scale_rad_per_s=0.0025)):
        result = simulate(build_closed_loop(plan, **kwargs),
                          t_final=plan.tf, simulator_config=SimulatorConfig(
                              integration_scheme="radau3", accuracy=1e-6))
        x, _ = result.floor_position("x")
        paths.append(np.interp(times, result.times["x"], x))
    # Within 5 mm: the smoothed model's own distance to v_s = 0 is of
    # that order here.
    assert np.max(np.abs(paths[0] - paths[1])) < 0.005


def test_stick_slip_rejects_what_it_cannot_do():
    with pytest.raises(ValueError, match="models Coulomb friction"):
        build_closed_loop(None, plant="stick_slip", friction="viscous")
    with pytest.raises(ValueError, match="runge_kutta5"):
        simulate(build_closed_loop(None, plant="stick_slip"), t_final=1.0,
                 simulator_config=SimulatorConfig(
                     integration_scheme="runge_kutta5"))


def test_stiction_breaks_when_the_torque_jumps_at_a_discrete_update():
    """A sampled torque that jumps past D_c at a discrete update (between
    integration steps, where no witness sees it) still breaks stiction."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (
        ConstantVectorSource, TrajectorySource, ZeroOrderHold)
    from pydrake.trajectories import PiecewisePolynomial
    builder = DiagramBuilder()
    plant = builder.AddSystem(BallbotPlantStickSlip(P))
    command = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.ZeroOrderHold(
            [0.0, 0.15, 1.0], [[0.5 * P.D_c, 2.0 * P.D_c, 2.0 * P.D_c]])))
    hold = builder.AddSystem(ZeroOrderHold(0.1, 1))
    builder.Connect(command.get_output_port(), hold.get_input_port())
    builder.Connect(hold.get_output_port(), plant.get_torque_input_port())
    zero = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(zero.get_output_port(), plant.get_body_force_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(0.19)
    plant_context = plant.GetMyContextFromRoot(context)
    assert plant.mode(plant_context) == 0.0
    simulator.AdvanceTo(0.5)
    assert plant.mode(plant_context) == 1.0
    assert plant.GetOutputPort("state").Eval(plant_context)[2] > 0.1


def test_closed_loop_with_sensor_noise_keeps_balance(one_metre_plan):
    result = simulate(build_closed_loop(
        one_metre_plan, plant="stick_slip",
        sensor_noise_rad=(1e-3, np.radians(0.005))),
        seed=1, simulator_config=SimulatorConfig(accuracy=1e-3),
        initial_states={"x": [0.0, 0.01, 0.0, 0.0]})
    assert not result.metrics["fell"]
    assert abs(result.metrics["final_position_m"][0] - 1.0) < 0.01
