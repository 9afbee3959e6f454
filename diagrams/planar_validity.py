"""The validity map of the paper's planar model: the 1 m and (1, 1) m
moves with sech (Eq. 9) and free-form plans at lean limits 0.41, 1, 2, 5,
7 and 10 deg, each run in closed loop (the paper's PID cascade, default
gains) on the planar model (BallbotPlant, exact rolling) and on
the 3D MultibodyPlant (BallbotMultibody: one rigid body on a ball rolling
on a floor with friction mu); the final-position and peak-lean
differences, the 3D model's yaw drift, its peak friction demand and slip,
and the lean above which the planar prediction differs by more than
1 cm.  Prints a Markdown table and writes the figure (a long study: about
20 3D runs of up to 31 s)."""

import json
from pathlib import Path

import numpy as np

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake import progress
from ballbot_drake.analysis import matched_limits
from ballbot_drake.model import (
    BallbotParameters, PAPER_MAX_LEAN, planar_friction_demand)
from ballbot_drake.planning import (
    PlanningError, plan_freeform_move, plan_freeform_move_3d,
    plan_static_move, plan_static_move_3d)
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, simulate)
from ballbot_drake.views import pyplot, save_figure

from _common import add_out_option, make_parser, number, out_dir, wrote

LEANS_DEG = (np.degrees(PAPER_MAX_LEAN), 1.0, 2.0, 5.0, 7.0, 10.0)
MOVES = {"1 m": (1.0, 0.0), "(1, 1) m": (1.0, 1.0)}
#: The planar prediction "holds" while it is within this of the 3D run.
THRESHOLD_M = 0.01


def plan_move(p, target, profile, max_lean):
    """The sech or free-form plan (0, 0) -> target; the free-form one under
    the sech plan's own lean rate and acceleration (matched_limits)."""
    distance = float(np.hypot(*target))
    sech_planar = plan_static_move(p, 0.0, distance / p.r,
                                   max_lean=max_lean)
    if profile == "sech":
        if target[1] == 0.0:
            return sech_planar
        return plan_static_move_3d(p, (0.0, 0.0), target,
                                   max_lean=max_lean)
    rate, accel = matched_limits(sech_planar)
    options = dict(max_lean=max_lean, max_lean_rate=rate,
                   max_lean_accel=accel)
    if target[1] == 0.0:
        return plan_freeform_move(p, 0.0, distance / p.r, **options)
    return plan_freeform_move_3d(p, (0.0, 0.0), target, **options)


def run_pair(plan, target, floor_friction, settle):
    """The planar and the 3D run of one plan: one row of the table."""
    planar_run = simulate(build_closed_loop(plan), settle_time=settle)
    planar = planar_run.metrics
    predicted = float(np.max(planar_friction_demand(
        BallbotParameters(), planar_run.states,
        {k: planar_run.torques[k] for k in planar_run.states})))
    full = simulate(build_closed_loop(
        plan, plant="multibody", floor_friction=floor_friction),
        settle_time=settle, simulator_config=SimulatorConfig(
            integration_scheme="runge_kutta3", accuracy=1e-3,
            max_step_size=1e-3)).metrics
    difference = np.subtract(full["final_position_m"],
                             planar["final_position_m"])
    return {
        "plan_tf_s": float(plan.tf - plan.t0),
        "final_difference_m": float(np.hypot(*difference)),
        "planar_error_m": float(np.hypot(*np.subtract(
            planar["final_position_m"], target))),
        "error_3d_m": float(np.hypot(*np.subtract(full["final_position_m"],
                                                  target))),
        "planar_peak_lean_deg": planar["peak_lean_deg"],
        "peak_lean_3d_deg": full["peak_lean_deg"],
        "peak_lean_difference_deg": abs(full["peak_lean_deg"]
                                        - planar["peak_lean_deg"]),
        "peak_yaw_deg": full["peak_yaw_deg"],
        "planar_friction_demand": predicted,
        "peak_friction_demand": full["peak_friction_demand"],
        "peak_slip_speed_m_per_s": full["peak_slip_speed_m_per_s"],
        "slipped": full["slipped"],
        "fell": bool(planar["fell"] or full["fell"]),
        "wall_time_3d_s": full["wall_time_s"]}


def study(floor_friction=1.0, settle=8.0, leans_deg=LEANS_DEG):
    """Every row of the map (a dict per move, profile and lean limit)."""
    p = BallbotParameters()
    rows = []
    for move, target in MOVES.items():
        for profile in ("sech", "free"):
            for lean in leans_deg:
                row = {"move": move, "profile": profile,
                       "max_lean_deg": float(lean)}
                try:
                    plan = plan_move(p, target, profile, np.radians(lean))
                except PlanningError as e:
                    row["error"] = str(e)
                else:
                    row.update(run_pair(plan, target, floor_friction,
                                        settle))
                rows.append(row)
                print(json.dumps(row), flush=True)
    return rows


def holds_below(rows, move, profile):
    """The largest lean limit up to which every run's planar prediction
    is within THRESHOLD_M of the 3D run (None if not even the first)."""
    last = None
    for row in rows:
        if row["move"] != move or row["profile"] != profile:
            continue
        if "error" in row or row["fell"] or \
                row["final_difference_m"] > THRESHOLD_M:
            break
        last = row["max_lean_deg"]
    return last


def print_table(rows):
    print("| move | profile | lean limit [deg] | tf [s] | peak lean "
          "planar / 3D [deg] | final: planar vs 3D [mm] | error planar, "
          "3D [mm] | peak yaw [deg] | friction demand planar / 3D | "
          "slip [m/s] |")
    print("| --- | --- | ---: | ---: | --- | ---: | --- | ---: | --- "
          "| ---: |")
    for r in rows:
        head = f"| {r['move']} | {r['profile']} | {r['max_lean_deg']:.2f} |"
        if "error" in r:
            print(f"{head} no plan: {r['error'][:60]} |||||||")
            continue
        print(f"{head} {r['plan_tf_s']:.2f} | "
              f"{r['planar_peak_lean_deg']:.3f} / "
              f"{r['peak_lean_3d_deg']:.3f} | "
              f"{1e3 * r['final_difference_m']:.2f} | "
              f"{1e3 * r['planar_error_m']:.1f}, "
              f"{1e3 * r['error_3d_m']:.1f}"
              f"{' (fell)' if r['fell'] else ''} | "
              f"{r['peak_yaw_deg']:.1e} | "
              f"{r['planar_friction_demand']:.3f} / "
              f"{r['peak_friction_demand']:.3f} | "
              f"{r['peak_slip_speed_m_per_s']:.4f}"
              f"{' (slip)' if r['slipped'] else ''} |")
    for move in MOVES:
        for profile in ("sech", "free"):
            limit = holds_below(rows, move, profile)
            print(f"- {move}, {profile}: the planar prediction is within "
                  f"{100 * THRESHOLD_M:g} cm of the 3D model up to a lean "
                  f"limit of {limit if limit is None else f'{limit:.2f}'}"
                  f" deg")


def figure(rows, path, mu):
    """Left: the 3D run's final position minus the planar one against the
    run's peak lean; right: the friction demand, planar prediction and 3D
    measurement, against mu."""
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, move in enumerate(MOVES):
        for profile, style in (("sech", "o-"), ("free", "s--")):
            sel = [r for r in rows if r["move"] == move and
                   r["profile"] == profile and "error" not in r]
            lean = [r["planar_peak_lean_deg"] for r in sel]
            label = f"{move}, {profile}"
            left.semilogy(lean, [max(1e3 * r["final_difference_m"], 1e-3)
                                 for r in sel], style, color=f"C{i}",
                          label=label)
            right.plot(lean, [r["peak_friction_demand"] for r in sel],
                       style, color=f"C{i}", label=f"{label}, 3D")
            right.plot(lean, [r["planar_friction_demand"] for r in sel],
                       style[0], color=f"C{i}", mfc="none", ms=11,
                       label=f"{label}, planar prediction")
    left.axhline(1e3 * THRESHOLD_M, color="k", lw=0.8, ls=":",
                 label="1 cm")
    right.axhline(mu, color="k", lw=0.8, ls=":", label=f"mu = {mu:g}")
    left.set_ylabel("final position, 3D minus planar [mm]")
    right.set_ylabel("peak friction demand |F_t| / F_n")
    for ax, where in ((left, "best"), (right, "upper left")):
        ax.set_xlabel("peak lean of the run (planar model) [deg]")
        ax.legend(fontsize=7, loc=where)
    limits = [holds_below(rows, move, profile) for move in MOVES
              for profile in ("sech", "free")]
    held = ("nowhere" if None in limits else
            f"up to a {min(limits):g} deg lean limit")
    drive = ClosedLoopConfig.torque_limit_Nm
    fig.suptitle(f"The planar model is within {100 * THRESHOLD_M:g} cm of "
                 f"the 3D robot {held} (default gains, "
                 f"{'unlimited' if drive is None else f'{drive:g} N m'} "
                 f"drive, mu = {mu:g})")
    fig.tight_layout()
    return save_figure(fig, path)


def build_parser():
    parser = make_parser(__doc__)
    add_out_option(parser, __file__)
    parser.add_argument("--floor-friction", type=number(above=0.0),
                        default=1.0, metavar="MU",
                        help="ball-floor mu of the 3D model (default "
                        "%(default)g)")
    parser.add_argument("--leans-deg", type=number(above=0.0), nargs="+",
                        default=[round(float(v), 4) for v in LEANS_DEG],
                        metavar="DEG",
                        help="lean limits, deg (default: %(default)s)")
    parser.add_argument("--figure", metavar="FILE",
                        help="the figure's path (default: "
                        "<out>/planar_validity.png)")
    parser.add_argument("--from-json", metavar="FILE",
                        help="re-plot the rows of an earlier run's "
                        "planar_validity.json, no runs (default: none, "
                        "run the study)")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    if args.from_json:
        rows = json.loads(Path(args.from_json).read_text())
    else:
        with progress.status("planar and multibody runs"):
            rows = study(floor_friction=args.floor_friction,
                         leans_deg=args.leans_deg)
    (out / "planar_validity.json").write_text(json.dumps(rows, indent=1))
    print_table(rows)
    wrote(out / "planar_validity.json", figure(
        rows, args.figure or out / "planar_validity.png",
        args.floor_friction))


if __name__ == "__main__":
    main()
