"""The closed-loop Diagram of the paper's Fig. 5 (Sec. VI-VII), per plane:

    trajectory_source -> controller -> torque (+ feedforward, Eq. 14)
    -> plant -> state -> sensing -> controller

build_closed_loop wires it from a ClosedLoopConfig with one small helper
per job: plants, sensing, the controller (the PID cascade in one place;
the LQR and a user's controller through make_controller), actuation,
the plant's torque (loop breaks, disturbance), push, logging.
"""

import dataclasses

import numpy as np

from pydrake.common import RandomDistribution
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder, ConstantVectorSource, MatrixGain, RandomSource, Saturation,
    TrajectorySource, ZeroOrderHold)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.control import (
    BalancingController, ControllerGains, LqrController, TrackingController)
from ballbot_drake.model import (
    PLANES, BallbotMultibody, BallbotParameters, BallbotPlant,
    BallbotPlantStickSlip, BallbotPlantSymbolic)
from ballbot_drake.simulation.config import ClosedLoopConfig
from ballbot_drake.simulation.digital import (
    add_digital_cascade, folds_torque_limit)
from ballbot_drake.simulation.logs import Logs, MuxedLogs, RowsLogger
from ballbot_drake.simulation.fused import LeanSymbolicPlant
from ballbot_drake.simulation.sources import PlanPorts, plane_trajectories

#: The ports a make_controller(plane) System must have.
CONTROLLER_INPUTS = ("state", "plan_state")
CONTROLLER_OUTPUT = "torque"


@dataclasses.dataclass
class ClosedLoop:
    """A built closed loop: the Diagram, its named parts per plane, the
    loggers (per plane: "state", "torque", "phi_desired",
    "phi_compensation", "phi_plan", "theta_plan") and the config.

    The Diagram exports each plane's true state as output state_<plane>
    (and the ports of config.break_loop / disturbance_input).  Only the
    logged signals have loggers (config.log_signals); the others are in
    signal_ports.  ``planes[plane]["plant"]`` has set_ballbot_parameters;
    a baked plant (config.bake_parameters) accepts only ``parameters``,
    and simulate(plant_parameters=...) then uses rebuild."""
    diagram: object
    planes: dict
    loggers: dict
    end_time: float
    parameters: BallbotParameters
    config: ClosedLoopConfig
    #: plane -> {name: OutputPort} of the signals not logged (replayed
    #: from the state by simulate; see ClosedLoopConfig.log_signals).
    signal_ports: dict = dataclasses.field(default_factory=dict)
    #: f(plant_parameters) -> the same loop built for other parameters.
    rebuild: object = None
    #: Only the plant state is output and logged (a fused loop built with
    #: state_only, for batch runs): simulate() refuses it.
    state_only: bool = False

    @property
    def controller(self):
        return self.config.controller

    @property
    def tracking(self):
        return self.config.tracking

    @property
    def feedforward(self):
        return self.config.feedforward

    def plant(self, plane="x"):
        return self.planes[plane]["plant"]


@dataclasses.dataclass
class PlantPorts:
    """One plane's plant: the System (a later 3D plant may serve both
    planes) and the ports the builder wires."""
    system: object
    torque: object      # InputPort [tau] (N m)
    body_force: object  # InputPort [F] (N)
    state: object       # OutputPort [theta, phi, thetadot, phidot]


def build_closed_loop(plan=None, *, config=None, planes=None, gains=None,
                      plant_parameters=None, controller_parameters=None,
                      make_controller=None, **overrides):
    """Builds the closed loop of the paper's Fig. 5 (per plane).

    Args:
        plan: a plan of ballbot_drake.planning (its plane_trajectories())
            or {plane: PlaneTrajectories}; None: pure balancing, phi_d = 0.
        config: a ClosedLoopConfig (default: its defaults); ``overrides``
            are its field names (controller="lqr", torque_limit=50.0,
            ...) replacing those of config; an unknown one is a TypeError.
        planes: the planes to build ("x",) or ("x", "y"); default from the
            plan (no plan: ("x",)).
        gains: ControllerGains (default: the designed defaults).
        plant_parameters: the simulated robot (default Table I);
            controller_parameters: the model the LQR is designed on.
        make_controller: f(plane) -> System with input ports "state" (the
            measured [theta, phi, thetadot, phidot]) and "plan_state" (the
            planned one, same order) and output port "torque" [tau]; the
            config's controller becomes "custom".  controller=f is the
            same.
    Returns a ClosedLoop.
    """
    loop = _build(plan, config, planes, gains, plant_parameters,
                  controller_parameters, make_controller, overrides)
    if loop.config.plant == "symbolic" and loop.config.bake_parameters:
        def rebuild(parameters):
            return _build(plan, loop.config, planes, gains, parameters,
                          controller_parameters, make_controller, {})
        loop.rebuild = rebuild
    return loop


def _build(plan, config, planes, gains, plant_parameters,
           controller_parameters, make_controller, overrides,
           external=False):
    """build_closed_loop's work; ``external``: the plan, push and sensor
    noise are diagram inputs "<name>_<plane>" instead of sources."""
    config, make_controller = _resolve_config(config, make_controller,
                                              overrides)
    sources = plane_trajectories(plan) if plan is not None else {}
    planes = _check_planes(planes, sources, plan is not None)
    config.validate(planes, has_plan=plan is not None)
    gains = ControllerGains() if gains is None else gains
    plant_parameters = plant_parameters or BallbotParameters()
    if config.controller == "lqr":
        design = controller_parameters or BallbotParameters()

        def make_controller(plane):
            return LqrController(design, gains)
    builder = DiagramBuilder()
    parts, loggers, plants, ports = {}, {}, {}, {}
    for plane in planes:
        if plane not in plants:  # a plant may serve several planes
            plants.update(add_plants(builder, plane, planes, config,
                                     plant_parameters))
        plan_ports = PlanPorts(builder, plane, sources.get(plane),
                               external=external)
        log = (MuxedLogs if config.plant == "multibody" else Logs)(
            builder, plane, config.log_period,
            config.logs_signals() and not external)
        parts[plane] = _wire_plane(builder, plane, plants[plane],
                                   plan_ports, config, gains,
                                   make_controller, log)
        if isinstance(log, MuxedLogs):
            log.finish()
        loggers[plane], ports[plane] = log.loggers, log.ports
    diagram = builder.Build()
    diagram.set_name("ballbot_closed_loop")
    end_time = max((s.end_time for s in sources.values()), default=0.0)
    return ClosedLoop(diagram=diagram, planes=parts, loggers=loggers,
                      end_time=end_time, parameters=plant_parameters,
                      config=config, signal_ports=ports)


def _resolve_config(config, make_controller, overrides):
    """The ClosedLoopConfig with overrides applied, and make_controller
    (controller=f is make_controller=f)."""
    config = ClosedLoopConfig() if config is None else config
    if callable(overrides.get("controller")):
        if make_controller is not None:
            raise TypeError("give make_controller or a callable "
                            "controller, not both")
        make_controller = overrides.pop("controller")
    config = config.replace(**overrides)
    if make_controller is not None:
        if config.controller not in ("pid", "custom") or (
                "controller" in overrides):
            raise ValueError(f"make_controller replaces the controller; "
                             f"got controller={config.controller!r} too")
        config = config.replace(controller="custom")
    elif config.controller == "custom":
        raise ValueError("controller='custom' needs make_controller")
    return config, make_controller


def _check_planes(planes, sources, has_plan):
    if planes is None:
        planes = tuple(sources) if sources else ("x",)
    planes = tuple(planes)
    for plane in planes:
        if plane not in PLANES:
            raise ValueError(f"unknown plane {plane!r}; expected one of "
                             f"{PLANES}")
        if has_plan and plane not in sources:
            raise ValueError(f"the plan has no plane {plane!r}")
    return planes


def add_plants(builder, plane, planes, config, parameters):
    """Adds the plant that serves ``plane`` (of the built ``planes``) and
    returns {plane: PlantPorts} for every plane it serves.

    The planar models (config.plant) serve one plane each, "plant_<plane>"
    with ports "torque", "body_force" -> "state".  A plant of both planes
    (one System with inputs "torque_x", "torque_y", ...) would return the
    same System with each plane's ports.  The builder adds the plants
    plane by plane between the planes' other systems: that order is the
    continuous state's, which the integrator's numbers depend on."""
    if config.plant == "multibody":
        return _add_multibody(builder, planes, config, parameters)
    if config.plant == "stick_slip":
        model = BallbotPlantStickSlip(parameters)
    elif config.plant == "symbolic" and config.bake_parameters:
        model = LeanSymbolicPlant(
            parameters, friction=config.friction,
            friction_velocity_scale=config.friction_velocity_scale)
    else:
        make = BallbotPlantSymbolic if config.plant == "symbolic" \
            else BallbotPlant
        model = make(parameters=parameters, friction=config.friction,
                     friction_velocity_scale=config.friction_velocity_scale)
    plant = builder.AddNamedSystem(f"plant_{plane}", model)
    return {plane: PlantPorts(
        system=plant, torque=plant.GetInputPort("torque"),
        body_force=plant.GetInputPort("body_force"),
        state=plant.GetOutputPort("state"))}


def _add_multibody(builder, planes, config, parameters):
    """The 3D MultibodyPlant "plant_multibody" serving both planes (an
    unbuilt plane gets zero torque and push).  With the digital PID
    cascade (or no controller) the loop has no continuous state: the
    plant is built discrete_only."""
    plant = builder.AddNamedSystem("plant_multibody", BallbotMultibody(
        parameters, config.multibody_parameters(),
        discrete_only=config.controller in ("pid", "none")))
    ports = {}
    for plane in PLANES:
        ports[plane] = PlantPorts(
            system=plant, torque=plant.GetInputPort(f"torque_{plane}"),
            body_force=plant.GetInputPort(f"body_force_{plane}"),
            state=plant.GetOutputPort(f"state_{plane}"))
        if plane not in planes:
            zero = builder.AddNamedSystem(f"idle_{plane}",
                                          ConstantVectorSource([0.0]))
            builder.Connect(zero.get_output_port(), ports[plane].torque)
            builder.Connect(zero.get_output_port(), ports[plane].body_force)
    return {plane: ports[plane] for plane in planes}


def _wire_plane(builder, plane, plant, source, config, gains,
                make_controller, log):
    """Everything of one plane around its plant (source: its PlanPorts);
    its parts."""
    part = {"plant": plant.system, "trajectory_source": source}
    builder.ExportOutput(plant.state, f"state_{plane}")
    measured = add_sensing(builder, plane, plant.state, config,
                           source.external)
    log.add("state", plant.state)
    if not source.external:
        add_plan_logs(log, source, config)
    if config.controller == "pid":
        torque = add_pid_cascade(builder, plane, measured, source, config,
                                 gains, part, log)
    elif config.controller == "none":
        torque = None
    else:
        torque = add_controller(builder, plane, measured, source,
                                make_controller, part,
                                config.controller == "lqr")
    torque = add_actuation(builder, plane, torque, source, config,
                           saturate=not folds_torque_limit(config))
    log.add("torque", torque)
    connect_plant_torque(builder, plane, torque, plant, config)
    if source.external:
        builder.ExportInput(plant.body_force, f"body_force_{plane}")
    else:
        add_push(builder, plane, plant, config.push.get(plane))
    return part


def add_plan_logs(log, source, config):
    """Logs "phi_plan" and "theta_plan": for the multibody loop, as rows
    of the plan's one stacked source (PlanPorts "plan", which its
    digital cascade reads too), else from their own sources."""
    if config.plant == "multibody" and config.logs_signals():
        plan = log.add("plan", source.port("plan"))
        log.loggers.pop("plan")
        for name, start in (("phi_plan", 0), ("theta_plan", 2)):
            log.loggers[name] = RowsLogger(plan, slice(start, start + 2))
        return
    log.add("phi_plan", source.port("phi_plan"))
    log.add("theta_plan", source.port("theta_plan"))


def add_sensing(builder, plane, state, config, external=False):
    """The measured state: the true one plus sensor noise on [theta, phi]
    (Drake RandomSource, resampled every 10 ms; external: the diagram
    input noise_<plane> of unit normals) and through a zero-order hold at
    control_period, as configured.  Returns its OutputPort."""
    if config.sensor_noise is not None:
        sigma_theta, sigma_phi = config.sensor_noise
        scale = builder.AddNamedSystem(f"sensor_noise_scale_{plane}",
                                       MatrixGain(np.array(
            [[sigma_theta, 0.0], [0.0, sigma_phi], [0.0, 0.0], [0.0, 0.0]])))
        measured = builder.AddNamedSystem(f"measured_state_{plane}",
                                          Adder(2, 4))
        if external:
            builder.ExportInput(scale.get_input_port(), f"noise_{plane}")
        else:
            noise = builder.AddNamedSystem(
                f"sensor_noise_{plane}", RandomSource(
                    RandomDistribution.kGaussian, 2, 0.01))
            builder.Connect(noise.get_output_port(),
                            scale.get_input_port())
        builder.Connect(scale.get_output_port(), measured.get_input_port(0))
        builder.Connect(state, measured.get_input_port(1))
        state = measured.get_output_port()
    if config.control_period is not None:
        sampler = builder.AddNamedSystem(
            f"state_sample_hold_{plane}",
            ZeroOrderHold(config.control_period, 4))
        builder.Connect(state, sampler.get_input_port())
        state = sampler.get_output_port()
    return state


def add_pid_cascade(builder, plane, state, source, config, gains, part,
                    log):
    """The paper's PID cascade (Sec. VI, Fig. 5), the one place it is
    wired: the tracking PID on theta gives phi_d = phi_p + [phi_c, 0]
    (Eq. 15; tracking=False: phi_d = phi_p), the balancing PID on phi
    gives the torque.  With break_loop "phi_compensation", phi_c is the
    output break_out_<plane> and the sum takes the input break_in_<plane>.
    Returns the torque OutputPort.

    With plant "multibody" (discrete-time) the cascade is digital, at the
    plant's time step (simulation/digital.py)."""
    if config.plant == "multibody":
        return add_digital_cascade(builder, plane, state, source, config,
                                   gains, part, log)
    balancing = builder.AddNamedSystem(f"balancing_controller_{plane}",
                                       BalancingController(gains))
    part["balancing_controller"] = balancing
    builder.Connect(state, balancing.GetInputPort("state"))
    phi_desired = None  # the plan's
    if config.tracking:
        track = builder.AddNamedSystem(f"tracking_controller_{plane}",
                                       TrackingController(gains))
        part["tracking_controller"] = track
        for name in ("theta_plan", "phi_plan"):
            source.connect(name, track.GetInputPort(name))
        builder.Connect(state, track.GetInputPort("state"))
        compensation = track.GetOutputPort("phi_compensation")
        phi_desired = track.GetOutputPort("phi_desired")
        log.add("phi_compensation", compensation)
        if config.break_loop == "phi_compensation":
            builder.ExportOutput(compensation, f"break_out_{plane}")
            lift = builder.AddNamedSystem(f"break_lift_{plane}", MatrixGain(
                np.array([[1.0], [0.0]])))
            builder.ExportInput(lift.get_input_port(), f"break_in_{plane}")
            total = builder.AddNamedSystem(f"break_phi_desired_{plane}",
                                           Adder(2, 2))
            source.connect("phi_plan", total.get_input_port(0))
            builder.Connect(lift.get_output_port(), total.get_input_port(1))
            phi_desired = total.get_output_port()
    if phi_desired is None:
        source.connect("phi_plan", balancing.GetInputPort("phi_desired"))
        if not source.external:
            log.add("phi_desired", source.port("phi_plan"))
    else:
        builder.Connect(phi_desired, balancing.GetInputPort("phi_desired"))
        log.add("phi_desired", phi_desired)
    return balancing.GetOutputPort("torque")


def add_controller(builder, plane, state, source, make_controller, part,
                   lqr=False):
    """make_controller(plane)'s System, fed the measured state and the
    plan_state; named "lqr_controller_<plane>" (lqr) or
    "controller_<plane>".  Returns its torque OutputPort."""
    system = make_controller(plane)
    for name in CONTROLLER_INPUTS:
        if not system.HasInputPort(name):
            raise ValueError(f"make_controller({plane!r}) gave a System "
                             f"without an input port {name!r}; it needs "
                             f"{CONTROLLER_INPUTS} -> {CONTROLLER_OUTPUT!r}")
    if not system.HasOutputPort(CONTROLLER_OUTPUT):
        raise ValueError(f"make_controller({plane!r}) gave a System without "
                         f"an output port {CONTROLLER_OUTPUT!r}")
    key = "lqr_controller" if lqr else "controller"
    controller = builder.AddNamedSystem(f"{key}_{plane}", system)
    part[key] = controller
    source.connect("plan_state", controller.GetInputPort("plan_state"))
    builder.Connect(state, controller.GetInputPort("state"))
    return controller.GetOutputPort(CONTROLLER_OUTPUT)


def add_actuation(builder, plane, torque, source, config, saturate=True):
    """The motor torque command: the controller's torque (None: none) plus
    the plan's Eq. 14 torque (feedforward, or controller "none"), held at
    control_period and saturated at torque_limit, as configured (not
    ``saturate``: the torque is saturated already)."""
    torques = [] if torque is None else [torque]
    if config.feedforward or config.controller == "none":
        if source.external:
            adder = builder.AddNamedSystem(f"feedforward_{plane}",
                                           Adder(1, 1))
            source.connect("feedforward_torque", adder.get_input_port(0))
            torques.append(adder.get_output_port())
        else:
            torques.append(source.port("feedforward_torque"))
    torque = torques[0]
    if len(torques) > 1:
        total = builder.AddNamedSystem(f"torque_sum_{plane}",
                                       Adder(len(torques), 1))
        for i, port in enumerate(torques):
            builder.Connect(port, total.get_input_port(i))
        torque = total.get_output_port()
    if config.control_period is not None:
        hold = builder.AddNamedSystem(
            f"torque_sample_hold_{plane}",
            ZeroOrderHold(config.control_period, 1))
        builder.Connect(torque, hold.get_input_port())
        torque = hold.get_output_port()
    if config.torque_limit is not None and saturate:
        limit = config.torque_limit
        saturation = builder.AddNamedSystem(
            f"torque_limit_{plane}", Saturation([-limit], [limit]))
        builder.Connect(torque, saturation.get_input_port())
        torque = saturation.get_output_port()
    return torque


def connect_plant_torque(builder, plane, torque, plant, config):
    """The torque the plant receives: the command, or (break_loop
    "torque") the input break_in_<plane> with the command exported as
    break_out_<plane>; plus the input torque_disturbance_<plane> if
    disturbance_input."""
    if config.break_loop == "torque":
        builder.ExportOutput(torque, f"break_out_{plane}")
    if config.disturbance_input:
        total = builder.AddNamedSystem(f"torque_disturbance_sum_{plane}",
                                       Adder(2, 1))
        builder.ExportInput(total.get_input_port(1),
                            f"torque_disturbance_{plane}")
        if config.break_loop != "torque":
            builder.Connect(torque, total.get_input_port(0))
        received, free = total.get_output_port(), total.get_input_port(0)
        builder.Connect(received, plant.torque)
    else:
        free = plant.torque
        if config.break_loop != "torque":
            builder.Connect(torque, plant.torque)
    if config.break_loop == "torque":
        builder.ExportInput(free, f"break_in_{plane}")


def add_push(builder, plane, plant, push):
    """The body force: the push (start_s, duration_s, force_N) as a pulse,
    or zero."""
    if push is not None:
        t0, duration, force = push
        pulse = PiecewisePolynomial.ZeroOrderHold(
            [0.0, t0, t0 + duration, t0 + duration + 1.0],
            [[0.0, force, 0.0, 0.0]])
        pusher = builder.AddNamedSystem(f"push_{plane}",
                                        TrajectorySource(pulse))
    else:
        pusher = builder.AddNamedSystem(f"push_{plane}",
                                        ConstantVectorSource([0.0]))
    builder.Connect(pusher.get_output_port(), plant.body_force)


def open_plane_diagram(config, gains, parameters, plane):
    """One plane's closed loop of build_closed_loop with plant "python"
    and the plan, push and sensor noise as diagram inputs
    "<name>_<plane>" (for generating the fused path; no loggers; of
    config.push only this plane's, which the diagram takes as an input)."""
    config = config.replace(plant="python", log_signals=False, push={
        k: v for k, v in config.push.items() if k == plane})
    return _build(None, config, (plane,), gains, parameters, None, None,
                  {}, external=True)
