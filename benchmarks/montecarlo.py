"""Monte Carlo benchmark: samples per second of the 3D (0, 0) -> (1, 1) m
closed loop (31 s simulated each, sampled plant parameters, initial lean
and sensor noise; ballbot_drake.analysis.MonteCarloSpec) on 1 and 2
local worker processes, in one process.

    python benchmarks/montecarlo.py [--samples N]
"""

import argparse

from ballbot_drake.analysis import montecarlo


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = []
    for workers in (1, 2):
        result = montecarlo(samples=args.samples, seed=args.seed,
                            workers=workers)
        rows.append((workers, result["wall_time_s"],
                     args.samples / result["wall_time_s"],
                     result["success_rate"]))
    print(f"{'workers':>7s} {'wall [s]':>9s} {'samples/s':>10s} "
          f"{'success':>8s}")
    for workers, wall, rate, success in rows:
        print(f"{workers:7d} {wall:9.2f} {rate:10.3f} {100 * success:7.1f}%")
    print(f"speed-up 2 workers / 1 worker: {rows[1][2] / rows[0][2]:.2f}x")


if __name__ == "__main__":
    main()
