"""Verified run 5: the Eq. 14 feedforward torque of the 1 m plan alone,
no feedback.  The upright is unstable, so the robot falls, as the paper
found on the real robot; the run stops at the 30 deg fall limit."""

import argparse

from ballbot_drake.views import plot_body_tracking, save_figure
from ballbot_drake.simulation import run_open_loop

from _common import out_dir, report


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="out/open_loop")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = out_dir(args.out)
    metrics, result, _ = run_open_loop()
    report("open-loop Eq. 14 torque", metrics, as_json=args.json)
    save_figure(plot_body_tracking(result), out / "open_loop_lean.png")


if __name__ == "__main__":
    main()
