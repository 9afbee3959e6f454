"""The controllers under the drive limit, side by side: the PID cascade
with the default and the searched gains (diagrams/policy_search.py,
bundled as ballbot_drake/data/searched_gains_pid.yaml), the plain and
the saturation-aware LQR, the DP policy (--controller dp) and the DP
bound (control/dp.py).  For each: the largest initial lean at rest and
the largest push at rest (N s over 0.1 s) that it survives (never past
30 deg) and that it returns from (back within the goal tolerance, at
rest, 90 s later), by bisection (the PID also on the 3D robot,
plant "multibody", mu = 0.5); the 1 m move's final error, settle
time (from when the ball stays within the goal tolerance) and peak
torque; and the 3D robot's peak friction demand recovering from an
8 deg lean (mu = 0.5).  Prints the Markdown table of docs/control.md
and writes it as JSON (--out: table.json), and the figure of each
controller's recovery from a FIGURE_LEAN_DEG lean at rest
(recovery.png)."""

import json
from pathlib import Path

import matplotlib
import numpy as np

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake.cli_run import GOAL_TOLERANCE, SPEED_TOLERANCE
from ballbot_drake.control import ControllerGains, LqrController
from ballbot_drake.control.dp import DpPolicy
from ballbot_drake.model import BallbotParameters, PAPER_MAX_LEAN
from ballbot_drake.planning import plan_static_move
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, build_loop, simulate)

from _common import add_out_option, make_parser, out_dir, wrote
from recoverable_region import extent

DATA = Path(__file__).resolve().parent.parent / "ballbot_drake" / "data"
RUN_S = 90.0
FIGURE_LEAN_DEG = 20.0
LEAN_TOP_DEG, PUSH_TOP_NS = 30.0, 400.0  # the bisections' tops


def plain_lqr(plane):
    """The LQR without its saturation-aware ball-term limit."""
    return LqrController(None, None, ClosedLoopConfig.torque_limit_Nm,
                         position_limit=False)


def rows():
    """{row: (controller, gains, plant)}."""
    searched = ControllerGains.load_yaml(DATA / "searched_gains_pid.yaml")
    return {"PID (default gains)": ("pid", None, "planar"),
            "PID (default gains), 3D robot": ("pid", None, "multibody"),
            "PID (the paper's linear tracking law)": (
                "pid", ControllerGains(braking_share=0.0), "planar"),
            "PID (searched)": ("pid", searched, "planar"),
            "LQR (plain)": (plain_lqr, None, "planar"),
            "LQR (saturation-aware, the default)": ("lqr", None, "planar"),
            "DP policy": ("dp", None, "planar")}


def outcome(controller, gains, plant, lean=0.0, impulse=0.0):
    """(survived, returned) of a run at rest from a lean or a push."""
    push = {"x": {"start_s": 1.0, "duration_s": 0.1,
                  "force_N": impulse / 0.1}} if impulse else {}
    loop = build_loop(None, controller=controller, gains=gains, push=push,
                      plant=plant)
    m = simulate(loop, t_final=RUN_S, initial_states={
        "x": [0.0, np.radians(lean), 0.0, 0.0]}).metrics
    back = (abs(m["final_position_m"][0]) < GOAL_TOLERANCE
            and abs(m["final_velocity_m_per_s"][0]) < SPEED_TOLERANCE)
    return not m["fell"], (not m["fell"]) and back


def largest(test, top, tolerance):
    """The largest value in [0, top] for which test holds (monotone
    assumed), by bisection to tolerance."""
    if test(top):
        return top
    lo, hi = 0.0, top
    while hi - lo > tolerance:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if test(mid) else (lo, mid)
    return lo


def move(controller, gains, plan):
    loop = build_loop(plan, controller=controller, gains=gains)
    result = simulate(loop)
    x, _ = result.floor_position("x")
    t = result.times["x"]
    away = np.abs(x - 1.0) > GOAL_TOLERANCE
    return {"final_error_mm": 1e3 * abs(x[-1] - 1.0),
            "settled_at_s": float(t[away][-1]) if away.any() else 0.0,
            "peak_torque_Nm": result.metrics["peak_torque_Nm"]}


def demand_3d(controller, gains):
    loop = build_closed_loop(None, plant="multibody", controller=controller,
                             gains=gains)
    m = simulate(loop, t_final=10.0, initial_states={
        "x": [0.0, np.radians(8.0), 0.0, 0.0]},
        simulator_config=SimulatorConfig(integration_scheme="runge_kutta3",
                                         accuracy=1e-3,
                                         max_step_size=1e-3)).metrics
    return None if m["fell"] else m["peak_friction_demand"]


def measure(controller, gains, plant, plan):
    """A row of the table; the 1 m move on the planar plant only."""
    row = {}
    for key, index in (("survives", 0), ("returns", 1)):
        row[f"lean_{key}_deg"] = largest(
            lambda a, k=index: outcome(controller, gains, plant, lean=a)[k],
            LEAN_TOP_DEG, 0.25)
        row[f"push_{key}_Ns"] = largest(
            lambda i, k=index: outcome(controller, gains, plant,
                                       impulse=i)[k],
            PUSH_TOP_NS, 2.0)
    row.update(move(controller, gains, plan) if plant == "planar" else {
        "final_error_mm": None, "settled_at_s": None,
        "peak_torque_Nm": None})
    row["demand_3d_8deg"] = demand_3d(controller, gains)
    return row


def bound():
    """The DP bound: recoverable_region.extent of the bundled policy."""
    region = extent(DpPolicy.load())
    return {"lean_returns_deg": region["largest_lean_at_rest_deg"],
            "push_returns_Ns": region["largest_push_at_rest_Ns"]}


def cell(value, digits=1, top=None):
    """value to digits; ">= top" at a bisection's top (never failed)."""
    if value is None:
        return "-"
    return f"{'>= ' if value == top else ''}{value:.{digits}f}"


def table(results):
    lines = ["| controller | lean survived / returned from [deg] | push "
             "survived / returned from [N s] | 1 m move: error [mm], "
             "settled at [s], peak torque [N m] | 3D, 8 deg: peak "
             "friction demand |", "| --- | --- | --- | --- | --- |"]
    for name, r in results.items():
        if name == "DP bound":
            lines.append(f"| DP bound | {cell(r['lean_returns_deg'])} "
                         f"(rest upright) | {cell(r['push_returns_Ns'], 0)}"
                         f" (the mesh's edge) | - | - |")
            continue
        lines.append(
            f"| {name} | {cell(r['lean_survives_deg'], 1, LEAN_TOP_DEG)} / "
            f"{cell(r['lean_returns_deg'], 1, LEAN_TOP_DEG)} | "
            f"{cell(r['push_survives_Ns'], 0, PUSH_TOP_NS)}"
            f" / {cell(r['push_returns_Ns'], 0, PUSH_TOP_NS)} | "
            f"{cell(r['final_error_mm'])}, {cell(r['settled_at_s'])}, "
            f"{cell(r['peak_torque_Nm'])} | "
            f"{cell(r['demand_3d_8deg'], 3)} |")
    return "\n".join(lines)


def recovery_figure(names, path):
    """recovery.png: the ball and the lean of each planar row's
    controller from a FIGURE_LEAN_DEG lean at rest over RUN_S (none:
    no figure); the title says how many are home at rest at the end."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax_x, ax_phi) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    home = []
    names = [name for name in names if rows()[name][2] == "planar"]
    if not names:
        return
    for name, (controller, gains, _) in rows().items():
        if name not in names:
            continue
        loop = build_loop(None, controller=controller, gains=gains)
        result = simulate(loop, t_final=RUN_S, initial_states={
            "x": [0.0, np.radians(FIGURE_LEAN_DEG), 0.0, 0.0]})
        x, v = result.floor_position("x")[:2]
        t = result.times["x"]
        m = result.metrics
        away = (np.abs(x) > GOAL_TOLERANCE) | (np.abs(v) > SPEED_TOLERANCE)
        if m["fell"]:
            label = f"{name}: falls at {m['fell_at_s']:.2f} s"
        elif away[-1]:
            label = f"{name}: not home at {RUN_S:g} s"
        else:
            label = f"{name}: home at {t[away][-1] if away.any() else 0:.0f} s"
            home.append(name)
        ax_x.plot(t, x, label=label)
        ax_phi.plot(t, np.degrees(result.states["x"][1]))
    ax_x.set_ylabel("ball x [m]")
    ax_phi.set_ylabel("body lean phi [deg]")
    ax_phi.set_xlabel("t [s]")
    ax_phi.set_ylim(-5, FIGURE_LEAN_DEG + 1)
    for ax in (ax_x, ax_phi):
        ax.grid(True)
    ax_x.legend(fontsize=8)
    ax_x.set_title(
        f"Recovery from a {FIGURE_LEAN_DEG:g} deg lean at rest under the "
        f"{ClosedLoopConfig.torque_limit_Nm:g} N m drive: {len(home)} of "
        f"{len(names)} controllers home at rest within {RUN_S:g} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    wrote(path)


def build_parser():
    parser = make_parser(__doc__)
    add_out_option(parser, __file__)
    parser.add_argument("--rows", nargs="+", choices=list(rows()),
                        metavar="ROW", help=f"measure only these rows "
                        f"(default: all, and the DP bound): {list(rows())}")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN)
    results = {name: measure(controller, gains, plant, plan)
               for name, (controller, gains, plant) in rows().items()
               if args.rows is None or name in args.rows}
    if args.rows is None:
        results["DP bound"] = bound()
    path = out_dir(args.out) / "table.json"
    path.write_text(json.dumps(results, indent=1))
    wrote(path)
    recovery_figure([n for n in results if n != "DP bound"],
                    path.with_name("recovery.png"))
    print(table(results))


if __name__ == "__main__":
    main()
