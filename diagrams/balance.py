"""Verified run 1: pure balancing (phi_d = 0) from a 2 deg lean and after
a push on the body, Coulomb friction on, the drive saturated at the
default torque limit (ClosedLoopConfig.torque_limit, 25 N m; --torque-limit
none: the paper's unlimited drive).  Reports settle time (|phi| last above
0.1 deg), peak lean, peak torque and the floor friction the run needs,
and writes the figures."""

import argparse

import numpy as np

from ballbot_drake.model import BallbotParameters, planar_friction_demand
from ballbot_drake.views import plot_body_tracking, save_figure
from ballbot_drake.simulation import ClosedLoopConfig, run_balance

from _common import default_out, out_dir, report, wrote


def _limit(text):
    return None if text.lower() == "none" else float(text)


def _with_demand(metrics, result):
    """The metrics with the planar model's peak floor friction demand."""
    demand = planar_friction_demand(BallbotParameters(), result.states["x"],
                                    result.torques["x"])
    return {**metrics, "peak_friction_demand": float(np.max(demand))}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--lean-deg", type=float, default=2.0)
    parser.add_argument("--push-newtons", type=float, default=100.0)
    parser.add_argument("--push-seconds", type=float, default=0.1)
    parser.add_argument("--torque-limit", type=_limit,
                        default=ClosedLoopConfig.torque_limit,
                        help="N m, or none (default %(default)s)")
    parser.add_argument("--out", default=str(default_out(__file__)),
                        help="output folder (default: %(default)s)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = out_dir(args.out)
    metrics, result, _ = run_balance(initial_lean_deg=args.lean_deg,
                                     torque_limit=args.torque_limit)
    report(f"balancing from {args.lean_deg:g} deg",
           _with_demand(metrics, result), as_json=args.json)
    wrote(save_figure(plot_body_tracking(
        result, title=f"Balancing from a {args.lean_deg:g} deg lean "
        f"(commanded phi_d = phi_c, holding the ball at theta = 0)"),
        out / "lean_recovery.png"))
    metrics, result, _ = run_balance(
        initial_lean_deg=0.0, torque_limit=args.torque_limit,
        push=(1.0, args.push_seconds, args.push_newtons))
    report(f"push of {args.push_newtons * args.push_seconds:g} N s at "
           f"t = 1 s", _with_demand(metrics, result), as_json=args.json)
    wrote(save_figure(plot_body_tracking(
        result, title=f"Recovery from a {args.push_newtons:g} N, "
        f"{args.push_seconds:g} s push on the body at t = 1 s"),
        out / "push_recovery.png"))


if __name__ == "__main__":
    main()
