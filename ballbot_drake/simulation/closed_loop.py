"""Closed-loop diagrams (paper Sec. VI-VII): plant, trajectory source,
balancing and tracking controllers, optional feedforward torque (Eq. 14),
the LQR alternative, and their simulation with Drake's Simulator."""

import dataclasses
import time

import numpy as np

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.common import RandomDistribution
from pydrake.systems.primitives import (
    Adder, ConstantVectorSource, LogVectorOutput, MatrixGain, Multiplexer,
    RandomSource, Saturation, TrajectorySource, ZeroOrderHold)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import dynamics

from ballbot_drake.control import (
    BalancingController, ControllerGains, LqrController, TrackingController)
from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import PlaneTrajectories
from ballbot_drake.model import BallbotPlant
from ballbot_drake.model import BallbotPlantSymbolic
from ballbot_drake.model import BallbotPlantStickSlip

CONTROLLERS = ("pid", "lqr", "none")
PLANT_MODELS = ("symbolic", "python", "stick_slip")


def plane_trajectories(plan):
    """{plane: PlaneTrajectories} of a plan (any plan of
    ballbot_drake.planning: its plane_trajectories()), or such a dict."""
    if isinstance(plan, dict):
        if not all(isinstance(v, PlaneTrajectories) for v in plan.values()):
            raise TypeError("a dict plan must map planes to "
                            "PlaneTrajectories")
        return dict(plan)
    if not hasattr(plan, "plane_trajectories"):
        raise TypeError(f"cannot play a plan of type "
                        f"{type(plan).__name__}")
    return plan.plane_trajectories()


def PlanSource(plane_plan=None, theta_hold=0.0):
    """The trajectory source of one plane, a Diagram named
    "trajectory_source" (Drake TrajectorySources inside).

    .. pydrake_system::

        name: trajectory_source
        output_ports:
        - phi_plan
        - theta_plan
        - plan_state
        - feedforward_torque

    phi_plan: [phi_p, phidot_p]; theta_plan: [theta_p, thetadot_p];
    plan_state: [theta_p, phi_p, thetadot_p, phidot_p]; feedforward_torque:
    [tau] of Eq. 14.  Past the plan's end the angles hold and the rates
    and torque are zero.  Without a plan (pure balancing) it outputs
    phi_p = 0 and theta_p = theta_hold at rest.
    """
    builder = DiagramBuilder()
    if plane_plan is None:
        body = builder.AddNamedSystem("body", ConstantVectorSource([0., 0.]))
        ball = builder.AddNamedSystem(
            "ball", ConstantVectorSource([float(theta_hold), 0.0]))
        torque = builder.AddNamedSystem("torque", ConstantVectorSource([0.]))
    else:
        body = builder.AddNamedSystem(
            "body", TrajectorySource(plane_plan.body,
                                     output_derivative_order=1))
        # [theta_p, thetadot_p] held after the end: thetadot_p(tf) ~ 0 by
        # the plan's terminal condition.
        ball = builder.AddNamedSystem("ball",
                                      TrajectorySource(plane_plan.ball))
        torque = builder.AddNamedSystem(
            "torque", TrajectorySource(plane_plan.torque))
    mux = builder.AddNamedSystem("plan_state_mux", Multiplexer([2, 2]))
    # [phi, phidot, theta, thetadot] -> [theta, phi, thetadot, phidot]
    order = builder.AddNamedSystem("plan_state_order", MatrixGain(np.array(
        [[0., 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0]])))
    builder.Connect(body.get_output_port(), mux.get_input_port(0))
    builder.Connect(ball.get_output_port(), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), order.get_input_port())
    builder.ExportOutput(body.get_output_port(), "phi_plan")
    builder.ExportOutput(ball.get_output_port(), "theta_plan")
    builder.ExportOutput(order.get_output_port(), "plan_state")
    builder.ExportOutput(torque.get_output_port(), "feedforward_torque")
    diagram = builder.Build()
    diagram.set_name("trajectory_source")
    return diagram


@dataclasses.dataclass
class ClosedLoop:
    """A built closed loop: the Diagram, its named parts per plane, and
    the loggers (per plane: "state", "torque", "phi_desired",
    "phi_compensation", "phi_plan", "theta_plan")."""
    diagram: object
    planes: dict
    loggers: dict
    end_time: float
    controller: str
    tracking: bool
    feedforward: bool
    parameters: BallbotParameters

    def plant(self, plane="x"):
        return self.planes[plane]["plant"]


def build_closed_loop(plan=None, *, planes=None, controller="pid",
                      tracking=True, feedforward=False, gains=None,
                      plant_parameters=None, controller_parameters=None,
                      friction="coulomb",
                      friction_velocity_scale=(
                          dynamics.DEFAULT_FRICTION_VELOCITY_SCALE),
                      torque_limit=None, push=None, plant="symbolic",
                      log_period=0.0, control_period=None,
                      sensor_noise=None):
    """Builds the closed loop of the paper's Fig. 5 (per plane):

        trajectory_source -> tracking_controller -> phi_desired ->
        balancing_controller -> torque (+ feedforward) -> plant

    Args:
        plan: a plan from ballbot_drake.planning.core (None: pure balancing,
            phi_d = 0).
        planes: the planes to build ("x",) or ("x", "y"); default from the
            plan (a planar plan is plane "x"; no plan: ("x",)).
        controller: "pid" (the paper's cascade), "lqr" (Drake's
            LinearQuadraticRegulator with an integral of the ball error, on
            the upright linearization), or "none" (open-loop feedforward
            torque alone).
        tracking: with "pid", close the tracking loop (False: the paper's
            feedforward tracking, phi_d = phi_p).
        feedforward: add the Eq. 14 torque of the plan to the torque.
        gains: ControllerGains (default: the designed defaults).
        plant_parameters: the simulated robot (default Table I);
            controller_parameters: the model the LQR is designed on.
        torque_limit: saturate the motor torque at +-torque_limit (N m).
        push: {plane: (start_s, duration_s, force_N)}, a horizontal push
            on the body's centre of mass.
        plant: "symbolic" (BallbotPlantSymbolic, evaluated in C++; the
            default) or "python" (the BallbotPlant LeafSystem), the same
            equations with the smoothed sgn; or "stick_slip"
            (BallbotPlantStickSlip: exact Coulomb friction with stiction,
            hybrid; ``friction`` must be "coulomb").
        log_period: the loggers' sampling period (s); 0 logs every
            integrator step.
        control_period: if given (s), the controllers see the state through
            a zero-order hold sampled at this period and their torque is
            held likewise (a sample-and-hold digital loop around the
            continuous controllers).
        sensor_noise: (sigma_theta, sigma_phi) (rad): white Gaussian noise,
            resampled every 10 ms (Drake RandomSource), added to the
            measured theta and phi; the noise is drawn from the context's
            random state (diagram.SetRandomContext).
    Returns a ClosedLoop.
    """
    if plant not in PLANT_MODELS:
        raise ValueError(f"unknown plant {plant!r}; expected one of "
                         f"{PLANT_MODELS}")
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; expected one "
                         f"of {CONTROLLERS}")
    if controller == "lqr" and not tracking:
        raise ValueError("the LQR controller feeds back the ball angle; "
                         "tracking=False applies to the pid controller")
    dynamics.check_friction_model(friction)
    if torque_limit is not None and not (np.isfinite(torque_limit)
                                         and torque_limit > 0):
        raise ValueError(f"torque_limit must be > 0, got {torque_limit!r}")
    gains = ControllerGains() if gains is None else gains
    plant_parameters = plant_parameters or BallbotParameters()
    controller_parameters = controller_parameters or BallbotParameters()
    sources = plane_trajectories(plan) if plan is not None else {}
    if planes is None:
        planes = tuple(sources) if sources else ("x",)
    planes = tuple(planes)
    for plane in planes:
        if plane not in ("x", "y"):
            raise ValueError(f"unknown plane {plane!r}; expected 'x' or 'y'")
        if plan is not None and plane not in sources:
            raise ValueError(f"the plan has no plane {plane!r}")
    if controller == "none" and plan is None:
        raise ValueError("controller='none' plays the plan's feedforward "
                         "torque and needs a plan")
    if control_period is not None and not (np.isfinite(control_period)
                                           and control_period > 0):
        raise ValueError(f"control_period must be > 0, got "
                         f"{control_period!r}")
    if sensor_noise is not None and (len(sensor_noise) != 2 or not all(
            np.isfinite(v) and v >= 0 for v in sensor_noise)):
        raise ValueError(f"sensor_noise must be (sigma_theta, sigma_phi) "
                         f">= 0, got {sensor_noise!r}")
    push = push or {}
    for plane, value in push.items():
        if plane not in planes or len(value) != 3 or not all(
                np.isfinite(v) for v in value) or value[1] <= 0:
            raise ValueError(f"push must be {{plane: (start, duration > 0, "
                             f"force)}} for a built plane, got {push!r}")

    if plant == "stick_slip":
        if friction != "coulomb":
            raise ValueError("plant='stick_slip' models Coulomb friction; "
                             f"got friction={friction!r}")
        def make_plant(parameters, friction, friction_velocity_scale):
            return BallbotPlantStickSlip(parameters)
    else:
        make_plant = BallbotPlantSymbolic if plant == "symbolic" else \
            BallbotPlant
    builder = DiagramBuilder()
    parts, loggers = {}, {}
    for plane in planes:
        def name(base, plane=plane):
            return f"{base}_{plane}"
        model = builder.AddNamedSystem(name("plant"), make_plant(
            parameters=plant_parameters, friction=friction,
            friction_velocity_scale=friction_velocity_scale))
        source = builder.AddNamedSystem(
            name("trajectory_source"), PlanSource(sources.get(plane)))
        part = {"plant": model, "trajectory_source": source}
        state = model.GetOutputPort("state")
        true_state = state
        if sensor_noise is not None:
            noise = builder.AddNamedSystem(name("sensor_noise"), RandomSource(
                RandomDistribution.kGaussian, 2, 0.01))
            scale = builder.AddNamedSystem(name("sensor_noise_scale"),
                                           MatrixGain(np.array(
                [[sensor_noise[0], 0.0], [0.0, sensor_noise[1]],
                 [0.0, 0.0], [0.0, 0.0]])))
            measured = builder.AddNamedSystem(name("measured_state"),
                                              Adder(2, 4))
            builder.Connect(noise.get_output_port(), scale.get_input_port())
            builder.Connect(scale.get_output_port(),
                            measured.get_input_port(0))
            builder.Connect(state, measured.get_input_port(1))
            state = measured.get_output_port()
        if control_period is not None:
            sampler = builder.AddNamedSystem(
                name("state_sample_hold"), ZeroOrderHold(control_period, 4))
            builder.Connect(state, sampler.get_input_port())
            state = sampler.get_output_port()
        torques = []
        log = {"state": _log(true_state, builder, log_period,
                             name("log_state")),
               "phi_plan": _log(source.GetOutputPort("phi_plan"), builder,
                                log_period, name("log_phi_plan")),
               "theta_plan": _log(source.GetOutputPort("theta_plan"),
                                  builder, log_period,
                                  name("log_theta_plan"))}
        if controller == "pid":
            balancing = builder.AddNamedSystem(
                name("balancing_controller"), BalancingController(gains))
            part["balancing_controller"] = balancing
            builder.Connect(state, balancing.GetInputPort("state"))
            if tracking:
                track = builder.AddNamedSystem(
                    name("tracking_controller"), TrackingController(gains))
                part["tracking_controller"] = track
                builder.Connect(source.GetOutputPort("theta_plan"),
                                track.GetInputPort("theta_plan"))
                builder.Connect(source.GetOutputPort("phi_plan"),
                                track.GetInputPort("phi_plan"))
                builder.Connect(state, track.GetInputPort("state"))
                phi_desired = track.GetOutputPort("phi_desired")
                log["phi_compensation"] = _log(
                    track.GetOutputPort("phi_compensation"), builder,
                    log_period, name("log_phi_compensation"))
            else:
                phi_desired = source.GetOutputPort("phi_plan")
            builder.Connect(phi_desired,
                            balancing.GetInputPort("phi_desired"))
            log["phi_desired"] = _log(phi_desired, builder, log_period,
                                      name("log_phi_desired"))
            torques.append(balancing.GetOutputPort("torque"))
        elif controller == "lqr":
            lqr = builder.AddNamedSystem(name("lqr_controller"),
                                         LqrController(controller_parameters,
                                                       gains))
            part["lqr_controller"] = lqr
            builder.Connect(source.GetOutputPort("plan_state"),
                            lqr.GetInputPort("plan_state"))
            builder.Connect(state, lqr.GetInputPort("state"))
            torques.append(lqr.GetOutputPort("torque"))
        if feedforward or controller == "none":
            torques.append(source.GetOutputPort("feedforward_torque"))
        if len(torques) > 1:
            total = builder.AddNamedSystem(name("torque_sum"),
                                           Adder(len(torques), 1))
            for i, port in enumerate(torques):
                builder.Connect(port, total.get_input_port(i))
            torque = total.get_output_port()
        else:
            torque = torques[0]
        if control_period is not None:
            hold = builder.AddNamedSystem(
                name("torque_sample_hold"), ZeroOrderHold(control_period, 1))
            builder.Connect(torque, hold.get_input_port())
            torque = hold.get_output_port()
        if torque_limit is not None:
            saturation = builder.AddNamedSystem(
                name("torque_limit"),
                Saturation([-torque_limit], [torque_limit]))
            builder.Connect(torque, saturation.get_input_port())
            torque = saturation.get_output_port()
        builder.Connect(torque, model.GetInputPort("torque"))
        log["torque"] = _log(torque, builder, log_period,
                             name("log_torque"))
        if plane in push:
            t0, duration, force = push[plane]
            pulse = PiecewisePolynomial.ZeroOrderHold(
                [0.0, t0, t0 + duration, t0 + duration + 1.0],
                [[0.0, force, 0.0, 0.0]])
            pusher = builder.AddNamedSystem(name("push"),
                                            TrajectorySource(pulse))
        else:
            pusher = builder.AddNamedSystem(name("push"),
                                            ConstantVectorSource([0.0]))
        builder.Connect(pusher.get_output_port(),
                        model.GetInputPort("body_force"))
        parts[plane] = part
        loggers[plane] = log
    diagram = builder.Build()
    diagram.set_name("ballbot_closed_loop")
    end_time = max((s.end_time for s in sources.values()), default=0.0)
    return ClosedLoop(diagram=diagram, planes=parts, loggers=loggers,
                      end_time=end_time, controller=controller,
                      tracking=tracking, feedforward=feedforward,
                      parameters=plant_parameters)


def _log(port, builder, period, name):
    if period:
        logger = LogVectorOutput(port, builder, publish_period=period)
    else:
        logger = LogVectorOutput(port, builder)
    logger.set_name(name)
    return logger


# ---------------------------------------------------------------------------
# Simulation.

@dataclasses.dataclass
class SimulationResult:
    """Logs and the summary of a closed-loop run."""
    times: dict       # plane -> sample times (s)
    states: dict      # plane -> (4, n) [theta, phi, thetadot, phidot]
    torques: dict     # plane -> (n,) applied torque (N m)
    logs: dict        # plane -> {name: (times, data)}
    metrics: dict     # the JSON summary
    parameters: BallbotParameters  # the simulated robot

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
    planes = closed_loop.planes
    for plane, x0 in (initial_states or {}).items():
        if plane not in planes:
            raise ValueError(f"initial state for unknown plane {plane!r}")
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (4,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"initial state of plane {plane} must be 4 "
                             f"finite numbers, got {x0!r}")
        plant = planes[plane]["plant"]
        plant.GetMyMutableContextFromRoot(context).SetContinuousState(x0)
    limit = np.radians(fall_limit_deg)
    fell = {"value": False, "time": None}
    plants = [(plane, part["plant"]) for plane, part in planes.items()]

    def monitor(root):
        for plane, plant in plants:
            x = plant.GetMyContextFromRoot(root).get_continuous_state_vector()
            if not abs(x[1]) <= limit:  # also catches NaN
                fell["value"], fell["time"] = True, root.get_time()
                return EventStatus.ReachedTermination(
                    plant, f"plane {plane} fell: |phi| > {fall_limit_deg} "
                    f"deg")
        return EventStatus.DidNothing()

    simulator.set_monitor(monitor)
    start = time.perf_counter()
    simulator.AdvanceTo(t_final)
    wall = time.perf_counter() - start
    times, states, torques, logs = {}, {}, {}, {}
    for plane, log in closed_loop.loggers.items():
        found = {name: logger.FindLog(context)
                 for name, logger in log.items()}
        logs[plane] = {name: (f.sample_times(), f.data())
                       for name, f in found.items()}
        times[plane] = found["state"].sample_times()
        states[plane] = found["state"].data()
        torques[plane] = found["torque"].data()[0]
    result = SimulationResult(times=times, states=states, torques=torques,
                              logs=logs, metrics={},
                              parameters=run_parameters)
    result.metrics.update(_metrics(result, closed_loop, fell, wall,
                                   context.get_time(),
                                   integrator.get_num_steps_taken()))
    return result


def _metrics(result, closed_loop, fell, wall, sim_time, steps):
    final_position, final_velocity, final_lean = [0.0, 0.0], [0.0, 0.0], \
        [0.0, 0.0]
    peak_lean, peak_torque, peak_comp = 0.0, 0.0, 0.0
    index = {"x": 0, "y": 1}
    tracking_error = [0.0, 0.0]
    for plane, x in result.states.items():
        i = index[plane]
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
