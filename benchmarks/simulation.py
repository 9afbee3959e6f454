"""Simulation benchmark: the 3D (0, 0) -> (1, 1) m sech move (PID
cascade, Coulomb friction (the smoothed sgn), Table I) in Drake's
Simulator, in one process, for three designs of the same closed loop:

- "separate": build_closed_loop with bake_parameters=False and
  log_signals=True (the model coefficients in the context, every signal
  logged at every step: the configuration of the builder before the
  lean diagram),
- "lean": build_closed_loop's defaults (coefficients baked, only the
  state logged, the other signals replayed),
- "fused": build_fused_closed_loop (the planes' generated loops ONE
  SymbolicVectorSystem, each plane fed by ONE stacked-plan
  TrajectorySource, its output logged by ONE VectorLogSink; simulate
  advances it in 2 s
  chunks with no per-step Python monitor and no replay),

each at three settings (radau3, max step 0.1 s): accuracy 1e-5 (a
tight setting), 1e-3 (DEFAULT_SETTINGS), 1e-2 (FAST_SETTINGS).  Prints
integrator steps, the real-time factor (simulated / wall time of the
whole simulate() call, the median of interleaved repeats), the largest
floor-path error during the planned move against a reference (the fused
path, equal to the separate diagram to rounding (tests/test_fused.py), at
radau3 1e-9, max step 0.01 s; its path between steps a cubic Hermite
interpolation of the logged position and velocity), and the
speed ratio against "separate" at 1e-5.

    python benchmarks/simulation.py [--repeats N]
"""

import argparse
import os
import statistics
import time

# One core per process for every row alike: numpy's OpenBLAS threads spin
# after the planner's calls and steal the core the integrators run on.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.interpolate import CubicHermiteSpline  # noqa: E402

from ballbot_drake import BallbotParameters  # noqa: E402
from ballbot_drake.planning import plan_static_move_3d  # noqa: E402
from ballbot_drake.simulation import (  # noqa: E402
    DEFAULT_SETTINGS, FAST_SETTINGS, build_closed_loop,
    build_fused_closed_loop, simulate)

SETTINGS = {
    "radau3 1e-5 (tight)": dict(DEFAULT_SETTINGS, accuracy=1e-5),
    "radau3 1e-3 (default)": DEFAULT_SETTINGS,
    "radau3 1e-2 (fast)": FAST_SETTINGS,
}
REFERENCE = dict(integrator="radau3", accuracy=1e-9, max_step=0.01)


def designs(plan):
    """{name: ClosedLoop} of the three designs."""
    return {
        "separate": build_closed_loop(plan, bake_parameters=False,
                                      log_signals=True),
        "lean": build_closed_loop(plan),
        "fused": build_fused_closed_loop(plan),
    }


def reference_path(result):
    """{plane: CubicHermiteSpline of the floor position} of a run."""
    splines = {}
    for plane in result.states:
        t = result.times[plane]
        keep = np.concatenate([[True], np.diff(t) > 0])
        position, velocity = result.floor_position(plane)
        splines[plane] = CubicHermiteSpline(t[keep], position[keep],
                                            velocity[keep])
    return splines


def path_error(result, reference, tf):
    """The largest floor-path distance (m) to the reference at the run's
    samples during the move (t <= tf)."""
    squared = 0.0
    for plane, spline in reference.items():
        t = result.times[plane]
        during = t <= tf
        position = result.floor_position(plane)[0][during]
        squared = squared + (position - spline(t[during])) ** 2
    return float(np.sqrt(np.max(squared)))


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    loops = designs(plan)
    start = time.perf_counter()
    reference = reference_path(simulate(loops["fused"], **REFERENCE))
    reference_wall = time.perf_counter() - start
    rows = [(design, setting) for setting in SETTINGS for design in loops]
    walls = {row: [] for row in rows}
    results = {}
    for _ in range(args.repeats):  # interleaved
        for design, setting in rows:
            begin = time.perf_counter()
            results[design, setting] = simulate(loops[design],
                                                **SETTINGS[setting])
            walls[design, setting].append(time.perf_counter() - begin)
    print_table(rows, walls, results, reference, plan.tf, args.repeats)
    print(f"reference: fused path, {REFERENCE}, "
          f"{reference_wall:.1f} s wall")


def print_table(rows, walls, results, reference, tf, repeats):
    """The table: one row per (design, setting)."""
    speed = {row: results[row].metrics["sim_time_s"]
             / statistics.median(walls[row]) for row in rows}
    base = speed[rows[0]]
    print(f"3D (1, 1) m sech move, Coulomb friction, "
          f"{results[rows[0]].metrics['sim_time_s']:.1f} s simulated; "
          f"median of {repeats} interleaved repeats")
    print(f"| {'design':8s} | {'setting':28s} | {'steps':>5s} | "
          f"{'x real time':>11s} | {'move error [mm]':>15s} | "
          f"{'vs separate 1e-5':>16s} |")
    print(f"|{'-' * 10}|{'-' * 30}|{'-' * 7}|{'-' * 13}|{'-' * 17}|"
          f"{'-' * 18}|")
    for row in rows:
        m = results[row].metrics
        error = 1e3 * path_error(results[row], reference, tf)
        print(f"| {row[0]:8s} | {row[1]:28s} | "
              f"{m['integrator_steps']:5d} | {speed[row]:11.0f} | "
              f"{error:15.4f} | {speed[row] / base:15.2f}x |")


if __name__ == "__main__":
    main()
