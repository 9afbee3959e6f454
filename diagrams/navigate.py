"""Navigation among walls: plans and runs one move on each of the three
bundled maps (the GCS route, the minimum-time corridor plan, its
closed-loop run); prints a Markdown table, one row per map, and writes
each map's figure into --out (out/navigate/).

Coulomb friction on.  The row: move time, planned and executed minimum
wall clearance, goal error, planning time.  Figures: hallway.png,
room_with_box.png, two_routes.png (docs/navigation.md, "Measured on the
bundled maps"; copies docs/navigation_hallway.png,
docs/navigation_room_with_box.png, docs/navigation_two_routes.png)."""

import json

import numpy as np

from ballbot_drake import progress
from ballbot_drake.planning import CorridorLimits, load_map, plan_navigation
from ballbot_drake.simulation import executed_path, run_navigation
from ballbot_drake.views import plot_navigation, save_figure

from _common import add_out_option, make_parser, number, out_dir

MOVES = (("hallway", (0.0, 0.0), (3.0, 2.0)),
         ("room_with_box", (0.5, 2.0), (3.5, 1.6)),
         ("two_routes", (0.5, 1.6), (4.5, 1.6)))


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--max-lean-deg", type=number(above=0.0),
                        default=1.0, metavar="DEG",
                        help="lean limit of every plan, deg "
                        "(default: %(default)g)")
    add_out_option(parser, __file__)
    parser.add_argument("--json", action="store_true",
                        help="also print each run's metrics as one JSON "
                        "line before its row")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    limits = CorridorLimits(max_lean=np.radians(args.max_lean_deg))
    print("| map | start -> goal (m) | route regions | move time (s) | "
          "planned min clearance (m) | executed min clearance (m) | goal "
          "error (mm) | planning time (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, start, goal in MOVES:
        with progress.status(f"{name}: planning and simulating"):
            plan = plan_navigation(load_map(name), start, goal,
                                   limits=limits)
            metrics, result = run_navigation(plan)
        save_figure(plot_navigation(plan, executed_path(result), metrics),
                    out / f"{name}.png")
        if args.json:
            print(json.dumps({k: v for k, v in metrics.items()
                              if not isinstance(v, dict)}))
        print(f"| {name} | {start} -> {goal} | {metrics['route_regions']} "
              f"| {metrics['move_time_s']:.2f} | "
              f"{metrics['planned_min_wall_clearance_m']:.4f} | "
              f"{metrics['min_wall_clearance_m']:.4f} | "
              f"{1e3 * metrics['goal_error_m']:.1f} | "
              f"{metrics['planning_time_s']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
