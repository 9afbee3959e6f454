"""Verified run 3: the (0, 0) -> (1, 1) m move of the 3D robot (paper
Fig. 7-10), both planes with one tf, Coulomb friction on.  Writes Fig.
6-10 and, with --html, the Meshcat animation."""

import argparse

from ballbot_drake.views import (
    plot_static_plan, save_figure, write_closed_loop_figures)
from ballbot_drake.simulation import run_move_3d

from _common import default_out, out_dir, report, wrote


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--x", type=float, default=1.0)
    parser.add_argument("--y", type=float, default=1.0)
    parser.add_argument("--controller", choices=("pid", "lqr"),
                        default="pid")
    parser.add_argument("--out", default=str(default_out(__file__)),
                        help="output folder (default: %(default)s)")
    parser.add_argument("--html")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = out_dir(args.out)
    metrics, result, plan = run_move_3d(target=(args.x, args.y),
                                        controller=args.controller)
    report(f"(0, 0) -> ({args.x:g}, {args.y:g}) m, {args.controller}",
           metrics, as_json=args.json)
    wrote(write_closed_loop_figures(result, plan, out),
          save_figure(plot_static_plan(plan.x), out / "fig6_plan.png"))
    if args.html:
        from ballbot_drake.views import write_html_animation
        wrote(write_html_animation(result, args.html, plan=plan))


if __name__ == "__main__":
    main()
