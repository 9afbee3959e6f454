"""What numpy's BLAS threads cost the planners: the free-form 1.41 m move
(the diagonal of the (1, 1) m 3D move) and the free-form 3D (1, 1) m move,
each planned in a fresh subprocess with OpenBLAS on one thread (what
importing ballbot_drake sets) and on OPENBLAS_NUM_THREADS threads (what
numpy starts with on this machine: its core count), alternated; wall
time, median of the repeats, and the ratio.

    python benchmarks/blas_threads.py [--repeats N] [--busy K]

--busy K runs K CPU-bound processes beside the measurement (a loaded
machine).
"""

import argparse
import os
import statistics
import subprocess
import sys

CASES = {
    "free-form 1.41 m": "plan_freeform_move(P, 0.0, 2 ** 0.5 / P.r)",
    "free-form 3D (1, 1) m": "plan_freeform_move_3d(P, (0, 0), (1, 1))",
}

CODE = """
import time
from ballbot_drake import BallbotParameters
from ballbot_drake.planning import plan_freeform_move, plan_freeform_move_3d
P = BallbotParameters()
start = time.perf_counter()
{call}
print(time.perf_counter() - start)
"""


def timed(call, threads):
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = str(threads)
    out = subprocess.run([sys.executable, "-c", CODE.format(call=call)],
                         env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--busy", type=int, default=0)
    args = parser.parse_args()
    cores = os.cpu_count()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(args.busy)]
    try:
        times = {(case, n): [] for case in CASES for n in (None, cores)}
        for _ in range(args.repeats):
            for case, call in CASES.items():
                for n in (None, cores):
                    times[case, n].append(timed(call, n))
    finally:
        for process in busy:
            process.kill()
    print(f"median of {args.repeats} alternated runs, {args.busy} busy "
          f"processes, {cores} cores")
    print(f"| plan | BLAS on 1 thread [s] | on {cores} threads [s] | "
          f"{cores} threads / 1 |\n|---|---|---|---|")
    for case in CASES:
        one = statistics.median(times[case, None])
        many = statistics.median(times[case, cores])
        print(f"| {case} | {one:.2f} | {many:.2f} | {many / one:.2f} |")


if __name__ == "__main__":
    main()
