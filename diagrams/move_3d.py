"""Verified run 3, the 3D robot's (0, 0) -> (1, 1) m move (paper Fig.
7-10): runs it in closed loop, both planes with one tf; prints its
summary and writes Fig. 6-10 into --out (out/move_3d/).

Coulomb friction on; --x, --y move the goal, --controller picks the PID
cascade or the LQR alternative.

Figures: fig6_plan.png (x plane), fig7_compensation.png,
fig8_body_tracking.png, fig9_ball_tracking.png, fig10_floor_path.png
(README.md shows docs/fig10_floor_path.png, the same run's figure made
by `ballbot-drake simulate --x 1 --y 1 --plots out`); with --html, the
Meshcat replay.  The numbers: docs/control.md, verified runs."""

from ballbot_drake.views import (
    plot_static_plan, save_figure, write_closed_loop_figures)
from ballbot_drake.simulation import run_move_3d

from _common import (
    add_html_option, add_json_flag, add_out_option, make_parser, number,
    out_dir, report, wrote)


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--x", type=number(), default=1.0, metavar="M",
                        help="goal x, m (default: %(default)g)")
    parser.add_argument("--y", type=number(), default=1.0, metavar="M",
                        help="goal y, m (default: %(default)g)")
    parser.add_argument("--controller", choices=("pid", "lqr"),
                        default="pid",
                        help="the paper's PID cascade or the LQR "
                        "alternative (default: %(default)s)")
    add_out_option(parser, __file__)
    add_html_option(parser)
    add_json_flag(parser)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    metrics, result, plan = run_move_3d(target=(args.x, args.y),
                                        controller=args.controller)
    report(f"(0, 0) -> ({args.x:g}, {args.y:g}) m, {args.controller}",
           metrics, as_json=args.json)
    wrote(write_closed_loop_figures(result, out),
          save_figure(plot_static_plan(plan.x), out / "fig6_plan.png"))
    if args.html:
        from ballbot_drake.views import write_html_animation
        wrote(write_html_animation(result, args.html, plan=plan))


if __name__ == "__main__":
    main()
