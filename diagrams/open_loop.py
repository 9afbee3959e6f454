"""Verified run 5: the Eq. 14 feedforward torque of the 1 m plan alone,
no feedback.  The upright is unstable, so the robot falls, as the paper
found on the real robot; the run stops at the 30 deg fall limit."""

import argparse

from ballbot_drake.views import plot_body_tracking, save_figure
from ballbot_drake.simulation import run_open_loop

from _common import default_out, out_dir, report, wrote


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(default_out(__file__)),
                        help="output folder (default: %(default)s)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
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
