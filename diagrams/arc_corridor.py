"""The paper's arc against the corridor arc: runs the circular arc
(0, 0) -> (1, 1) m about (1, 0) twice in closed loop; prints both runs'
distance from the circle as one JSON line and writes one figure,
<--out>/arc_corridor.png (out/arc_corridor/).

The two plans: the paper's three-configuration plan (Fig. 11-12) and the
path-following corridor plan (the ball centre within --half-width of the
circle at every time, through the paper's middle point), each run with
Coulomb friction.  docs/navigation.md shows the figure (its copy
docs/navigation_arc.png) and the numbers."""

import json

import numpy as np

from ballbot_drake import progress
from ballbot_drake.planning import CorridorLimits, plan_arc_corridor
from ballbot_drake.simulation import executed_path, run_arc, run_arc_corridor
from ballbot_drake.views import plot_arc_comparison, save_figure

from _common import add_out_option, make_parser, number, out_dir


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--max-lean-deg", type=number(above=0.0),
                        default=1.0, metavar="DEG",
                        help="lean limit of both plans, deg "
                        "(default: %(default)g)")
    parser.add_argument("--half-width", type=number(above=0.0),
                        default=0.01, metavar="M",
                        help="corridor half width about the circle, m "
                        "(default: %(default)g)")
    add_out_option(parser, __file__)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    lean = np.radians(args.max_lean_deg)
    _, paper_result, paper_plan = run_arc(max_lean=lean)
    paper_path = executed_path(paper_result)
    t = np.linspace(paper_plan.t0, paper_plan.tf, 20001)
    planned = paper_plan.floor_path(t).T
    paper = {
        "move_time_s": paper_plan.tf - paper_plan.t0,
        "planned_max_circle_deviation_m": float(np.max(np.abs(
            np.linalg.norm(planned - [1.0, 0.0], axis=1) - 1.0))),
        "executed_max_circle_deviation_m": float(np.max(np.abs(
            np.linalg.norm(paper_path - [1.0, 0.0], axis=1) - 1.0)))}
    with progress.status("planning the corridor arc and running it"):
        plan = plan_arc_corridor(half_width=args.half_width,
                                 limits=CorridorLimits(max_lean=lean))
        metrics, result = run_arc_corridor(plan)
    keys = ("move_time_s", "planned_max_circle_deviation_m",
            "executed_max_circle_deviation_m", "final_error_m",
            "planning_time_s")
    print(json.dumps({"paper_arc": paper,
                      "corridor_arc": {k: metrics[k] for k in keys}}))
    save_figure(plot_arc_comparison(paper_plan, paper_path, plan,
                                    executed_path(result),
                                    half_width=args.half_width),
                out / "arc_corridor.png")


if __name__ == "__main__":
    main()
