"""The verified closed-loop runs of the paper's Sec. VI-VII (friction on,
Table I), at the tolerances the package promises."""

import json

import numpy as np
import pytest

from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import (
    InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import Linearize

from ballbot_drake import BallbotParameters
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, build_loop, simulate)
from ballbot_drake.planning import plan_static_move
from ballbot_drake.simulation import (
    run_arc, run_balance, run_move_1m, run_move_3d, run_open_loop)

REQUIRED_KEYS = {"final_position_m", "final_velocity_m_per_s",
                 "final_lean_deg",
                 "peak_lean_deg", "peak_torque_Nm", "peak_compensation_deg",
                 "fell", "sim_time_s", "wall_time_s"}


@pytest.fixture(scope="module")
def move_1m():
    return run_move_1m()


def test_balancing_from_a_two_degree_lean():
    metrics, result, _ = run_balance(initial_lean_deg=2.0, t_final=10.0)
    assert not metrics["fell"]
    assert metrics["settle_time_s"] < 5.0
    assert abs(metrics["final_lean_deg"][0]) < 0.1
    assert abs(metrics["final_position_m"][0]) < 0.01
    np.testing.assert_allclose(metrics["peak_lean_deg"], 2.0, rtol=1e-6)


def test_balancing_after_a_push():
    metrics, result, _ = run_balance(initial_lean_deg=0.0,
                                     push=(1.0, 0.1, 100.0), t_final=10.0)
    assert not metrics["fell"]
    assert metrics["peak_lean_deg"] > 1.0  # the 10 N s push did something
    assert metrics["settle_time_s"] < 7.0
    assert abs(metrics["final_lean_deg"][0]) < 0.1


def test_one_metre_move_with_tracking(move_1m):
    metrics, result, plan = move_1m
    assert REQUIRED_KEYS <= set(metrics)
    assert not metrics["fell"]
    assert abs(metrics["final_position_m"][0] - 1.0) < 0.01
    assert abs(metrics["final_velocity_m_per_s"][0]) < 0.01
    assert abs(metrics["final_lean_deg"][0]) < 0.1
    json.dumps(metrics)  # serializable


def test_one_metre_move_feedforward_tracking_only_misses():
    """The paper: the balancing loop alone 'may not reach the desired
    configuration'. With Coulomb friction it overshoots by ~18 cm."""
    metrics, _, _ = run_move_1m(tracking=False)
    assert not metrics["fell"]
    assert metrics["final_error_m"] > 0.05


def test_lqr_move():
    metrics, _, _ = run_move_1m(controller="lqr")
    assert abs(metrics["final_position_m"][0] - 1.0) < 0.01
    assert abs(metrics["final_velocity_m_per_s"][0]) < 0.01


def test_move_to_one_one_in_3d():
    metrics, result, plan = run_move_3d(target=(1.0, 1.0))
    assert not metrics["fell"]
    for i in range(2):
        assert abs(metrics["final_position_m"][i] - 1.0) < 0.01
        assert abs(metrics["final_velocity_m_per_s"][i]) < 0.01
    # The run covered the plan and the settle time, and the floor path
    # followed the planned one throughout (not just at the end): within
    # 1 cm, and on the diagonal, the planes being alike.
    np.testing.assert_allclose(metrics["sim_time_s"], plan.tf + 8.0,
                               rtol=1e-12)
    t = result.times["x"]
    x, _ = result.floor_position("x")
    y, _ = result.floor_position("y")
    planned = plan.floor_path(np.clip(t, plan.t0, plan.tf))
    assert np.max(np.hypot(x - planned[0], y - planned[1])) < 0.01
    np.testing.assert_allclose(x, y, atol=1e-9)


def test_circular_arc_in_closed_loop():
    metrics, result, plan = run_arc()
    assert not metrics["fell"]
    assert metrics["final_error_m"] < 0.01
    assert metrics["max_path_deviation_m"] < 0.02


def test_open_loop_feedforward_falls():
    metrics, result, plan = run_open_loop()
    assert metrics["fell"]
    assert metrics["fell_at_s"] < 10.0
    # The torque applied was the plan's Eq. 14 torque alone (the last
    # sample is interpolated at the fall).
    t = result.times["x"]
    assert t[-1] == metrics["fell_at_s"]
    np.testing.assert_allclose(result.torques["x"][:-1],
                               plan.plane.torque(t[:-1]), rtol=0, atol=1e-6)


def test_friction_smoothing_converges():
    """Halving the smoothing velocity v_s moves the 1 m closed-loop run
    less each time (first-order convergence towards sgn)."""
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=np.radians(0.41))
    times = np.linspace(0.0, plan.tf, 300)
    paths = {}
    for v_s in (0.02, 0.01, 0.005, 0.0025):
        result = simulate(build_loop(
            plan, friction_velocity_scale_rad_per_s=v_s), t_final=plan.tf,
            simulator_config=SimulatorConfig(integration_scheme="radau3",
                                             accuracy=1e-5))
        x, _ = result.floor_position("x")
        paths[v_s] = np.interp(times, result.times["x"], x)
    errors = [np.max(np.abs(paths[v] - paths[0.0025]))
              for v in (0.02, 0.01, 0.005)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.005


@pytest.mark.parametrize("kwargs, match", [
    (dict(controller="mpc"), "'mpc'"),
    (dict(controller="lqr", tracking=False), "tracking=False"),
    (dict(torque_limit_Nm=-1.0), "torque_limit_Nm must be > 0"),
    (dict(friction="dry"), "'dry'"),
    (dict(plant="c++"), "'c\\+\\+'"),
    (dict(controller="none"), "needs a plan"),
    (dict(push={"x": {"start_s": 1.0, "duration_s": -0.1, "force_N": 5.0}}),
     r"push duration_s must be > 0, got -0.1 \(accepted: \(0, 1000\] s\)"),
    (dict(push={"x": {"start_s": 1.0, "duration_s": 0.1}}), "push must be"),
    (dict(push={"x": (1.0, 0.1, 5.0)}), "push must be"),
    (dict(push={"x": {"start_s": 1.0, "duration_s": 0.1, "force_N": 1e9}}),
     r"push force_N must be in"),
    (dict(sensor_noise_rad=[0.1, -1.0]), "sensor_noise_rad must be >= 0"),
    (dict(planes=("z",)), "'z'"),
    (dict(break_loop="plant"), "unknown break_loop 'plant'"),
    (dict(break_loop="phi_compensation", tracking=False),
     "needs the pid controller with tracking"),
    (dict(sensor_noise_rad=[0.1]), "sensor_noise_rad must be"),
    (dict(control_period_s=0.0), "control_period_s must be > 0, got 0.0"),
    (dict(log_period_s=-1.0), "log_period_s must be >= 0"),
    (dict(controller="custom"), "needs make_controller"),
])
def test_builder_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        build_closed_loop(None, **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t_final=0.0), "t_final must be > 0"),
    (dict(t_final=np.nan), "t_final must be finite, got nan"),
    (dict(t_final=1.0, fall_limit_deg=-5.0), "fall_limit_deg"),
    (dict(t_final=1.0, settle_time=-1.0), "settle_time must be >= 0"),
    (dict(t_final=1.0, simulator_config=SimulatorConfig(
        integration_scheme="euler")), "'euler'"),
    (dict(t_final=1.0, simulator_config=SimulatorConfig(accuracy=0.0)),
     "accuracy must be > 0, got 0.0 \\(accepted: \\(0, 1\\]\\)"),
    (dict(t_final=1.0, simulator_config=SimulatorConfig(accuracy=np.nan)),
     "accuracy must be finite"),
    (dict(t_final=1.0, simulator_config=SimulatorConfig(accuracy=2.0)),
     "got 2.0"),
    (dict(t_final=1.0, simulator_config=SimulatorConfig(
        max_step_size=-0.1)), "max_step_size must be > 0, got -0.1"),
    (dict(t_final=1.0, simulator_config=SimulatorConfig(
        max_step_size=np.inf)), "max_step_size must be finite"),
    (dict(t_final=1.0, initial_states={"x": [0.0, np.nan, 0, 0]}),
     "4 finite numbers"),
    (dict(t_final=1.0, initial_states={"y": [0.0, 0.0, 0, 0]}),
     "unknown plane 'y'"),
])
def test_simulate_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(build_closed_loop(None), **kwargs)


def _closed_poles(diagram):
    context = diagram.CreateDefaultContext()
    for i in range(diagram.num_input_ports()):
        diagram.get_input_port(i).FixValue(
            context, np.zeros(diagram.get_input_port(i).size()))
    linear = Linearize(diagram, context,
                       input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput)
    return np.sort_complex(np.linalg.eigvals(linear.A()))


@pytest.mark.parametrize("break_loop, options", [
    ("torque", {}),
    ("torque", dict(controller="lqr", feedforward=True)),
    ("torque", dict(tracking=False, disturbance_input=True)),
    ("phi_compensation", {}),
])
def test_broken_loop_closes_to_the_built_loop(break_loop, options):
    """Drake's Linearize of the diagram opened at break_loop (zero plan,
    upright rest) is a loop gain L = (A, B, C, D) from break_in_x to
    break_out_x; closing it (u = y) has the eigenvalues of the closed
    diagram's Linearize."""
    closed = build_closed_loop(None, friction="viscous", **options)
    opened = build_closed_loop(None, friction="viscous",
                               break_loop=break_loop, **options)
    diagram = opened.diagram
    context = diagram.CreateDefaultContext()
    for name in ("break_in_x", "torque_disturbance_x"):
        if diagram.HasInputPort(name):
            diagram.GetInputPort(name).FixValue(context, [0.0])
    loop = Linearize(
        diagram, context,
        input_port_index=diagram.GetInputPort("break_in_x").get_index(),
        output_port_index=diagram.GetOutputPort("break_out_x").get_index())
    A, B, C, D = loop.A(), loop.B(), loop.C(), loop.D()
    assert B.shape[1] == C.shape[0] == 1
    A_closed = A + B @ np.linalg.solve(np.eye(1) - D, C)
    expected = _closed_poles(closed.diagram)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(A_closed)), expected,
        rtol=1e-6, atol=1e-9)
    # The break really cut the loop: opened, the poles move (at the
    # torque, to the plant's unstable upright pole); closed, none is
    # unstable (tracking=False leaves theta and the PID integral at 0).
    opened_poles = np.sort_complex(np.linalg.eigvals(A))
    assert np.max(np.abs(opened_poles - expected)) > 0.1
    if break_loop == "torque":
        assert np.max(opened_poles.real) > 0.5
    assert np.max(expected.real) < 1e-9


def test_every_diagram_exports_the_true_states():
    loop = build_closed_loop(plan_static_move(
        BallbotParameters(), 0.0, 1.0, max_lean=np.radians(0.41)))
    context = loop.diagram.CreateDefaultContext()
    x0 = [0.1, 0.02, 0.3, 0.04]
    loop.plant("x").GetMyMutableContextFromRoot(context) \
        .SetContinuousState(x0)
    np.testing.assert_array_equal(
        loop.diagram.GetOutputPort("state_x").Eval(context), x0)
    assert loop.diagram.num_input_ports() == 0


def test_disturbance_input_adds_to_the_plant_torque():
    loop = build_closed_loop(None, disturbance_input=True,
                             planes=("x", "y"))
    diagram = loop.diagram
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("torque_disturbance_x").FixValue(context, [2.5])
    diagram.GetInputPort("torque_disturbance_y").FixValue(context, [0.0])
    plant = loop.plant("x")
    received = plant.GetInputPort("torque").Eval(
        plant.GetMyContextFromRoot(context))
    commanded = loop.loop.GetOutputPort("outputs").Eval(
        loop.loop.GetMyContextFromRoot(context))[loop.layout["x"]["torque"]]
    np.testing.assert_allclose(received, commanded + 2.5, rtol=1e-12)


def test_unknown_option_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="'torque_limt'"):
        build_closed_loop(None, torque_limt=5.0)


PUSH = {"start_s": 0.5, "duration_s": 0.1, "force_N": 50.0}


def test_config_from_yaml_builds_what_the_keywords_build(tmp_path):
    """A ClosedLoopConfig read with yaml_load_typed, given as config= (and
    overridden by a keyword), wires what the keywords alone wire."""
    filename = tmp_path / "loop.yaml"
    filename.write_text("controller: lqr\ntorque_limit_Nm: 20.0\n"
                        "push:\n  x: {start_s: 0.5, duration_s: 0.1, "
                        "force_N: 50.0}\n"
                        "sensor_noise_rad: [0.001, 0.002]\n")
    config = ClosedLoopConfig.load_yaml(filename)
    assert config == ClosedLoopConfig(
        controller="lqr", torque_limit_Nm=20.0, push={"x": PUSH},
        sensor_noise_rad=[0.001, 0.002])
    from_config = build_closed_loop(None, config=config, log_period_s=0.01)
    from_keywords = build_closed_loop(
        None, controller="lqr", torque_limit_Nm=20.0, log_period_s=0.01,
        push={"x": PUSH}, sensor_noise_rad=(0.001, 0.002))
    assert from_config.config.log_period_s == 0.01
    assert config.log_period_s == 0.0  # the given config is not changed
    runs = [simulate(loop, t_final=2.0, seed=3, initial_states={
        "x": [0.0, 0.01, 0.0, 0.0]}) for loop in (from_config,
                                                  from_keywords)]
    np.testing.assert_array_equal(runs[0].states["x"], runs[1].states["x"])
    assert runs[0].metrics["peak_torque_Nm"] <= 20.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant: planar\nbreak_loop: plant\n")
    with pytest.raises(ValueError, match=rf"^{bad}:2:1: .*unknown "
                       r"break_loop 'plant'"):
        ClosedLoopConfig.load_yaml(bad)
