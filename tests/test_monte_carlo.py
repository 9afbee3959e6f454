"""The lean Monte Carlo sample is simulate()'s run: the same final
position to the bit, a fall handed to simulate(), the fused path within
0.01 mm of the separate one with sensor noise, its own wall-time budget;
thread workers keep the order and abandon a late item."""

import dataclasses
import threading
import time

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis import (
    MonteCarloSpec, SampleRunner, montecarlo, sample_inputs)
from ballbot_drake.parallel import Failed, ordered_map
from ballbot_drake.simulation import simulate

TARGET = (0.3, 0.2)


def _sample(k=0, spec=MonteCarloSpec()):
    rng = np.random.default_rng(11)
    for _ in range(k + 1):
        sample = sample_inputs(spec, rng, BallbotParameters())
    return sample


@pytest.mark.parametrize("noise", [False, True])
def test_lean_sample_is_simulates_run_to_the_bit(noise):
    spec = MonteCarloSpec(sensor_noise=noise)
    runner = SampleRunner(spec, TARGET)
    plant, leans, seed = _sample(spec=spec)
    error, fell = runner.run(plant, leans, seed)
    with pytest.raises(ValueError, match="logs only the plant state"):
        simulate(runner.loop.rebuild(plant))
    m = simulate(runner.simulated_loop(plant), plant_parameters=plant,
                 seed=seed, initial_states={
                     "x": [0.0, leans[0], 0.0, 0.0],
                     "y": [0.0, leans[1], 0.0, 0.0]},
                 **runner.settings).metrics
    x, y = m["final_position"]
    assert not fell and not m["fell"]
    assert error == float(np.hypot(x - TARGET[0], y - TARGET[1]))


def test_fused_montecarlo_with_noise_equals_the_separate_one():
    spec = MonteCarloSpec()
    errors = [montecarlo(samples=2, seed=3, target=TARGET,
                         spec=dataclasses.replace(spec, path=path))["errors"]
              for path in ("separate", "fused")]
    np.testing.assert_allclose(errors[1], errors[0], atol=1e-5)  # 0.01 mm
    assert not np.array_equal(errors[0], montecarlo(
        samples=2, seed=3, target=TARGET,
        spec=dataclasses.replace(spec, sigma_theta=0.0,
                                 sigma_phi_deg=0.0))["errors"])


def test_a_fall_is_simulates_interpolated_fall():
    spec = MonteCarloSpec(sensor_noise=False)
    plant, _, seed = _sample(spec=spec)
    leans = np.radians([0.0, 35.0])  # past the 30 deg fall limit
    fused = SampleRunner(spec, TARGET).run(plant, leans, seed)
    separate = SampleRunner(dataclasses.replace(spec, path="separate"),
                            TARGET).run(plant, leans, seed)
    assert fused[1] and separate[1]
    assert abs(fused[0] - separate[0]) < 1e-5


def test_a_sample_stops_at_its_budget():
    runner = SampleRunner(MonteCarloSpec(), TARGET)
    start = time.perf_counter()
    with pytest.raises(TimeoutError, match="timed out"):
        runner.run(*_sample(), budget_s=0.05)
    assert time.perf_counter() - start < 5.0


def _thread_name(x):
    if x == 2:
        time.sleep(1.5)
    return x, threading.current_thread().name


def test_thread_workers_keep_order_and_abandon_a_late_item():
    out = ordered_map(_thread_name, [0, 1, 2, 3], workers=2, threads=True,
                      timeout=0.5, retries=1)
    assert [r[0] for r in out if not isinstance(r, Failed)] == [0, 1, 3]
    assert out[2] == Failed("timed out")
    assert all(r[1] != threading.main_thread().name
               for r in out if not isinstance(r, Failed))
