"""The ballbot-drake command line: plan and simulate moves of the ballbot.

Errors in the input are reported as one line on stderr with exit code 2.
"""

import argparse
import dataclasses
import inspect
import json
import math
import sys

import numpy as np

from ballbot_drake.simulation import INTEGRATORS, PLANT_MODELS, simulate
from ballbot_drake.model import PAPER_MAX_LEAN, BallbotParameters

#: simulate()'s integration defaults, which the simulate command shares.
_SIMULATE_DEFAULTS = {
    name: parameter.default for name, parameter in
    inspect.signature(simulate).parameters.items()
    if name in ("integrator", "accuracy", "max_step")}


class CommandError(Exception):
    """A user error: printed as one line, exit code 2."""


def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _positive(text):
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _accuracy(text):
    value = _positive(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {text!r}")
    return value


def _load_parameters(filename):
    if filename is None:
        return BallbotParameters()
    try:
        return BallbotParameters.load_yaml(filename)
    except (OSError, ValueError) as e:
        raise CommandError(str(e)) from e


def _plan_free(args, p, distance):
    """The plan command with --profile free."""
    from ballbot_drake.planning import plan_freeform_move
    if args.tf is not None:
        raise CommandError("--tf applies to --profile sech")
    method = "ipopt" if args.method == "nelder-mead" else args.method
    if args.method == "nelder-mead":
        raise CommandError("--method nelder-mead applies to --profile "
                           "sech")
    planar = plan_freeform_move(
        p, 0.0, distance / p.r, max_lean=PAPER_MAX_LEAN if
        args.max_lean_deg is None else np.radians(args.max_lean_deg),
        max_torque=args.max_torque, method=method
        if args.method_given else "ipopt")
    result = planar.to_dict()
    result.update({"tf": result["tf_s"], "target_m": [args.x, args.y],
                   "distance_m": distance,
                   "direction_deg": float(np.degrees(
                       np.arctan2(args.y, args.x))),
                   "terminal_position_error_m":
                       p.r * planar.terminal_position_error})
    if args.json:
        print(json.dumps(result))
    else:
        print(f"free-form move of {distance:.3f} m: tf = "
              f"{result['tf_s']:.3f} s, peak lean "
              f"{result['peak_lean_deg']:.4f} deg, peak torque "
              f"{result['peak_torque_Nm']:.3f} N m, terminal errors "
              f"{result['terminal_position_error_rad']:.2e} rad; "
              f"{1e3 * result['solve_time_s']:.0f} ms")
    return 0


def _plan(args):
    from ballbot_drake.planning import plan_static_move

    args.method_given = args.method is not None
    if args.method is None:
        args.method = "snopt"
    p = _load_parameters(args.params)
    if args.x == 0.0 and args.y == 0.0:
        raise CommandError("the target (--x, --y) is the start (0, 0): "
                           "nothing to plan")
    max_lean = None if args.max_lean_deg is None else np.radians(
        args.max_lean_deg)
    distance = float(np.hypot(args.x, args.y))
    if args.profile == "free":
        return _plan_free(args, p, distance)
    if args.tf is not None:
        planar = plan_static_move(
            p, 0.0, distance / p.r, tf=args.tf, method=args.method)
    else:
        if max_lean is None and args.max_torque is None:
            max_lean = PAPER_MAX_LEAN
        planar = plan_static_move(
            p, 0.0, distance / p.r, max_lean=max_lean,
            max_torque=args.max_torque, method=args.method)
    direction = np.arctan2(args.y, args.x)
    result = planar.to_dict()
    result.update({
        "profile": "sech",
        "tf": result["tf_s"],
        "target_m": [args.x, args.y],
        "distance_m": distance,
        "direction_deg": float(np.degrees(direction)),
        "a1_x_deg": result["a1_deg"] * np.cos(direction),
        "a1_y_deg": result["a1_deg"] * np.sin(direction),
        "terminal_position_error_m": p.r * planar.terminal_position_error,
        "terminal_velocity_error_m_per_s": (
            p.r * planar.terminal_velocity_error),
    })
    if args.json:
        print(json.dumps(result))
    else:
        print(f"move of {distance:.3f} m towards {result['direction_deg']:.1f}"
              f" deg: a1 = {result['a1_deg']:.4f} deg, a2 = "
              f"{result['a2_deg']:.4f} deg, tf = {result['tf_s']:.3f} s")
        print(f"terminal errors {result['terminal_position_error_rad']:.2e}"
              f" rad, {result['terminal_velocity_error_rad_per_s']:.2e} "
              f"rad/s; peak lean {result['peak_lean_deg']:.4f} deg, peak "
              f"torque {result['peak_torque_Nm']:.3f} N m; "
              f"{args.method} {1e3 * result['solve_time_s']:.1f} ms")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit code 2)."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _scenario(args):
    """The run the simulate flags ask for, as a Scenario (with --scenario:
    that one, --torque-limit still applying), and its name."""
    from ballbot_drake.simulation import Scenario, find_scenario
    if args.scenario:
        name, scenario = find_scenario(args.scenario)
        if args.torque_limit is not None:
            scenario = dataclasses.replace(scenario,
                                           torque_limit=args.torque_limit)
        scenario = dataclasses.replace(
            scenario, plant=args.plant, floor_friction=args.floor_friction)
        return name, scenario
    if args.x == 0.0 and args.y == 0.0:
        raise CommandError("the target (--x, --y) is the start (0, 0): "
                           "nothing to plan")
    if args.controller == "lqr" and args.no_tracking:
        raise CommandError("--no-tracking applies to --controller pid")
    return None, Scenario(
        target_x=args.x, target_y=args.y, controller=args.controller,
        tracking=not args.no_tracking, feedforward=args.feedforward,
        profile=args.profile, max_lean_deg=args.max_lean_deg,
        settle_s=args.settle, torque_limit=args.torque_limit,
        plant=args.plant, floor_friction=args.floor_friction).check(
            "simulate")


def _simulate(args):
    from ballbot_drake.control import ControllerGains
    from ballbot_drake.simulation import run_scenario
    p = _load_parameters(args.params)
    plant_p = _load_parameters(args.plant_params) if args.plant_params \
        else None
    _, scenario = _scenario(args)
    plant_p = plant_p or scenario.plant_parameters(p)
    gains = scenario.controller_gains()
    if args.gains:
        try:
            gains = ControllerGains.load_yaml(args.gains)
        except (OSError, ValueError) as e:
            raise CommandError(str(e)) from e
    metrics, result, plan = run_scenario(
        scenario, parameters=p, plant_parameters=plant_p, gains=gains,
        details={"scenario": args.scenario} if args.scenario else None,
        fall_limit_deg=args.fall_limit_deg, integrator=args.integrator,
        accuracy=args.accuracy, max_step=args.max_step, initial_states={
            "x": [0.0, math.radians(args.initial_lean_deg), 0.0, 0.0]}
        if args.initial_lean_deg else None)
    metrics["files"] = [str(f) for f in _write_files(args, result, plan)]
    if args.json:
        print(json.dumps(metrics))
    else:
        _print_run(scenario, plan, metrics)
    return 1 if metrics["fell"] else 0


def _write_files(args, result, plan):
    """The figures (--plots) and the animation (--html) of a run."""
    written = []
    if args.plots:
        from ballbot_drake.views import (
            plot_static_plan, save_figure, write_closed_loop_figures)
        from pathlib import Path
        written += write_closed_loop_figures(result, plan, args.plots)
        written.append(save_figure(plot_static_plan(
            plan.x, "Planned trajectories, x plane (paper Fig. 6)"),
            Path(args.plots) / "fig6_plan.png"))
    if args.html and "multibody_state" in result.plant_samples:
        from ballbot_drake.model import MultibodyParameters
        from ballbot_drake.views import write_multibody_html
        written.append(write_multibody_html(
            result, args.html, multibody=MultibodyParameters(
                floor_friction=args.floor_friction)))
    elif args.html:
        from ballbot_drake.views import write_html_animation
        written.append(write_html_animation(result, args.html, plan=plan))
    return written


def _print_run(scenario, plan, metrics):
    """The simulate command's text summary."""
    status = (f"FELL at t = {metrics['fell_at_s']:.2f} s"
              if metrics["fell"] else "balanced throughout")
    print(f"move (0, 0) -> ({scenario.target_x:g}, {scenario.target_y:g}) "
          f"m, plan tf = {plan.tf:.2f} s, {scenario.controller}"
          f"{'' if scenario.tracking else ' (no tracking)'}"
          f"{' + feedforward' if scenario.feedforward else ''}: {status}")
    print(f"final position ({metrics['final_position'][0]:.4f}, "
          f"{metrics['final_position'][1]:.4f}) m, error "
          f"{100 * metrics['final_error_m']:.2f} cm; final velocity "
          f"({metrics['final_velocity'][0]:.4f}, "
          f"{metrics['final_velocity'][1]:.4f}) m/s")
    print(f"peak lean {metrics['peak_lean_deg']:.3f} deg, peak torque "
          f"{metrics['peak_torque']:.2f} N m, peak compensation "
          f"{metrics['peak_compensation_deg']:.3f} deg; simulated "
          f"{metrics['sim_time_s']:.1f} s in "
          f"{metrics['wall_time_s']:.2f} s")
    if "peak_friction_demand" in metrics:
        print(f"floor: peak friction demand "
              f"{metrics['peak_friction_demand']:.3f} (mu = "
              f"{metrics['floor_friction']:g}), peak slip "
              f"{metrics['peak_slip_speed']:.4f} m/s"
              f"{' (SLIPPED)' if metrics['slipped'] else ''}, peak yaw "
              f"{metrics['peak_yaw_deg']:.2e} deg")
    if metrics["max_sample_interval_s"] > COARSE_SAMPLES_S:
        print(f"note: logged at the integrator's steps, up to "
              f"{metrics['max_sample_interval_s']:.2f} s apart; the "
              f"peaks and figures are of those samples (the default "
              f"integrator settings sample finely)")
    for f in metrics["files"]:
        print(f"wrote {f}")


#: Above this gap between logged samples (s) the text summary says the
#: peaks are of coarse samples.  The defaults step at most 0.1 s, and
#: their peaks agree with a 0.01 s RK3 run to 4 digits.
COARSE_SAMPLES_S = 0.11


def _montecarlo(args):
    from ballbot_drake.analysis import MonteCarloSpec, montecarlo
    from ballbot_drake.parallel import terminal_progress
    if args.samples < 1:
        raise CommandError(f"--samples must be >= 1, got {args.samples}")
    if args.workers < 1:
        raise CommandError(f"--workers must be >= 1, got {args.workers}")
    spec = MonteCarloSpec()
    result = montecarlo(samples=args.samples, seed=args.seed,
                        workers=args.workers, target=(args.x, args.y),
                        spec=spec, progress=terminal_progress,
                        scheduler=args.scheduler)
    errors = result["errors"]
    summary = {
        "samples": result["samples"], "seed": args.seed,
        "success_rate": result["success_rate"],
        "fell": int(result["fell"].sum()),
        "final_error_m": {
            "mean": float(errors.mean()), "median": float(np.median(errors)),
            "p95": float(np.percentile(errors, 95)),
            "max": float(errors.max())},
        "wall_time_s": result["wall_time_s"],
        "samples_per_s": result["samples"] / result["wall_time_s"],
    }
    if args.histogram:
        from ballbot_drake.views import pyplot, save_figure
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.hist(100 * errors, bins=min(40, max(5, args.samples // 5)))
        ax.axvline(100 * spec.success_radius_m, color="r", lw=1,
                   label="success radius")
        ax.set_xlabel("final position error [cm]")
        ax.set_ylabel("samples")
        ax.set_title(f"Monte Carlo, {args.samples} samples, success "
                     f"{100 * result['success_rate']:.1f} %")
        ax.legend()
        summary["histogram"] = str(save_figure(fig, args.histogram))
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{summary['samples']} samples (seed {args.seed}): success "
              f"{100 * summary['success_rate']:.1f} % (within "
              f"{100 * spec.success_radius_m:g} cm, never fell), "
              f"{summary['fell']} fell; final error median "
              f"{100 * summary['final_error_m']['median']:.2f} cm, 95th "
              f"percentile {100 * summary['final_error_m']['p95']:.2f} cm; "
              f"{summary['samples_per_s']:.2f} samples/s")
    return 0


def _add_plan_command(sub):
    """The plan command's flags."""
    plan = sub.add_parser(
        "plan", help="plan a static-to-static move (paper Sec. IV)",
        description="Plans a static-to-static move from (0, 0) to (x, y) "
        "with Eq. 9 in the plane of motion. Without --tf it is the "
        "shortest move under --max-lean-deg (default 0.41 deg, about the "
        "paper's plan) and --max-torque.")
    plan.add_argument("--x", type=_finite, default=1.0, help="m")
    plan.add_argument("--y", type=_finite, default=0.0, help="m")
    plan.add_argument("--tf", type=_positive, help="fixed duration, s")
    plan.add_argument("--max-lean-deg", type=_positive)
    plan.add_argument("--max-torque", type=_positive, help="N m")
    plan.add_argument("--method", choices=("snopt", "ipopt", "nelder-mead"),
                      default=None, help="default snopt (sech), ipopt "
                      "(free)")
    plan.add_argument("--profile", choices=("sech", "free"), default="sech",
                      help="Eq. 9 (the paper's) or a free-form minimum-time "
                      "lean profile")
    plan.add_argument("--params", help="YAML file of BallbotParameters")
    plan.add_argument("--json", action="store_true")
    plan.set_defaults(run=_plan)



def _add_simulate_command(sub):
    """The simulate command's flags."""
    sim = sub.add_parser(
        "simulate", help="plan a move and run it in closed loop",
        description="Plans a static-to-static move of the 3D robot from "
        "(0, 0) to (x, y) and simulates it in closed loop with Coulomb "
        "friction (exit code 1 if the robot falls).")
    sim.add_argument("--x", type=_finite, default=1.0, help="m")
    sim.add_argument("--y", type=_finite, default=1.0, help="m")
    sim.add_argument("--controller", choices=("pid", "lqr"), default="pid")
    sim.add_argument("--no-tracking", action="store_true",
                     help="balancing loop only (feedforward tracking)")
    sim.add_argument("--feedforward", action="store_true",
                     help="add the Eq. 14 torque")
    sim.add_argument("--max-lean-deg", type=_positive,
                     default=math.degrees(PAPER_MAX_LEAN))
    sim.add_argument("--profile", choices=("sech", "free"), default="sech")
    sim.add_argument("--torque-limit", type=_positive, help="N m")
    sim.add_argument("--plant", choices=PLANT_MODELS, default="symbolic",
                     help="multibody: the 3D rigid body on a ball rolling "
                     "with floor friction")
    sim.add_argument("--floor-friction", type=_positive, default=1.0,
                     help="ball-floor mu of the multibody plant")
    sim.add_argument("--initial-lean-deg", type=_finite, default=0.0,
                     help="start tilted by this much in the x plane")
    sim.add_argument("--settle", type=_positive, default=8.0,
                     help="s simulated after the plan ends")
    sim.add_argument("--fall-limit-deg", type=_positive, default=30.0)
    sim.add_argument("--integrator", choices=INTEGRATORS,
                     default=_SIMULATE_DEFAULTS["integrator"],
                     help="Drake's integrator (default %(default)s)")
    sim.add_argument("--accuracy", type=_accuracy,
                     default=_SIMULATE_DEFAULTS["accuracy"],
                     help="the integrator's target accuracy, in (0, 1] "
                     "(default %(default)g)")
    sim.add_argument("--max-step", type=_positive,
                     default=_SIMULATE_DEFAULTS["max_step"],
                     help="the integrator's largest step, s (default "
                     "%(default)g)")
    sim.add_argument("--params", help="YAML BallbotParameters of the model "
                     "the planner and controllers use")
    sim.add_argument("--plant-params", help="YAML BallbotParameters of the "
                     "simulated robot (default: --params)")
    sim.add_argument("--gains", help="YAML ControllerGains")
    sim.add_argument("--scenario", help="a bundled scenario name (see "
                     "ballbot_drake/data/scenarios.yaml) or FILE.yaml[:NAME];"
                     " it sets the target, controller, profile and the "
                     "plant's and gains' changes")
    sim.add_argument("--plots", help="directory for the figures")
    sim.add_argument("--html", help="file for the Meshcat animation")
    sim.add_argument("--json", action="store_true")
    sim.set_defaults(run=_simulate)



def _add_montecarlo_command(sub):
    """The montecarlo command's flags."""
    mc = sub.add_parser(
        "montecarlo", help="Monte Carlo of the 3D move under model error",
        description="Runs the (0, 0) -> (x, y) move with sampled plant "
        "parameters, initial lean and sensor noise (distributions: "
        "ballbot_drake.robustness.MonteCarloSpec) and reports the success "
        "rate and the final errors.")
    mc.add_argument("--samples", type=int, default=20)
    mc.add_argument("--seed", type=int, default=0)
    mc.add_argument("--workers", type=int, default=1)
    mc.add_argument("--scheduler", help="Dask scheduler address tcp://...")
    mc.add_argument("--x", type=_finite, default=1.0)
    mc.add_argument("--y", type=_finite, default=1.0)
    mc.add_argument("--histogram", help="PNG of the final errors")
    mc.add_argument("--json", action="store_true")
    mc.set_defaults(run=_montecarlo)


def build_parser():
    parser = _Parser(prog="ballbot-drake", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True,
                                parser_class=_Parser)
    _add_plan_command(sub)
    _add_simulate_command(sub)
    _add_montecarlo_command(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    from ballbot_drake.planning import PlanningError
    try:
        return args.run(args)
    except (CommandError, PlanningError, ValueError, KeyError, OSError,
            RuntimeError) as e:
        message = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"ballbot-drake {args.command}: error: {message}",
              file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
