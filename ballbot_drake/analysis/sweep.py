"""Sweeps: the simulate command's run once per value of one or more gains
(ControllerGains fields, angles in degrees: compensation_limit_deg) or
parameters of the simulated robot (BallbotParameters fields; the planner
and controllers keep their model), on the Monte Carlo's sample runners
(sample_runner: one loop per gains, the robot's parameters written into
its context) and worker pool (parallel.ordered_map).  Gains that do not
stabilize the upright linearization are rows that say so."""

import itertools
import math

import numpy as np

from ballbot_drake.analysis.monte_carlo import MonteCarloSpec
from ballbot_drake.analysis.sample_runner import (
    Study, nominal_plan, run_metrics)
from ballbot_drake.control import (
    ControllerGains, UnstableGainsError, check_closed_loop_stable)
from ballbot_drake.control.stability import (
    CONTROLLERS as STABILITY_CHECKED)
from ballbot_drake.model import PARAMETER_NAMES, BallbotParameters
from ballbot_drake.parallel import Failed, ordered_map
from ballbot_drake.simulation import (
    DEFAULT_SIMULATOR_CONFIG, GOAL_TOLERANCE, SPEED_TOLERANCE, Scenario)

#: The gains a sweep varies: ControllerGains' scalar fields as its YAML
#: file names them (angles in degrees).
GAIN_NAMES = tuple(name for name, value in
                   ControllerGains().to_yaml_fields().items()
                   if not isinstance(value, (list, tuple)))
#: Every name a sweep varies.
SWEEP_NAMES = GAIN_NAMES + PARAMETER_NAMES
#: A row's metrics (None where the row did not run).
ROW_METRICS = ("reached_goal", "goal_error_m", "final_speed_m_per_s",
               "settle_rms_error_m", "settled_at_s", "peak_lean_deg",
               "peak_torque_Nm", "fell")


def check_name(name):
    """ValueError naming ``name`` and the valid ones unless a sweep can
    vary it."""
    if name not in SWEEP_NAMES:
        raise ValueError(
            f"cannot sweep {name!r}: not a gain or robot parameter; "
            f"expected one of {', '.join(SWEEP_NAMES)}")
    return name


def parse_vary(text):
    """(name, values) of "NAME=START:STOP:N" (N evenly spaced values,
    START and STOP included; N = 1: START); ValueError naming the text."""
    name, _, span = text.partition("=")
    check_name(name.strip())
    try:
        start, stop, count = span.split(":")
        start, stop, count = float(start), float(stop), int(count)
    except ValueError:
        raise ValueError(f"{text!r}: expected NAME=START:STOP:N, e.g. "
                         f"balance_kp=4000:12000:5") from None
    if not (math.isfinite(start) and math.isfinite(stop)
            and 1 <= count <= 1000):
        raise ValueError(f"{text!r}: START and STOP must be finite and N "
                         f"in [1, 1000]")
    return name.strip(), [float(v) for v in np.linspace(start, stop, count)]


def _point(values, gains, plant):
    """(gains, plant parameters) with a grid point's values."""
    changes = {k: v for k, v in values.items() if k in GAIN_NAMES}
    if changes:
        fields = {**gains.to_yaml_fields(), **changes}
        gains = ControllerGains(**fields)
    robot = {k: v for k, v in values.items() if k in PARAMETER_NAMES}
    return gains, plant.replace(**robot) if robot else plant


def _unstable(gains, parameters, scenario):
    """The refusal of gains that do not stabilize the loop, or None (also
    for a controller without a linear check: control.stability's
    CONTROLLERS are checked, as build_closed_loop checks them)."""
    if scenario.controller not in STABILITY_CHECKED:
        return None
    try:
        check_closed_loop_stable(gains, parameters, scenario.controller,
                                 tracking=scenario.tracking)
    except UnstableGainsError as e:
        return str(e)
    return None


def sweep(vary, *, scenario=None, gains=None, parameters=None,
          plant_parameters=None, simulator_config=DEFAULT_SIMULATOR_CONFIG,
          path="auto", fall_limit_deg=30.0, initial_lean_deg=0.0,
          goal_tolerance_m=GOAL_TOLERANCE,
          speed_tolerance_m_per_s=SPEED_TOLERANCE, allow_unstable=False,
          workers=1, progress=None):
    """One run of ``scenario`` (default Scenario(), the simulate command's
    move) per point of the grid of ``vary`` ({name: values}, names from
    SWEEP_NAMES; several names: every combination, the first varying
    slowest), from ``gains`` (default the scenario's) and the simulated
    robot ``plant_parameters`` (default the scenario's plant_scale on
    ``parameters``, the planner's and controllers' model, default Table
    I), integrated with ``simulator_config`` on ``path``, starting tilted
    by ``initial_lean_deg`` in the x plane, on ``workers`` threads;
    ``progress(done, total)`` as rows finish.

    Returns a list of rows, in grid order: {name: value, ..., "stable"
    (the gains stabilize the upright linearization), "error" (None, the
    refusal of unstable gains, not run unless ``allow_unstable``, or why
    the run failed), and ROW_METRICS (None where it did not run;
    settled_at_s also where the run never settled: simulation.
    settling_metrics, at ``goal_tolerance_m``)}.
    """
    scenario = Scenario() if scenario is None else scenario
    parameters = parameters or BallbotParameters()
    gains = gains or scenario.controller_gains()
    plant = plant_parameters or scenario.plant_parameters(parameters)
    names = [check_name(name) for name in vary]
    if scenario.plant == "multibody" and set(names) & set(PARAMETER_NAMES):
        raise ValueError("a sweep writes the robot's parameters into one "
                         "built loop; the multibody plant is built for its "
                         "parameters (sweep its gains, or use plant "
                         "'planar' or 'stick_slip')")
    grid = [dict(zip(names, point)) for point in itertools.product(
        *(list(vary[name]) for name in names))]
    if not grid:
        raise ValueError("a sweep needs at least one value per name")
    spec = MonteCarloSpec(sensor_noise=False, path=path)
    rows, items = [], []
    for values in grid:
        point_gains, point_plant = _point(values, gains, plant)
        refusal = _unstable(point_gains, parameters, scenario)
        rows.append({**values, "stable": refusal is None, "error": refusal,
                     **dict.fromkeys(ROW_METRICS)})
        if refusal is None or allow_unstable:
            study = Study.of(scenario, gains=point_gains,
                             parameters=parameters,
                             simulator_config=simulator_config,
                             fall_limit_deg=fall_limit_deg,
                             allow_unstable=allow_unstable)
            items.append((len(rows) - 1, (
                point_plant, np.radians([initial_lean_deg, 0.0]), None,
                (spec, study, None, goal_tolerance_m,
                 speed_tolerance_m_per_s))))
    if items:
        nominal_plan(items[0][1][3][1])  # here, before the threads start
    results = ordered_map(run_metrics, [item for _, item in items],
                          workers=workers, threads=True, progress=progress)
    for (index, _), result in zip(items, results):
        if isinstance(result, Failed):
            rows[index]["error"] = result.reason
            continue
        rows[index].update({key: result[key] for key in ROW_METRICS})
    return rows


__all__ = ["GAIN_NAMES", "ROW_METRICS", "SWEEP_NAMES", "check_name",
           "parse_vary", "sweep"]
