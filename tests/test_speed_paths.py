"""The fast paths keep the numbers: the lean diagram's replayed signals
are the logged ones, the fused Monte Carlo is the separate one, and the
run budget stops a run quickly, naming the limit."""

import time

import dataclasses
import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis import MonteCarloSpec, montecarlo
from ballbot_drake.planning import plan_static_move
from ballbot_drake.simulation import (
    build_closed_loop, build_fused_closed_loop, simulate)


@pytest.fixture(scope="module")
def plan():
    p = BallbotParameters()
    return plan_static_move(p, 0.0, 0.3 / p.r, max_lean=np.radians(0.41))


def test_lean_replayed_signals_equal_the_logged_ones(plan):
    runs = [simulate(build_closed_loop(plan, log_signals=logged),
                     t_final=2.0) for logged in (False, True)]
    replayed, logged = (run.logs["x"] for run in runs)
    assert runs[0].metrics["integrator_steps"] == \
        runs[1].metrics["integrator_steps"]
    for name in ("torque", "phi_compensation", "phi_desired"):
        t_r, v_r = replayed[name]
        t_l, v_l = logged[name]
        common, i_r, i_l = np.intersect1d(t_r, t_l, return_indices=True)
        assert common.size > 0.9 * t_r.size
        np.testing.assert_allclose(v_r[:, i_r], v_l[:, i_l], rtol=1e-12,
                                   atol=1e-14)


def test_substituted_fused_loop_equals_the_generated_one(plan):
    p = BallbotParameters().scaled(m_body=1.05, D_c=0.7)
    template = build_fused_closed_loop(plan, template=True)
    runs = [simulate(loop, plant_parameters=p, t_final=3.0).metrics
            for loop in (template, build_fused_closed_loop(
                plan, plant_parameters=p))]
    assert runs[0]["final_position"] == runs[1]["final_position"]


def test_fused_montecarlo_equals_the_separate_one():
    spec = MonteCarloSpec(sensor_noise=False)
    errors = [montecarlo(samples=2, seed=3, target=(0.3, 0.2),
                         spec=dataclasses.replace(spec, path=path))["errors"]
              for path in ("separate", "fused")]
    np.testing.assert_allclose(errors[1], errors[0], atol=1e-5)  # 0.01 mm


@pytest.mark.parametrize("options, match", [
    (dict(max_steps=10), "max_steps = 10"),
    (dict(max_wall_s=1e-9), "max_wall_s"),
])
def test_budget_stops_a_run_quickly(plan, options, match):
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match=match):
        simulate(build_closed_loop(plan), integrator="runge_kutta3",
                 max_step=1e-3, **options)
    assert time.perf_counter() - start < 10.0


def test_budget_refuses_a_tiny_max_step(plan):
    with pytest.raises(ValueError, match=r"max_step must be in \[1e-06, "):
        simulate(build_closed_loop(plan), max_step=1e-7)
