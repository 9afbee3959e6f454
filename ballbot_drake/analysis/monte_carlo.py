"""Monte Carlo over plant parameters, initial lean and sensor noise: the
3D move under sampled conditions, on local threads or processes or a
Dask cluster (ballbot_drake.parallel.ordered_map).  The planner and
controllers use the nominal BallbotParameters; each worker (a thread by
default) builds its loop once and runs each sample on it
(analysis/sample_runner.py)."""

import dataclasses
import json
import numbers
import os
import time

import numpy as np

from ballbot_drake.model import BallbotParameters, read_json_lines
from ballbot_drake.parallel import ClusterLostError, Failed, ordered_map
from ballbot_drake.analysis.sample_runner import Study, prepare, run_sample
from ballbot_drake.simulation import GOAL_TOLERANCE, Scenario


__all__ = ["ClusterLostError", "MonteCarloSpec", "montecarlo",
           "read_results_file", "sample_inputs"]


@dataclasses.dataclass(frozen=True)
class MonteCarloSpec:
    """The sampled distributions (relative factors on the nominal plant;
    angles in deg):  m_body, l ~ N(1, 0.05); I_body ~ N(1, 0.1);
    D_c, D_v ~ U(0.5, 1.5); initial lean in each plane ~ N(0, 0.5 deg);
    sensor noise sigma_theta = 0.001 rad (encoder), sigma_phi = 0.005 deg
    (IMU), resampled every 10 ms."""
    mass_sigma: float = 0.05
    com_sigma: float = 0.05
    inertia_sigma: float = 0.1
    friction_range: tuple = (0.5, 1.5)
    lean_sigma_deg: float = 0.5
    sigma_theta: float = 1e-3
    sigma_phi_deg: float = 0.005
    success_radius_m: float = GOAL_TOLERANCE
    #: False: no sensor noise (model mismatch, initial leans, pushes).
    sensor_noise: bool = True
    #: The loop's path (simulation.build_loop): "generated" or "separate"
    #: (the reference), the sample's parameters in its context.
    path: str = "generated"


def sample_inputs(spec, rng, nominal):
    """One sample: (plant BallbotParameters, initial leans (x, y) rad,
    noise seed)."""
    lo, hi = spec.friction_range
    factors = {
        "m_body": max(0.2, 1 + spec.mass_sigma * rng.standard_normal()),
        "l": max(0.2, 1 + spec.com_sigma * rng.standard_normal()),
        "I_body": max(0.2, 1 + spec.inertia_sigma * rng.standard_normal()),
        "D_c": rng.uniform(lo, hi),
        "D_v": rng.uniform(lo, hi),
    }
    leans = np.radians(spec.lean_sigma_deg) * rng.standard_normal(2)
    return nominal.scaled(**factors), leans, int(rng.integers(2**31))


def montecarlo(*, samples, seed=0, workers=1, target=None, spec=None,
               scenario=None, gains=None, parameters=None,
               plant_parameters=None, fall_limit_deg=30.0,
               allow_unstable=False, progress=None, scheduler=None,
               sample_timeout=120.0, results_file=None, resume=False,
               connect_timeout=5.0, force_workers=False,
               sample_function=None, threads=None):
    """The 3D move of ``scenario`` (default Scenario(): the simulate
    command's (0, 0) -> (1, 0) m move and loop; ``target`` (x, y) m
    replaces its goal) under sampled plant parameters, initial leans and
    sensor noise (MonteCarloSpec), planned and controlled on
    ``parameters`` (default Table I) with ``gains`` (default: the
    scenario's), the samples drawn around ``plant_parameters`` (default:
    the scenario's plant_scale on ``parameters``), the run stopped as
    fallen past ``fall_limit_deg``; gains that do not stabilize the loop
    are refused (control.UnstableGainsError) unless ``allow_unstable``.
    On ``workers`` local
    threads (``threads``; the default unless ``sample_function`` is
    given: Drake's AdvanceTo runs without the GIL) or processes (never
    more than there are samples to run; at most MAX_WORKERS_PER_CPU x
    os.cpu_count() unless ``force_workers``), or on a Dask cluster when
    ``scheduler`` is given (an address "tcp://..." reached within
    ``connect_timeout`` s, or a distributed.Client); each worker builds
    its loop once (sample_runner.SampleRunner).  The same seed gives the
    same samples and numbers on any worker count, threads, processes or
    Dask.

    Faults: a sample running longer than ``sample_timeout`` s (threads,
    local pool and Dask; with workers = 1 the samples run in this
    process) is resubmitted once, then reported failed ("timed out"), as
    is a sample that raises; a sample also stops itself past 1.1 x
    sample_timeout + 1 s (TimeoutError: a thread cannot be stopped from
    outside).  ``results_file``: one JSON line per finished sample
    ({"index", "error_m", "fell"} or {"index", "failed"}), appended and
    flushed as each finishes; with ``resume`` the indices already there
    are not run again.  A lost Dask scheduler raises ClusterLostError
    (what finished is in results_file).  ``sample_function`` replaces the
    simulation of one sample (for tests).

    Returns {"errors": array (m; nan where failed), "fell": array,
    "failed": {index: reason}, "success_rate" (failed samples count as
    failures), "samples", "wall_time_s"}."""
    _check_montecarlo_request(samples, workers, sample_timeout,
                              connect_timeout, force_workers)
    spec = spec or MonteCarloSpec()
    scenario = scenario or Scenario()
    if scenario.plant == "multibody":
        raise ValueError("montecarlo writes each sample's plant parameters "
                         "into one built loop; the multibody plant is "
                         "built for its parameters (use plant 'planar' or "
                         "'stick_slip')")
    if target is not None:
        scenario = dataclasses.replace(scenario, target_x=float(target[0]),
                                       target_y=float(target[1]))
    parameters = parameters or BallbotParameters()
    study = Study.of(scenario, gains=gains or scenario.controller_gains(),
                     parameters=parameters, fall_limit_deg=fall_limit_deg,
                     allow_unstable=allow_unstable)
    rng = np.random.default_rng(seed)
    nominal = plant_parameters or scenario.plant_parameters(parameters)
    inputs = [sample_inputs(spec, rng, nominal) for _ in range(samples)]
    done = read_results_file(results_file) if resume else {}
    todo = [i for i in range(samples) if i not in done]
    start = time.perf_counter()
    budget = None if sample_timeout is None else 1.1 * sample_timeout + 1
    key = (spec, study, budget)
    if threads is None:
        threads = sample_function is None
    if sample_function is None and scheduler is None:
        prepare(key)
    writer = _ResultsWriter(results_file)
    try:
        ordered_map(sample_function or run_sample,
                    [inputs[i] + (key,) for i in todo], threads=threads,
                    workers=workers, scheduler=scheduler, progress=progress,
                    timeout=sample_timeout, connect_timeout=connect_timeout,
                    on_result=lambda j, result: done.__setitem__(
                        todo[j], writer.write(todo[j], result)))
    finally:
        writer.close()
    return _summary(done, samples, spec, time.perf_counter() - start)


#: The largest local worker count per CPU montecarlo starts unforced.
MAX_WORKERS_PER_CPU = 4


def _check_montecarlo_request(samples, workers, sample_timeout,
                              connect_timeout, force_workers):
    for name, value in (("samples", samples), ("workers", workers)):
        if isinstance(value, bool) or not isinstance(
                value, numbers.Integral) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got "
                             f"{value!r}")
    cap = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if workers > cap and not force_workers:
        raise ValueError(
            f"workers = {workers} is above {MAX_WORKERS_PER_CPU} x the "
            f"{os.cpu_count()} CPUs ({cap}); pass force_workers to insist")
    for name, value in (("sample_timeout", sample_timeout),
                        ("connect_timeout", connect_timeout)):
        if value is not None and not (isinstance(value, numbers.Real)
                                      and 0 < value <= 1e6):
            raise ValueError(f"{name} must be in (0, 1e6] s, got {value!r}")


def _as_record(index, result):
    """One sample's JSON record."""
    if isinstance(result, Failed):
        return {"index": index, "failed": result.reason}
    error, fell = result
    return {"index": index, "error_m": float(error), "fell": bool(fell)}


class _ResultsWriter:
    """Appends one flushed JSON line per finished sample (or nothing);
    the file's directory is created, as for every output file."""

    def __init__(self, filename):
        if filename is not None:
            os.makedirs(os.path.dirname(filename) or ".", exist_ok=True)
        self._file = None if filename is None else open(
            filename, "a", encoding="utf-8")

    def write(self, index, result):
        record = _as_record(index, result)
        if self._file is not None:
            self._file.write(json.dumps(record) + "\n")
            self._file.flush()
            os.fsync(self._file.fileno())
        return record

    def close(self):
        if self._file is not None:
            self._file.close()


def read_results_file(filename):
    """{index: record} of a results file written by montecarlo (missing
    file: empty; a later line for an index wins; a malformed line is a
    ValueError naming the file and line)."""
    if filename is None or not os.path.exists(filename):
        return {}
    rows = read_json_lines(filename, {"index": int, "error_m": float,
                                      "fell": bool, "failed": str},
                           required=("index",))
    return {record["index"]: record for _, record in rows}


def _summary(records, samples, spec, wall):
    failed = {i: records[i]["failed"] for i in range(samples)
              if "failed" in records[i]}
    errors = np.array([records[i].get("error_m", np.nan)
                       for i in range(samples)])
    fell = np.array([bool(records[i].get("fell", False))
                     for i in range(samples)])
    success = (~fell) & (errors < spec.success_radius_m)
    return {"errors": errors, "fell": fell, "failed": failed,
            "success_rate": float(success.mean()), "samples": samples,
            "wall_time_s": wall}
