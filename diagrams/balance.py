"""Verified run 1: pure balancing (phi_d = 0) from a 2 deg lean and after
a push on the body, Coulomb friction on.  Reports settle time (|phi| last
above 0.1 deg) and peak lean, and writes the figures."""

import argparse

from ballbot_drake.views import plot_body_tracking, save_figure
from ballbot_drake.simulation import run_balance

from _common import out_dir, report


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--lean-deg", type=float, default=2.0)
    parser.add_argument("--push-newtons", type=float, default=100.0)
    parser.add_argument("--push-seconds", type=float, default=0.1)
    parser.add_argument("--out", default="out/balance")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = out_dir(args.out)
    metrics, result, _ = run_balance(initial_lean_deg=args.lean_deg)
    report(f"balancing from {args.lean_deg:g} deg", metrics,
           as_json=args.json)
    save_figure(plot_body_tracking(result), out / "lean_recovery.png")
    metrics, result, _ = run_balance(
        initial_lean_deg=0.0, push=(1.0, args.push_seconds,
                                    args.push_newtons))
    report(f"push of {args.push_newtons * args.push_seconds:g} N s at "
           f"t = 1 s", metrics, as_json=args.json)
    save_figure(plot_body_tracking(result), out / "push_recovery.png")


if __name__ == "__main__":
    main()
