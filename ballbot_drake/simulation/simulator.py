"""Running a ClosedLoop in Drake's Simulator: simulate() and its
SimulationResult (logs and the metrics summary)."""

import dataclasses
import functools
import numbers
import time

import numpy as np

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import (
    ApplySimulatorConfig, Simulator, SimulatorConfig)
from pydrake.systems.framework import EventStatus, LeafSystem

from ballbot_drake.model import (
    PLANES, BallbotPlantStickSlip, body_tilt)
from ballbot_drake.model.ranges import RANGES, check
from ballbot_drake.simulation.runs import (
    SimulationResult, floor_metrics, floor_samples)


def _config(integration_scheme, accuracy):
    return SimulatorConfig(integration_scheme=integration_scheme,
                           max_step_size=0.1, accuracy=accuracy,
                           use_error_control=True)


#: The integration schemes simulate runs (Drake's names): the
#: error-controlled ones, whose steps follow the accuracy (a fixed-step
#: scheme would ignore it).
INTEGRATORS = ("radau3", "runge_kutta3", "runge_kutta5", "implicit_euler")
#: simulate's default integration: Drake's error-controlled implicit
#: Radau3 at accuracy 1e-3, steps of at most 0.1 s (docs/benchmarks.md
#: gives its error).
DEFAULT_SIMULATOR_CONFIG = _config("radau3", 1e-3)
#: The fast preset (simulate --fast): accuracy 1e-2.
FAST_SIMULATOR_CONFIG = _config("radau3", 1e-2)
#: The budget of one run: simulate refuses a max_step_size below
#: MIN_MAX_STEP or a t_final above MAX_T_FINAL (model.ranges.RANGES) and
#: stops with a RuntimeError naming the limit after max_steps integrator
#: steps or max_wall_s seconds.
MIN_MAX_STEP = RANGES["simulate.max_step"].low
MAX_T_FINAL = RANGES["simulate.t_final"].high
MAX_STEPS, MAX_WALL_S = 5_000_000, 600.0


def simulate(closed_loop, *, t_final=None, settle_time=8.0,
             initial_states=None, fall_limit_deg=30.0,
             simulator_config=DEFAULT_SIMULATOR_CONFIG, seed=None,
             plant_parameters=None, max_steps=MAX_STEPS,
             max_wall_s=MAX_WALL_S, progress=None, stop=None):
    """Runs a ClosedLoop in Drake's Simulator.

    The default integrator is Drake's error-controlled implicit Radau3
    (DEFAULT_SIMULATOR_CONFIG; FAST_SIMULATOR_CONFIG is the fast preset):
    with Coulomb friction the smoothed sgn has slope D_c / v_s at rest, a
    stiff mode that holds explicit Runge-Kutta to millisecond steps
    whenever the ball is nearly stuck.

    The loop's logger records every integrator step (or every log_period_s)
    in C++; the run ends at the first step past a fall, whose time is the
    crossing interpolated in that step (the logs end there; advance).

    Args:
        t_final: s (default: the plan's end + settle_time), <=
            MAX_T_FINAL.
        settle_time: s >= 0 after the plan's end.
        initial_states: {plane: [theta, phi, thetadot, phidot]}.
        fall_limit_deg: the run stops, with fell = True, once any |phi|
            exceeds this, in (0, 90].
        simulator_config: Drake's SimulatorConfig (integration_scheme,
            accuracy in (0, 1], max_step_size in [MIN_MAX_STEP, 10] s);
            its accuracy is also the context's, which sets how tightly
            witness functions (the stick-slip plant's mode switches) are
            isolated.
        seed: seeds the context's random state (sensor noise).
        plant_parameters: BallbotParameters of the simulated robot,
            written into the context (default: the loop's).
        max_steps, max_wall_s: the run's budget (RuntimeError past it).
        progress: called as progress(simulated time, t_final) (s) after
            every integrator step (ballbot_drake.progress).
        stop: a threading.Event; once it is set (by another thread) the
            run ends within CLOCK_STEPS steps with a RuntimeError.
    Returns a SimulationResult whose metrics hold final_position_m ([x,
    y]), final_velocity_m_per_s, final_lean_deg ([pitch plane x, roll
    plane y]),
    peak_lean_deg (the body's tilt from vertical, both planes),
    peak_plane_lean_deg ([x, y] per plane), peak_torque_Nm,
    peak_compensation_deg, fell, sim_time_s, wall_time_s,
    integrator_steps, and the lateral planes' final errors against the
    plan.  The peaks are of the samples, and max_sample_interval_s (the
    longest gap between samples) says how coarse they were.  Its config
    holds the loop's ClosedLoopConfig fields, its gains (as their YAML
    file names them), the plant parameters and the integration settings;
    goal_m the plan's end on the floor.
    """
    if not hasattr(closed_loop, "diagram") or not hasattr(
            closed_loop, "end_time"):
        raise TypeError(f"simulate needs a ClosedLoop (build_closed_loop),"
                        f" got {closed_loop!r:.60}")
    if seed is not None:
        check("--seed", seed, "seed")
        if not isinstance(seed, numbers.Integral) or seed >= 2**64:
            raise ValueError(f"seed must be an integer below 2^64 (Drake's "
                             f"generator), got {seed!r}")
    if settle_time is None or not (np.isfinite(settle_time)
                                   and settle_time >= 0):
        raise ValueError(f"settle_time must be >= 0 s, got {settle_time!r}")
    if t_final is None:
        t_final = closed_loop.end_time + settle_time
    _check_run(closed_loop, t_final, fall_limit_deg, simulator_config,
               max_steps, max_wall_s)
    run_parameters = plant_parameters or closed_loop.parameters
    simulator = Simulator(closed_loop.diagram)
    ApplySimulatorConfig(simulator_config, simulator)
    context = simulator.get_mutable_context()
    context.SetAccuracy(simulator_config.accuracy)  # witness isolation
    if seed is not None:
        closed_loop.diagram.SetRandomContext(context,
                                             RandomGenerator(int(seed)))
    closed_loop.set_parameters(context, run_parameters)
    closed_loop.set_states(context, initial_states or {})
    start = time.perf_counter()
    run = advance(simulator, closed_loop, t_final, fall_limit_deg,
                  max_steps, max_wall_s + start, progress, stop)
    wall = time.perf_counter() - start
    times = closed_loop.logger.FindLog(context).sample_times()
    if times.size == 0 or times[-1] < context.get_time():
        # The logs reach the run's end (a periodic log, or the step past
        # a fall).
        closed_loop.diagram.ForcedPublish(context)
    result = collect(closed_loop, context, run_parameters, run["fell_at"])
    result.config = {
        **dataclasses.asdict(closed_loop.config),
        "gains": closed_loop.gains and closed_loop.gains.to_yaml_fields(),
        "plant_parameters": dataclasses.asdict(run_parameters),
        "integrator": simulator_config.integration_scheme,
        "accuracy": simulator_config.accuracy,
        "max_step_s": simulator_config.max_step_size,
        "fall_limit_deg": fall_limit_deg, "t_final_s": float(t_final),
        "seed": seed}
    result.plan_end_s = float(closed_loop.end_time)
    for plane, plan in closed_loop.plan.items():
        end = plan.end_time
        result.goal_m[PLANES.index(plane)] = float(run_parameters.r * (
            plan.ball.value(end)[0, 0] + plan.body.value(end)[0, 0]))
    fell = {"value": run["fell_at"] is not None, "time": run["fell_at"]}
    result.metrics.update(_metrics(result, closed_loop, fell, wall,
                                   min(context.get_time(),
                                       run["fell_at"] or np.inf),
                                   run["steps"]))
    for plant in closed_loop.plants():
        record = plant.floor_record(context)
        result.metrics.update(floor_metrics(plant, record))
        result.plant_samples.update(floor_samples(record))
    return result


def _check_run(closed_loop, t_final, fall_limit_deg, config,
               max_steps=MAX_STEPS, max_wall_s=MAX_WALL_S):
    """ValueError naming a bad simulate() option."""
    if not isinstance(config, SimulatorConfig):
        raise TypeError(f"simulator_config must be a SimulatorConfig, got "
                        f"{type(config).__name__}")
    for name, value, label in (
            ("t_final", t_final, "t_final"),
            ("max_step", config.max_step_size, "max_step_size"),
            ("accuracy", config.accuracy, "accuracy"),
            ("fall_limit_deg", fall_limit_deg, "fall_limit_deg")):
        check(f"simulate.{name}", value, label)
    if config.integration_scheme not in INTEGRATORS:
        raise ValueError(f"integration_scheme "
                         f"{config.integration_scheme!r} is not one of "
                         f"simulate's error-controlled {INTEGRATORS}")
    if not config.use_error_control:
        raise ValueError("simulate needs use_error_control=True (its "
                         "accuracy sets the steps)")
    if not (max_steps >= 1 and max_wall_s > 0):
        raise ValueError(f"max_steps must be >= 1 and max_wall_s > 0, got "
                         f"{max_steps!r}, {max_wall_s!r}")
    _check_step_count(closed_loop.diagram, t_final, config, max_steps)
    if config.integration_scheme == "runge_kutta5" and any(
            isinstance(plant, BallbotPlantStickSlip)
            for plant in closed_loop.plants()):
        raise ValueError(
            "the stick-slip plant cannot be simulated with runge_kutta5 "
            "(its mode switches are missed); use runge_kutta3, radau3 or "
            "implicit_euler")


def _check_step_count(diagram, t_final, config, max_steps):
    """ValueError when the run needs more than max_steps steps whatever
    happens: t_final over the largest integrator step (with continuous
    state) or over the diagram's one discrete update period."""
    discrete = diagram.GetUniquePeriodicDiscreteUpdateAttribute()
    for what, step in (
            ("max_step_size", config.max_step_size
             if diagram.num_continuous_states() else None),
            ("the discrete update period", discrete and
             discrete.period_sec())):
        if step and t_final / step > max_steps:
            raise ValueError(
                f"t_final = {t_final:g} s at {what} {step:g} s takes at "
                f"least {t_final / step:.3g} steps, more than max_steps = "
                f"{max_steps}; shorten the run or lengthen the step")


#: advance checks the wall clock every CLOCK_STEPS integrator steps.
CLOCK_STEPS = 64


def advance(simulator, closed_loop, t_final, fall_limit_deg, max_steps,
            deadline, progress=None, stop=None):
    """Advances to t_final in one AdvanceTo, with a monitor after every
    integrator step: the run ends at the first step with |phi| past the
    fall limit (or NaN) in any plane (the fall time is the crossing
    interpolated in that step), and stops with a RuntimeError naming the
    budget past max_steps steps or, checked every CLOCK_STEPS steps, the
    wall-clock ``deadline`` or a set ``stop`` Event (a cooperative stop
    from another thread).  An interrupt (SIGINT) raises
    KeyboardInterrupt from within the step; ``progress(t, t_final)`` is
    called after each step.  Returns {"fell_at": the
    crossing time or None, "steps"}."""
    limit = float(np.radians(fall_limit_deg))
    readers = _phi_readers(closed_loop, simulator.get_context())
    last, ended, count = [None, None], [], [0]
    nothing = EventStatus.DidNothing()
    cancelled = stop.is_set if stop is not None else (lambda: False)

    def monitor(root):
        phi = [read() for read in readers]
        count[0] += 1
        if progress is not None:
            progress(root.get_time(), t_final)
        for v in phi:
            if not -limit <= v <= limit:  # NaN falls too
                ended.append(_crossing(last[0], last[1], root.get_time(),
                                       np.array(phi), limit))
                return EventStatus.ReachedTermination(None, "fell")
        if count[0] > max_steps:
            ended.append(f"more than max_steps = {max_steps} steps")
        elif count[0] % CLOCK_STEPS == 0 and cancelled():
            ended.append("stopped by its caller")
        elif count[0] % CLOCK_STEPS == 0 and time.perf_counter() > deadline:
            ended.append("over its wall-time budget max_wall_s")
        else:
            last[0], last[1] = root.get_time(), phi
            return nothing
        return EventStatus.ReachedTermination(None, "stopped")
    simulator.set_monitor(monitor)
    try:
        simulator.AdvanceTo(t_final)
    finally:
        simulator.clear_monitor()
    steps = simulator.get_integrator().get_num_steps_taken()
    if ended and isinstance(ended[0], str):
        raise RuntimeError(f"simulate stopped at t = "
                           f"{simulator.get_context().get_time():g} s: "
                           f"{ended[0]}")
    return {"fell_at": ended[0] if ended else None, "steps": steps}


def _phi_readers(closed_loop, root):
    """One function per plane reading its plant's phi in the context
    ``root``: from the continuous state where the plant's state is (a
    generated loop's rows, a LeafSystem plant's own), else the plant's
    state output."""
    if closed_loop.generated:
        x = closed_loop.loop.GetMyContextFromRoot(
            root).get_continuous_state_vector()
        return [functools.partial(x.GetAtIndex, int(rows[1]))
                for rows in closed_loop.state_rows.values()]
    readers = []
    for plane, part in closed_loop.planes.items():
        plant = part["plant"]
        if isinstance(plant, LeafSystem) and (
                plant.num_continuous_states() == 4):
            x = plant.GetMyContextFromRoot(root).get_continuous_state_vector()
            readers.append(functools.partial(x.GetAtIndex, 1))
        else:  # the plant's own state output, in its context
            name = f"state_{plane}" if plant.HasOutputPort(
                f"state_{plane}") else "state"
            readers.append(functools.partial(
                _phi_of, plant.GetOutputPort(name),
                plant.GetMyContextFromRoot(root)))
    return readers


def _phi_of(port, context):
    return port.Eval(context)[1]


def _crossing(t0, phi0, t1, phi1, limit):
    """The time in [t0, t1] where the planes' |phi| first reaches
    ``limit``, interpolated linearly (t1 without a finite sample
    before)."""
    if t0 is None or not np.all(np.isfinite(phi1)):
        return float(t1)
    a, b = np.abs(np.asarray(phi0)), np.abs(phi1)
    over = b > limit
    s = float(np.clip(np.min((limit - a[over]) / (b[over] - a[over])),
                      0.0, 1.0))
    return float(t0 + s * (t1 - t0))


def collect(closed_loop, context, parameters, fell_at=None):
    """The SimulationResult of the logger's log (metrics still empty),
    ending at the fall with a sample interpolated there."""
    logs = closed_loop.log(context)
    times, states, torques = {}, {}, {}
    for plane, signals in logs.items():
        if fell_at is not None:
            signals.update({name: _until(t, data, fell_at)
                            for name, (t, data) in signals.items()})
        times[plane] = signals["state"][0]
        states[plane] = signals["state"][1]
        torques[plane] = signals["torque"][1][0]
    return SimulationResult(times=times, states=states, torques=torques,
                            logs=logs, metrics={}, parameters=parameters)


def _until(t, data, end):
    """The samples (t, data columns) up to ``end``, with one interpolated
    at ``end`` from the samples around it (where there is one after)."""
    keep = t <= end
    after = np.flatnonzero(~keep)
    if not after.size or not keep.any() or t[keep][-1] == end:
        return t[keep], data[:, keep]
    k = after[0]
    s = (end - t[k - 1]) / (t[k] - t[k - 1])
    column = data[:, k - 1] + s * (data[:, k] - data[:, k - 1])
    return (np.append(t[keep], end),
            np.hstack([data[:, keep], column[:, None]]))


def _peak_tilt_deg(states, plane_lean):
    """The body's largest tilt from vertical (deg): with pitch phi_x and
    roll -phi_y, ballbot_drake.model.body_tilt (one logger samples both
    planes at the same times; exact for a single plane)."""
    phi = [states[plane][1] for plane in PLANES if plane in states]
    if len(phi) == 1:
        return plane_lean[PLANES.index(next(iter(states)))]
    return float(np.degrees(np.max(body_tilt(phi[0], phi[1]))))


def _metrics(result, closed_loop, fell, wall, sim_time, steps):
    final_position, final_velocity, final_lean = [0.0, 0.0], [0.0, 0.0], \
        [0.0, 0.0]
    plane_lean, peak_torque, peak_comp = [0.0, 0.0], 0.0, 0.0
    tracking_error = [0.0, 0.0]
    for plane, x in result.states.items():
        i = PLANES.index(plane)
        pos, vel = result.floor_position(plane)
        final_position[i], final_velocity[i] = float(pos[-1]), float(vel[-1])
        final_lean[i] = float(np.degrees(x[1, -1]))
        plane_lean[i] = float(np.degrees(np.max(np.abs(x[1]))))
        peak_torque = max(peak_torque,
                          float(np.max(np.abs(result.torques[plane]))))
        if "phi_compensation" in result.logs[plane]:
            peak_comp = max(peak_comp, float(np.degrees(np.max(np.abs(
                result.logs[plane]["phi_compensation"][1])))))
        theta_plan = result.logs[plane]["theta_plan"][1][0]
        tracking_error[i] = float(np.max(np.abs(
            result.r * (theta_plan - x[0]))))
    return {
        "final_position_m": final_position,
        "final_velocity_m_per_s": final_velocity,
        "final_lean_deg": final_lean,
        "peak_lean_deg": _peak_tilt_deg(result.states, plane_lean),
        "peak_plane_lean_deg": plane_lean,
        "peak_torque_Nm": peak_torque,
        "peak_compensation_deg": peak_comp,
        "fell": bool(fell["value"]),
        "fell_at_s": fell["time"],
        "sim_time_s": float(sim_time),
        "wall_time_s": float(wall),
        "integrator_steps": int(steps),
        "max_sample_interval_s": max(
            (float(np.max(np.diff(t))) for t in result.times.values()
             if len(t) > 1), default=0.0),
        "max_ball_tracking_error_m": tracking_error,
        "controller": closed_loop.controller,
        "generated": bool(closed_loop.generated),
        "tracking": closed_loop.tracking,
        "feedforward": closed_loop.feedforward,
    }
