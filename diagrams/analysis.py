"""Controller analysis: runs the loop-margin, stick-slip and region-of-
attraction studies (several minutes of simulation); prints the summary as
indented JSON and writes five PNG figures into --out (out/analysis/).

The margins of the balancing and tracking loops (Bode and root-locus
plots), the Coulomb-friction describing function against simulation, and
the region of attraction of balancing (simulated grid and the LQR
cost-to-go certificate) with the torque saturated at simulate's drive
limit (or --torque-limit), which every figure's title names.

Figures: bode.png, root_locus_balancing.png, root_locus_tracking.png,
roa_pid.png, roa_lqr.png (docs/analysis.md; docs/bode.png and
docs/roa_lqr.png are copies)."""

import json

import numpy as np

from ballbot_drake import progress
from ballbot_drake.analysis import (
    broken_loop, lqr_lyapunov_certificate, margins, measure_limit_cycle,
    plant_linearization, predict_friction_limit_cycle, roa_grid)
from ballbot_drake.views import (
    plot_bode, plot_region_of_attraction, plot_root_locus, save_figure)
from ballbot_drake.simulation import ClosedLoopConfig, run_balance

from _common import make_parser, number, out_dir


def loop_margins(summary, figures):
    """The margins of the balancing, tracking and LQR loops; Bode and
    root-locus figures."""
    models = {
        "balancing PID (break at torque)": broken_loop(loop="balancing"),
        "tracking PID (break at phi_c)": broken_loop(loop="tracking"),
        "LQR (break at torque)": broken_loop(loop="balancing",
                                             controller="lqr"),
    }
    for name, model in models.items():
        m = margins(model)
        summary[name] = {
            "gain_margins [(omega, k)]": m.gain_margins,
            "lower_gain_margin": m.lower_gain_margin,
            "upper_gain_margin": m.upper_gain_margin,
            "phase_margins_deg [(omega_c, pm)]": m.phase_margins_deg,
            "delay_margin_s": m.delay_margin_s,
        }
    figures["bode"] = plot_bode(models)
    figures["root_locus_balancing"] = plot_root_locus(
        models["balancing PID (break at torque)"],
        title="Balancing loop root locus")
    figures["root_locus_tracking"] = plot_root_locus(
        models["tracking PID (break at phi_c)"],
        title="Tracking loop root locus")


def stick_slip_cycles(summary):
    """The describing function's stick-slip cycle against a 50 s
    balancing simulation, for each controller."""
    for controller in ("pid", "lqr"):
        predicted = predict_friction_limit_cycle(controller=controller)[0]
        _, result, _ = run_balance(initial_lean_deg=0.5, t_final=50.0,
                                   controller=controller)
        period, rate, position = measure_limit_cycle(result, after=20.0)
        summary[f"stick-slip cycle, {controller}"] = {
            "describing function": {
                "period_s": predicted.period_s,
                "thetadot_amplitude_rad_s": predicted.thetadot_amplitude,
                "position_amplitude_m": predicted.position_amplitude_m},
            "simulation": {"period_s": period,
                           "thetadot_amplitude_rad_s": rate,
                           "position_amplitude_m": position}}


def region_of_attraction(summary, figures, torque_limit, grid, samples):
    """The simulated grid of recovered starts per controller and the LQR
    certificate, with the torque saturated at torque_limit."""
    phi = np.linspace(-16, 16, grid)
    rate = np.linspace(-60, 60, grid)
    certificate = lqr_lyapunov_certificate(torque_limit=torque_limit,
                                           samples=samples)
    for controller in ("pid", "lqr"):
        ok = roa_grid(phi, rate, controller=controller,
                      torque_limit=torque_limit)
        summary[f"region of attraction, {controller}"] = {
            "torque_limit_Nm": torque_limit,
            "recovered_fraction_of_grid": float(ok.mean()),
            "largest_recovered_lean_at_rest_deg": float(
                max(abs(p) for p, row in zip(phi, ok) if row[grid // 2])
                if ok[:, grid // 2].any() else 0.0)}
        figures[f"roa_{controller}"] = plot_region_of_attraction(
            phi, rate, ok, certificate if controller == "lqr" else None,
            title=f"Region of attraction, {controller}, |tau| <= "
                  f"{torque_limit:g} N m")
    S = certificate.S
    summary["LQR certificate"] = {
        "rho": certificate.rho, "samples": certificate.samples_checked,
        "lean_at_rest_deg": float(np.degrees(np.sqrt(certificate.rho
                                                     / S[1, 1])))}


def plant_summary():
    """The upright plant's eigenvalues ([re, im], 1/s) and whether it is
    controllable."""
    plant = plant_linearization()
    return {"plant_eigenvalues_per_s": [[float(e.real), float(e.imag)]
                                        for e in plant["eigenvalues"]],
            "plant_controllable": plant["controllable"]}


def analyse(*, torque_limit=ClosedLoopConfig.torque_limit_Nm, grid=15,
            samples=20000):
    """Returns the JSON-ready analysis summary and the figures."""
    summary, figures = plant_summary(), {}
    with progress.status("loop margins"):
        loop_margins(summary, figures)
    with progress.status("stick-slip cycles (50 s balancing runs)"):
        stick_slip_cycles(summary)
    with progress.status(f"region of attraction ({grid} x {grid} grid)"):
        region_of_attraction(summary, figures, torque_limit, grid, samples)
    return summary, figures


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--torque-limit", type=number(above=0.0),
                        default=ClosedLoopConfig.torque_limit_Nm,
                        metavar="N_M", help="motor torque limit of the "
                        "region-of-attraction runs, N m (default: "
                        "simulate's, %(default)g)")
    parser.add_argument("--grid", type=number(minimum=2, integer=True),
                        default=15, metavar="N",
                        help="points per axis of the simulated (lean, lean "
                        "rate) grid, +-16 deg by +-60 deg/s "
                        "(default: %(default)s)")
    parser.add_argument("--out", default="out/analysis", metavar="DIR",
                        help="output folder of the figures "
                        "(default: %(default)s)")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    summary, figures = analyse(torque_limit=args.torque_limit,
                               grid=args.grid)
    for name, fig in figures.items():
        save_figure(fig, out / f"{name}.png")
    print(json.dumps(summary, indent=1, default=str))


if __name__ == "__main__":
    main()
