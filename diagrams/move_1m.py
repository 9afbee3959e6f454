"""Verified run 2, the paper's 1 m move (Sec. VII-A) in one plane: runs
it in closed loop four ways; prints each run's summary and writes the
tracking run's Fig. 6-10 into --out (out/move_1m/).

Coulomb friction on.  The four runs: with the tracking loop (paper
Fig. 5), with the balancing loop alone (feedforward tracking: the
paper's "may not reach the desired configuration"), with the Eq. 14
feedforward torque, and with the LQR alternative.

Figures: fig6_plan.png, fig7_compensation.png, fig8_body_tracking.png,
fig9_ball_tracking.png, fig10_floor_path.png.  The numbers:
docs/control.md, verified runs."""

from ballbot_drake.views import (
    plot_static_plan, save_figure, write_closed_loop_figures)
from ballbot_drake.simulation import run_move_1m

from _common import (
    add_json_flag, add_out_option, make_parser, out_dir, report, wrote)


def build_parser():
    parser = make_parser(__doc__)
    add_out_option(parser, __file__)
    add_json_flag(parser)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    metrics, result, plan = run_move_1m()
    report("1 m, PID balancing + tracking", metrics, as_json=args.json)
    wrote(write_closed_loop_figures(result, out),
          save_figure(plot_static_plan(plan), out / "fig6_plan.png"))
    for name, kwargs in (
            ("1 m, balancing loop only (feedforward tracking)",
             dict(tracking=False)),
            ("1 m, PID + Eq. 14 feedforward torque", dict(feedforward=True)),
            ("1 m, LQR", dict(controller="lqr"))):
        metrics, result, _ = run_move_1m(**kwargs)
        report(name, metrics, as_json=args.json)


if __name__ == "__main__":
    main()
