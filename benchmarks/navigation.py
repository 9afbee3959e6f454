"""The navigation planner against a baseline commit's, side by side in one
process.

    python benchmarks/navigation.py --baseline f694aa9

The baseline's planning/corridor.py, route.py and maps.py (f694aa9: the
planner of 97c20a3 on the modules it now imports) are read with
`git show` into temporary modules (on this checkout's other modules), so
both planners run in the same interpreter, one after the other on each
case (a slower minute of the machine hits both).  Cases: the bundled maps
with docs/navigation.md's start and goal, the corridor arc, and generated
maps -- a 50 m x 2 m room (a 1 m move), a 1000-vertex circle, and a 5 x 5
grid of pillars (60 overlapping corridor pieces), and with --random N
that many random start/goal pairs on the pillar grid.  Each case's plan of
this checkout then runs in closed loop (navigate's run).  Prints a
Markdown table: planning time (s) then and now (with --repeat N the
fastest of N plans), each with its CPU time
(what an idle machine's wall time would be near), the ratio of the
wall times, move time
(s) then and now, the planned and the executed minimum wall clearance (m;
for the arc the distance from the circle), the goal error (mm).  A
planner that fails or takes longer than its budget is shown as
such (each planner has --budget s per case); --baseline none runs this
checkout's planner only.
"""

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ballbot_drake.planning import corridor, route
from ballbot_drake.planning.maps import load_map, make_map
from ballbot_drake.simulation import run_arc_corridor, run_navigation

ROOT = Path(__file__).resolve().parent.parent


def baseline_planners(revision, directory):
    """(corridor, route) modules of ``revision``'s planner (with its maps
    module's geometry functions: the maps themselves are this checkout's;
    and its convex stage, flat.py, where it has one; the solve itself,
    toolkit.py, is this checkout's)."""
    modules = {}
    names = ["maps", "corridor", "route"]
    if subprocess.run(["git", "cat-file", "-e",
                       f"{revision}:ballbot_drake/planning/flat.py"],
                      cwd=ROOT, stderr=subprocess.DEVNULL).returncode == 0:
        names.insert(1, "flat")
    for name in names:
        text = subprocess.run(
            ["git", "show", f"{revision}:ballbot_drake/planning/{name}.py"],
            cwd=ROOT, check=True, capture_output=True, text=True).stdout
        for module in names:
            text = text.replace(
                f"from ballbot_drake.planning.{module} import",
                f"from baseline_{module} import")
        path = Path(directory) / f"baseline_{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(f"baseline_{name}",
                                                      path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        modules[name] = module
    return modules["corridor"], modules["route"]


def pillars(columns=5, rows=5):
    """A grid of 1 m pillars at a 2 m pitch: the corridor pieces between
    them, each from one crossing to the next (overlapping there)."""
    def box(x0, y0, x1, y1):
        return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    return ([box(2 * i, 2 * j, 2 * i + 3, 2 * j + 1)
             for j in range(rows + 1) for i in range(columns)]
            + [box(2 * i, 2 * j, 2 * i + 1, 2 * j + 3)
               for i in range(columns + 1) for j in range(rows)])


def circle(vertices=1000, radius=2.0):
    angles = np.linspace(0.0, 2 * np.pi, vertices, endpoint=False)
    return [np.stack([2 + radius * np.cos(angles),
                      2 + radius * np.sin(angles)], axis=1).tolist()]


CASES = {
    "hallway": (lambda: load_map("hallway"), (0.0, 0.0), (3.0, 2.0)),
    "room_with_box": (lambda: load_map("room_with_box"), (0.5, 2.0),
                      (3.5, 1.6)),
    "two_routes": (lambda: load_map("two_routes"), (0.5, 1.6), (4.5, 1.6)),
    "arc": None,
    "room 50 m": (lambda: make_map([[[0, 0], [50, 0], [50, 2], [0, 2]]],
                                   0.25, "room 50 m"), (1.0, 1.0),
                  (2.0, 1.0)),
    "circle 1000": (lambda: make_map(circle(), 0.25, "circle 1000"),
                    (1.0, 2.0), (3.0, 2.0)),
    "pillars 5 x 5": (lambda: make_map(pillars(), 0.25, "pillars"),
                      (0.5, 0.5), (10.5, 10.5)),
}


def random_pillar_cases(count, seed):
    """``count`` start/goal pairs on the 5 x 5 pillar grid, uniform over
    its bounding box (to the centimetre) where both lie in a shrunken
    corridor piece and at least 1 m apart, as CASES entries."""
    free_map = make_map(pillars(), 0.25, "pillars")
    corners = np.vstack([np.asarray(p) for p in free_map.polygons])
    rng = np.random.default_rng(seed)
    cases = {}
    while len(cases) < count:
        a, b = np.round(rng.uniform(corners.min(0), corners.max(0),
                                    (2, 2)), 2)
        if (np.linalg.norm(a - b) >= 1.0 and free_map.region_containing(a)
                and free_map.region_containing(b)):
            cases[f"pillars ({a[0]:g}, {a[1]:g}) -> ({b[0]:g}, {b[1]:g})"] \
                = (CASES["pillars 5 x 5"][0], tuple(a), tuple(b))
    return cases


def plan_case(name, corridor_module, route_module, budget, repeat=1):
    """(planning time s, plan, its CPU time s) of one case, the fastest of
    ``repeat`` plans, or (the error, None, None)."""
    fastest = None
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        try:
            if name == "arc":
                plan = corridor_module.plan_arc_corridor()
            else:
                make, a, b = CASES[name]
                plan = route_module.plan_navigation(make(), a, b,
                                                    max_solve_time_s=budget)
        except Exception as e:  # noqa: BLE001 (a baseline's failure is data)
            return (f"{type(e).__name__}: {str(e).splitlines()[0][:60]}",
                    None, None)
        timing = (time.perf_counter() - start, plan,
                  time.process_time() - cpu)
        if fastest is None or timing[0] < fastest[0]:
            fastest = timing
    return fastest


def row(name, then, now):
    (then_time, then_plan, then_cpu), (now_time, now_plan, now_cpu) = \
        then, now
    if name == "arc":
        metrics, _ = run_arc_corridor(now_plan)
        planned = metrics["planned_max_circle_deviation_m"]
        executed = metrics["executed_max_circle_deviation_m"]
        error = metrics["final_error_m"]
    else:
        metrics, _ = run_navigation(now_plan)
        planned = now_plan.min_wall_clearance_m
        executed = metrics["min_wall_clearance_m"]
        error = metrics["goal_error_m"]
    ok = then_plan is not None
    return (f"| {name} | {then_time:.2f} | {then_cpu:.2f} | " if ok else
            f"| {name} | {then_time} | - | ") + (
        f"{now_time:.2f} | {now_cpu:.2f} | {now_time / then_time:.3f} | "
        f"{then_plan.tf:.2f} " if ok else
        f"{now_time:.2f} | {now_cpu:.2f} | - | - ") + (
        f"| {now_plan.tf:.2f} | {planned:.4f} | {executed:.4f} | "
        f"{1e3 * error:.1f} |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="f694aa9",
                        help="the commit planning 'then' (default "
                        "%(default)s; 'none': this planner only)")
    parser.add_argument("--cases", nargs="+", default=list(CASES),
                        choices=list(CASES), metavar="CASE",
                        help=f"cases to run (default all: {list(CASES)})")
    parser.add_argument("--budget", type=float, default=120.0,
                        help="each planner's planning budget per case, s "
                        "(default %(default)g)")
    parser.add_argument("--random", type=int, default=0, metavar="N",
                        help="also N random start/goal pairs on the 5 x 5 "
                        "pillar grid (in its corridors, at least 1 m apart; "
                        "default %(default)d)")
    parser.add_argument("--seed", type=int, default=0,
                        help="the random pairs' seed (default %(default)d)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="plans per case and planner, the fastest "
                        "reported (default %(default)d)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    if args.random < 0:
        parser.error(f"--random must be >= 0, got {args.random}")
    extra = random_pillar_cases(args.random, args.seed)
    CASES.update(extra)
    print("| case | planning then (s) | then, CPU (s) | planning now (s) | "
          "now, CPU (s) | now / then | move then (s) | move now (s) | "
          "planned clearance (m) | executed clearance (m) | goal error "
          "(mm) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as directory:
        old = (None if args.baseline == "none"
               else baseline_planners(args.baseline, directory))
        for name in args.cases + list(extra):
            then = (("not run", None, None) if old is None
                    else plan_case(name, *old, args.budget, args.repeat))
            now = plan_case(name, corridor, route, args.budget, args.repeat)
            if now[1] is None:
                print(f"| {name} | ... | failed: {now[0]} |", flush=True)
                continue
            print(row(name, then, now), flush=True)


if __name__ == "__main__":
    main()
