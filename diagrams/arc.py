"""Verified run 4, the paper's circular arc: runs the (0, 0) -> (1, 1) m
arc of Fig. 11-12 in closed loop; prints its summary (deviation from the
planned floor path, final error) and writes the figures into --out
(out/arc/).

The arc passes through a non-static middle configuration; the paper
planned it but never ran it.  Coulomb friction on.

Figures: fig7_compensation.png, fig8_body_tracking.png,
fig9_ball_tracking.png, fig10_floor_path.png (paper Fig. 7-10 for the
arc) and fig11_12_plan.png (the plan, paper Fig. 11-12); with --html, the
Meshcat replay.  The run's numbers: docs/control.md, verified runs."""

import numpy as np

from ballbot_drake.planning import circular_arc_waypoints
from ballbot_drake.views import (
    plot_waypoint_plan, save_figure, write_closed_loop_figures)
from ballbot_drake.simulation import run_arc

from _common import (
    add_html_option, add_json_flag, add_out_option, make_parser, number,
    out_dir, report, wrote)


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--speed", type=number(above=0.0), default=0.1,
                        metavar="M_S",
                        help="speed through the middle point, m/s "
                        "(default: %(default)g)")
    parser.add_argument("--max-lean-deg", type=number(above=0.0),
                        default=1.0, metavar="DEG",
                        help="lean limit of the plan, deg "
                        "(default: %(default)g)")
    add_out_option(parser, __file__)
    add_html_option(parser)
    add_json_flag(parser)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    metrics, result, plan = run_arc(speed=args.speed,
                                    max_lean=np.radians(args.max_lean_deg))
    report("circular arc (0, 0) -> (1, 1) m", metrics, as_json=args.json)
    wrote(write_closed_loop_figures(result, out),
          save_figure(plot_waypoint_plan(plan, circular_arc_waypoints(
              speed=args.speed)), out / "fig11_12_plan.png"))
    if args.html:
        from ballbot_drake.views import write_html_animation
        wrote(write_html_animation(result, args.html, plan=plan))


if __name__ == "__main__":
    main()
