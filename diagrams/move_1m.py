"""Verified run 2: the 1 m move of the paper's Sec. VII-A in one plane,
Coulomb friction on: with the tracking loop (paper Fig. 5), with the
balancing loop alone (feedforward tracking: the paper's "may not reach the
desired configuration"), with the Eq. 14 feedforward torque, and with the
LQR alternative.  Writes Fig. 6-10 for the tracking run."""

import argparse

from ballbot_drake.views import (
    plot_static_plan, save_figure, write_closed_loop_figures)
from ballbot_drake.simulation import run_move_1m

from _common import default_out, out_dir, report, wrote


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(default_out(__file__)),
                        help="output folder (default: %(default)s)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = out_dir(args.out)
    metrics, result, plan = run_move_1m()
    report("1 m, PID balancing + tracking", metrics, as_json=args.json)
    wrote(write_closed_loop_figures(result, plan.plane, out),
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
