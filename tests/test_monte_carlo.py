"""Monte Carlo samples on the generated path within 0.01 mm of the
separate systems' (with sensor noise, and through a fall), a sample's
own wall-time budget and its stop; thread workers keep the order and stop
a late item; result rows carry what each sample drew."""

import dataclasses
import json
import threading
import time

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis import (
    MonteCarloSpec, SampleRunner, montecarlo, sample_inputs)
from ballbot_drake.analysis.monte_carlo import SAMPLED_PARAMETERS
from ballbot_drake.parallel import Failed, ordered_map
from ballbot_drake.control import ControllerGains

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


def test_a_sample_stops_at_its_budget_and_at_its_stop_event():
    runner = SampleRunner(MonteCarloSpec(), TARGET)
    start = time.perf_counter()
    with pytest.raises(TimeoutError, match="timed out"):
        runner.run(*_sample(), budget_s=0.05)
    assert time.perf_counter() - start < 5.0
    stop = threading.Event()
    stop.set()  # as the thread backend does for a late sample
    with pytest.raises(RuntimeError, match=r"simulate stopped at t = "
                       r"[0-9.e-]+ s: stopped by its caller"):
        runner.run(*_sample(), stop=stop)


_THREADS = []


def _thread_name(x, stop):
    _THREADS.append(threading.current_thread())
    if x == 2:
        # Cooperates: ends once its stop is set (after the timeout).
        assert stop.wait(30.0)
        return "stopped", threading.current_thread()
    return x, threading.current_thread()


def test_thread_workers_keep_order_and_stop_a_late_item():
    """The late item's stop is set at its timeout (twice: it is retried
    once) and its threads have ended when ordered_map returns."""
    start = time.perf_counter()
    out = ordered_map(_thread_name, [0, 1, 2, 3], workers=2, threads=True,
                      timeout=0.5, retries=1)
    assert [r[0] for r in out if not isinstance(r, Failed)] == [0, 1, 3]
    assert out[2] == Failed("timed out")
    assert all(r[1] is not threading.main_thread()
               for r in out if not isinstance(r, Failed))
    assert len(_THREADS) == 5  # item 2 twice
    assert not any(thread.is_alive() for thread in _THREADS)
    assert time.perf_counter() - start < 20.0


def test_result_rows_carry_the_drawn_parameters_and_leans(tmp_path):
    """Each row holds its sample's drawn parameters (the BallbotParameters
    fields, SI units), initial leans (deg) and noise seed: the values
    sample_inputs draws for that index under the run's seed."""
    path = tmp_path / "r.jsonl"
    montecarlo(samples=3, seed=5, results_file=path,
               sample_function=lambda args: (0.01, False))
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    record = lines[0]["run"]
    assert (record["samples"], record["seed"], record["target_m"]) == (
        3, 5, [1.0, 0.0])
    assert record["sensor_noise"] and record["gains.balance_kp"] == \
        ControllerGains().balance_kp
    rng = np.random.default_rng(5)
    for row in lines[1:]:
        plant, leans, seed = sample_inputs(MonteCarloSpec(), rng,
                                           BallbotParameters())
        assert row["parameters"] == {name: getattr(plant, name)
                                     for name in SAMPLED_PARAMETERS}
        np.testing.assert_allclose(row["initial_lean_deg"],
                                   np.degrees(leans), rtol=1e-12)
        assert row["noise_seed"] == seed


def test_the_library_runs_the_loops_the_command_line_runs():
    """MonteCarloSpec's default path is the command line's ("auto"): a
    stick-slip study, which has no generated path, builds its loop."""
    from ballbot_drake.analysis import Study
    from ballbot_drake.simulation import Scenario
    assert MonteCarloSpec().path == "auto"
    runner = SampleRunner(MonteCarloSpec(), Study.of(Scenario(
        plant="stick_slip")))
    assert not runner.loop.generated
