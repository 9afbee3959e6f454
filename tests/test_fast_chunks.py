"""The chunked advance (the fused path: C++ logs, no per-step Python
monitor) stops at a fall like the monitored one, keeps the budget, and
simulate --fast runs the fused path where it applies."""

import json

import numpy as np
import pytest

from ballbot_drake.cli import main
from ballbot_drake.simulation import (
    build_closed_loop, build_fused_closed_loop, simulate)

FALL = dict(t_final=6.0, initial_states={"x": [0.0, np.radians(10.0),
                                               0.0, 0.0]})


def test_fused_fall_matches_the_monitored_one():
    runs = [simulate(loop, **FALL) for loop in (
        build_closed_loop(None, torque_limit=2.0),
        build_fused_closed_loop(None, torque_limit=2.0))]
    monitored, chunked = (run.metrics for run in runs)
    assert monitored["fell"] and chunked["fell"]
    assert chunked["sim_time_s"] == chunked["fell_at_s"]
    assert chunked["fell_at_s"] == pytest.approx(monitored["fell_at_s"],
                                                 abs=2e-3)
    t, phi = runs[1].times["x"], runs[1].states["x"][1]
    assert t[-1] <= chunked["fell_at_s"] < 1.0  # logs end at the fall
    assert np.degrees(np.max(np.abs(phi))) < 30.0


def test_fused_run_keeps_the_step_budget():
    with pytest.raises(RuntimeError, match="max_steps = 10"):
        simulate(build_fused_closed_loop(None), t_final=5.0, max_steps=10,
                 integrator="runge_kutta3", max_step=1e-3)


@pytest.mark.parametrize("extra, design", [
    ((), "fused"), (("--controller", "lqr"), "lean")])
def test_simulate_fast_runs_the_fused_path_where_it_applies(
        capsys, extra, design):
    code = main(["simulate", "--x", "0.3", "--settle", "2", "--fast",
                 "--json", *extra])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["reached_goal"]
    assert out["config"]["design"] == design
    assert out["config"]["accuracy"] == 1e-2
