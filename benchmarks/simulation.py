"""Simulation speed and accuracy of the two paths of one closed loop.

- "separate": build_closed_loop, the separate systems (the plant
  LeafSystem in Python, Drake's PID systems, the model coefficients in
  the context, every signal logged in C++);
- "generated": generate() of that loop (its "loop" subsystem one
  SymbolicVectorSystem, the coefficients its parameter): the default of
  simulate and of the command line.

Each at Drake's Radau3 with accuracy 1e-5 (a tight setting), 1e-3
(DEFAULT_SIMULATOR_CONFIG), 1e-2 (FAST_SIMULATOR_CONFIG).  Prints the
real-time factor of the 3D (1, 1) m move (median of --repeats
interleaved runs), the integrator steps, and the largest floor-path
error during the planned move against a reference (the generated path
at Radau3 1e-9, max step 0.01 s), and the speed ratio against
"separate" at 1e-5.

    python benchmarks/simulation.py [--repeats N] [--also SETTING ...]

--also adds settings, each scheme:accuracy:max_step (Drake's scheme
names, e.g. implicit_euler:1e-2:0.1).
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
from pydrake.systems.analysis import SimulatorConfig  # noqa: E402

from ballbot_drake.simulation import (  # noqa: E402
    DEFAULT_SIMULATOR_CONFIG, FAST_SIMULATOR_CONFIG, build_closed_loop,
    generate, simulate)

SETTINGS = {
    "radau3 1e-5 (tight)": SimulatorConfig(
        integration_scheme="radau3", accuracy=1e-5, max_step_size=0.1),
    "radau3 1e-3 (default)": DEFAULT_SIMULATOR_CONFIG,
    "radau3 1e-2 (fast)": FAST_SIMULATOR_CONFIG,
}
REFERENCE = SimulatorConfig(integration_scheme="radau3", accuracy=1e-9,
                            max_step_size=0.01)


def paths(plan):
    """{name: ClosedLoop} of the two paths."""
    separate = build_closed_loop(plan)
    return {"separate": separate, "generated": generate(separate)}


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
    parser.add_argument("--also", nargs="*", default=[],
                        help="more settings, scheme:accuracy:max_step")
    args = parser.parse_args()
    for setting in args.also:
        try:
            scheme, accuracy, step = setting.split(":")
            SETTINGS[setting] = SimulatorConfig(
                integration_scheme=scheme, accuracy=float(accuracy),
                max_step_size=float(step))
        except ValueError:
            parser.error(f"--also {setting!r}: expected "
                         f"scheme:accuracy:max_step, e.g. "
                         f"runge_kutta3:1e-3:0.1")
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    loops = paths(plan)
    start = time.perf_counter()
    reference = reference_path(simulate(loops["generated"],
                                        simulator_config=REFERENCE))
    reference_wall = time.perf_counter() - start
    rows = [(design, setting) for setting in SETTINGS for design in loops]
    walls = {row: [] for row in rows}
    results = {}
    for _ in range(args.repeats):  # interleaved
        for design, setting in rows:
            begin = time.perf_counter()
            results[design, setting] = simulate(
                loops[design], simulator_config=SETTINGS[setting])
            walls[design, setting].append(time.perf_counter() - begin)
    print_table(rows, walls, results, reference, plan.tf, args.repeats)
    print(f"reference: generated path, {REFERENCE}, "
          f"{reference_wall:.1f} s wall")


def print_table(rows, walls, results, reference, tf, repeats):
    """The table: one row per (design, setting)."""
    speed = {row: results[row].metrics["sim_time_s"]
             / statistics.median(walls[row]) for row in rows}
    base = speed[rows[0]]
    print(f"3D (1, 1) m sech move, Coulomb friction, "
          f"{results[rows[0]].metrics['sim_time_s']:.1f} s simulated; "
          f"median of {repeats} interleaved repeats")
    print(f"| {'path':9s} | {'setting':28s} | {'steps':>5s} | "
          f"{'x real time':>11s} | {'move error [mm]':>15s} | "
          f"{'vs separate 1e-5':>16s} |")
    print(f"|{'-' * 11}|{'-' * 30}|{'-' * 7}|{'-' * 13}|{'-' * 17}|"
          f"{'-' * 18}|")
    for row in rows:
        m = results[row].metrics
        error = 1e3 * path_error(results[row], reference, tf)
        print(f"| {row[0]:9s} | {row[1]:28s} | "
              f"{m['integrator_steps']:5d} | {speed[row]:11.0f} | "
              f"{error:15.4f} | {speed[row] / base:15.2f}x |")


if __name__ == "__main__":
    main()
