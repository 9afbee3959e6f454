"""Running a ClosedLoop in Drake's Simulator: simulate() and its
SimulationResult (logs and the metrics summary)."""

import dataclasses
import time

import numpy as np

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from ballbot_drake.model import PLANES, BallbotParameters


@dataclasses.dataclass
class SimulationResult:
    """Logs and the summary of a closed-loop run."""
    times: dict       # plane -> sample times (s)
    states: dict      # plane -> (4, n) [theta, phi, thetadot, phidot]
    torques: dict     # plane -> (n,) applied torque (N m)
    logs: dict        # plane -> {name: (times, data)}
    metrics: dict     # the JSON summary
    parameters: BallbotParameters  # the simulated robot
    #: name -> (times, data) from the plants' own logs (run_samples)
    plant_samples: dict = dataclasses.field(default_factory=dict)

    @property
    def r(self):
        return self.parameters.r

    def floor_position(self, plane):
        x = self.states[plane]
        return self.r * (x[0] + x[1]), self.r * (x[2] + x[3])


INTEGRATORS = ("radau3", "runge_kutta3", "runge_kutta5", "implicit_euler")


def simulate(closed_loop, *, t_final=None, settle_time=8.0,
             initial_states=None, fall_limit_deg=30.0, accuracy=1e-5,
             max_step=0.1, integrator="radau3", seed=None,
             plant_parameters=None):
    """Runs a ClosedLoop in Drake's Simulator.

    The default integrator is Drake's error-controlled implicit Radau3:
    with Coulomb friction the smoothed sgn has slope D_c / v_s at rest, a
    stiff mode (~1300 1/s for Table I) that holds explicit Runge-Kutta to
    millisecond steps whenever the ball is nearly stuck.

    Args:
        t_final: s (default: the plan's end + settle_time).
        initial_states: {plane: [theta, phi, thetadot, phidot]}.
        fall_limit_deg: the run stops, with fell = True, once any |phi|
            exceeds this.
        accuracy: the integrator's target accuracy, in (0, 1]; also the
            context's accuracy, which sets how tightly witness functions
            (the stick-slip plant's mode switches) are isolated.
        max_step: the integrator's largest step (s).  With the implicit
            integrators it matters as much as accuracy: their error
            estimate misses the stiff friction band on long steps (see
            README, "Simulation benchmark", for measured trade-offs).
        integrator: one of INTEGRATORS (Drake's names).
        seed: seeds the context's random state (sensor noise).
        plant_parameters: BallbotParameters written into this run's
            context (the diagram is not rebuilt).
    Returns a SimulationResult whose metrics hold final_position ([x, y]
    m), final_velocity, final_lean_deg ([pitch plane x, roll plane y]),
    peak_lean_deg, peak_torque (N m), peak_compensation_deg, fell,
    sim_time_s, wall_time_s, integrator_steps, and the lateral planes'
    final errors against the plan.  The peaks are of the logged samples;
    with log_period 0 those are the integrator's steps, and
    max_sample_interval_s (the longest gap between samples) says how
    coarse they were: a long-step integrator can miss a peak between
    them.
    """
    if t_final is None:
        t_final = closed_loop.end_time + settle_time
    _check_run(closed_loop, t_final, fall_limit_deg, integrator, accuracy,
               max_step)
    diagram = closed_loop.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    integrator = ResetIntegratorFromFlags(simulator, integrator, max_step)
    integrator.set_target_accuracy(accuracy)
    context.SetAccuracy(accuracy)  # witness-function isolation
    if seed is not None:
        diagram.SetRandomContext(context, RandomGenerator(int(seed)))
    run_parameters = closed_loop.parameters
    if plant_parameters is not None:
        run_parameters = plant_parameters
        for part in closed_loop.planes.values():
            plant = part["plant"]
            plant.set_ballbot_parameters(
                plant.GetMyMutableContextFromRoot(context), plant_parameters)
    _set_initial_states(closed_loop.planes, context, initial_states or {})
    fell = {"value": False, "time": None}
    simulator.set_monitor(_fall_monitor(closed_loop, fall_limit_deg, fell))
    start = time.perf_counter()
    simulator.AdvanceTo(t_final)
    wall = time.perf_counter() - start
    result = _collect(closed_loop, context, run_parameters)
    result.metrics.update(_metrics(result, closed_loop, fell, wall,
                                   context.get_time(),
                                   integrator.get_num_steps_taken()))
    for plant in {id(p["plant"]): p["plant"]
                  for p in closed_loop.planes.values()}.values():
        result.metrics.update(plant.run_metrics(context))
        result.plant_samples.update(plant.run_samples(context))
    return result


def _check_run(closed_loop, t_final, fall_limit_deg, integrator, accuracy,
               max_step):
    """ValueError naming a bad simulate() option."""
    if not (np.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be > 0, got {t_final!r}")
    if not (np.isfinite(fall_limit_deg) and fall_limit_deg > 0):
        raise ValueError(f"fall_limit_deg must be > 0, got "
                         f"{fall_limit_deg!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; expected one "
                         f"of {INTEGRATORS}")
    if not (np.isfinite(accuracy) and 0 < accuracy <= 1):
        raise ValueError(f"accuracy must be in (0, 1], got {accuracy!r}")
    if not (np.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be > 0 s, got {max_step!r}")
    for part in closed_loop.planes.values():
        if integrator in part["plant"].refused_integrators:
            raise ValueError(
                f"the plant {part['plant'].get_name()!r} cannot be "
                f"simulated with {integrator} (with runge_kutta5 the "
                f"stick-slip plant's mode switches are missed); use "
                f"runge_kutta3, radau3 or implicit_euler")


def _set_initial_states(planes, context, initial_states):
    """Writes {plane: [theta, phi, thetadot, phidot]} into the plants'
    states (each plant's set_planar_states: a plant may serve several
    planes)."""
    by_plant = {}
    for plane, x0 in initial_states.items():
        if plane not in planes:
            raise ValueError(f"initial state for unknown plane {plane!r}")
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (4,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"initial state of plane {plane} must be 4 "
                             f"finite numbers, got {x0!r}")
        plant = planes[plane]["plant"]
        by_plant.setdefault(id(plant), (plant, {}))[1][plane] = x0
    for plant, states in by_plant.values():
        plant.set_planar_states(plant.GetMyMutableContextFromRoot(context),
                                states)


def _fall_monitor(closed_loop, fall_limit_deg, fell):
    """A Simulator monitor that stops the run once any |phi| (of the
    diagram's state_<plane> outputs) exceeds the limit (or is NaN),
    recording it in ``fell``."""
    limit = np.radians(fall_limit_deg)
    plants = [(plane, part["plant"], closed_loop.diagram.GetOutputPort(
        f"state_{plane}")) for plane, part in closed_loop.planes.items()]

    def monitor(root):
        for plane, plant, state in plants:
            x = state.Eval(root)
            if not abs(x[1]) <= limit:  # also catches NaN
                fell["value"], fell["time"] = True, root.get_time()
                return EventStatus.ReachedTermination(
                    plant, f"plane {plane} fell: |phi| > {fall_limit_deg} "
                    f"deg")
        return EventStatus.DidNothing()
    return monitor


def _collect(closed_loop, context, parameters):
    """The SimulationResult of the loggers' logs (metrics still empty)."""
    times, states, torques, logs = {}, {}, {}, {}
    for plane, log in closed_loop.loggers.items():
        found = {name: logger.FindLog(context)
                 for name, logger in log.items()}
        logs[plane] = {name: (f.sample_times(), f.data())
                       for name, f in found.items()}
        times[plane] = found["state"].sample_times()
        states[plane] = found["state"].data()
        torques[plane] = found["torque"].data()[0]
    return SimulationResult(times=times, states=states, torques=torques,
                            logs=logs, metrics={}, parameters=parameters)


def _metrics(result, closed_loop, fell, wall, sim_time, steps):
    final_position, final_velocity, final_lean = [0.0, 0.0], [0.0, 0.0], \
        [0.0, 0.0]
    peak_lean, peak_torque, peak_comp = 0.0, 0.0, 0.0
    tracking_error = [0.0, 0.0]
    for plane, x in result.states.items():
        i = PLANES.index(plane)
        pos, vel = result.floor_position(plane)
        final_position[i], final_velocity[i] = float(pos[-1]), float(vel[-1])
        final_lean[i] = float(np.degrees(x[1, -1]))
        peak_lean = max(peak_lean, float(np.degrees(np.max(np.abs(x[1])))))
        peak_torque = max(peak_torque,
                          float(np.max(np.abs(result.torques[plane]))))
        if "phi_compensation" in result.logs[plane]:
            peak_comp = max(peak_comp, float(np.degrees(np.max(np.abs(
                result.logs[plane]["phi_compensation"][1])))))
        theta_plan = result.logs[plane]["theta_plan"][1][0]
        tracking_error[i] = float(np.max(np.abs(
            result.r * (theta_plan - x[0]))))
    return {
        "final_position": final_position,
        "final_velocity": final_velocity,
        "final_lean_deg": final_lean,
        "peak_lean_deg": peak_lean,
        "peak_torque": peak_torque,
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
        "tracking": closed_loop.tracking,
        "feedforward": closed_loop.feedforward,
    }
