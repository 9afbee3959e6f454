"""Sech vs free-form lean profiles: plans and runs 16 moves in closed loop
(0.5, 1, 2 and 4 m at lean limits of 0.5, 1, 2 and 5 deg, each profile);
prints a Markdown table and writes one figure, <--out>/move_time.png
(out/compare_profiles/).

The free-form plan is also bounded by the sech plan's own peak lean rate
and acceleration, or 2 deg/s and 5 deg/s^2 if larger.  The table: move
time, peak lean, peak torque and the closed-loop final error with Coulomb
friction (its copy: docs/profile_comparison.md; the figure's:
docs/profile_move_time.png, shown in docs/fast_motion.md)."""

import numpy as np

from ballbot_drake import progress
from ballbot_drake.views import pyplot, save_figure
from ballbot_drake.analysis import compare

from _common import add_out_option, make_parser, out_dir, wrote


def build_parser():
    parser = make_parser(__doc__)
    add_out_option(parser, __file__)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    cases = [(d, lean) for d in (0.5, 1.0, 2.0, 4.0)
             for lean in (0.5, 1.0, 2.0, 5.0)]
    rows = []
    with progress.bar(len(cases), "moves planned and run") as bar:
        for d, lean in cases:
            rows.append(compare(d, np.radians(lean)))
            bar.update(1)
    print("| distance [m] | lean limit [deg] | sech tf [s] | free tf [s] | "
          "sech / free | peak lean sech, free [deg] | peak torque sech, "
          "free [N m] | final error sech, free [mm] |")
    print("| ---: | ---: | ---: | ---: | ---: | --- | --- | --- |")
    for r in rows:
        print(f"| {r['distance_m']:g} | {r['max_lean_deg']:g} | "
              f"{r['sech_tf_s']:.2f} | {r['free_tf_s']:.2f} | "
              f"{r['sech_tf_s'] / r['free_tf_s']:.2f} | "
              f"{r['sech_peak_lean_deg']:.3f}, {r['free_peak_lean_deg']:.3f}"
              f" | {r['sech_peak_torque_Nm']:.2f}, "
              f"{r['free_peak_torque_Nm']:.2f} | "
              f"{1e3 * r['sech_final_error_m']:.1f}"
              f"{' (fell)' if r['sech_fell'] else ''}, "
              f"{1e3 * r['free_final_error_m']:.1f}"
              f"{' (fell)' if r['free_fell'] else ''} |")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for i, lean in enumerate((0.5, 1.0, 2.0, 5.0)):
        sel = [r for r in rows if r["max_lean_deg"] == lean]
        d = [r["distance_m"] for r in sel]
        ax.plot(d, [r["sech_tf_s"] for r in sel], "o--", color=f"C{i}",
                label=f"sech, {lean:g} deg")
        ax.plot(d, [r["free_tf_s"] for r in sel], "s-", color=f"C{i}",
                label=f"free-form, {lean:g} deg")
    ax.set_xlabel("distance [m]")
    ax.set_ylabel("move time [s]")
    ax.set_title("Move time: sech (Eq. 9) vs free-form lean profile")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    wrote(save_figure(fig, out / "move_time.png"))


if __name__ == "__main__":
    main()
