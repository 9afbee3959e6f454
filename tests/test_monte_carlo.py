"""Monte Carlo samples on the generated path within 0.01 mm of the
separate systems' (with sensor noise, and through a fall), a sample's
own wall-time budget; thread workers keep the order and abandon a late
item."""

import dataclasses
import threading
import time

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis import (
    MonteCarloSpec, SampleRunner, montecarlo, sample_inputs)
from ballbot_drake.parallel import Failed, ordered_map

TARGET = (0.3, 0.2)


def _sample(k=0, spec=MonteCarloSpec()):
    rng = np.random.default_rng(11)
    for _ in range(k + 1):
        sample = sample_inputs(spec, rng, BallbotParameters())
    return sample


def test_generated_montecarlo_with_noise_equals_the_separate_one():
    spec = MonteCarloSpec()
    errors = [montecarlo(samples=1, seed=3, target=TARGET,
                         spec=dataclasses.replace(spec, path=path))["errors"]
              for path in ("separate", "generated")]
    np.testing.assert_allclose(errors[1], errors[0], atol=1e-6)
    quiet = montecarlo(samples=1, seed=3, target=TARGET,
                       spec=dataclasses.replace(spec, sigma_theta=0.0,
                                                sigma_phi_deg=0.0))["errors"]
    assert np.max(np.abs(np.subtract(errors[0], quiet))) > 1e-6


def test_a_fallen_sample_is_the_separate_loops_fall():
    spec = MonteCarloSpec(sensor_noise=False)
    plant, _, seed = _sample(spec=spec)
    leans = np.radians([0.0, 35.0])  # past the 30 deg fall limit
    generated = SampleRunner(spec, TARGET).run(plant, leans, seed)
    separate = SampleRunner(dataclasses.replace(spec, path="separate"),
                            TARGET).run(plant, leans, seed)
    assert generated[1] and separate[1]
    assert abs(generated[0] - separate[0]) < 1e-6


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
