"""Monte Carlo benchmark: samples per second of the 3D (0, 0) -> (1, 1) m
closed loop (31 s simulated each, sampled plant parameters and initial
leans, with and without sensor noise; ballbot_drake.analysis.
MonteCarloSpec) on the separate-systems path and the fused path, on 1 and
2 local worker processes, in one process.  The wall time is montecarlo's
(with 2 workers it includes starting the worker processes and building
their loops).  Also prints the largest per-sample difference of the final
position error between the two paths.

    python benchmarks/montecarlo.py [--samples N] [--repeats N]
"""

import argparse
import dataclasses
import statistics

import numpy as np

from ballbot_drake.analysis import MonteCarloSpec, montecarlo


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cases = [(noise, path, workers) for noise in (True, False)
             for path in ("separate", "fused") for workers in (1, 2)]
    walls = {case: [] for case in cases}
    errors = {}
    for _ in range(args.repeats):  # interleaved
        for noise, path, workers in cases:
            spec = dataclasses.replace(MonteCarloSpec(), sensor_noise=noise,
                                       path=path)
            result = montecarlo(samples=args.samples, seed=args.seed,
                                workers=workers, spec=spec)
            walls[noise, path, workers].append(result["wall_time_s"])
            errors[noise, path, workers] = result["errors"]
    print(f"{args.samples} samples, seed {args.seed}, median of "
          f"{args.repeats} interleaved repeats")
    print(f"| {'sensor noise':12s} | {'path':8s} | {'workers':>7s} | "
          f"{'wall [s]':>8s} | {'samples/s':>9s} | "
          f"{'max diff vs separate [mm]':>25s} |")
    print(f"|{'-' * 14}|{'-' * 10}|{'-' * 9}|{'-' * 10}|{'-' * 11}|"
          f"{'-' * 27}|")
    for case in cases:
        noise, path, workers = case
        wall = statistics.median(walls[case])
        diff = 1e3 * np.max(np.abs(errors[case]
                                   - errors[noise, "separate", 1]))
        print(f"| {'yes' if noise else 'no':12s} | {path:8s} | "
              f"{workers:7d} | {wall:8.2f} | {args.samples / wall:9.2f} | "
              f"{diff:25.2e} |")


if __name__ == "__main__":
    main()
