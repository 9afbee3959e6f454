"""simulate()'s one advance: a fall ends the run at the interpolated
crossing (the logs end there), the budget stops a run quickly naming the
limit, and the simulate command names the path it ran."""

import json
import time

import numpy as np
import pytest

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake import BallbotParameters
from ballbot_drake.cli import main
from ballbot_drake.planning import plan_static_move
from ballbot_drake.simulation import build_loop, simulate

FALL = dict(t_final=6.0, initial_states={"x": [0.0, np.radians(10.0),
                                               0.0, 0.0]})


@pytest.fixture(scope="module")
def plan():
    p = BallbotParameters()
    return plan_static_move(p, 0.0, 0.3 / p.r, max_lean=np.radians(0.41))


@pytest.mark.parametrize("path", ["separate", "generated"])
def test_a_fall_ends_at_the_crossing_of_a_fine_run(path):
    """The fall time interpolated in the integrator's step against the
    crossing of a run whose steps are at most 1 ms."""
    loop = build_loop(None, path=path, torque_limit_Nm=2.0)
    run = simulate(loop, **FALL)
    fine = simulate(loop, simulator_config=SimulatorConfig(
        integration_scheme="runge_kutta3", accuracy=1e-6,
        max_step_size=1e-3), **FALL)
    assert run.metrics["fell"] and fine.metrics["fell"]
    assert run.metrics["fell_at_s"] == pytest.approx(
        fine.metrics["fell_at_s"], abs=2e-3)
    t, phi = run.times["x"], run.states["x"][1]
    assert t[-1] <= run.metrics["fell_at_s"] < 1.0  # logs end at the fall
    assert np.degrees(np.max(np.abs(phi))) < 30.0
    t, phi = fine.times["x"], fine.states["x"][1]
    assert np.degrees(np.abs(phi[-1])) == pytest.approx(30.0, abs=0.2)


@pytest.mark.parametrize("path", ["separate", "generated"])
@pytest.mark.parametrize("options, match", [
    (dict(max_steps=100), "max_steps = 100"),
    (dict(max_wall_s=1e-9), "max_wall_s"),
])
def test_budget_stops_a_run_quickly(plan, path, options, match):
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match=match):
        simulate(build_loop(plan, path=path),
                 simulator_config=SimulatorConfig(
                     integration_scheme="runge_kutta3",
                     max_step_size=0.5), **options)
    assert time.perf_counter() - start < 30.0


def test_budget_refuses_a_tiny_max_step(plan):
    with pytest.raises(ValueError, match=r"max_step_size must be in "
                       r"\[1e-06, 10\] s, got 1e-07"):
        simulate(build_loop(plan), simulator_config=SimulatorConfig(
            max_step_size=1e-7))


@pytest.mark.parametrize("extra, path", [
    ((), "generated"), (("--path", "separate"), "separate"),
    (("--plant", "stick_slip"), "separate")])
def test_simulate_names_the_path_it_ran(capsys, extra, path):
    code = main(["simulate", "--x", "0.3", "--settle", "2", "--fast",
                 "--json", *extra])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["reached_goal"]
    assert out["config"]["path"] == path
    assert out["config"]["accuracy"] == 1e-2


@pytest.mark.parametrize("log_period", [0.0, 0.3])
def test_the_logs_end_at_the_run_end(plan, log_period):
    """A periodic log is published at t_final too, so the final metrics
    are the run's end, as with the per-step log."""
    run = simulate(build_loop(plan, log_period_s=log_period), t_final=3.27)
    assert run.times["x"][-1] == pytest.approx(3.27, abs=1e-12)
    if log_period:
        assert np.all(np.diff(run.times["x"][:-1]) > 0.29)


@pytest.mark.parametrize("path", ["separate", "generated"])
def test_a_fallen_runs_logs_end_at_the_fall(path):
    run = simulate(build_loop(None, path=path), t_final=3.0,
                   initial_states={"x": [0.0, 0.45, 0.0, 0.0]})
    m = run.metrics
    assert m["fell"] and run.times["x"][-1] == m["fell_at_s"]
    assert abs(run.states["x"][1, -1]) == pytest.approx(np.radians(30.0),
                                                        rel=1e-9)
    assert m["peak_lean_deg"] == pytest.approx(30.0, rel=1e-9)


@pytest.mark.parametrize("scheme", ["explicit_euler", "runge_kutta2",
                                    "cenic"])
def test_schemes_without_error_control_are_refused(plan, scheme):
    with pytest.raises(ValueError, match=f"'{scheme}' is not one of "
                       "simulate's error-controlled"):
        simulate(build_loop(plan), simulator_config=SimulatorConfig(
            integration_scheme=scheme))
