"""Monte Carlo benchmark: samples per second of the 3D (0, 0) -> (1, 1) m
closed loop (31.2 s simulated each, sampled plant parameters and initial
leans, with and without sensor noise; ballbot_drake.analysis.
MonteCarloSpec), in one process, interleaved:

- "old": the design before the lean runner, kept here as the baseline:
  a spawn process pool, each worker building the FusedTemplate once and
  running each sample with simulate() on the fused loop with all its
  signals logged (no noise on radau3 1e-3); its rebuilds now share the
  library's fused builder (the stacked plan reused, chunks without
  pydrake's per-step Ctrl-C check), so "x old" shows what the lean
  runner, its state-only loop and the threads add;
- "new": montecarlo() as it is (thread workers, analysis/sample_runner);
- "separate": the separate-systems Diagram with simulate() (the
  reference of the last column), 1 worker.

The wall time is montecarlo's (with the old 2 workers it includes
starting the processes and building their loops); "CPU/sample" is this
process's and its reaped children's CPU time per sample (less sensitive
to a loaded machine than the wall time).  --stages prints the CPU time
of each stage of one sample, old and new.

    python benchmarks/montecarlo.py [--samples N] [--repeats N] [--stages]
"""

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from ballbot_drake.analysis import (
    MonteCarloSpec, SampleRunner, montecarlo, sample_inputs)
from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import (
    DEFAULT_SETTINGS, build_fused_closed_loop, simulate)

_OLD = {}


def _old_loop(spec, target):
    """The old worker's loop: the plan and the FusedTemplate."""
    plan = plan_static_move_3d(BallbotParameters(), (0.0, 0.0), target)
    noise = (spec.sigma_theta, np.radians(spec.sigma_phi_deg)) \
        if spec.sensor_noise else None
    return build_fused_closed_loop(plan, sensor_noise=noise, template=True)


def _old_settings(spec):
    if spec.sensor_noise:
        return dict(integrator="runge_kutta3", accuracy=1e-3)
    return DEFAULT_SETTINGS


def old_sample(args):
    """The old sample function (a copy of its _run_sample)."""
    plant, leans, seed, key = args
    if _OLD.get("key") != key[:2]:
        _OLD["loop"], _OLD["key"] = _old_loop(*key[:2]), key[:2]
    spec, target = key[:2]
    m = simulate(_OLD["loop"], plant_parameters=plant, seed=seed,
                 **_old_settings(spec), initial_states={
                     "x": [0.0, leans[0], 0.0, 0.0],
                     "y": [0.0, leans[1], 0.0, 0.0]}).metrics
    return (float(np.hypot(m["final_position"][0] - target[0],
                           m["final_position"][1] - target[1])),
            bool(m["fell"]))


def _cpu():
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _run(case, samples, seed):
    noise, design, workers = case
    path = "separate" if design == "separate" else "fused"
    spec = dataclasses.replace(MonteCarloSpec(), sensor_noise=noise,
                               path=path)
    options = dict(sample_function=old_sample, threads=False) \
        if design == "old" else {}
    cpu = _cpu()
    result = montecarlo(samples=samples, seed=seed, workers=workers,
                        spec=spec, **options)
    return result["wall_time_s"], _cpu() - cpu, result["errors"]


def throughput(samples, repeats, seed):
    """The table of samples/s per (noise, design, workers)."""
    cases = [(noise, design, workers) for noise in (True, False)
             for design, workers in (("separate", 1), ("old", 1),
                                     ("old", 2), ("new", 1), ("new", 2))]
    walls = {case: [] for case in cases}
    cpus = {case: [] for case in cases}
    errors = {}
    for _ in range(repeats):  # interleaved
        for case in cases:
            wall, cpu, errors[case] = _run(case, samples, seed)
            walls[case].append(wall)
            cpus[case].append(cpu)
    print(f"{samples} samples, seed {seed}, median of {repeats} "
          f"interleaved repeats, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} at the end")
    print("| sensor noise | design   | workers | wall [s] | samples/s | "
          "x old | CPU/sample [s] | max diff vs separate [mm] |")
    print("|---|---|---|---|---|---|---|---|")
    for case in cases:
        noise, design, workers = case
        wall = statistics.median(walls[case])
        old = statistics.median(walls[noise, "old", workers]) \
            if design != "separate" else wall
        diff = 1e3 * np.max(np.abs(errors[case]
                                   - errors[noise, "separate", 1]))
        print(f"| {'yes' if noise else 'no'} | {design} | {workers} | "
              f"{wall:.2f} | {samples / wall:.2f} | {old / wall:.2f} | "
              f"{statistics.median(cpus[case]) / samples:.3f} | "
              f"{diff:.2e} |")


def _startup_s():
    """CPU + wall of a fresh interpreter importing the package (what a
    spawned worker pays first)."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import ballbot_drake.analysis"],
                   check=True)
    return time.perf_counter() - start


def stages(seed, samples=4):
    """The median CPU time (ms) of each stage of a sample, old and new."""
    from pydrake.common import RandomGenerator
    cpu = time.process_time
    for noise in (True, False):
        spec = dataclasses.replace(MonteCarloSpec(), sensor_noise=noise)
        rng = np.random.default_rng(seed)
        inputs = [sample_inputs(spec, rng, BallbotParameters())
                  for _ in range(samples)]
        t = cpu()
        old = _old_loop(spec, (1.0, 1.0))
        once = {"old: plan + template (per worker)": cpu() - t}
        t = cpu()
        runner = SampleRunner(spec, (1.0, 1.0))
        once["new: plan + template (per worker)"] = cpu() - t
        acc = {}
        for plant, leans, s in inputs:
            initial = {"x": [0.0, leans[0], 0.0, 0.0],
                       "y": [0.0, leans[1], 0.0, 0.0]}
            t = cpu()
            loop = old.rebuild(plant)
            acc.setdefault("old: rebuild",
                           []).append(cpu() - t)
            t = cpu()
            m = simulate(loop, plant_parameters=plant, seed=s,
                         initial_states=initial,
                         **_old_settings(spec)).metrics
            total = cpu() - t
            acc.setdefault("old: simulate (AdvanceTo + recording)",
                           []).append(total)
            acc.setdefault("old: of it wall in AdvanceTo", []).append(
                m["wall_time_s"])
            t = cpu()
            loop = runner.loop.rebuild(plant)
            acc.setdefault("new: rebuild", []).append(cpu() - t)
            t = cpu()
            runner.start_simulator(loop, RandomGenerator(s), initial)
            acc.setdefault("new: Simulator + context", []).append(
                cpu() - t)
            t = cpu()
            runner.run(plant, leans, s)
            acc.setdefault("new: whole sample (run)", []).append(cpu() - t)
        print(f"sensor noise {'yes' if noise else 'no'}: start-up of a "
              f"spawned worker (import, wall) {_startup_s():.2f} s")
        for name, value in once.items():
            print(f"  {name:44s} {1e3 * value:8.1f} ms")
        for name, values in acc.items():
            print(f"  {name:44s} {1e3 * statistics.median(values):8.1f} ms")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stages", action="store_true",
                        help="print the per-stage CPU times instead")
    args = parser.parse_args()
    if args.stages:
        stages(args.seed)
    else:
        throughput(args.samples, args.repeats, args.seed)


if __name__ == "__main__":
    main()
