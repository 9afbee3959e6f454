"""Verified run 5, open loop: runs the Eq. 14 feedforward torque of the
1 m plan alone, no feedback; prints the run's summary and writes
<--out>/open_loop_lean.png (out/open_loop/).

The upright is unstable, so the robot falls, as the paper found on the
real robot; the run stops at the 30 deg fall limit.  The numbers:
docs/control.md, verified runs."""

from ballbot_drake.views import plot_body_tracking, save_figure
from ballbot_drake.simulation import run_open_loop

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
    metrics, result, _ = run_open_loop()
    report("open-loop Eq. 14 torque", metrics, as_json=args.json)
    fell = metrics["fell_at_s"]
    wrote(save_figure(plot_body_tracking(
        result, title="Open loop: the Eq. 14 torque alone, no feedback"
        + (f" (fell at t = {fell:.2f} s)" if metrics["fell"] else "")),
        out / "open_loop_lean.png"))


if __name__ == "__main__":
    main()
