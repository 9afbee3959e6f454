"""Monte Carlo benchmark: samples per second of the 3D (0, 0) -> (1, 1) m
closed loop (31.2 s simulated each, sampled plant parameters and initial
leans, with and without sensor noise; ballbot_drake.analysis.
MonteCarloSpec), in one process, interleaved: montecarlo() on the
generated path (the default) with 1 and 2 thread workers, and on the
separate systems (the reference) with 1.  "CPU/sample" is this process's
CPU time per sample (less sensitive to a loaded machine than the wall
time); the last column is the largest per-sample difference of the
final error from the separate path's.  benchmarks/against_baseline.py
compares this checkout with an older commit.

    python benchmarks/montecarlo.py [--samples N] [--repeats N]
"""

import argparse
import statistics
import time

import numpy as np

from ballbot_drake.analysis import MonteCarloSpec, montecarlo

TARGET = (1.0, 1.0)


def run(noise, path, workers, samples):
    """(wall s, CPU s, errors) of one montecarlo()."""
    spec = MonteCarloSpec(sensor_noise=noise, path=path)
    wall, cpu = time.perf_counter(), time.process_time()
    errors = montecarlo(samples=samples, workers=workers, target=TARGET,
                        spec=spec)["errors"]
    return (time.perf_counter() - wall, time.process_time() - cpu,
            np.asarray(errors))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    cases = [(noise, path, workers) for noise in (True, False)
             for path, workers in (("generated", 1), ("generated", 2),
                                   ("separate", 1))]
    for noise in (True, False):  # the loops built, the plan made
        for path in ("generated", "separate"):
            run(noise, path, 1, 1)
    walls = {case: [] for case in cases}
    cpus = {case: [] for case in cases}
    errors = {}
    for _ in range(args.repeats):
        for case in cases:
            wall, cpu, errors[case] = run(*case, args.samples)
            walls[case].append(wall)
            cpus[case].append(cpu)
    print(f"{args.samples} samples of the (0, 0) -> {TARGET} m move, "
          f"median of {args.repeats} interleaved repeats")
    print("| sensor noise | path | workers | samples/s | CPU/sample [s] | "
          "largest difference from separate [mm] |\n|---|---|---|---|---|"
          "---|")
    for case in cases:
        noise, path, workers = case
        reference = errors[noise, "separate", 1]
        difference = 1e3 * float(np.max(np.abs(errors[case] - reference)))
        print(f"| {'yes' if noise else 'no'} | {path} | {workers} | "
              f"{args.samples / statistics.median(walls[case]):.2f} | "
              f"{statistics.median(cpus[case]) / args.samples:.3f} | "
              f"{difference:.1e} |")


if __name__ == "__main__":
    main()
