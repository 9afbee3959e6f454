"""The generated fused path equals the separate-systems Diagram."""

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.control import ControllerGains
from ballbot_drake.planning import plan_static_move
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, build_fused_closed_loop,
    fused_expressions, simulate)
from ballbot_drake.simulation import simulator
from ballbot_drake.simulation.builder import open_plane_diagram
from pydrake.symbolic import Evaluate


@pytest.mark.parametrize("noise", [None, [1e-3, 1e-4]])
def test_fused_derivatives_equal_the_separate_diagram(noise):
    config = ClosedLoopConfig(sensor_noise=noise, torque_limit=20.0)
    gains, p = ControllerGains(), BallbotParameters()
    x, u, xdot, _, _, _ = fused_expressions(config, gains, p)
    loop = open_plane_diagram(config.replace(plant="symbolic"), gains, p,
                              "x")
    context = loop.diagram.CreateDefaultContext()
    rng = np.random.default_rng(1)
    names = ["phi_plan", "theta_plan", "body_force"] + (
        ["noise"] if noise else [])
    for _ in range(200):
        xv = rng.normal(0, 0.3, len(x))
        uv = rng.normal(0, 0.3, len(u))
        context.SetTime(rng.uniform(0, 10))
        context.SetContinuousState(xv)
        k = 0
        for name in names:
            port = loop.diagram.GetInputPort(f"{name}_x")
            port.FixValue(context, uv[k:k + port.size()])
            k += port.size()
        env = dict(zip(list(x) + list(u), list(xv) + list(uv)))
        fused = Evaluate(xdot.reshape(-1, 1), env).ravel()
        separate = loop.diagram.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(fused, separate, rtol=1e-12, atol=1e-12)


def test_fused_path_equals_the_separate_one(monkeypatch):
    """With the unlimited drive (torque_limit None): the saturation's
    expression (the derivatives test above checks it at 1e-12) changes
    the fused path's adaptive step sequence at rounding level (2.8e-9 m
    here with the default 25 N m, measured)."""
    # In one AdvanceTo, as the separate loop (chunk boundaries perturb a
    # tight run's steps: 1e-7 then takes 20x more).
    monkeypatch.setattr(simulator, "CHUNK_S", np.inf)
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1.0 / p.r, max_lean=np.radians(0.41))
    runs = [simulate(loop, accuracy=1e-7, max_step=0.01).metrics
            for loop in (build_closed_loop(plan, torque_limit=None),
                         build_fused_closed_loop(plan, torque_limit=None))]
    assert abs(runs[0]["final_position"][0]
               - runs[1]["final_position"][0]) < 1e-9  # 1e-6 mm
    assert runs[0]["peak_torque"] == pytest.approx(runs[1]["peak_torque"],
                                                   rel=1e-6)


def test_a_rebuild_reuses_the_stacked_plan(monkeypatch):
    """A baked loop's rebuild (a Monte Carlo sample) plays the first
    build's stacked plan, not a new stacking of it, and its source gives
    the same values."""
    from ballbot_drake.simulation import sources
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1.0 / p.r, max_lean=np.radians(0.41))
    loop = build_fused_closed_loop(plan, template=True)
    calls = []
    real = sources.stacked_plan
    monkeypatch.setattr(sources, "stacked_plan",
                        lambda *a, **k: calls.append(a) or real(*a, **k))
    rebuilt = loop.rebuild(BallbotParameters().scaled(m_body=1.1))
    assert calls == []
    for built in (loop, rebuilt):
        source = built.diagram.GetSubsystemByName("plan_source_x")
        context = source.CreateDefaultContext()
        values = []
        for t in (0.0, 0.5 * plan.tf, plan.tf + 1.0):
            context.SetTime(t)
            values.append(source.get_output_port().Eval(context))
        if built is loop:
            first = values
    np.testing.assert_array_equal(values, first)
    assert not np.allclose(first[0], first[1])


def test_a_state_only_loop_outputs_the_state_and_simulate_refuses_it():
    """build_fused_closed_loop(state_only=True): each system's output is
    the plant state alone (the full loop's first rows, to the bit at a
    random point) and simulate() refuses the loop by name."""
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1.0 / p.r, max_lean=np.radians(0.41))
    full = build_fused_closed_loop(plan, template=True)
    lean = build_fused_closed_loop(plan, template=True, state_only=True)
    assert lean.state_only and not full.state_only
    assert set(lean.loggers["x"]) == {"state"}
    outputs = []
    for loop in (full, lean):
        system = loop.diagram.GetSubsystemByName("fused_loop")
        context = system.CreateDefaultContext()
        context.SetContinuousState(np.linspace(0.1, 0.6, 6))
        system.get_input_port().FixValue(context, [0.01, 0.02, 0.3, 0.4])
        context.SetTime(1.0)
        outputs.append(system.get_output_port().Eval(context))
    assert outputs[1].size == 4 and outputs[0].size > 4
    np.testing.assert_array_equal(outputs[1], outputs[0][:4])
    with pytest.raises(ValueError, match="logs only the plant state"):
        simulate(lean)
    with pytest.raises(ValueError, match="logs only the plant state"):
        simulate(lean.rebuild(p.scaled(m_body=1.1)))


def test_one_plan_source_for_the_planes_runs_as_one_source_each(
        monkeypatch):
    """The 3D fused loop plays both planes' stacked plans from ONE
    TrajectorySource (their rows stacked, the same segments); the run is
    the same to the bit as with one source per plane."""
    from ballbot_drake.planning import plan_static_move_3d
    from ballbot_drake.simulation import fused
    plan = plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (0.3, 0.2))
    merged = build_fused_closed_loop(plan)
    names = {s.get_name() for s in merged.diagram.GetSystems()}
    assert "plan_source" in names and "plan_source_x" not in names
    monkeypatch.setattr(fused, "_merged_plan", lambda *args: None)
    separate_sources = build_fused_closed_loop(plan)
    names = {s.get_name() for s in separate_sources.diagram.GetSystems()}
    assert {"plan_source_x", "plan_source_y"} <= names
    runs = [simulate(loop, t_final=4.0).metrics["final_position"]
            for loop in (merged, separate_sources)]
    assert runs[0] == runs[1]


@pytest.mark.parametrize("push", [{"y": [1.0, 0.1, 5.0]},
                                  {"x": [1.0, 0.1, 5.0],
                                   "y": [1.5, 0.1, -5.0]}])
def test_a_3d_fused_loop_with_pushes_runs_as_the_separate_one(
        monkeypatch, push):
    """Pushes on one or both planes of a 3D fused loop (each plane's F in
    the one system's input, after the plans): the run is the separate
    diagram's to rounding (the unlimited drive, as in
    test_fused_path_equals_the_separate_one)."""
    from ballbot_drake.planning import plan_static_move_3d
    monkeypatch.setattr(simulator, "CHUNK_S", np.inf)
    plan = plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (0.3, 0.2))
    runs = [simulate(loop, t_final=3.0, accuracy=1e-7,
                     max_step=0.01).metrics["final_position"]
            for loop in (build_closed_loop(plan, push=push,
                                           torque_limit=None),
                         build_fused_closed_loop(plan, push=push,
                                                 torque_limit=None))]
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-9)
    still = simulate(build_fused_closed_loop(plan, torque_limit=None),
                     t_final=3.0, accuracy=1e-7, max_step=0.01).metrics
    assert np.max(np.abs(np.subtract(still["final_position"],
                                     runs[1]))) > 1e-4
