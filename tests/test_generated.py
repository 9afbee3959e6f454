"""The generated path is the separate systems' loop: the same time
derivatives and outputs (to 1e-12) at random states, inputs and plant
parameters; the same runs at physical tolerances; refused, with the
reason, where the loop has no symbolic form."""

import numpy as np
import pytest

from pydrake.systems.framework import LeafSystem
from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake import BallbotParameters
from ballbot_drake.model import coefficients_vector
from ballbot_drake.planning import plan_static_move, plan_static_move_3d
from ballbot_drake.simulation import (
    build_closed_loop, build_loop, generate, generation_refusal, simulate)

#: The two paths compared under the same integration: their derivatives
#: agree to rounding, so their runs agree far below the integrator's
#: error.
SAME = SimulatorConfig(integration_scheme="radau3", accuracy=1e-4,
                       max_step_size=0.1)


@pytest.fixture(scope="module")
def plan_1m():
    p = BallbotParameters()
    return plan_static_move(p, 0.0, 1.0 / p.r, max_lean=np.radians(0.41))


@pytest.fixture(scope="module")
def plan_3d():
    return plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (0.3, 0.2))


@pytest.mark.parametrize("options", [
    dict(),
    dict(sensor_noise_rad=[1e-3, 1e-4], torque_limit_Nm=20.0),
    dict(controller="lqr"),
    dict(tracking=False, feedforward=True, torque_limit_Nm=None),
    dict(push={"x": {"start_s": 1.0, "duration_s": 0.1, "force_N": 5.0},
               "y": {"start_s": 0.5, "duration_s": 0.2, "force_N": -3.0}}),
])
def test_generated_derivatives_and_outputs_equal_the_separate_ones(
        plan_3d, options):
    separate = build_closed_loop(plan_3d, **options)
    generated = generate(separate)
    assert generated.generated and not separate.generated
    a = separate.loop.CreateDefaultContext()
    b = generated.loop.CreateDefaultContext()
    assert a.num_continuous_states() == b.num_continuous_states()
    rng = np.random.default_rng(1)
    for _ in range(100):
        plant = BallbotParameters().scaled(
            m_body=rng.uniform(0.8, 1.2), l=rng.uniform(0.8, 1.2),
            D_c=rng.uniform(0.5, 1.5))
        for part in separate.planes.values():
            system = part["plant"]
            system.set_ballbot_parameters(
                separate.loop.GetMutableSubsystemContext(system, a), plant)
        x = rng.normal(0, 0.3, a.num_continuous_states())
        u = rng.normal(0, 0.3, separate.loop.GetInputPort("inputs").size())
        for context in (a, b):
            context.SetTime(rng.uniform(0, 10))
            context.SetContinuousState(x)
        separate.loop.GetInputPort("inputs").FixValue(a, u)
        generated.loop.get_input_port().FixValue(
            b, np.concatenate([u, coefficients_vector(plant)]))
        np.testing.assert_allclose(
            generated.loop.EvalTimeDerivatives(b).CopyToVector(),
            separate.loop.EvalTimeDerivatives(a).CopyToVector(),
            rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            generated.loop.get_output_port().Eval(b),
            separate.loop.GetOutputPort("outputs").Eval(a),
            rtol=1e-12, atol=1e-12)


def test_generated_run_equals_the_separate_one(plan_1m):
    runs = [simulate(loop, simulator_config=SAME).metrics
            for loop in (build_loop(plan_1m, path="separate"),
                         build_loop(plan_1m, path="generated"))]
    assert [m["generated"] for m in runs] == [False, True]
    np.testing.assert_allclose(runs[1]["final_position_m"],
                               runs[0]["final_position_m"], atol=1e-6)
    assert runs[1]["peak_torque_Nm"] == pytest.approx(
        runs[0]["peak_torque_Nm"], rel=1e-6)


def test_plant_parameters_live_in_the_generated_loops_context(plan_1m):
    """One generated loop runs another robot as the separate loop does
    (no rebuild), and the parameters change the run."""
    heavy = BallbotParameters().scaled(m_body=1.1, D_c=0.7)
    separate = build_loop(plan_1m, path="separate")
    generated = build_loop(plan_1m, path="generated")
    runs = [simulate(loop, plant_parameters=heavy, t_final=4.0,
                     simulator_config=SAME).metrics["final_position_m"]
            for loop in (separate, generated)]
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-6)
    nominal = simulate(generated, t_final=4.0, simulator_config=SAME)
    assert abs(nominal.metrics["final_position_m"][0] - runs[1][0]) > 1e-4


def test_pushes_on_both_planes_run_as_the_separate_loop(plan_3d):
    push = {"x": {"start_s": 1.0, "duration_s": 0.1, "force_N": 5.0},
            "y": {"start_s": 1.5, "duration_s": 0.1, "force_N": -5.0}}
    runs = [simulate(build_loop(plan_3d, path=path, push=push),
                     t_final=3.0, simulator_config=SAME
                     ).metrics["final_position_m"]
            for path in ("separate", "generated")]
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-6)
    still = simulate(build_loop(plan_3d, path="generated"), t_final=3.0,
                     simulator_config=SAME).metrics["final_position_m"]
    assert np.max(np.abs(np.subtract(still, runs[1]))) > 1e-4


def test_initial_states_reach_the_generated_plants(plan_3d):
    loop = build_loop(plan_3d, path="generated")
    x0 = {"x": [0.1, 0.02, 0.0, 0.0], "y": [-0.1, -0.01, 0.0, 0.0]}
    result = simulate(loop, t_final=0.5, initial_states=x0)
    for plane, x in x0.items():
        np.testing.assert_array_equal(result.states[plane][:, 0], x)


def test_both_planes_play_one_plan_source(plan_3d):
    loop = build_loop(plan_3d, path="generated")
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert "plan_source" in names
    assert not {"plan_source_x", "plan_source_y"} & names


class _PythonController(LeafSystem):
    """A controller without a symbolic conversion (a plain LeafSystem)."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorInputPort("plan_state", 4)
        self.DeclareVectorOutputPort("torque", 1, self._torque)

    def _torque(self, context, output):
        x = self.get_input_port(0).Eval(context)
        output.SetFromVector([8000.0 * x[1] + 2800.0 * x[3]])


@pytest.mark.parametrize("options, reason", [
    (dict(plant="stick_slip"), "plant 'stick_slip'"),
    (dict(control_period_s=0.01), "control_period"),
    (dict(break_loop="torque"), "break_loop"),
    (dict(make_controller=lambda plane: _PythonController()),
     "do not convert to symbolic"),
])
def test_a_loop_without_a_symbolic_form_is_refused_by_name(
        plan_1m, options, reason):
    loop = build_closed_loop(plan_1m, **options)
    assert reason in generation_refusal(loop)
    with pytest.raises(ValueError, match=reason):
        generate(loop)
    with pytest.raises(ValueError, match=reason):
        build_loop(plan_1m, path="generated", **options)
    assert not build_loop(plan_1m, path="auto", **options).generated


def test_a_new_context_of_a_generated_loop_holds_its_robot(plan_1m):
    """A fresh context (no set_parameters) has the built robot's
    coefficients: the generated diagram's derivatives equal the separate
    one's there, and with a heavier robot built in, they differ."""
    heavy = BallbotParameters().scaled(m_body=1.2)
    derivatives = []
    for options in (dict(path="separate"), dict(path="generated"),
                    dict(path="generated", plant_parameters=heavy)):
        loop = build_loop(plan_1m, **options)
        context = loop.diagram.CreateDefaultContext()
        context.SetContinuousState(np.linspace(0.01, 0.06, 6))
        derivatives.append(
            loop.diagram.EvalTimeDerivatives(context).CopyToVector())
    np.testing.assert_allclose(derivatives[1], derivatives[0], rtol=1e-12,
                               atol=1e-12)
    assert np.max(np.abs(derivatives[2] - derivatives[1])) > 1e-3


def test_a_generated_loop_has_no_plant_system(plan_1m):
    loop = build_loop(plan_1m, path="generated")
    with pytest.raises(ValueError, match="no plant System"):
        loop.plant("x")
    with pytest.raises(ValueError, match="unknown path 'fused'"):
        build_loop(plan_1m, path="fused")


def _sampled_lqr():
    """Drake's LQR behind a zero-order hold: a controller with discrete
    state, which a generated system cannot hold."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ZeroOrderHold
    from ballbot_drake.control import LqrController
    builder = DiagramBuilder()
    lqr = builder.AddSystem(LqrController(BallbotParameters()))
    hold = builder.AddSystem(ZeroOrderHold(0.01, 1))
    builder.Connect(lqr.GetOutputPort("torque"), hold.get_input_port())
    builder.ExportInput(lqr.GetInputPort("state"), "state")
    builder.ExportInput(lqr.GetInputPort("plan_state"), "plan_state")
    builder.ExportOutput(hold.get_output_port(), "torque")
    return builder.Build()


def test_a_sampled_controller_runs_on_the_separate_systems(plan_1m):
    loop = build_closed_loop(plan_1m, make_controller=lambda plane:
                             _sampled_lqr())
    assert "discrete or abstract state" in generation_refusal(loop)
    auto = build_loop(plan_1m, make_controller=lambda plane:
                      _sampled_lqr())
    assert not auto.generated
    m = simulate(auto, t_final=6.0).metrics
    assert m["peak_torque_Nm"] > 1.0 and abs(m["final_position_m"][0]) > 0.1
