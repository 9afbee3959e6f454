"""Exact Coulomb friction with stiction (the hybrid plant)."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator

from ballbot_drake import BallbotParameters, BallbotPlant
from ballbot_drake.model import dynamics
from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.planning import plan_static_move
from ballbot_drake.model.stick_slip import (
    BallbotPlantStickSlip, stuck_motion)

P = BallbotParameters()


def _run(plant, x0, tau, t_final=1.0, accuracy=1e-8):
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    context.SetAccuracy(accuracy)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    plant.get_torque_input_port().FixValue(context, [tau])
    if plant.HasInputPort("body_force"):
        plant.GetInputPort("body_force").FixValue(context, [0.0])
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
    # The smoothed sgn creeps instead (and needs ~40,000 steps).
    smooth = _run(BallbotPlant(P, friction_velocity_scale=1e-3),
                  [0.0, 0.01, 0.0, 0.0], tau=0.5 * P.D_c)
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


def test_breaks_away_and_slips_like_coulomb():
    plant = BallbotPlantStickSlip(P)
    context = _run(plant, [0.0, 0.0, 0.0, 0.0], tau=2.0 * P.D_c,
                   t_final=0.5)
    assert plant.mode(context) == 1.0
    # While slipping it is Eq. 1-5 with sgn = +1 exactly: compare with the
    # smoothed model far from zero speed.
    x = context.get_continuous_state_vector().CopyToVector()
    assert x[2] > 0.5
    slip = dynamics.generalized_acceleration(P, x[:2], x[2:], 2.0 * P.D_c)
    reference = dynamics.generalized_acceleration(
        P, x[:2], x[2:], 2.0 * P.D_c - P.D_c, "viscous")
    np.testing.assert_allclose(slip, reference, rtol=1e-9)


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
        x = context.get_continuous_state_vector().CopyToVector()
        energies.append(dynamics.kinetic_energy(P, x[:2], x[2:])
                        + dynamics.potential_energy(P, x[:2]))
    assert np.all(np.diff(energies) <= 1e-7 * abs(energies[0]))


def test_closed_loop_agrees_with_the_smoothed_model():
    plan = plan_static_move(P, 0.0, 1 / P.r, max_lean=np.radians(0.41))
    times = np.linspace(0.0, plan.tf, 200)
    paths = []
    for kwargs in (dict(plant="stick_slip"),
                   dict(friction_velocity_scale=0.0025)):
        result = simulate(build_closed_loop(plan, **kwargs),
                          t_final=plan.tf, integrator="radau3",
                          accuracy=1e-6)
        x, _ = result.floor_position("x")
        paths.append(np.interp(times, result.times["x"], x))
    # The smoothed model's own distance to v_s = 0 is ~3 mm here.
    assert np.max(np.abs(paths[0] - paths[1])) < 0.005


def test_stick_slip_rejects_what_it_cannot_do():
    with pytest.raises(ValueError, match="models Coulomb friction"):
        build_closed_loop(None, plant="stick_slip", friction="viscous")
    with pytest.raises(ValueError, match="runge_kutta5"):
        simulate(build_closed_loop(None, plant="stick_slip"), t_final=1.0,
                 integrator="runge_kutta5")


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


def test_closed_loop_with_sensor_noise_keeps_balance():
    plan = plan_static_move(P, 0.0, 1 / P.r, max_lean=np.radians(0.41))
    result = simulate(build_closed_loop(
        plan, plant="stick_slip", sensor_noise=(1e-3, np.radians(0.005))),
        seed=1, integrator="runge_kutta3", accuracy=1e-3,
        initial_states={"x": [0.0, 0.01, 0.0, 0.0]})
    assert not result.metrics["fell"]
    assert abs(result.metrics["final_position"][0] - 1.0) < 0.01
