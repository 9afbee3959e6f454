"""Verified run 1, balancing: runs pure balancing (phi_d = 0) from a lean
and after a push on the body; prints each run's summary (settle time,
peak lean, peak torque, floor friction demand) and writes two figures
into --out (out/balance/).

Coulomb friction on, the drive saturated at the default torque limit
(ClosedLoopConfig.torque_limit_Nm, 25 N m; --torque-limit none: the paper's
unlimited drive).  The settle time is when |phi| was last above 0.1 deg;
the friction demand is the planar model's peak |F_t| / F_n.

Figures: lean_recovery.png, push_recovery.png.  The numbers:
docs/control.md, verified runs."""

import argparse

import numpy as np

from ballbot_drake.model import BallbotParameters, planar_friction_demand
from ballbot_drake.views import plot_body_tracking, save_figure
from ballbot_drake.simulation import ClosedLoopConfig, run_balance

from _common import (
    add_json_flag, add_out_option, make_parser, number, out_dir, report, wrote)


def _limit(text):
    """--torque-limit: N m (> 0), or none (the unlimited drive)."""
    if text.strip().lower() == "none":
        return None
    try:
        return number(above=0.0)(text)
    except argparse.ArgumentTypeError as e:
        raise argparse.ArgumentTypeError(f"{e} (or 'none')") from None


def _with_demand(metrics, result):
    """The metrics with the planar model's peak floor friction demand."""
    demand = planar_friction_demand(BallbotParameters(), result.states["x"],
                                    result.torques["x"])
    return {**metrics, "peak_friction_demand": float(np.max(demand))}


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--lean-deg", type=number(minimum=-30.0,
                                                  maximum=30.0),
                        default=2.0, metavar="DEG",
                        help="initial lean of the first run, deg, in "
                        "[-30, 30] (default: %(default)g)")
    parser.add_argument("--push-newtons", type=number(), default=100.0,
                        metavar="N",
                        help="force of the push on the body at t = 1 s, N "
                        "(default: %(default)g)")
    parser.add_argument("--push-seconds", type=number(above=0.0),
                        default=0.1, metavar="S",
                        help="duration of the push, s (default: "
                        "%(default)g)")
    parser.add_argument("--torque-limit", type=_limit,
                        default=ClosedLoopConfig.torque_limit_Nm,
                        metavar="N_M",
                        help="drive torque limit, N m, or none: the "
                        "paper's unlimited drive (default: %(default)s)")
    add_out_option(parser, __file__)
    add_json_flag(parser)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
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
