"""Runs as data: SimulationResult, the logs and summary of a run, written
to and read back from a file (save_run, load_run), its settling metrics,
the labels that tell several runs apart (run_labels) and the line that
says what made them (made_by).

A saved run holds ``t_s`` (the sample times, s) and every logged signal
row of every plane as an array named ``<plane>_<row>_<unit>`` (the rows
and units of LOGGED_ROWS, e.g. ``x_phi_rad``, ``y_torque_Nm``), each as
long as ``t_s``, and ``metadata``: the run's JSON (format, planes and
signals, config, metrics, the simulated robot's parameters, goal_m,
plan_end_s and the package and Drake versions).  In a ``.npz`` (numpy)
``metadata`` is a 0-d string array; a ``.csv`` has the metadata JSON on
its first line after ``# ``, the array names on the second and one row
per sample after, numbers written with 17 significant digits (so a
load gives back the saved floats).  The plants' own logs (plant_samples,
the multibody plant's contact log) are not saved.
"""

import collections
import dataclasses
import importlib.metadata
import io
import json
import math
import typing
import zipfile
from pathlib import Path

import numpy as np

from ballbot_drake.model import PLANES, BallbotParameters
from ballbot_drake.model.files import write_file

#: logged signal -> its rows as (name, unit suffix): the saved arrays.
LOGGED_ROWS = {
    "state": (("theta", "rad"), ("phi", "rad"),
              ("thetadot", "rad_per_s"), ("phidot", "rad_per_s")),
    "torque": (("torque", "Nm"),),
    "phi_plan": (("phi_plan", "rad"), ("phidot_plan", "rad_per_s")),
    "theta_plan": (("theta_plan", "rad"), ("thetadot_plan", "rad_per_s")),
    "phi_desired": (("phi_desired", "rad"),
                    ("phidot_desired", "rad_per_s")),
    "phi_compensation": (("phi_compensation", "rad"),),
}
#: The file formats save_run writes (by the file's suffix).
FORMATS = (".npz", ".csv")
#: The metadata's format version.
FORMAT_VERSION = 1


class FloorMotion(typing.NamedTuple):
    """The ball centre's floor coordinate in one plane over the samples:
    position (m) and velocity (m/s), r (theta + phi) and its rate."""
    position: np.ndarray
    velocity: np.ndarray


@dataclasses.dataclass(repr=False)
class SimulationResult:
    """Logs and the summary of a closed-loop run.

    Per plane ("x": the pitch plane, "y": the roll plane), every array
    over the same sample times of the loop's one logger:

    - times[plane]: (n,) sample times, s.
    - states[plane]: (4, n) [theta, phi, thetadot, phidot], rad and
      rad/s (theta: the ball's angle, phi: the body's lean).
    - torques[plane]: (n,) the applied motor torque, N m.
    - logs[plane]: {signal: (times, (rows, n) data)} of every logged
      signal: "state", "torque", "phi_plan" [phi_p, phidot_p],
      "theta_plan" [theta_p, thetadot_p], and with the PID cascade
      "phi_desired" [phi_d, phidot_d] and (tracking) "phi_compensation"
      [phi_c]; rad, rad/s and N m (simulation.runs.LOGGED_ROWS).

    metrics: the JSON summary (simulate's docstring); parameters: the
    simulated robot; config: the run's configuration as JSON (simulate's
    loop, plant and integrator settings; the CLI's full "config"); goal_m:
    [x, y] the plan's end on the floor (m); plan_end_s: the plan's end
    (s), where the settle window starts; plant_samples: name -> (times,
    data) from the plants' own logs (floor_samples; not saved by save()).
    floor_position(plane) gives (position m, velocity m/s) = r (theta +
    phi), r (thetadot + phidot).  save(path) writes the run as .npz or
    .csv (simulation.runs.save_run; load_run reads it back).
    """
    times: dict
    states: dict
    torques: dict
    logs: dict
    metrics: dict
    parameters: BallbotParameters
    plant_samples: dict = dataclasses.field(default_factory=dict)
    config: dict = dataclasses.field(default_factory=dict)
    goal_m: list = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    plan_end_s: float = 0.0

    @property
    def r(self):
        return self.parameters.r

    def floor_position(self, plane):
        """The FloorMotion (position m, velocity m/s) of ``plane``."""
        x = self.states[plane]
        return FloorMotion(self.r * (x[0] + x[1]), self.r * (x[2] + x[3]))

    def save(self, filename):
        """Writes the run to ``filename`` (.npz or .csv, atomically);
        returns the path (simulation.runs.save_run)."""
        return save_run(self, filename)

    def __repr__(self):
        t = next(iter(self.times.values()), np.zeros(0))
        span = f"{t[0]:g}..{t[-1]:g} s" if t.size else "no samples"
        return (f"SimulationResult(planes={list(self.states)}, {t.size} "
                f"samples over {span}, plant="
                f"{self.config.get('plant')!r}, controller="
                f"{self.config.get('controller')!r}, fell="
                f"{self.metrics.get('fell')})")


def versions():
    """The package's and Drake's versions ("unknown" for one that is not
    installed, e.g. the package run from a source tree)."""
    return {name: package_version(name) for name in ("ballbot_drake",
                                                      "drake")}


def package_version(name="ballbot_drake"):
    """The installed version of ``name``, or "unknown"."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def run_arrays(result):
    """{name: array} of a run: ``t_s`` and ``<plane>_<row>_<unit>`` of
    every logged row (LOGGED_ROWS); ValueError naming a signal without
    units or planes logged at different times."""
    planes = list(result.logs)
    t = result.times[planes[0]]
    arrays = {"t_s": np.asarray(t, dtype=float)}
    for plane in planes:
        for signal, (times, data) in result.logs[plane].items():
            if signal not in LOGGED_ROWS:
                raise ValueError(f"logged signal {signal!r} has no saved "
                                 f"rows and units (runs.LOGGED_ROWS)")
            if not np.array_equal(times, t):
                raise ValueError(f"signal {plane}/{signal} is not logged at "
                                 f"the run's sample times")
            for (row, unit), values in zip(LOGGED_ROWS[signal], data):
                arrays[f"{plane}_{row}_{unit}"] = np.asarray(values, float)
    return arrays


def run_metadata(result):
    """The JSON-ready metadata of a run (the module docstring)."""
    return {"format": FORMAT_VERSION,
            "signals": {plane: list(logs)
                        for plane, logs in result.logs.items()},
            "config": result.config, "metrics": result.metrics,
            "parameters": dataclasses.asdict(result.parameters),
            "goal_m": list(result.goal_m), "plan_end_s": result.plan_end_s,
            "versions": versions()}


def run_format(filename):
    """The format (".npz" or ".csv", FORMATS) a run is saved in by its
    name's suffix; ValueError naming the file otherwise."""
    suffix = Path(filename).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"{filename}: a run is saved as one of {FORMATS}, "
                         f"got {suffix or 'no suffix'!r}")
    return suffix


def save_run(result, filename):
    """Writes a SimulationResult to ``filename`` (.npz or .csv, the module
    docstring), atomically; returns the path."""
    suffix = run_format(filename)
    arrays = run_arrays(result)
    metadata = json.dumps(run_metadata(result))
    if suffix == ".npz":
        return write_file(filename, lambda f: np.savez(
            f, metadata=np.array(metadata), **arrays))
    text = io.StringIO()
    text.write(f"# {metadata}\n{','.join(arrays)}\n")
    np.savetxt(text, np.column_stack(list(arrays.values())), delimiter=",",
               fmt="%.17g")
    return write_file(filename, text.getvalue())


def _read(filename):
    """(metadata dict, {name: array}) of a saved run."""
    if run_format(filename) == ".npz":
        with np.load(filename, allow_pickle=False) as data:
            if "metadata" not in data:
                raise ValueError("no 'metadata' entry")
            return (json.loads(str(data["metadata"])),
                    {name: data[name] for name in data.files
                     if name != "metadata"})
    with open(filename, encoding="utf-8") as f:
        first, header = f.readline(), f.readline()
        if not first.startswith("# "):
            raise ValueError("the first line is not '# ' and the metadata "
                             "JSON")
        values = np.loadtxt(io.StringIO(f.read()), delimiter=",", ndmin=2)
    names = header.strip().split(",")
    return json.loads(first[2:]), dict(zip(names, values.T))


def load_run(filename):
    """The SimulationResult saved in ``filename`` by save_run: its logs,
    states and torques rebuilt from the arrays, its config, metrics,
    parameters, goal and plan end from the metadata.  ValueError naming
    the file and the fault for one that is not a saved run (OSError for
    one that cannot be read)."""
    try:
        metadata, arrays = _read(filename)
        t = arrays["t_s"]
        logs = {plane: {signal: (t, np.vstack([
            arrays[f"{plane}_{row}_{unit}"]
            for row, unit in LOGGED_ROWS[signal]])) for signal in signals}
            for plane, signals in metadata["signals"].items()}
        return SimulationResult(
            times={plane: t for plane in logs},
            states={plane: signals["state"][1] for plane, signals in
                    logs.items()},
            torques={plane: signals["torque"][1][0] for plane, signals in
                     logs.items()},
            logs=logs, metrics=metadata["metrics"],
            parameters=BallbotParameters(**metadata["parameters"]),
            config=metadata["config"], goal_m=metadata["goal_m"],
            plan_end_s=metadata["plan_end_s"])
    except (KeyError, TypeError, ValueError, zipfile.BadZipFile) as e:
        what = f"missing {e}" if isinstance(e, KeyError) else str(e)
        raise ValueError(f"{filename}: not a saved run: {what}") from e


def goal_distance(result):
    """(times s, distance m) of the ball from the run's goal_m on the
    floor."""
    planes = list(result.states)
    t = result.times[planes[0]]
    squares = sum((result.floor_position(plane)[0]
                   - result.goal_m[PLANES.index(plane)]) ** 2
                  for plane in planes)
    return t, np.sqrt(squares)


def settling_metrics(result, tolerance_m):
    """settle_rms_error_m: the RMS distance from the goal (m) over the
    settle window, from the plan's end to the run's end, weighted by time
    (trapezoidal; the one sample's distance in a window of one instant);
    settled_at_s: the first sample time from which the distance stays
    within ``tolerance_m`` to the end (None if it ends outside it or
    the run fell)."""
    if not (isinstance(tolerance_m, (int, float)) and tolerance_m > 0):
        raise ValueError(f"tolerance_m must be > 0 m, got {tolerance_m!r}")
    t, d = goal_distance(result)
    window = t >= result.plan_end_s
    if not window.any():  # the run ended (fell) before the plan did
        window = t >= t[-1]
    tw, dw = t[window], d[window]
    span = tw[-1] - tw[0]
    squares = dw ** 2
    rms = math.sqrt(np.sum(0.5 * (squares[1:] + squares[:-1])
                           * np.diff(tw)) / span) if span > 0 else \
        float(dw[-1])
    outside = np.flatnonzero(d > tolerance_m)
    if result.metrics.get("fell") or (outside.size and
                                      outside[-1] == t.size - 1):
        settled = None
    else:
        settled = float(t[outside[-1] + 1] if outside.size else t[0])
    return {"settle_rms_error_m": float(rms), "settled_at_s": settled}


#: The slip speed (m/s) above which a run is flagged as slipping: SAP's
#: regularized friction lets a rolling ball creep at well under 1 mm/s.
SLIP_THRESHOLD = 0.01


def traction_metrics(contact_force, slip_velocity, times=None, *,
                     slip_threshold=SLIP_THRESHOLD):
    """The traction a run needed, from the logged "contact_force" (3, n)
    [N] and "slip_velocity" (2, n) [m/s] outputs of the contact variant:

    - peak_friction_demand: max |tangential| / normal force over the
      samples in contact (the floor friction coefficient the run needs);
    - peak_slip_speed_m_per_s, slipped (peak above slip_threshold) and,
      with ``times``, slip_time_s, the time spent above it.
    """
    force = np.asarray(contact_force, dtype=float)
    slip = np.asarray(slip_velocity, dtype=float)
    if force.ndim != 2 or force.shape[0] != 3 or slip.ndim != 2 or \
            slip.shape[0] != 2:
        raise ValueError(f"expected contact_force (3, n) and slip_velocity "
                         f"(2, n), got {force.shape} and {slip.shape}")
    in_contact = force[2] > 0.0
    demand = np.hypot(force[0, in_contact], force[1, in_contact]) \
        / force[2, in_contact]
    speed = np.hypot(slip[0], slip[1])
    metrics = {
        "peak_friction_demand": float(np.max(demand, initial=0.0)),
        "peak_slip_speed_m_per_s": float(np.max(speed, initial=0.0)),
        "slipped": bool(np.any(speed > slip_threshold))}
    if times is not None:
        dt = np.diff(np.asarray(times, dtype=float), append=times[-1])
        metrics["slip_time_s"] = float(np.sum(dt[speed > slip_threshold]))
    return metrics


def floor_metrics(plant, record):
    """What a run did on the floor, from a plant's floor_record (None:
    {}): the true final ball position [x, y] and velocity (the planar
    metrics read the encoder, which counts slip as motion), final and
    peak |yaw| (deg), traction_metrics, the floor friction and
    "multibody_parameters", the plant's MultibodyParameters (a dict, so
    a replay draws the same geometry)."""
    if record is None:
        return {}
    position = record["position"]
    yaw = np.degrees(record["yaw"][0])
    multibody = plant.multibody_parameters
    return {"final_position_m": position[:2, -1].tolist(),
            "final_velocity_m_per_s": position[2:, -1].tolist(),
            "final_yaw_deg": float(yaw[-1]),
            "peak_yaw_deg": float(np.max(np.abs(yaw))),
            "floor_friction": multibody.floor_friction,
            "multibody_parameters": dataclasses.asdict(multibody),
            **traction_metrics(record["contact_force"],
                               record["slip_velocity"], record["t_s"])}


def floor_samples(record):
    """A floor_record's samples for SimulationResult.plant_samples:
    {"multibody_state": (times, states), "ball_centre": (times, [x, y,
    xdot, ydot])} ({} for None)."""
    if record is None:
        return {}
    return {"multibody_state": (record["t_s"], record["multibody_state"]),
            "ball_centre": (record["t_s"], record["position"])}


def _flatten(config, prefix=""):
    """{key path: leaf value} of a nested config (lists are leaves, empty
    mappings nothing)."""
    out = {}
    for key, value in config.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _text(value):
    if isinstance(value, float):
        return f"{value:g}"
    return json.dumps(value) if isinstance(value, list) else str(value)


#: Config keys a label leaves out: file names (their contents are in the
#: config) and the path, which follows from the plant.
UNLABELLED = ("gains_file", "params", "plant_params", "path")


def config_differences(configs):
    """The key paths whose values differ between the configs, one per
    last part ("gains.balance_kp" rather than "gain_changes.balance_kp":
    a key every config has before one some lack), UNLABELLED left out."""
    flat = [_flatten(config) for config in configs]
    keys = list(dict.fromkeys(key for f in flat for key in f))
    chosen = {}
    for key in keys:
        name = key.rsplit(".", 1)[-1]
        if name in UNLABELLED or len({json.dumps(f.get(key), default=str)
                                      for f in flat}) < 2:
            continue
        if name not in chosen or (all(key in f for f in flat) and not all(
                chosen[name] in f for f in flat)):
            chosen[name] = key
    return list(chosen.values())


def run_labels(configs, names=None):
    """A label per config: "key=value" of the keys whose values differ
    between the configs (config_differences, by the last part of a
    nested key), each config's differences from the most common value
    (all of them for a config that has the most common value of each);
    ``names`` (default "run 1", "run 2", ...) where nothing differs."""
    names = names or [f"run {i + 1}" for i in range(len(configs))]
    keys = config_differences(configs)
    if not keys:
        return list(names)
    flat = [_flatten(config) for config in configs]
    texts = [{key: _text(f.get(key)) for key in keys} for f in flat]
    common = {key: collections.Counter(t[key] for t in texts).most_common(
        1)[0][0] for key in keys}
    labels = []
    for t in texts:
        shown = [key for key in keys if t[key] != common[key]] or keys
        labels.append(", ".join(f"{key.rsplit('.', 1)[-1]}={t[key]}"
                                for key in shown))
    return labels


def as_list(runs):
    """One run or a list or tuple of runs, as a list."""
    return list(runs) if isinstance(runs, (list, tuple)) else [runs]


_CONTROLLER_LABEL = {"pid": "PID cascade", "lqr": "LQR", "none":
                     "open loop (Eq. 14 torque)", "custom": "custom"}


def made_by(runs):
    """What made the runs, for a title: "<plant> plant, <controller>"
    from each run's config (the distinct ones, "; " between)."""
    texts = []
    for run in as_list(runs):
        config = run.config
        plant = config.get("plant", "?")
        controller = _CONTROLLER_LABEL.get(config.get("controller"),
                                           config.get("controller", "?"))
        if plant == "multibody" and config.get("controller") == "pid":
            controller = "digital " + controller
        if config.get("controller") == "pid" and not config.get(
                "tracking", True):
            controller += " without tracking"
        if config.get("feedforward"):
            controller += " + feedforward"
        texts.append(f"{plant.replace('_', '-')} plant, {controller}")
    return "; ".join(dict.fromkeys(texts))
