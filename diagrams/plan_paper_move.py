"""The paper's plans: plans the 1 m move (Sec. VII-A; the minimum-time
plan under 0.41 deg and the paper's tf = 19.54 s) and the circular arc
(Sec. VII-B) without simulating; prints the plans as indented JSON and
writes two PNGs into --out (out/plan_paper_move/).

Figures: fig6_plan.png (the tf = 19.54 s plan, paper Fig. 6) and
fig11_12_arc_plan.png (the arc, paper Fig. 11-12); docs/planning.md
describes them."""

import json
from pathlib import Path

import numpy as np

from ballbot_drake import BallbotParameters
from ballbot_drake.planning import (
    circular_arc_waypoints, plan_static_move, plan_waypoints)
from ballbot_drake.views import (
    plot_static_plan, plot_waypoint_plan, save_figure)

from _common import default_out, make_parser


def plan_paper_moves(*, parameters=None, max_lean_deg=0.41,
                     arc_max_lean_deg=1.0):
    """Returns (the 1 m min-time plan under the paper's 0.41 deg peak
    lean, the 1 m plan at the paper's tf = 19.54 s, the arc plan)."""
    p = parameters or BallbotParameters()
    min_time = plan_static_move(p, 0.0, 1.0 / p.r,
                                max_lean=np.radians(max_lean_deg))
    fixed = plan_static_move(p, 0.0, 1.0 / p.r, tf=19.54)
    arc = plan_waypoints(p, circular_arc_waypoints(),
                         max_lean=np.radians(arc_max_lean_deg))
    return min_time, fixed, arc


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--out", type=Path, metavar="DIR",
                        default=default_out(__file__),
                        help="output folder (default: %(default)s)")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    min_time, fixed, arc = plan_paper_moves()
    for path in (
            save_figure(plot_static_plan(fixed, "1 m move, tf = 19.54 s "
                                         "(paper Fig. 6)"),
                        args.out / "fig6_plan.png"),
            save_figure(plot_waypoint_plan(arc, circular_arc_waypoints()),
                        args.out / "fig11_12_arc_plan.png")):
        print(f"wrote {path}")
    print(json.dumps({"min_time_0.41deg": min_time.to_dict(),
                      "fixed_tf_19.54s": fixed.to_dict(),
                      "arc_segment_durations_s": [
                          s.tf - s.t0 for s in arc.segments],
                      "arc_solve_time_s": arc.info.solve_time}, indent=1))


if __name__ == "__main__":
    main()
