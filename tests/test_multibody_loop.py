"""build_closed_loop(plant="multibody"): the digital PID cascade against
the continuous one (at a sample and over a short run), the
MultibodyParameters a ClosedLoopConfig carries
(from YAML too), the defaults, and the LQR and a user's controller run
unchanged on the 3D plant."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from ballbot_drake import BallbotPlant
from ballbot_drake.control import ControllerGains
from ballbot_drake.model import MultibodyParameters
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, simulate)
from ballbot_drake.simulation.digital import (
    cascade_diagram, digital_cascade_system)

DEG = np.pi / 180
SCRIPT = Path(__file__).parent.parent / "diagrams" / "custom_controller.py"


def _set_integrals(diagram, context, z_t, z_b):
    """Puts the integrals z_t, z_b in a cascade_diagram's context (the
    discrete state of the digital one, the continuous of the other)."""
    cascade = diagram.GetSubsystemByName("pid_cascade")
    for name, z in (("tracking_controller", z_t),
                    ("balancing_controller", z_b)):
        system = cascade.GetSubsystemByName(name)
        sub = system.GetMyMutableContextFromRoot(context)
        if sub.num_continuous_states():
            sub.SetContinuousState([z])
        else:
            sub.SetDiscreteState([z])


@pytest.mark.parametrize("state, plan, integrals", [
    ([0.3, 1 * DEG, 0.5, -0.02], [0.5 * DEG, 0.01, 0.25, 0.4], [0, 0]),
    ([-1.0, -2 * DEG, 0.1, 0.3], [0.0, 0.0, -0.2, 0.0], [0.3, -1e-3]),
    # A ball error large enough to saturate the compensation.
    ([5.0, 0.2 * DEG, 0.0, 0.0], [0.1 * DEG, 0.0, 0.0, 0.0],
     [2.0, 4e-4])])
def test_the_digital_cascade_is_the_continuous_one_sampled(
        state, plan, integrals):
    """At a sample the digital cascade's outputs are the continuous
    cascade's and its integrals step by h times the continuous ones'
    derivatives (the zero-order hold of an integrator is exact)."""
    gains, h = ControllerGains(), 1e-3
    outputs, steps = [], []
    for period in (h, None):
        diagram = cascade_diagram(gains, period)
        context = diagram.CreateDefaultContext()
        diagram.get_input_port().FixValue(context, state + plan)
        _set_integrals(diagram, context, *integrals)
        outputs.append(diagram.get_output_port().Eval(context))
        if period is None:
            # Both states are [z_b, z_t] (the cascade's order).
            rates = diagram.EvalTimeDerivatives(context).CopyToVector()
            steps.append(np.array(integrals[::-1]) + h * rates)
        else:
            update = diagram.EvalUniquePeriodicDiscreteUpdate(context)
            steps.append([update.get_vector(i)[0] for i in range(2)])
    np.testing.assert_allclose(outputs[0], outputs[1], rtol=1e-12,
                               atol=1e-15)
    np.testing.assert_allclose(steps[0], steps[1], rtol=1e-12, atol=1e-15)
    assert abs(outputs[0][0]) > 1.0


def _balance_on_the_planar_plant(period, t_final=0.5):
    """The state after t_final of the viscous planar plant balancing from
    a 0.5 deg lean with cascade_diagram(period) (None: continuous), the
    compensation inside its limit throughout."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", BallbotPlant(
        friction="viscous"))
    cascade = builder.AddNamedSystem("cascade", cascade_diagram(
        ControllerGains(), period))
    at_rest_plan = builder.AddNamedSystem("inputs", MatrixGain(
        np.vstack([np.eye(4), np.zeros((4, 4))])))
    torque = builder.AddNamedSystem("torque", MatrixGain(np.eye(4)[:1]))
    force = builder.AddNamedSystem("force", ConstantVectorSource([0.0]))
    builder.Connect(plant.get_state_output_port(),
                    at_rest_plan.get_input_port())
    builder.Connect(at_rest_plan.get_output_port(),
                    cascade.GetInputPort("inputs"))
    builder.Connect(cascade.GetOutputPort("outputs"),
                    torque.get_input_port())
    builder.Connect(torque.get_output_port(), plant.get_torque_input_port())
    builder.Connect(force.get_output_port(),
                    plant.get_body_force_input_port())
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant_context.SetContinuousState([0.0, 0.5 * DEG, 0.0, 0.0])
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    simulator.AdvanceTo(t_final)
    return plant_context.get_continuous_state_vector().CopyToVector()


def test_the_sampled_loop_converges_to_the_continuous_one():
    """Over a short run the digital cascade's loop deviates from the
    continuous one at first order in the period (the zero-order hold's
    mean delay h / 2): halving h halves the deviation, and at 1 ms the
    lean is within 0.1 % of the start's 0.5 deg."""
    continuous = _balance_on_the_planar_plant(None)
    coarse, fine = (np.abs(_balance_on_the_planar_plant(h) - continuous)
                    for h in (1e-3, 5e-4))
    np.testing.assert_allclose(coarse / fine, 2.0, rtol=0.1)
    assert coarse[1] < 1e-3 * 0.5 * DEG


def _update_and_output(system, context, u, z):
    """(discrete update, output) of a cascade System at input u, state z
    (its groups, one per integral, or one of all)."""
    system.get_input_port().FixValue(context, u)
    state = context.get_mutable_discrete_state()
    sizes = [state.get_vector(i).size() for i in range(state.num_groups())]
    for i, part in enumerate(np.split(z, np.cumsum(sizes)[:-1])):
        state.get_mutable_vector(i).SetFromVector(part)
    update = system.EvalUniquePeriodicDiscreteUpdate(context)
    return (np.concatenate([update.get_vector(i).CopyToVector()
                            for i in range(update.num_groups())]),
            system.get_output_port().Eval(context))


@pytest.mark.parametrize("tracking, torque_limit", [
    (True, 50.0), (True, None), (False, 50.0)])
def test_the_fused_cascade_is_the_digital_one(tracking, torque_limit):
    """The one SymbolicVectorSystem (digital_cascade_system) equals the
    cascade's Systems (cascade_diagram) to 1e-12 at random inputs and
    integrals, with the compensation and torque saturated and not."""
    gains, h = ControllerGains(), 1e-3
    split = cascade_diagram(gains, h, tracking, torque_limit)
    fused = digital_cascade_system(gains, h, tracking, torque_limit)
    contexts = split.CreateDefaultContext(), fused.CreateDefaultContext()
    rng = np.random.default_rng(1)
    scale = np.array([1.0, 2 * DEG, 1.0, 0.1, 2 * DEG, 0.1, 1.0, 1.0])
    clipped = {"torque": 0, "compensation": 0}
    for _ in range(200):
        u = scale * rng.normal(size=8) * rng.choice([0.01, 0.1, 1.0])
        # [z_b, z_t] (z_b only without tracking)
        z = rng.normal(size=2 if tracking else 1) * [1e-3, 0.1][
            :2 if tracking else 1]
        (update, out), (fused_update, fused_out) = (
            _update_and_output(system, context, u, z)
            for system, context in zip((split, fused), contexts))
        np.testing.assert_allclose(fused_update, update, rtol=1e-12,
                                   atol=1e-15)
        np.testing.assert_allclose(fused_out, out, rtol=1e-12, atol=1e-15)
        clipped["torque"] += torque_limit is not None and abs(
            out[0]) == torque_limit
        clipped["compensation"] += tracking and abs(out[3]) == \
            gains.compensation_limit
    assert all(0 < n < 200 for name, n in clipped.items()
               if name == "compensation" and tracking
               or name == "torque" and torque_limit is not None)


def test_multibody_parameters_reach_the_plant_from_yaml(tmp_path):
    """A time_step of 0.5 ms and a yaw inertia in the YAML reach the
    MultibodyPlant and the digital cascade (which then leaves the
    Simulator no continuous state to integrate); the LQR (a continuous
    integral) keeps its state."""
    path = tmp_path / "loop.yaml"
    path.write_text("plant: multibody\nfloor_friction: 0.8\nmultibody: "
                    "{time_step_s: 0.0005, body_yaw_inertia_kg_m2: 2.0}\n")
    config = ClosedLoopConfig.load_yaml(path)
    loop = build_closed_loop(None, config=config)
    assert loop.diagram.CreateDefaultContext().num_continuous_states() == 0
    plant = loop.plant("x")
    assert plant.multibody_plant().time_step() == 5e-4
    assert plant.multibody_parameters == MultibodyParameters(
        time_step_s=5e-4, body_yaw_inertia_kg_m2=2.0, floor_friction=0.8)
    for name in ("balancing_controller", "tracking_controller"):
        system = loop.planes["x"][name]
        assert system.GetUniquePeriodicDiscreteUpdateAttribute() \
            .period_sec() == 5e-4
    lqr = build_closed_loop(None, plant="multibody", controller="lqr")
    assert lqr.diagram.CreateDefaultContext().num_continuous_states() > 0


@pytest.mark.parametrize("multibody, match", [
    ({"time_step_s": -1e-3}, "MultibodyParameters.time_step_s must be"),
    ({"contact_stiffnes": 1e6}, r"unknown multibody parameter\(s\) "
     r"\['contact_stiffnes'\]"),
    ({"floor_friction": 0.3}, "floor_friction is ClosedLoopConfig"),
    (MultibodyParameters(), "multibody must map MultibodyParameters"),
])
def test_bad_multibody_parameters_are_named(multibody, match):
    with pytest.raises(ValueError, match=match):
        ClosedLoopConfig(plant="multibody", multibody=multibody).validate()


def test_the_default_floor_is_rubber_on_a_hard_floor():
    assert MultibodyParameters().floor_friction == 0.5
    assert ClosedLoopConfig().multibody_parameters() == MultibodyParameters()
    plant = build_closed_loop(None, plant="multibody").plant("x")
    assert plant.multibody_parameters.floor_friction == 0.5


def _custom_controller():
    spec = importlib.util.spec_from_file_location("custom_controller",
                                                  SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.PdPd


@pytest.mark.parametrize("controller", ["lqr", "custom"])
def test_other_controllers_balance_the_3d_robot(controller):
    """The LQR and a user's controller (diagrams/custom_controller.py's
    PD-PD of Drake MatrixGains) run unchanged on the 3D plant: from a
    0.1 deg tilt in x and 0.05 deg in y they are upright within 0.03 deg
    and 3 mm of the start after 2 s without slipping on mu = 0.5.  (From
    1 deg both ask more torque than the floor can take, about 200 N m
    against mu m g r = 28 N m: the ball slips, and their positive
    feedback of the ball rate spins it up within milliseconds.)"""
    options = {"controller": "lqr"} if controller == "lqr" else {
        "make_controller": lambda plane: _custom_controller()()}
    loop = build_closed_loop(None, planes=("x", "y"), plant="multibody",
                             **options)
    metrics = simulate(loop, t_final=2.0, simulator_config=SimulatorConfig(
                       integration_scheme="runge_kutta3", accuracy=1e-3,
                       max_step_size=1e-3), initial_states={
                           "x": [0.0, 0.1 * DEG, 0.0, 0.0],
                           "y": [0.0, 0.05 * DEG, 0.0, 0.0]}).metrics
    assert metrics["controller"] == controller
    assert not metrics["fell"] and not metrics["slipped"]
    assert max(abs(v) for v in metrics["final_lean_deg"]) < 0.03
    assert max(abs(v) for v in metrics["final_position_m"]) < 3e-3
    assert metrics["peak_friction_demand"] < 0.45
