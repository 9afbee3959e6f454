"""The simulate and montecarlo commands: the run their options describe
(defaults < --scenario or --config < explicit flags), its JSON "config"
(which --config reads back), the goal verdict, and their summaries."""

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np

from ballbot_drake import progress
from ballbot_drake.analysis.monte_carlo import MAX_WORKERS_PER_CPU
from ballbot_drake.cli_checks import (
    UNLIMITED_TORQUE, CommandError, check_output_directory,
    check_output_file, check_save)
from ballbot_drake.control import ControllerGains, UnstableGainsError
from ballbot_drake.model import (
    BallbotParameters, YamlInputError, strict_yaml_load)
from ballbot_drake.model.yaml_io import renamed_key
from ballbot_drake.simulation import (
    DEFAULT_SIMULATOR_CONFIG, FAST_SIMULATOR_CONFIG, GOAL_TOLERANCE,
    SPEED_TOLERANCE, Scenario, find_scenario, goal_verdict)
from ballbot_drake.simulation.runs import (
    FORMATS, goal_distance, load_run, run_labels, settling_metrics)

#: flag (argparse dest) -> the Scenario field it overrides.
SCENARIO_FLAGS = {
    "x": "target_x_m", "y": "target_y_m", "controller": "controller",
    "profile": "profile", "max_lean_deg": "max_lean_deg",
    "settle": "settle_s", "torque_limit": "torque_limit_Nm",
    "feedforward": "feedforward", "plant": "plant",
    "floor_friction": "floor_friction", "log_period": "log_period_s"}

#: The run options' defaults (argparse dest -> value; the flags default
#: to None: then the --config's value, else this) and their "config" key.
RUN_DEFAULTS = {
    "integrator": DEFAULT_SIMULATOR_CONFIG.integration_scheme,
    "accuracy": DEFAULT_SIMULATOR_CONFIG.accuracy,
    "max_step": DEFAULT_SIMULATOR_CONFIG.max_step_size,
    "fall_limit_deg": 30.0, "goal_tolerance": GOAL_TOLERANCE,
    "speed_tolerance": SPEED_TOLERANCE, "initial_lean_deg": 0.0,
    "path": "auto"}
CONFIG_KEYS = {
    "integrator": "integrator", "accuracy": "accuracy",
    "max_step": "max_step_s", "fall_limit_deg": "fall_limit_deg",
    "goal_tolerance": "goal_tolerance_m",
    "speed_tolerance": "speed_tolerance_m_per_s",
    "initial_lean_deg": "initial_lean_deg", "path": "path"}
#: The files a run was read from, as the "config" names them.
FILE_KEYS = {"params": "params", "plant_params": "plant_params",
             "gains": "gains_file"}

#: Above this gap between logged samples (s) the text summary says the
#: peaks are of coarse samples (the defaults step at most 0.1 s).
COARSE_SAMPLES_S = 0.11


@dataclasses.dataclass
class Run:
    """What simulate, montecarlo and sweep run: the scenario (its name or
    None), the gains, the planner's and controllers' model
    (``parameters``), the simulated robot, the options (RUN_DEFAULTS'
    names), allow_unstable and the files read."""
    name: object
    scenario: Scenario
    gains: ControllerGains
    parameters: BallbotParameters
    plant_parameters: BallbotParameters
    options: dict
    allow_unstable: bool = False
    files: dict = dataclasses.field(default_factory=dict)

    def simulator_config(self):
        from pydrake.systems.analysis import SimulatorConfig
        return SimulatorConfig(
            integration_scheme=self.options["integrator"],
            accuracy=self.options["accuracy"],
            max_step_size=self.options["max_step"])

    def config(self):
        """The JSON "config": every value the run used (gains as their
        YAML file has them, angles in deg), which --config reads back."""
        return {"scenario": self.name, **dataclasses.asdict(self.scenario),
                "gains": self.gains.to_yaml_fields(),
                "gain_changes": self.scenario.gains,
                "parameters": dataclasses.asdict(self.parameters),
                "plant_parameters": dataclasses.asdict(
                    self.plant_parameters),
                **{key: self.files.get(dest)
                   for dest, key in FILE_KEYS.items()},
                **{CONFIG_KEYS[dest]: value
                   for dest, value in self.options.items()},
                "allow_unstable": self.allow_unstable}


def load_parameters(flag, filename):
    if filename is None:
        return BallbotParameters()
    try:
        return BallbotParameters.load_yaml(filename)
    except (OSError, ValueError) as e:
        raise CommandError(f"{flag}: {e}") from e


def read_config(filename):
    """A Run of a --config file: a simulate --json's "config" or the whole
    output holding it (JSON or YAML), or a run simulate saved (.npz or
    .csv: the config in its metadata); CommandError naming the file and
    the bad key."""
    try:
        suffix = Path(filename).suffix.lower()
        if suffix in FORMATS:
            data = load_run(filename).config
            if "target_x_m" not in data:  # saved from Python, or navigate
                raise ValueError("not a run saved by simulate (its config "
                                 "has no target_x_m)")
        elif suffix == ".json":
            with open(filename, encoding="utf-8") as f:
                data = json.load(f)
        else:
            data = strict_yaml_load(dict, filename=filename)
        data = dict(data.get("config", data))
        names = {f.name for f in dataclasses.fields(Scenario)}
        known = names | {"scenario", "gain_changes", "parameters",
                         "plant_parameters", "allow_unstable",
                         *FILE_KEYS.values(), *CONFIG_KEYS.values()}
        unknown = sorted(set(data) - known)
        if renamed_key(Scenario, unknown):
            raise ValueError(renamed_key(Scenario, unknown))
        if unknown:
            raise ValueError(f"unknown keys {unknown}")
        scenario = Scenario(**{
            **{key: data[key] for key in names - {"gains"} if key in data},
            "gains": data.get("gain_changes", {})})
        # A config's gains are a run's whole set: one written before the
        # tracking loop had its braking curve ran the linear law.
        gains = ControllerGains(**{"braking_share": 0.0, **data[
            "gains"]}) if "gains" in data else scenario.controller_gains()
        parameters = BallbotParameters(**data.get("parameters", {}))
        options = {dest: data.get(key, RUN_DEFAULTS[dest])
                   for dest, key in CONFIG_KEYS.items()}
        plant = BallbotParameters(**data["plant_parameters"]) \
            if "plant_parameters" in data \
            else scenario.plant_parameters(parameters)
    except (OSError, ValueError, TypeError, AttributeError) as e:
        raise CommandError(f"--config {filename}: {e}") from e
    return Run(data.get("scenario"), scenario.check(f"--config {filename}"),
               gains, parameters, plant, options,
               bool(data.get("allow_unstable", False)),
               {dest: data.get(key) for dest, key in FILE_KEYS.items()})


def resolve_run(args):
    """The Run of parsed options: the defaults or the --config's, then
    the --scenario's values, then every flag given explicitly."""
    if getattr(args, "fast", False):
        args.integrator = FAST_SIMULATOR_CONFIG.integration_scheme
        args.accuracy = FAST_SIMULATOR_CONFIG.accuracy
        args.max_step = FAST_SIMULATOR_CONFIG.max_step_size
    base = read_config(args.config) if args.config else Run(
        None, Scenario(), None, BallbotParameters(), None,
        dict(RUN_DEFAULTS))
    options = {dest: value if getattr(args, dest, None) is None
               else getattr(args, dest)
               for dest, value in base.options.items()}
    parameters = load_parameters("--params", args.params) \
        if args.params else base.parameters
    name, scenario = resolve_scenario(args, base)
    plant = base.plant_parameters
    # --params is the default simulated robot too: a config's plant
    # follows it unless that plant came from a --plant-params file.
    follows = args.params and not base.files.get("plant_params")
    if plant is None or args.plant_params or args.scenario or follows:
        start = load_parameters("--plant-params", args.plant_params) \
            if args.plant_params else parameters
        try:
            plant = scenario.plant_parameters(start)
        except ValueError as e:
            raise CommandError(f"plant_scale on --plant-params: {e}") from e
    gains = resolve_gains(args, base.gains or scenario.controller_gains())
    files = {dest: getattr(args, dest) or base.files.get(dest)
             for dest in FILE_KEYS}
    return Run(name, scenario, gains, parameters, plant, options,
               args.allow_unstable or base.allow_unstable, files)


def resolve_scenario(args, base):
    """(name or None, the Scenario to run): ``base``'s (a Run), or the
    --scenario file's values, then every flag given explicitly."""
    name, scenario = base.name, base.scenario
    if args.scenario is not None:
        try:
            name, scenario = find_scenario(args.scenario)
        except ValueError as e:
            raise CommandError(f"--scenario: {e}") from e
    given = {field: getattr(args, flag, None)
             for flag, field in SCENARIO_FLAGS.items()
             if getattr(args, flag, None) is not None}
    if given.get("torque_limit_Nm") == UNLIMITED_TORQUE:
        given["torque_limit_Nm"] = None  # the paper's unlimited drive
    if args.no_tracking:
        given["tracking"] = False
    scenario = dataclasses.replace(scenario, **given)
    if scenario.controller != "pid" and not scenario.tracking:
        raise CommandError("--no-tracking applies to --controller pid")
    if "floor_friction" in given and scenario.plant != "multibody":
        raise CommandError(f"--floor-friction applies to --plant "
                           f"multibody (the {scenario.plant} plant rolls "
                           f"without slip)")
    return name, scenario.check(name or "simulate")


def resolve_gains(args, gains):
    """``gains``, then the --gains file's values (only the keys it
    names)."""
    if args.gains is None:
        return gains
    try:
        loaded = ControllerGains.load_yaml(args.gains)
        keys = strict_yaml_load(dict, filename=args.gains)
        return dataclasses.replace(
            gains, **{key: getattr(loaded, key) for key in keys})
    except (OSError, ValueError, TypeError, RuntimeError) as e:
        raise CommandError(f"--gains: {e}") from e


def unstable_refusal(run, error):
    """The CommandError of gains the library refused (UnstableGainsError),
    naming where they came from."""
    source = run.files.get("gains") or (
        f"scenario {run.name}" if run.name else "the default gains")
    return CommandError(f"{source}: {error}; --allow-unstable runs them")


def verdict(metrics, target, goal_tolerance, speed_tolerance):
    """Adds reached_goal, goal_error_m (replacing final_error_m) and
    final_speed_m_per_s (simulation.goal_verdict); returns the
    summary's headline."""
    metrics.pop("final_error_m")
    metrics.update(goal_verdict(metrics, target, goal_tolerance,
                                speed_tolerance))
    error, speed = metrics["goal_error_m"], metrics["final_speed_m_per_s"]
    if metrics["fell"]:
        return f"FELL at t = {metrics['fell_at_s']:.2f} s"
    if metrics["reached_goal"]:
        return f"REACHED the goal ({1e3 * error:.1f} mm off)"
    if error > goal_tolerance:
        return f"MISSED the goal by {100 * error:.1f} cm"
    return (f"MISSED the goal: still moving at {speed:.3f} m/s "
            f"({1e3 * error:.1f} mm off)")


def simulate_command(args):
    """The simulate command on --path; the JSON's config names the path
    run ("generated" or "separate")."""
    from ballbot_drake.simulation import run_scenario
    check_output_directory("--plots", args.plots)
    check_output_file("--html", args.html)
    check_save("--save", args.save)
    run = resolve_run(args)
    lean = run.options["initial_lean_deg"]
    try:
        with progress.status(f"planning ({run.scenario.profile})") as line:
            metrics, result, plan = run_scenario(
                run.scenario, parameters=run.parameters,
                plant_parameters=run.plant_parameters, gains=run.gains,
                fall_limit_deg=run.options["fall_limit_deg"],
                simulator_config=run.simulator_config(),
                path=run.options["path"], allow_unstable=run.allow_unstable,
                initial_states={"x": [0.0, math.radians(lean), 0.0, 0.0]}
                if lean else None,
                progress=line.counter("simulating", unit="s"))
    except UnstableGainsError as e:
        raise unstable_refusal(run, e) from e
    for key in ("controller", "tracking", "feedforward", "profile"):
        metrics.pop(key, None)  # in "config"
    generated = metrics.pop("generated")
    headline = verdict(metrics, run.scenario.target,
                       run.options["goal_tolerance"],
                       run.options["speed_tolerance"])
    metrics.update(settling_metrics(result, run.options["goal_tolerance"]))
    result.metrics = dict(metrics)
    result.config = run.config()
    result.config["path"] = "generated" if generated else "separate"
    metrics["config"] = result.config
    metrics["files"] = [str(f) for f in write_files(args, result, plan)]
    if args.json:
        print(json.dumps(metrics))
    else:
        print_run(headline, run.name, run.scenario, plan, metrics)
    return 0 if metrics["reached_goal"] else 1


def write_files(args, result, plan):
    """The figures (--plots) and the animation (--html) of a run; the
    paths written."""
    written = [result.save(args.save)] if args.save else []
    if args.plots:
        from ballbot_drake.views import (
            plot_static_plan, save_figure, write_closed_loop_figures)
        written += write_closed_loop_figures(result, args.plots)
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
    print(f"final position ({metrics['final_position_m'][0]:.4f}, "
          f"{metrics['final_position_m'][1]:.4f}) m, "
          f"{100 * metrics['goal_error_m']:.2f} cm from the goal; final "
          f"velocity ({metrics['final_velocity_m_per_s'][0]:.4f}, "
          f"{metrics['final_velocity_m_per_s'][1]:.4f}) m/s")
    print(f"peak lean {metrics['peak_lean_deg']:.3f} deg (per plane "
          f"{metrics['peak_plane_lean_deg'][0]:.3f}, "
          f"{metrics['peak_plane_lean_deg'][1]:.3f}), peak torque "
          f"{metrics['peak_torque_Nm']:.2f} N m, peak compensation "
          f"{metrics['peak_compensation_deg']:.3f} deg; simulated "
          f"{metrics['sim_time_s']:.1f} s in "
          f"{metrics['wall_time_s']:.2f} s")
    settled = metrics["settled_at_s"]
    print(f"settling: RMS distance from the goal after the plan "
          f"{1e3 * metrics['settle_rms_error_m']:.2f} mm; "
          + ("never settled within the goal tolerance" if settled is None
             else f"within the goal tolerance from t = {settled:.2f} s"))
    if "peak_friction_demand" in metrics:
        print(f"floor: peak friction demand "
              f"{metrics['peak_friction_demand']:.3f} (mu = "
              f"{metrics['floor_friction']:g}), peak slip "
              f"{metrics['peak_slip_speed_m_per_s']:.4f} m/s"
              f"{' (SLIPPED)' if metrics['slipped'] else ''}, peak yaw "
              f"{metrics['peak_yaw_deg']:.2e} deg")
    period = metrics["config"]["log_period_s"]
    if metrics["max_sample_interval_s"] > COARSE_SAMPLES_S:
        print((f"note: logged every {period:g} s" if period else
               f"note: logged at the integrator's steps, up to "
               f"{metrics['max_sample_interval_s']:.2f} s apart") +
              "; the peaks and figures are of those samples (the default "
              "integrator settings sample finely)")
    for f in metrics["files"]:
        print(f"wrote {f}")


def check_montecarlo(args):
    """The montecarlo flags checked before any sample runs; returns the
    worker count to start and the results file."""
    workers = min(args.workers, args.samples)
    cap = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if args.scheduler is None and workers > cap and not args.force:
        raise CommandError(
            f"--workers {args.workers} is above {MAX_WORKERS_PER_CPU} x the "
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
    """The montecarlo command: the run's options (resolve_run) under
    sampled plants, leans and noise."""
    from ballbot_drake.analysis import MonteCarloSpec, montecarlo
    workers, results = check_montecarlo(args)
    run = resolve_run(args)
    spec = MonteCarloSpec(success_radius_m=run.options["goal_tolerance"],
                          sensor_noise=not args.no_sensor_noise,
                          path=run.options["path"])
    try:
        with progress.bar(args.samples, "samples") as bar:
            result = montecarlo(
                samples=args.samples, seed=args.seed, workers=workers,
                spec=spec, scenario=run.scenario, gains=run.gains,
                parameters=run.parameters,
                plant_parameters=run.plant_parameters,
                fall_limit_deg=run.options["fall_limit_deg"],
                allow_unstable=run.allow_unstable,
                progress=progress.counted(bar), scheduler=args.scheduler,
                sample_timeout=args.sample_timeout, results_file=results,
                resume=args.resume is not None,
                connect_timeout=args.connect_timeout,
                force_workers=args.force)
    except UnstableGainsError as e:
        raise unstable_refusal(run, e) from e
    except YamlInputError as e:  # the results file resumed
        raise CommandError(f"--resume: {e}") from e
    summary = montecarlo_summary(args, result, workers, run)
    if args.histogram:
        summary["histogram"] = write_histogram(args, spec, result)
    if args.json:
        print(json.dumps(summary))
    else:
        print_montecarlo(summary, spec)
    return 0 if summary["failed"] == 0 else 1


#: The "config" keys a Monte Carlo does not use (its samples' integration
#: is sample_runner.sample_settings', their leans sampled).
MONTECARLO_UNUSED = ("integrator", "accuracy", "max_step_s",
                     "speed_tolerance_m_per_s", "initial_lean_deg")


def montecarlo_summary(args, result, workers, run):
    errors = np.asarray(result["errors"], dtype=float)
    ran = errors[np.isfinite(errors)]
    stats = {"mean": np.mean, "median": np.median,
             "p95": lambda e: np.percentile(e, 95), "max": np.max}
    return {
        "samples": result["samples"], "seed": args.seed,
        "workers": workers, "target_m": list(run.scenario.target),
        "success_rate": result["success_rate"],
        "fell": int(np.sum(result["fell"])),
        "failed": len(result.get("failed", {})),
        "final_error_m": {key: float(f(ran)) if ran.size else None
                          for key, f in stats.items()},
        "results": args.resume or args.results,
        "wall_time_s": result["wall_time_s"],
        "samples_per_s": result["samples"] / result["wall_time_s"],
        "config": {key: value for key, value in run.config().items()
                   if key not in MONTECARLO_UNUSED},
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


#: compare's columns: (metric key, header, scale, format).
COMPARE_COLUMNS = (
    ("reached_goal", "reached", None, "{}"),
    ("goal_error_m", "goal error mm", 1e3, "{:.2f}"),
    ("settle_rms_error_m", "settle RMS mm", 1e3, "{:.2f}"),
    ("settled_at_s", "settled at s", 1.0, "{:.2f}"),
    ("peak_lean_deg", "peak lean deg", 1.0, "{:.3f}"),
    ("peak_torque_Nm", "peak torque N m", 1.0, "{:.2f}"),
    ("fell", "fell", None, "{}"))


def compare_command(args):
    """The compare command: the saved runs' metrics side by side (the
    settling metrics and the final distance from the goal computed where
    a run lacks them), and with --plots
    their Fig. 8-10 and torque overlaid."""
    check_output_directory("--plots", args.plots)
    if args.labels is not None and len(args.labels) != len(args.runs):
        raise CommandError(f"--labels: {len(args.labels)} labels for "
                           f"{len(args.runs)} runs")
    runs = [load_run(filename) for filename in args.runs]
    labels = args.labels or run_labels(
        [run.config for run in runs], names=[Path(f).stem
                                             for f in args.runs])
    rows = []
    for filename, label, run in zip(args.runs, labels, runs):
        metrics = {**settling_metrics(run, run.config.get(
            "goal_tolerance_m", GOAL_TOLERANCE)),
            "goal_error_m": float(goal_distance(run)[1][-1]),
            **run.metrics}
        rows.append({"label": label, "file": filename, **{
            key: metrics.get(key) for key, *_ in COMPARE_COLUMNS}})
    files = []
    if args.plots:
        from ballbot_drake.views import write_closed_loop_figures
        files = [str(f) for f in write_closed_loop_figures(
            runs, args.plots, labels=labels, names=(
                "fig8_body_tracking", "fig9_ball_tracking",
                "fig10_floor_path", "torque"))]
    if args.json:
        print(json.dumps({"runs": rows, "files": files}))
        return 0
    table = [["run"] + [header for _, header, *_ in COMPARE_COLUMNS]] + [
        [row["label"]] + [_cell(row[key], scale, form)
                          for key, _, scale, form in COMPARE_COLUMNS]
        for row in rows]
    widths = [max(len(line[i]) for line in table)
              for i in range(len(table[0]))]
    for line in table:
        print("  ".join(cell.ljust(w) if i == 0 else cell.rjust(w)
                        for i, (cell, w) in enumerate(zip(line, widths))))
    for f in files:
        print(f"wrote {f}")
    return 0


def _cell(value, scale, form):
    if value is None:
        return "-"
    return form.format(value * scale if scale is not None else value)
