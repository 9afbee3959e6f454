"""Monte Carlo over plant parameters, initial lean and sensor noise: the
3D move under sampled conditions, on local threads or processes or a
Dask cluster (ballbot_drake.parallel.ordered_map).  The planner and
controllers use the nominal BallbotParameters; each worker (a thread by
default) builds its loop once and runs each sample on it
(analysis/sample_runner.py)."""

import dataclasses
import json
import math
import numbers
import os
import time

import numpy as np

from ballbot_drake.model import (
    BallbotParameters, YamlInputError, read_json_lines)
from ballbot_drake.parallel import ClusterLostError, Failed, ordered_map
from ballbot_drake.analysis.sample_runner import Study, prepare, run_sample
from ballbot_drake.simulation import GOAL_TOLERANCE, Scenario
from ballbot_drake.simulation.runs import package_version


__all__ = ["ClusterLostError", "MonteCarloSpec", "montecarlo",
           "read_results_file", "run_record", "sample_inputs"]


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
    #: The loop's path (simulation.build_loop): "auto" (generated where
    #: the loop has that path, as the command line runs it), "generated"
    #: or "separate" (the reference), the sample's parameters in its
    #: context.
    path: str = "auto"


#: The BallbotParameters fields a sample draws (each result row's
#: "parameters", in the fields' units).
SAMPLED_PARAMETERS = ("m_body", "l", "I_body", "D_c", "D_v")


def sample_inputs(spec, rng, nominal):
    """One sample: (plant BallbotParameters, initial leans (x, y) rad,
    noise seed)."""
    lo, hi = spec.friction_range
    factors = dict(zip(SAMPLED_PARAMETERS, (
        max(0.2, 1 + spec.mass_sigma * rng.standard_normal()),
        max(0.2, 1 + spec.com_sigma * rng.standard_normal()),
        max(0.2, 1 + spec.inertia_sigma * rng.standard_normal()),
        rng.uniform(lo, hi), rng.uniform(lo, hi))))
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
    is a sample that raises; on threads a timed-out or interrupted
    sample is stopped within a few integrator steps (simulate's stop) and
    waited for, and a sample also stops itself past 1.1 x sample_timeout
    + 1 s (TimeoutError; with workers = 1 nothing else stops it).
    ``results_file``: a
    new JSON-lines file (read_results_file), its first line the run
    record (what the results depend on: run_record), then one line per
    finished sample,
    flushed as each finishes; with ``resume`` it is continued: its run
    record and every row must match this run (ValueError naming the
    difference), and the samples there are not run again.  A lost Dask
    scheduler raises ClusterLostError (what finished is in
    results_file).  ``sample_function`` replaces the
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
        scenario = dataclasses.replace(scenario, target_x_m=float(target[0]),
                                       target_y_m=float(target[1]))
    parameters = parameters or BallbotParameters()
    study = Study.of(scenario, gains=gains or scenario.controller_gains(),
                     parameters=parameters, fall_limit_deg=fall_limit_deg,
                     allow_unstable=allow_unstable)
    rng = np.random.default_rng(seed)
    nominal = plant_parameters or scenario.plant_parameters(parameters)
    inputs = [sample_inputs(spec, rng, nominal) for _ in range(samples)]
    run = run_record(samples, seed, study, nominal, spec)
    resumed = resume and results_file is not None and os.path.exists(
        results_file)
    done = read_results_file(results_file, run, [
        _sample_record(s) for s in inputs]) if resumed else {}
    todo = [i for i in range(samples) if i not in done]
    start = time.perf_counter()
    budget = None if sample_timeout is None else 1.1 * sample_timeout + 1
    key = (spec, study, budget)
    if threads is None:
        threads = sample_function is None
    if sample_function is None and scheduler is None:
        prepare(key)  # here, before the threads start
    writer = _ResultsWriter(results_file, None if resumed else run)
    try:
        ordered_map(sample_function or run_sample,
                    [inputs[i] + (key,) for i in todo], threads=threads,
                    workers=workers, scheduler=scheduler, progress=progress,
                    timeout=sample_timeout, connect_timeout=connect_timeout,
                    on_result=lambda j, result: done.__setitem__(
                        todo[j], writer.write(todo[j], result,
                                              inputs[todo[j]])))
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


def run_record(samples, seed, study, plant_parameters, spec):
    """What a run's results depend on, as its results file's first line
    holds it (JSON values): samples, seed, target_m, the Study's parts
    (scenario.<field>, gains.<field>, parameters.<field>,
    simulator_config, fall_limit_deg, allow_unstable), the nominal
    plant_parameters.<field> the samples are drawn around, each
    MonteCarloSpec field and the package version."""
    version = package_version()
    parts = json.loads(study.text)
    parts["plant_parameters"] = dataclasses.asdict(plant_parameters)
    flat = {}
    for key, value in parts.items():
        if isinstance(value, dict) and key != "simulator_config":
            flat.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            flat[key] = value
    scenario = parts["scenario"]
    return json.loads(json.dumps({
        "samples": samples, "seed": seed,
        "target_m": [scenario["target_x_m"], scenario["target_y_m"]],
        **flat, **dataclasses.asdict(spec), "version": version}))


def _sample_record(inputs):
    """A sample's drawn values, as its result row holds them."""
    plant, leans, seed = inputs[:3]
    return {"parameters": {name: getattr(plant, name)
                           for name in SAMPLED_PARAMETERS},
            "initial_lean_deg": [float(v) for v in np.degrees(leans)],
            "noise_seed": seed}


def _as_record(index, result, inputs):
    """One sample's JSON record."""
    if isinstance(result, Failed):
        outcome = {"failed": result.reason}
    else:
        outcome = {"error_m": float(result[0]), "fell": bool(result[1])}
    return {"index": index, **outcome, **_sample_record(inputs)}


class _ResultsWriter:
    """Writes ``run`` (unless None: the file is resumed) and one flushed
    JSON line per finished sample into a file (or nothing); a file to
    start must not exist; its directory is created, as for every output
    file."""

    def __init__(self, filename, run):
        self._file = None
        if filename is None:
            return
        os.makedirs(os.path.dirname(filename) or ".", exist_ok=True)
        try:
            self._file = open(filename, "a" if run is None else "x",
                              encoding="utf-8")
        except FileExistsError as e:
            raise ValueError(f"{filename} exists: resume it or give a new "
                             f"results file") from e
        if run is not None:
            self._line({"run": run})

    def _line(self, record):
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def write(self, index, result, inputs):
        record = _as_record(index, result, inputs)
        if self._file is not None:
            self._line(record)
        return record

    def close(self):
        if self._file is not None:
            self._file.close()


#: A results file's fields and their JSON types ("run": the first line's).
RESULT_FIELDS = {"index": int, "error_m": float, "fell": bool,
                 "failed": str, "parameters": dict,
                 "initial_lean_deg": list, "noise_seed": int, "run": dict}


def read_results_file(filename, run=None, samples=None):
    """{index: record} of a montecarlo results file: JSON lines, the
    first {"run": run record} (run_record), then one row per finished
    sample: "index" (an integer from 0, each once), either "error_m" (a
    finite number >= 0) and "fell" (true or false) or "failed" (the
    reason), and the sample's drawn "parameters", "initial_lean_deg" and
    "noise_seed".  With ``run``, the file's run record must equal it and
    each index be below its samples; with ``samples`` (each sample's
    drawn values), each row's must equal its sample's.  Anything else is
    a YamlInputError "FILE:LINE: problem" naming the field."""
    rows = read_json_lines(filename, RESULT_FIELDS, required=())
    if not rows or set(rows[0][1]) != {"run"}:
        raise YamlInputError(f"{filename}:{rows[0][0] if rows else 1}: the "
                             f"first line must be the run record "
                             f"{{\"run\": ...}} montecarlo writes")
    _check_run(filename, rows[0][0], rows[0][1]["run"], run)
    records = {}
    for line, record in rows[1:]:
        _check_row(f"{filename}:{line}", record, records,
                   None if run is None else run["samples"], samples)
        records[record["index"]] = record
    return records


def _check_run(filename, line, found, run):
    """YamlInputError naming the first field where a file's run record
    differs from ``run``."""
    if run is None:
        return
    for key in list(run) + [k for k in found if k not in run]:
        if found.get(key) != run.get(key):
            raise YamlInputError(
                f"{filename}:{line}: written by a run with {key} = "
                f"{json.dumps(found.get(key))}, this one has {key} = "
                f"{json.dumps(run.get(key))}; resume with the options "
                f"that wrote it, or start a new results file")


def _check_row(where, record, records, count, samples):
    """YamlInputError naming the bad field of one result row."""
    if "run" in record:
        raise YamlInputError(f"{where}: a second run record")
    index = record.get("index")
    if index is None or index < 0 or (count is not None and index >= count):
        raise YamlInputError(f"{where}: index must be an integer in [0, "
                             f"{'samples' if count is None else count}), "
                             f"got {json.dumps(index)}")
    if index in records:
        raise YamlInputError(f"{where}: index {index} appears twice")
    outcome = {"error_m", "fell"} & set(record)
    if ("failed" in record) == bool(outcome) or (
            outcome and len(outcome) != 2):
        raise YamlInputError(f"{where}: a row holds error_m and fell, or "
                             f"failed, got {sorted(record)}")
    error = record.get("error_m", 0.0)
    if not (math.isfinite(error) and error >= 0.0):
        raise YamlInputError(f"{where}: error_m must be a finite distance "
                             f">= 0 m, got {error!r}")
    drawn = None if samples is None else samples[index]
    for key in ("parameters", "initial_lean_deg", "noise_seed"):
        if key not in record or (drawn is not None and
                                 record[key] != drawn[key]):
            raise YamlInputError(
                f"{where}: {key} of sample {index} is "
                f"{json.dumps(record.get(key))}, not the drawn "
                f"{json.dumps(None if drawn is None else drawn[key])}")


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
