"""Running a ClosedLoop in Drake's Simulator: simulate() and its
SimulationResult (logs and the metrics summary)."""

import dataclasses
import time

import numpy as np

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from ballbot_drake.model import PLANES, BallbotParameters, body_tilt
from ballbot_drake.model.ranges import RANGES, check
from ballbot_drake.simulation.logs import LogData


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

#: simulate's defaults: a floor-path error during the 3D (1, 1) m move of
#: about 0.003 mm against a tight reference (docs/benchmarks.md).
DEFAULT_SETTINGS = dict(integrator="radau3", accuracy=1e-3, max_step=0.1)
#: The fast preset (simulate --fast): about 0.05 mm.
FAST_SETTINGS = dict(integrator="radau3", accuracy=1e-2, max_step=0.1)
#: The budget of one run: simulate refuses a max_step below MIN_MAX_STEP
#: or a t_final above MAX_T_FINAL (model.ranges.RANGES) and stops with a
#: RuntimeError naming the limit after max_steps integrator steps or
#: max_wall_s seconds.
MIN_MAX_STEP = RANGES["simulate.max_step"].low
MAX_T_FINAL = RANGES["simulate.t_final"].high
MAX_STEPS, MAX_WALL_S = 5_000_000, 600.0


def simulate(closed_loop, *, t_final=None, settle_time=8.0,
             initial_states=None, fall_limit_deg=30.0,
             accuracy=DEFAULT_SETTINGS["accuracy"],
             max_step=DEFAULT_SETTINGS["max_step"],
             integrator=DEFAULT_SETTINGS["integrator"], seed=None,
             plant_parameters=None, max_steps=MAX_STEPS,
             max_wall_s=MAX_WALL_S):
    """Runs a ClosedLoop in Drake's Simulator.

    The default integrator is Drake's error-controlled implicit Radau3
    (DEFAULT_SETTINGS; FAST_SETTINGS is the fast preset): with Coulomb
    friction the smoothed sgn has slope D_c / v_s at rest, a stiff mode
    (~1300 1/s for Table I) that holds explicit Runge-Kutta to
    millisecond steps whenever the ball is nearly stuck.

    The run stops at the first step past a fall; the fall time is the
    interpolated crossing and the logs end there.  Signals the loop does
    not log (ClosedLoopConfig.log_signals) are replayed afterwards from the
    integrator's steps with the loop's own systems.

    Args:
        t_final: s (default: the plan's end + settle_time), <=
            MAX_T_FINAL.
        initial_states: {plane: [theta, phi, thetadot, phidot]}.
        fall_limit_deg: the run stops, with fell = True, once any |phi|
            exceeds this, in (0, 90].
        accuracy: the integrator's target accuracy, in (0, 1]; also the
            context's accuracy, which sets how tightly witness functions
            (the stick-slip plant's mode switches) are isolated.
        max_step: the integrator's largest step (s), in [MIN_MAX_STEP,
            10].
            With the implicit integrators it matters as much as accuracy:
            their error estimate misses the stiff friction band on long
            steps (see docs/benchmarks.md for measured trade-offs).
        integrator: one of INTEGRATORS (Drake's names).
        seed: seeds the context's random state (sensor noise).
        plant_parameters: BallbotParameters of this run: written into the
            context, or (a baked loop, ClosedLoopConfig.bake_parameters)
            the loop rebuilt for them.
        max_steps, max_wall_s: the run's budget (RuntimeError past it).
    Returns a SimulationResult whose metrics hold final_position ([x, y]
    m), final_velocity, final_lean_deg ([pitch plane x, roll plane y]),
    peak_lean_deg (the body's tilt from vertical, both planes),
    peak_plane_lean_deg ([x, y] per plane), peak_torque (N m),
    peak_compensation_deg, fell, sim_time_s, wall_time_s,
    integrator_steps, and the lateral planes' final errors against the
    plan.  The peaks are of the samples (the integrator's steps, or the
    loggers' with log_period > 0), and
    max_sample_interval_s (the longest gap between samples) says how
    coarse they were: a long-step integrator can miss a peak between
    them.
    """
    if t_final is None:
        t_final = closed_loop.end_time + settle_time
    _check_run(closed_loop, t_final, fall_limit_deg, integrator, accuracy,
               max_step, max_steps, max_wall_s)
    run_parameters = closed_loop.parameters
    if plant_parameters is not None:
        run_parameters = plant_parameters
        if closed_loop.rebuild is not None and (
                plant_parameters != closed_loop.parameters):
            closed_loop = closed_loop.rebuild(plant_parameters)
    simulator = Simulator(closed_loop.diagram)
    context = simulator.get_mutable_context()
    integrator = ResetIntegratorFromFlags(simulator, integrator, max_step)
    integrator.set_target_accuracy(accuracy)
    context.SetAccuracy(accuracy)  # witness-function isolation
    if seed is not None:
        closed_loop.diagram.SetRandomContext(context,
                                             RandomGenerator(int(seed)))
    for part in closed_loop.planes.values():  # (a context's defaults too)
        plant = part["plant"]
        plant.set_ballbot_parameters(
            plant.GetMyMutableContextFromRoot(context), run_parameters)
    _set_initial_states(closed_loop.planes, context, initial_states or {})
    start = time.perf_counter()
    run = advance(simulator, closed_loop, t_final, fall_limit_deg,
                  max_steps, max_wall_s + start)
    wall = time.perf_counter() - start
    result = collect(closed_loop, context, run_parameters, run)
    fell = {"value": run["fell_at"] is not None, "time": run["fell_at"]}
    result.metrics.update(_metrics(result, closed_loop, fell, wall,
                                   min(context.get_time(),
                                       run["fell_at"] or np.inf),
                                   run["steps"]))
    for plant in {id(p["plant"]): p["plant"]
                  for p in closed_loop.planes.values()}.values():
        result.metrics.update(plant.run_metrics(context))
        result.plant_samples.update(plant.run_samples(context))
    return result


def _check_run(closed_loop, t_final, fall_limit_deg, integrator, accuracy,
               max_step, max_steps=MAX_STEPS, max_wall_s=MAX_WALL_S):
    """ValueError naming a bad simulate() option."""
    for name, value in (("t_final", t_final), ("max_step", max_step),
                        ("accuracy", accuracy),
                        ("fall_limit_deg", fall_limit_deg)):
        check(f"simulate.{name}", value, name)
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; expected one "
                         f"of {INTEGRATORS}")
    if not (max_steps >= 1 and max_wall_s > 0):
        raise ValueError(f"max_steps must be >= 1 and max_wall_s > 0, got "
                         f"{max_steps!r}, {max_wall_s!r}")
    if getattr(closed_loop, "state_only", False):
        raise ValueError(
            "this loop logs only the plant state (build_fused_closed_loop("
            "state_only=True), for batch runs); simulate() needs its "
            "signals: build it without state_only")
    for part in closed_loop.planes.values():
        if integrator in getattr(part["plant"], "refused_integrators", ()):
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


def state_indices(closed_loop):
    """{plane: the indices of its plant state [theta, phi, thetadot,
    phidot] in the diagram's continuous state}; None when a plane's state
    output is not a pick of the continuous state (the discrete-time
    MultibodyPlant)."""
    diagram = closed_loop.diagram
    context = diagram.CreateDefaultContext()
    n = context.num_continuous_states()
    picks = []
    for scale in (1.0, 2.0):
        context.SetContinuousState(scale * np.arange(n, dtype=float) + 1.0)
        picks.append({plane: diagram.GetOutputPort(f"state_{plane}").Eval(
            context) for plane in closed_loop.planes})
    index = {}
    for plane, first in picks[0].items():
        rows = first - 1.0
        if not (np.array_equal(picks[1][plane], 2.0 * rows + 1.0)
                and np.array_equal(rows, np.round(rows))):
            return None
        index[plane] = rows.astype(int)
    return index


def advance(simulator, closed_loop, t_final, fall_limit_deg, max_steps,
            deadline):
    """Advances to t_final, ending the run at the first step with |phi|
    > the limit (or NaN) in any plane (the fall time is the crossing
    interpolated in that step) and keeping the budget (RuntimeError
    naming max_steps / max_wall_s).  A loop that logs its state in C++
    (a "state" logger in every plane: the fused path, or a loop that
    logs its signals) advances in chunks (advance_in_chunks), checked
    between them; otherwise (the lean diagram, whose signals are
    replayed from the diagram's whole state, or a separate loop that
    logs its signals: with a sample-and-hold a fallen robot can spin up
    and take millions of steps before a chunk ends) a Python monitor
    records the continuous state at every step (Drake's dense output
    would be the C++ way, but with Radau3 it aborts on a rejected first
    step in pydrake 1.51).  Returns {"times", "states" (columns; None when
    logged), "index": state_indices, "fell_at", "steps"}."""
    if _chunked(closed_loop):
        return advance_in_chunks(simulator, closed_loop, t_final,
                                 np.radians(fall_limit_deg), max_steps,
                                 deadline)
    index = state_indices(closed_loop)
    read_phi = _phi_reader(closed_loop, index)
    limit = np.radians(fall_limit_deg)
    times, states, stop = [], [], []

    def monitor(root):
        x, phi = read_phi(root)
        times.append(root.get_time())
        states.append(x)
        if not np.all(np.abs(phi) <= limit):  # also catches NaN
            stop.append("fell")
        elif len(times) > max_steps:
            stop.append(f"more than max_steps = {max_steps} steps")
        elif len(times) % 256 == 0 and time.perf_counter() > deadline:
            stop.append("over its wall-time budget max_wall_s")
        else:
            return EventStatus.DidNothing()
        return EventStatus.ReachedTermination(None, stop[0])
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(t_final)
    simulator.clear_monitor()
    if stop and stop[0] != "fell":
        raise RuntimeError(f"simulate stopped at t = {times[-1]:g} s: "
                           f"{stop[0]}")
    times = np.array(times)
    states = np.array(states).T if index is not None else None
    fell_at = None
    if stop and index is None:
        fell_at = float(times[-1])
    elif stop:
        phi_rows = [index[plane][1] for plane in closed_loop.planes]
        fell_at, states[:, -1] = _crossing(times, states, phi_rows, limit)
        times[-1] = fell_at
    return {"times": times, "states": states, "index": index,
            "fell_at": fell_at,
            "steps": simulator.get_integrator().get_num_steps_taken()}


def _chunked(closed_loop):
    """Whether advance() runs the loop in chunks (see there)."""
    planes = closed_loop.planes
    if not all("state" in closed_loop.loggers.get(plane, {})
               for plane in planes) or closed_loop.config.log_period:
        return False
    return all("fused_loop" in planes[plane] for plane in planes) or (
        state_indices(closed_loop) is None)


#: advance_in_chunks' chunk (s of simulated time): boundaries on a grid
#: of CHUNK_S from the start (an AdvanceTo per chunk; docs/benchmarks.md
#: measures what chunking costs in steps).
CHUNK_S = 2.0
#: A chunk that took more steps than this shortens the next in
#: proportion (deterministic: the step count, not the wall time), so the
#: budget is checked about every CHUNK_STEPS steps.
CHUNK_STEPS = 4096
#: Once a chunk's largest |phi| passes NEAR_FALL of the fall limit the
#: chunks shorten to NEAR_FALL_CHUNK_S (s), so a run that falls is not
#: simulated long past the fall (a fallen robot can spin up and take
#: millions of steps).
NEAR_FALL, NEAR_FALL_CHUNK_S = 0.1, 0.02


def advance_in_chunks(simulator, closed_loop, t_final, limit, max_steps,
                      deadline):
    """advance() for a loop whose "state" loggers record every step:
    AdvanceTo in chunks (CHUNK_S; shorter after a chunk of more than
    CHUNK_STEPS steps or near a fall, NEAR_FALL), no Python in the loop;
    between chunks the new samples' phi are checked against ``limit``
    (rad; NaN falls too), the steps against max_steps and the clock
    against ``deadline``.  A fall
    ends the run; its time is the crossing interpolated between the
    samples around it (the logs end there)."""
    context = simulator.get_context()
    integrator = simulator.get_integrator()
    logs = [closed_loop.loggers[plane]["state"]
            for plane in closed_loop.planes]
    start, chunk, checked, steps = context.get_time(), CHUNK_S, 0, 0
    while context.get_time() < t_final:
        now = context.get_time()
        k = np.floor((now - start) / chunk + 1e-9) + 1
        # No per-step GIL for pydrake's Ctrl-C check: Python takes
        # Ctrl-C between chunks.
        simulator.AdvanceTo(min(t_final, start + k * chunk),
                            interruptible=False)
        taken = integrator.get_num_steps_taken() - steps
        steps += taken
        found = [log.FindLog(context) for log in logs]
        times = found[0].sample_times()
        phi = np.vstack([f.data()[1] for f in found])
        over = ~np.all(np.abs(phi[:, checked:]) <= limit, axis=0)
        if np.any(over):
            k = checked + int(np.argmax(over))
            states = np.vstack([f.data()[:, max(k - 1, 0):k + 1]
                                for f in found])
            fell_at, _ = _crossing(times[max(k - 1, 0):k + 1], states,
                                   list(range(1, states.shape[0], 4)),
                                   limit)
            return {"times": None, "states": None, "index": None,
                    "fell_at": fell_at, "steps": k}
        checked = phi.shape[1]
        if steps > max_steps or time.perf_counter() > deadline:
            reason = (f"more than max_steps = {max_steps} steps"
                      if steps > max_steps else
                      "over its wall-time budget max_wall_s")
            raise RuntimeError(f"simulate stopped at t = "
                               f"{context.get_time():g} s: {reason}")
        wanted = min(CHUNK_S, CHUNK_S * CHUNK_STEPS / max(taken, 1))
        if np.max(np.abs(phi[:, -(taken + 1):])) > NEAR_FALL * limit:
            wanted = min(wanted, NEAR_FALL_CHUNK_S)
        if wanted != chunk:
            start, chunk = context.get_time(), max(wanted, MIN_MAX_STEP)
    return {"times": None, "states": None, "index": None, "fell_at": None,
            "steps": steps}


def _phi_reader(closed_loop, index):
    """root context -> (the continuous state to record, or None; each
    plane's phi).  With a discrete-time plant (index None) phi comes from
    the diagram's state_<plane> outputs and nothing is recorded (such a
    loop logs its signals: ClosedLoopConfig.logs_signals)."""
    if index is not None:
        rows = [index[plane][1] for plane in closed_loop.planes]

        def read(root):
            x = root.get_continuous_state_vector().CopyToVector()
            return x, x[rows]
        return read
    ports = [closed_loop.diagram.GetOutputPort(f"state_{plane}")
             for plane in closed_loop.planes]

    def read(root):
        return None, np.array([port.Eval(root)[1] for port in ports])
    return read



def _crossing(times, states, rows, limit):
    """(time, state) where the last step first reaches |x[rows]| = limit,
    interpolated linearly in that step."""
    if times.size < 2 or not np.all(np.isfinite(states[:, -1])):
        return float(times[-1]), states[:, -1]
    a, b = np.abs(states[rows, -2]), np.abs(states[rows, -1])
    over = b > limit
    s = np.min((limit - a[over]) / (b[over] - a[over]))
    s = float(np.clip(s, 0.0, 1.0))
    t = times[-2] + s * (times[-1] - times[-2])
    return float(t), states[:, -2] + s * (states[:, -1] - states[:, -2])


def collect(closed_loop, context, parameters, run):
    """The SimulationResult (metrics still empty): the loggers' logs, or
    the recorded steps up to the fall with the signals replayed."""
    if not any(closed_loop.signal_ports.values()):
        return _logged(closed_loop, context, parameters, run["fell_at"])
    index, times, states = run["index"], run["times"], run["states"]
    logs = replay(closed_loop, times, states)
    for plane, rows in index.items():
        logs[plane]["state"] = (times, states[rows])
    return SimulationResult(
        times={plane: times for plane in logs},
        states={plane: logs[plane]["state"][1] for plane in logs},
        torques={plane: logs[plane]["torque"][1][0] for plane in logs},
        logs=logs, metrics={}, parameters=parameters)


def replay(closed_loop, times, states):
    """{plane: {name: (times, values)}} of the loop's signal_ports at the
    diagram states (columns of ``states``) and times, evaluated with the
    loop's own systems in a scratch context."""
    context = closed_loop.diagram.CreateDefaultContext()
    ports = [(plane, name, port, port.get_system().GetMyContextFromRoot(
        context)) for plane, named in closed_loop.signal_ports.items()
        for name, port in named.items() if name != "state"]
    values = {key[:2]: np.empty((key[2].size(), times.size))
              for key in ports}
    for k, t in enumerate(times):
        context.SetTime(t)
        context.SetContinuousState(states[:, k])
        for plane, name, port, sub in ports:
            values[plane, name][:, k] = port.Eval(sub)
    logs = {plane: {} for plane in closed_loop.signal_ports}
    for (plane, name), data in values.items():
        logs[plane][name] = (times, data)
    return logs


def _logged(closed_loop, context, parameters, fell_at=None):
    """The SimulationResult of the loggers' logs (metrics still empty),
    up to the fall."""
    times, states, torques, logs = {}, {}, {}, {}
    end = np.inf if fell_at is None else fell_at
    for plane, log in closed_loop.loggers.items():
        found = {name: logger.FindLog(context)
                 for name, logger in log.items()}
        logs[plane] = {name: (f.sample_times()[f.sample_times() <= end],
                              f.data()[:, f.sample_times() <= end])
                       for name, f in found.items()}
        found = {name: LogData(*value) for name, value in logs[plane].items()}
        times[plane] = found["state"].sample_times()
        states[plane] = found["state"].data()
        torques[plane] = found["torque"].data()[0]
    return SimulationResult(times=times, states=states, torques=torques,
                            logs=logs, metrics={}, parameters=parameters)


def _peak_tilt_deg(states, plane_lean):
    """The body's largest tilt from vertical (deg): with pitch phi_x and
    roll -phi_y, ballbot_drake.model.body_tilt (exact for a single
    plane).  Planes
    logged at different times fall back to the tilt of the per-plane
    peaks (an upper bound)."""
    phi = [states[plane][1] for plane in PLANES if plane in states]
    if len(phi) == 1:
        return plane_lean[PLANES.index(next(iter(states)))]
    if phi[0].shape != phi[1].shape:
        a, b = np.radians(plane_lean)
        return float(np.degrees(np.arccos(np.cos(a) * np.cos(b))))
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
        "final_position": final_position,
        "final_velocity": final_velocity,
        "final_lean_deg": final_lean,
        "peak_lean_deg": _peak_tilt_deg(result.states, plane_lean),
        "peak_plane_lean_deg": plane_lean,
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
