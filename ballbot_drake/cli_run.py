"""The simulate and montecarlo commands: the configuration actually run
(defaults < scenario file < explicit flags), the goal verdict, and their
summaries."""

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np


from ballbot_drake.cli_checks import (
    UNLIMITED_TORQUE, CommandError, check_output_directory,
    check_output_file, status)
from ballbot_drake.model import (
    BallbotParameters, YamlInputError, strict_yaml_load)
from ballbot_drake.simulation import Scenario, find_scenario

#: simulate flag (argparse dest) -> the Scenario field it overrides.
SCENARIO_FLAGS = {
    "x": "target_x", "y": "target_y", "controller": "controller",
    "profile": "profile", "max_lean_deg": "max_lean_deg",
    "settle": "settle_s", "torque_limit": "torque_limit",
    "feedforward": "feedforward", "plant": "plant",
    "floor_friction": "floor_friction"}

#: The final speed (m/s) below which a run counts as stopped.  Under
#: Coulomb friction the verified runs end in a stick-slip cycle whose
#: ball speed reaches about 0.012 m/s (the arc, and the 1 m move with
#: feedforward); 0.02 m/s accepts that cycle and nothing faster.
SPEED_TOLERANCE = 0.02
#: The goal tolerance (m): the Monte Carlo success radius.
GOAL_TOLERANCE = 0.02

#: Above this gap between logged samples (s) the text summary says the
#: peaks are of coarse samples.  The defaults step at most 0.1 s, and
#: their peaks agree with a 0.01 s RK3 run to 4 digits.
COARSE_SAMPLES_S = 0.11

#: The most local workers per CPU montecarlo starts without --force.
WORKERS_PER_CPU = 4


def load_parameters(flag, filename):
    if filename is None:
        return BallbotParameters()
    try:
        return BallbotParameters.load_yaml(filename)
    except (OSError, ValueError) as e:
        raise CommandError(f"{flag}: {e}") from e


def resolve_scenario(args):
    """(name or None, the Scenario to run): the defaults, then the
    --scenario file's values, then every flag given explicitly."""
    name, scenario = None, Scenario()
    if args.scenario is not None:
        try:
            name, scenario = find_scenario(args.scenario)
        except ValueError as e:
            raise CommandError(f"--scenario: {e}") from e
    given = {field: getattr(args, flag)
             for flag, field in SCENARIO_FLAGS.items()
             if getattr(args, flag) is not None}
    if given.get("torque_limit") == UNLIMITED_TORQUE:
        given["torque_limit"] = None  # the paper's unlimited drive
    if args.no_tracking:
        given["tracking"] = False
    scenario = dataclasses.replace(scenario, **given)
    if scenario.controller != "pid" and not scenario.tracking:
        raise CommandError("--no-tracking applies to --controller pid")
    if "floor_friction" in given and scenario.plant != "multibody":
        raise CommandError(f"--floor-friction applies to --plant "
                           f"multibody (the {scenario.plant} plant rolls "
                           f"without slip)")
    if scenario.target == (0.0, 0.0):
        raise CommandError("the target (--x, --y) is the start (0, 0): "
                           "nothing to plan")
    return name, scenario.check(name or "simulate")


def resolve_gains(args, scenario):
    """The scenario's gain changes, then the --gains file's values (only
    the keys it names)."""
    from ballbot_drake.control import ControllerGains
    gains = scenario.controller_gains()
    if args.gains is None:
        return gains
    try:
        loaded = ControllerGains.load_yaml(args.gains)
        keys = ControllerGains.from_yaml_fields(
            strict_yaml_load(dict, filename=args.gains))
        return dataclasses.replace(
            gains, **{key: getattr(loaded, key) for key in keys})
    except (OSError, ValueError, TypeError, RuntimeError) as e:
        raise CommandError(f"--gains: {e}") from e


def check_gains(gains, parameters, controller, source):
    """Refuses, before any planning, gains whose linearized closed loop is
    not stable (control.check_closed_loop_stable), naming ``source``."""
    from ballbot_drake.control import check_closed_loop_stable
    if controller not in ("pid", "lqr"):
        return
    try:
        check_closed_loop_stable(gains, parameters, controller, source)
    except ValueError as e:
        raise CommandError(str(e)) from e


def verdict(metrics, goal_tolerance, speed_tolerance):
    """Adds reached_goal, goal_error_m (replacing final_error_m) and
    final_speed_m_per_s; returns the summary's headline."""
    error = metrics.pop("final_error_m")
    speed = float(math.hypot(*metrics["final_velocity"]))
    reached = (not metrics["fell"] and error <= goal_tolerance
               and speed <= speed_tolerance)
    metrics.update(reached_goal=bool(reached), goal_error_m=error,
                   final_speed_m_per_s=speed)
    if metrics["fell"]:
        return f"FELL at t = {metrics['fell_at_s']:.2f} s"
    if reached:
        return f"REACHED the goal ({1e3 * error:.1f} mm off)"
    if error > goal_tolerance:
        return f"MISSED the goal by {100 * error:.1f} cm"
    return (f"MISSED the goal: still moving at {speed:.3f} m/s "
            f"({1e3 * error:.1f} mm off)")


def run_config(args, name, scenario, gains, plant_parameters):
    """The configuration actually run, for the JSON's "config"."""
    return {"scenario": name, **dataclasses.asdict(scenario),
            "gains": dataclasses.asdict(gains),
            "plant_parameters": dataclasses.asdict(plant_parameters),
            "gain_changes": scenario.gains, "params": args.params,
            "plant_params": args.plant_params, "gains_file": args.gains,
            "integrator": args.integrator, "accuracy": args.accuracy,
            "max_step_s": args.max_step,
            "fall_limit_deg": args.fall_limit_deg,
            "goal_tolerance_m": args.goal_tolerance,
            "speed_tolerance_m_per_s": args.speed_tolerance}


def simulate_command(args):
    """The simulate command (--fast: FAST_SIMULATOR_CONFIG) on --path;
    the JSON's config names the path run ("generated" or "separate")."""
    from pydrake.systems.analysis import SimulatorConfig
    from ballbot_drake.simulation import FAST_SIMULATOR_CONFIG, run_scenario
    if args.fast:
        args.integrator = FAST_SIMULATOR_CONFIG.integration_scheme
        args.accuracy = FAST_SIMULATOR_CONFIG.accuracy
        args.max_step = FAST_SIMULATOR_CONFIG.max_step_size
    check_output_directory("--plots", args.plots)
    check_output_file("--html", args.html)
    p = load_parameters("--params", args.params)
    name, scenario = resolve_scenario(args)
    base = load_parameters("--plant-params", args.plant_params) \
        if args.plant_params else p
    try:
        plant_p = scenario.plant_parameters(base)
    except ValueError as e:
        raise CommandError(f"plant_scale on --plant-params: {e}") from e
    gains = resolve_gains(args, scenario)
    check_gains(gains, p, scenario.controller,
                args.gains or f"scenario {name}" if name or args.gains
                else "the default gains")
    with status(f"planning ({scenario.profile}) and simulating",
                not args.json):
        metrics, result, plan = run_scenario(
            scenario, parameters=p, plant_parameters=plant_p, gains=gains,
            fall_limit_deg=args.fall_limit_deg,
            simulator_config=SimulatorConfig(
                integration_scheme=args.integrator, accuracy=args.accuracy,
                max_step_size=args.max_step),
            path=args.path,
            initial_states={"x": [0.0, math.radians(args.initial_lean_deg),
                                  0.0, 0.0]}
            if args.initial_lean_deg else None)
    for key in ("controller", "tracking", "feedforward", "profile"):
        metrics.pop(key, None)  # in "config"
    generated = metrics.pop("generated")
    headline = verdict(metrics, args.goal_tolerance, args.speed_tolerance)
    metrics["config"] = run_config(args, name, scenario, gains,
                                   plant_p)
    metrics["config"]["path"] = "generated" if generated else "separate"
    metrics["files"] = [str(f) for f in write_files(args, result, plan)]
    if args.json:
        print(json.dumps(metrics))
    else:
        print_run(headline, name, scenario, plan, metrics)
    return 0 if metrics["reached_goal"] else 1


def write_files(args, result, plan):
    """The figures (--plots) and the animation (--html) of a run; the
    paths written."""
    written = []
    if args.plots:
        from ballbot_drake.views import (
            plot_static_plan, save_figure, write_closed_loop_figures)
        written += write_closed_loop_figures(result, plan, args.plots)
        written.append(save_figure(plot_static_plan(
            plan.x, "Planned trajectories, x plane (paper Fig. 6)"),
            Path(args.plots) / "fig6_plan.png"))
    if args.html and "multibody_state" in result.plant_samples:
        from ballbot_drake.views import write_multibody_html
        written.append(write_multibody_html(result, args.html))
    elif args.html:
        from ballbot_drake.views import write_html_animation
        written.append(write_html_animation(result, args.html, plan=plan))
    return written


def print_run(headline, name, scenario, plan, metrics):
    """The simulate command's text summary; the first line is the
    verdict."""
    print(headline)
    print(f"{'scenario ' + name + ': ' if name else ''}"
          f"{scenario.describe()}; plan tf = {plan.tf:.2f} s")
    print(f"final position ({metrics['final_position'][0]:.4f}, "
          f"{metrics['final_position'][1]:.4f}) m, "
          f"{100 * metrics['goal_error_m']:.2f} cm from the goal; final "
          f"velocity ({metrics['final_velocity'][0]:.4f}, "
          f"{metrics['final_velocity'][1]:.4f}) m/s")
    print(f"peak lean {metrics['peak_lean_deg']:.3f} deg (per plane "
          f"{metrics['peak_plane_lean_deg'][0]:.3f}, "
          f"{metrics['peak_plane_lean_deg'][1]:.3f}), peak torque "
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


def check_montecarlo(args):
    """The montecarlo flags checked before any sample runs; returns the
    worker count to start and the results file."""
    workers = min(args.workers, args.samples)
    cap = WORKERS_PER_CPU * (os.cpu_count() or 1)
    if args.scheduler is None and workers > cap and not args.force:
        raise CommandError(
            f"--workers {args.workers} is above {WORKERS_PER_CPU} x the "
            f"{os.cpu_count()} CPUs ({cap}); pass --force to start them")
    if args.resume is not None and not Path(args.resume).is_file():
        raise CommandError(f"--resume: no results file {args.resume}")
    if args.results is not None and Path(args.results).exists():
        raise CommandError(f"--results: {args.results} exists; continue it "
                           f"with --resume or give a new file")
    results = args.resume or args.results
    check_output_file("--results" if args.results else "--resume", results)
    check_output_file("--histogram", args.histogram)
    if args.histogram and Path(args.histogram).suffix.lower() != ".png":
        raise CommandError(f"--histogram: {args.histogram} must end in "
                           f".png")
    return workers, results


def montecarlo_command(args):
    from ballbot_drake.analysis import MonteCarloSpec, montecarlo
    from ballbot_drake.parallel import terminal_progress
    workers, results = check_montecarlo(args)
    spec = MonteCarloSpec(success_radius_m=args.goal_tolerance,
                          sensor_noise=not args.no_sensor_noise)
    try:
        result = montecarlo(
            samples=args.samples, seed=args.seed, workers=workers,
            target=(args.x, args.y), spec=spec,
            progress=None if args.json else terminal_progress,
            scheduler=args.scheduler, sample_timeout=args.sample_timeout,
            results_file=results, resume=args.resume is not None,
            connect_timeout=args.connect_timeout, force_workers=args.force)
    except YamlInputError as e:  # the results file resumed
        raise CommandError(f"--resume: {e}") from e
    summary = montecarlo_summary(args, result, workers)
    if args.histogram:
        summary["histogram"] = write_histogram(args, spec, result)
    if args.json:
        print(json.dumps(summary))
    else:
        print_montecarlo(summary, spec)
    return 0 if summary["failed"] == 0 else 1


def montecarlo_summary(args, result, workers):
    errors = np.asarray(result["errors"], dtype=float)
    ran = errors[np.isfinite(errors)]
    stats = {"mean": np.mean, "median": np.median,
             "p95": lambda e: np.percentile(e, 95), "max": np.max}
    return {
        "samples": result["samples"], "seed": args.seed,
        "workers": workers, "target_m": [args.x, args.y],
        "success_rate": result["success_rate"],
        "fell": int(np.sum(result["fell"])),
        "failed": len(result.get("failed", {})),
        "final_error_m": {key: float(f(ran)) if ran.size else None
                          for key, f in stats.items()},
        "results": args.resume or args.results,
        "wall_time_s": result["wall_time_s"],
        "samples_per_s": result["samples"] / result["wall_time_s"],
    }


def write_histogram(args, spec, result):
    """The PNG of the final errors; the path written."""
    from ballbot_drake.views import pyplot, save_figure
    errors = np.asarray(result["errors"], dtype=float)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(100 * errors[np.isfinite(errors)],
            bins=min(40, max(5, args.samples // 5)))
    ax.axvline(100 * spec.success_radius_m, color="r", lw=1,
               label="success radius")
    ax.set_xlabel("final position error [cm]")
    ax.set_ylabel("samples")
    ax.set_title(f"Monte Carlo, {args.samples} samples, success "
                 f"{100 * result['success_rate']:.1f} %")
    ax.legend()
    return str(save_figure(fig, args.histogram))


def print_montecarlo(summary, spec):
    errors = summary["final_error_m"]
    x, y = summary["target_m"]
    spread = "no sample finished" if errors["median"] is None else (
        f"final error median {100 * errors['median']:.2f} cm, 95th "
        f"percentile {100 * errors['p95']:.2f} cm")
    print(f"(0, 0) -> ({x:g}, {y:g}) m, "
          f"{'with' if spec.sensor_noise else 'without'} sensor noise: "
          f"{summary['samples']} samples (seed {summary['seed']}): success "
          f"{100 * summary['success_rate']:.1f} % (within "
          f"{100 * spec.success_radius_m:g} cm, never fell), "
          f"{summary['fell']} fell, {summary['failed']} failed; {spread}; "
          f"{summary['samples_per_s']:.2f} samples/s")
    for key in ("results", "histogram"):
        if summary.get(key):
            print(f"wrote {summary[key]}")


def interrupted_message(args):
    """The one line printed on Ctrl-C: what was saved."""
    results = getattr(args, "resume", None) or getattr(args, "results",
                                                       None)
    if results and Path(results).is_file():
        with open(results, encoding="utf-8") as f:  # rows, not the run
            count = sum(1 for line in f if line.startswith('{"index"'))
        return f"interrupted; {count} samples saved in {results}"
    return "interrupted; nothing saved"
