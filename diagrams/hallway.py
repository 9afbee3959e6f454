"""The hallway with a corner: plans (0, 0) -> (3, 0) -> (3, 2) m through
the bundled map "hallway" and runs it in closed loop; prints the run's
summary and one JSON line (move time, goal error, wall clearance) and
writes the floor-path figure into --out (out/hallway/).

The hallway is 1 m wide (clearance 0.25 m); Coulomb friction on.  By
default the corridor planner: the GCS route through the shrunken hallway
and the minimum-time plan whose ball centre stays inside it; reports the
planned and executed minimum wall clearance; figure floor_path.png.
With --primitives, the motion-primitive composition instead (the y leg
starts while the x leg brakes; it cuts the corner), with the same
clearance measured; figure floor_path_primitives.png.  With --html, the
Meshcat replay (walls drawn for the corridor plan).  The numbers of both:
docs/fast_motion.md ("The hallway") and docs/navigation.md."""

import functools
import json

import numpy as np

from ballbot_drake.planning import (
    PrimitiveLibrary, compose, composed_plane_trajectories,
    generate_library)
from ballbot_drake import progress
from ballbot_drake.parallel import ordered_map
from ballbot_drake.planning import CorridorLimits, load_map, plan_navigation
from ballbot_drake.simulation import (
    build_closed_loop, executed_path, run_navigation, simulate)
from ballbot_drake.views import (
    plot_floor_path, plot_navigation, save_figure,
    write_navigation_animation)

from _common import (
    add_html_option, add_out_option, make_parser, number, out_dir, report)


def run_primitives(args, free_map, out):
    """The primitive composition, its executed wall clearance reported."""
    if args.library:
        library = PrimitiveLibrary.load(args.library)
    else:
        with progress.bar(None, "primitives") as bar:
            library, seconds = generate_library(
                leans_deg=(0.5, args.lean_deg, 2.0), map=functools.partial(
                    ordered_map, workers=args.workers,
                    progress=progress.counted(bar)))
        print(f"generated {len(library.primitives)} primitives in "
              f"{seconds:.1f} s")
        if args.save_library:
            library.save(args.save_library)
    path = compose(library, [(3.0, 0.0), (3.0, 2.0)],
                   max_lean=np.radians(args.lean_deg), overlap=args.overlap)
    result = simulate(build_closed_loop(composed_plane_trajectories(path)))
    metrics = dict(result.metrics)
    metrics["path_tf_s"] = path.tf
    metrics["final_error_m"] = float(np.hypot(
        metrics["final_position_m"][0] - 3.0,
        metrics["final_position_m"][1] - 2.0))
    metrics["min_wall_clearance_m"] = float(np.min(
        free_map.wall_clearance(executed_path(result))))
    report(f"hallway primitives (0,0)->(3,0)->(3,2) m, overlap "
           f"{args.overlap:g}", metrics)
    print(json.dumps({key: metrics[key] for key in (
        "path_tf_s", "final_error_m", "min_wall_clearance_m")}))
    save_figure(plot_floor_path(result), out / "floor_path_primitives.png")
    return result


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--primitives", action="store_true",
                        help="compose motion primitives instead of the "
                        "corridor plan")
    parser.add_argument("--library", metavar="FILE",
                        help="with --primitives: a saved primitive library "
                        "(default: none, generate one)")
    parser.add_argument("--save-library", metavar="FILE",
                        help="with --primitives: write the generated "
                        "library here (default: not saved)")
    parser.add_argument("--workers", type=number(minimum=1, integer=True),
                        default=2, metavar="N",
                        help="processes generating the library "
                        "(default: %(default)s)")
    parser.add_argument("--overlap", type=number(minimum=0.0, maximum=1.0),
                        default=0.5, metavar="FRACTION",
                        help="with --primitives: the next leg starts when "
                        "the current one is (1 - overlap) done, in [0, 1]; "
                        "0 stops at the corner (default: %(default)g)")
    parser.add_argument("--lean-deg", type=number(above=0.0), default=1.0,
                        metavar="DEG",
                        help="lean limit of the plan, deg "
                        "(default: %(default)g)")
    add_out_option(parser, __file__)
    add_html_option(parser)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    free_map = load_map("hallway")
    if args.primitives:
        result = run_primitives(args, free_map, out)
        if args.html:
            from ballbot_drake.views import write_html_animation
            write_html_animation(result, args.html)
        return
    plan = plan_navigation(free_map, (0.0, 0.0), (3.0, 2.0),
                           limits=CorridorLimits(
                               max_lean=np.radians(args.lean_deg)))
    metrics, result = run_navigation(plan)
    report("hallway corridor (0,0) -> (3,2) m", metrics)
    print(json.dumps({key: metrics[key] for key in (
        "move_time_s", "goal_error_m", "planned_min_wall_clearance_m",
        "min_wall_clearance_m", "planning_time_s")}))
    save_figure(plot_navigation(plan, executed_path(result), metrics),
                out / "floor_path.png")
    if args.html:
        write_navigation_animation(result, args.html, plan)


if __name__ == "__main__":
    main()
