"""The closed-loop Diagram of the paper's Fig. 5 (Sec. VI-VII):

    plan_source, push, noise -> inputs -> loop -> outputs -> logger

The "loop" subsystem holds, per plane, the plant, the sensing, the
controller (the PID cascade, the LQR or a user's), the actuation and the
push; its ONE input port "inputs" is every plane's plan (and, as
configured, feedforward torque, push force and unit sensor noise), its
ONE output port "outputs" every plane's logged signals, recorded by ONE
VectorLogSink in C++.  The generated path (simulation/generated.py)
replaces that subsystem by its symbolic conversion and keeps the rest.
"""

import dataclasses

import numpy as np

from pydrake.common import RandomDistribution
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder, ConstantVectorSource, Demultiplexer, LogVectorOutput, MatrixGain,
    Multiplexer, RandomSource, Saturation, TrajectorySource, ZeroOrderHold)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.control import (
    ControllerGains, LqrController, PidCascade, check_closed_loop_stable)
from ballbot_drake.control.dp import DpController, DpPolicy
from ballbot_drake.control.stability import (
    CONTROLLERS as STABILITY_CHECKED)
from ballbot_drake.model import (
    PLANES, BallbotMultibody, BallbotParameters, BallbotPlant,
    BallbotPlantStickSlip, coefficients_vector)
from ballbot_drake.simulation.config import PUSH_KEYS, ClosedLoopConfig
from ballbot_drake.simulation.digital import (
    add_digital_cascade, folds_torque_limit)
from ballbot_drake.simulation.finite_torque import FiniteTorque
from ballbot_drake.simulation.sources import plan_source, plane_trajectories

#: The ports a make_controller(plane) System must have.
CONTROLLER_INPUTS = ("state", "plan_state")
CONTROLLER_OUTPUT = "torque"
#: The source of a generated loop's model coefficients (its last input
#: piece): a ConstantVectorSource, its value a parameter of the context.
COEFFICIENTS = "model_coefficients"
#: The rows of a plane's plan input: [phi_p, phidot_p, theta_p,
#: thetadot_p]; the named views of it the controllers read.
PLAN_VIEWS = {"phi_plan": (0, 1), "theta_plan": (2, 3),
              "plan_state": (2, 0, 3, 1)}


@dataclasses.dataclass
class ClosedLoop:
    """A built closed loop.

    diagram: the Diagram, exporting each plane's true plant state as
    output state_<plane> (and the ports of config.break_loop /
    disturbance_input).  loop: its "loop" subsystem (a Diagram of
    separate systems, or the generated SymbolicVectorSystem).  planes:
    {plane: {name: System}} of the separate systems ("plant", and
    "pid_cascade", "lqr_controller" or "controller"; empty for a
    generated loop).  layout: {plane: {signal:
    slice}} of the loop's output logged by ``logger`` ("state" [theta,
    phi, thetadot, phidot], "torque", and as the controller has them
    "phi_compensation", "phi_desired", "phi_plan", "theta_plan").
    inputs: [(plane, piece, size)] of the loop's input, in order.
    state_rows: {plane: the rows of its plant state in the loop's
    continuous state} of a generated loop (None: separate systems).
    gains: the ControllerGains it was built with.
    """
    diagram: object
    loop: object
    planes: dict
    layout: dict
    logger: object
    inputs: list
    end_time: float
    parameters: BallbotParameters
    config: ClosedLoopConfig
    plan: dict
    state_rows: dict = None
    gains: ControllerGains = None

    @property
    def generated(self):
        """Whether ``loop`` is the generated system."""
        return self.state_rows is not None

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
        """The plane's plant System (ValueError on a generated loop, whose
        plant is rows of its one system)."""
        if self.generated:
            raise ValueError("a generated loop has no plant System: its "
                             "plants are rows of its 'loop' system")
        return self.planes[plane]["plant"]

    def plants(self):
        """The distinct plant Systems (a plant may serve two planes; none
        in a generated loop)."""
        if self.generated:
            return []
        return list({id(part["plant"]): part["plant"]
                     for part in self.planes.values()}.values())

    def set_parameters(self, root_context, parameters):
        """Writes the simulated robot's BallbotParameters into a context
        of the diagram (no rebuild)."""
        if self.generated:
            source = self.diagram.GetSubsystemByName(COEFFICIENTS)
            source.get_mutable_source_value(
                source.GetMyMutableContextFromRoot(root_context)
            ).SetFromVector(coefficients_vector(parameters))
            return
        for plant in self.plants():
            plant.set_ballbot_parameters(
                plant.GetMyMutableContextFromRoot(root_context), parameters)

    def set_states(self, root_context, states):
        """Writes {plane: [theta, phi, thetadot, phidot]} into the plants'
        states in a context of the diagram."""
        states = {plane: _checked_state(plane, x, self.layout)
                  for plane, x in states.items()}
        if self.generated:
            context = self.loop.GetMyMutableContextFromRoot(root_context)
            values = context.get_continuous_state_vector().CopyToVector()
            for plane, x in states.items():
                values[self.state_rows[plane]] = x
            context.SetContinuousState(values)
            return
        for plant in self.plants():
            mine = {plane: x for plane, x in states.items()
                    if self.planes[plane]["plant"] is plant}
            if mine:
                plant.set_planar_states(
                    plant.GetMyMutableContextFromRoot(root_context), mine)

    def log(self, root_context):
        """{plane: {signal: (times, data)}} of the logger in a context."""
        found = self.logger.FindLog(root_context)
        times, data = found.sample_times(), found.data()
        return {plane: {name: (times, data[rows])
                        for name, rows in signals.items()}
                for plane, signals in self.layout.items()}


def _checked_state(plane, x, layout):
    if plane not in layout:
        raise ValueError(f"initial state for unknown plane {plane!r}")
    x = np.asarray(x, dtype=float)
    if x.shape != (4,) or not np.all(np.isfinite(x)):
        raise ValueError(f"initial state of plane {plane} must be 4 finite "
                         f"numbers, got {x!r}")
    return x


@dataclasses.dataclass
class PlantPorts:
    """One plane's plant: the System (the multibody plant serves both
    planes) and the ports the builder wires."""
    system: object
    torque: object      # InputPort [tau] (N m)
    body_force: object  # InputPort [F] (N)
    state: object       # OutputPort [theta, phi, thetadot, phidot]


def build_closed_loop(plan=None, *, config=None, planes=None, gains=None,
                      plant_parameters=None, controller_parameters=None,
                      make_controller=None, allow_unstable=False,
                      **overrides):
    """Builds the closed loop of the paper's Fig. 5 (per plane) as
    separate systems.

    Args:
        plan: a plan of ballbot_drake.planning (its plane_trajectories())
            or {plane: PlaneTrajectories}; None: balancing in place.
        config: a ClosedLoopConfig (default: its defaults); ``overrides``
            are its field names (controller="lqr", torque_limit_Nm=50.0,
            ...) replacing those of config; an unknown one is a TypeError.
        planes: the planes to build ("x",) or ("x", "y"); default from the
            plan (no plan: ("x",)).
        gains: ControllerGains (default: the designed defaults).
        plant_parameters: the simulated robot's default (Table I); any
            other can be written into a context (ClosedLoop.
            set_parameters); controller_parameters: the model the LQR is
            designed on.
        make_controller: f(plane) -> System with input ports "state" (the
            measured [theta, phi, thetadot, phidot]) and "plan_state" (the
            planned one, same order) and output port "torque" [tau]; the
            config's controller becomes "custom".  controller=f is the
            same.
        allow_unstable: build gains that do not stabilize the upright
            linearization of the pid or lqr loop on controller_parameters
            (else control.UnstableGainsError, naming the gains and the
            eigenvalue: control.check_closed_loop_stable).
    Returns a ClosedLoop.
    """
    config, make_controller = _resolve_config(config, make_controller,
                                              overrides)
    plans = plane_trajectories(plan) if plan is not None else {}
    planes = _check_planes(planes, plans, plan is not None)
    config.validate(planes, has_plan=plan is not None)
    gains = ControllerGains() if gains is None else gains
    parameters = plant_parameters or BallbotParameters()
    design = controller_parameters or BallbotParameters()
    if config.controller in STABILITY_CHECKED and not allow_unstable:
        check_closed_loop_stable(gains, design, config.controller,
                                 tracking=config.tracking)
    if config.controller == "lqr":
        def make_controller(plane):
            return LqrController(design, gains, config.torque_limit_Nm)
    elif config.controller == "dp":
        policy = DpPolicy.load()
        if config.torque_limit_Nm is None:
            raise ValueError(
                f"controller 'dp': its policy is computed for a drive "
                f"limit of {policy.torque_limit:g} N m; an unlimited drive "
                f"(torque_limit_Nm None) cannot run it")

        def make_controller(plane):
            return DpController(policy, config.torque_limit_Nm, gains,
                                design)
    inputs = input_pieces(config, planes)
    loop, parts, layout = _loop_diagram(config, planes, inputs, gains,
                                        parameters, make_controller, design)
    return assemble(loop, planes=planes, parts=parts, layout=layout,
                    inputs=inputs, plans=plans, config=config,
                    parameters=parameters, gains=gains)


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
        if not callable(make_controller):
            raise TypeError(f"make_controller must be callable, got "
                            f"{make_controller!r}")
        if config.controller not in ("pid", "custom") or (
                "controller" in overrides):
            raise ValueError(f"make_controller replaces the controller; "
                             f"got controller={config.controller!r} too")
        config = config.replace(controller="custom")
    elif config.controller == "custom":
        raise ValueError("controller='custom' needs make_controller")
    return config, make_controller


def _check_planes(planes, plans, has_plan):
    if planes is None:
        planes = tuple(plans) if plans else ("x",)
    planes = tuple(planes)
    for plane in planes:
        if plane not in PLANES:
            raise ValueError(f"unknown plane {plane!r}; expected one of "
                             f"{PLANES}")
        if has_plan and plane not in plans:
            raise ValueError(f"the plan has no plane {plane!r}")
    return planes


def input_pieces(config, planes):
    """[(plane, piece, size)] of the loop's input: every plane's plan
    [phi_p, phidot_p, theta_p, thetadot_p] first (one source can feed
    them all), then per plane its Eq. 14 torque (feedforward, or
    controller "none"), push force and 2 unit sensor noises, as
    configured."""
    pieces = [(plane, "plan", 4) for plane in planes]
    for plane in planes:
        if config.feedforward or config.controller == "none":
            pieces.append((plane, "feedforward_torque", 1))
        if config.push.get(plane) is not None:
            pieces.append((plane, "push", 1))
        if config.sensor_noise_rad is not None:
            pieces.append((plane, "noise", 2))
    return pieces


class LoopInputs:
    """The loop Diagram's pieces of its input port, by plane: port(name)
    gives "plan" and its PLAN_VIEWS (MatrixGains, added when first
    used) and the other pieces; connect(name, input_port) feeds one."""

    def __init__(self, builder, pieces):
        self._builder = builder
        split = builder.AddNamedSystem("input_pieces", Demultiplexer(
            [size for _, _, size in pieces]))
        builder.ExportInput(split.get_input_port(), "inputs")
        self._ports = {(plane, name): split.get_output_port(k)
                       for k, (plane, name, _) in enumerate(pieces)}

    def plane(self, plane):
        return _PlaneInputs(self, plane)

    def port(self, plane, name):
        key = (plane, name)
        if key not in self._ports:
            if name not in PLAN_VIEWS:
                raise KeyError(f"the loop has no input {name!r} for plane "
                               f"{plane!r}")
            rows = PLAN_VIEWS[name]
            select = np.zeros((len(rows), 4))
            select[range(len(rows)), rows] = 1.0
            view = self._builder.AddNamedSystem(f"{name}_{plane}",
                                                MatrixGain(select))
            self._builder.Connect(self._ports[plane, "plan"],
                                  view.get_input_port())
            self._ports[key] = view.get_output_port()
        return self._ports[key]


class _PlaneInputs:
    """LoopInputs of one plane (the ``source`` the wiring helpers take)."""

    def __init__(self, inputs, plane):
        self._inputs, self._plane = inputs, plane

    def port(self, name):
        return self._inputs.port(self._plane, name)

    def has(self, name):
        return name in PLAN_VIEWS or (
            (self._plane, name) in self._inputs._ports)

    def connect(self, name, input_port):
        self._inputs._builder.Connect(self.port(name), input_port)


class Signals:
    """A plane's signals to log: add(name, port) records an OutputPort
    (in order); the loop's output stacks them plane after plane."""

    def __init__(self):
        self.ports = {}

    def add(self, name, port):
        self.ports[name] = port
        return port


def _loop_diagram(config, planes, pieces, gains, parameters,
                  make_controller, design=None):
    """The "loop" Diagram: its input "inputs" (``pieces``), per plane the
    plant, sensing, controller, actuation and push, its output "outputs"
    (each plane's signals stacked); and the parts and layout.  design:
    the robot the PID cascade's braking curve is designed for."""
    builder = DiagramBuilder()
    inputs = LoopInputs(builder, pieces)
    plants, parts, signals = {}, {}, {}
    for plane in planes:
        if plane not in plants:  # a plant may serve several planes
            plants.update(add_plants(builder, plane, planes, config,
                                     parameters))
        signals[plane] = Signals()
        parts[plane] = _wire_plane(builder, plane, plants[plane],
                                   inputs.plane(plane), config, gains,
                                   make_controller, signals[plane], design)
    ports = [port for plane in planes
             for port in signals[plane].ports.values()]
    mux = builder.AddNamedSystem("outputs_mux", Multiplexer(
        [port.size() for port in ports]))
    for k, port in enumerate(ports):
        builder.Connect(port, mux.get_input_port(k))
    builder.ExportOutput(mux.get_output_port(), "outputs")
    layout, row = {}, 0
    for plane in planes:
        layout[plane] = {}
        for name, port in signals[plane].ports.items():
            layout[plane][name] = slice(row, row + port.size())
            row += port.size()
    loop = builder.Build()
    loop.set_name("loop")
    return loop, parts, layout


def assemble(loop, *, planes, parts, layout, inputs, plans, config,
    parameters, state_rows=None, gains=None):
    """The closed loop around ``loop`` (the separate systems' Diagram, or
    with ``state_rows`` its generated system: the same input and
    output): the plan
    source, the push and noise sources (and for a generated loop the
    COEFFICIENTS source) into its input, one logger of its output,
    state_<plane> exported; and the loop's other ports (break_loop,
    disturbance_input) exported under their names."""
    builder = DiagramBuilder()
    core = builder.AddNamedSystem("loop", loop)
    # A generated loop's one input and output are the Diagram's "inputs"
    # and "outputs".
    loop_in, loop_out = (core.get_input_port(), core.get_output_port()) \
        if state_rows is not None else (core.GetInputPort("inputs"),
                                        core.GetOutputPort("outputs"))
    sources = plan_source(builder, plans, planes, config)
    pieces = list(inputs)
    if (planes, "plan") in sources:  # one port feeds every plane's plan
        pieces = [(planes, "plan", 4 * len(planes))] + pieces[len(planes):]
    if len(pieces) == 1:
        feeds = [loop_in]
    else:
        mux = builder.AddNamedSystem("inputs_mux", Multiplexer(
            [size for _, _, size in pieces]))
        builder.Connect(mux.get_output_port(), loop_in)
        feeds = [mux.get_input_port(k) for k in range(len(pieces))]
    for feed, (plane, name, _) in zip(feeds, pieces):
        if name == "push":
            port = _push_source(builder, plane, config.push[plane])
        elif name == "noise":
            port = builder.AddNamedSystem(
                f"sensor_noise_{plane}", RandomSource(
                    RandomDistribution.kGaussian, 2, 0.01)).get_output_port()
        elif name == COEFFICIENTS:
            port = builder.AddNamedSystem(COEFFICIENTS, ConstantVectorSource(
                coefficients_vector(parameters))).get_output_port()
        else:
            port = sources[plane, name]
        builder.Connect(port, feed)
    sizes, names = [], []
    for plane in planes:
        state = layout[plane]["state"]
        end = max(s.stop for s in layout[plane].values())
        sizes += [4] + ([end - state.stop] if end > state.stop else [])
        names += [f"state_{plane}"] + ([None] if end > state.stop else [])
    split = builder.AddNamedSystem("outputs", Demultiplexer(sizes))
    builder.Connect(loop_out, split.get_input_port())
    for k, name in enumerate(names):
        if name is not None:
            builder.ExportOutput(split.get_output_port(k), name)
    for port in _ports(core.get_input_port, loop.num_input_ports()):
        if port != loop_in:
            builder.ExportInput(port, port.get_name())
    for port in _ports(core.get_output_port, loop.num_output_ports()):
        if port != loop_out:
            builder.ExportOutput(port, port.get_name())
    if config.log_period_s:
        logger = LogVectorOutput(loop_out, builder,
                                 publish_period=config.log_period_s)
    else:
        logger = LogVectorOutput(loop_out, builder)
    logger.set_name("logger")
    diagram = builder.Build()
    diagram.set_name("ballbot_closed_loop")
    return ClosedLoop(
        diagram=diagram, loop=core, planes=parts, layout=layout,
        logger=logger, inputs=inputs,
        end_time=max((p.end_time for p in plans.values()), default=0.0),
        parameters=parameters, config=config, plan=plans,
        state_rows=state_rows, gains=gains)


def _ports(get, count):
    return [get(k) for k in range(count)]


def add_plants(builder, plane, planes, config, parameters):
    """Adds the plant that serves ``plane`` (of the built ``planes``) and
    returns {plane: PlantPorts} for every plane it serves.

    The planar models (config.plant) serve one plane each, "plant_<plane>"
    with ports "torque", "body_force" -> "state"; the multibody plant
    serves both planes (inputs "torque_x", "torque_y", ...)."""
    if config.plant == "multibody":
        return _add_multibody(builder, planes, config, parameters)
    if config.plant == "stick_slip":
        model = BallbotPlantStickSlip(parameters)
    else:
        model = BallbotPlant(
            parameters=parameters, friction=config.friction,
            friction_velocity_scale=config.friction_velocity_scale_rad_per_s)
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
                make_controller, log, design=None):
    """Everything of one plane around its plant (source: its loop
    inputs, log: its Signals); its parts."""
    part = {"plant": plant.system}
    log.add("state", plant.state)
    measured = add_sensing(builder, plane, plant.state, source, config)
    if config.controller == "pid":
        torque = add_pid_cascade(builder, plane, measured, source, config,
                                 gains, part, log, design)
    elif config.controller == "none":
        torque = None
    else:
        torque = add_controller(builder, plane, measured, source,
                                make_controller, part,
                                config.controller == "lqr", log)
    torque = add_actuation(builder, plane, torque, source, config,
                           saturate=not folds_torque_limit(config))
    log.add("torque", torque)
    connect_plant_torque(builder, plane, torque, plant, config)
    if source.has("push"):
        builder.Connect(source.port("push"), plant.body_force)
    else:
        zero = builder.AddNamedSystem(f"no_push_{plane}",
                                      ConstantVectorSource([0.0]))
        builder.Connect(zero.get_output_port(), plant.body_force)
    log.add("phi_plan", source.port("phi_plan"))
    log.add("theta_plan", source.port("theta_plan"))
    return part


def add_sensing(builder, plane, state, source, config):
    """The measured state: the true one plus sensor noise on [theta, phi]
    (the loop input "noise" of 2 unit normals scaled by
    config.sensor_noise_rad) and through a zero-order hold at
    control_period_s, as configured.  Returns its OutputPort."""
    if config.sensor_noise_rad is not None:
        sigma_theta, sigma_phi = config.sensor_noise_rad
        scale = builder.AddNamedSystem(f"sensor_noise_scale_{plane}",
                                       MatrixGain(np.array(
            [[sigma_theta, 0.0], [0.0, sigma_phi], [0.0, 0.0], [0.0, 0.0]])))
        measured = builder.AddNamedSystem(f"measured_state_{plane}",
                                          Adder(2, 4))
        source.connect("noise", scale.get_input_port())
        builder.Connect(scale.get_output_port(), measured.get_input_port(0))
        builder.Connect(state, measured.get_input_port(1))
        state = measured.get_output_port()
    if config.control_period_s is not None:
        sampler = builder.AddNamedSystem(
            f"state_sample_hold_{plane}",
            ZeroOrderHold(config.control_period_s, 4))
        builder.Connect(state, sampler.get_input_port())
        state = sampler.get_output_port()
    return state


def add_pid_cascade(builder, plane, state, source, config, gains, part,
                    log, design=None):
    """The paper's PID cascade (Sec. VI, Fig. 5), the control.PidCascade
    "pid_cascade_<plane>" (part["pid_cascade"]): the tracking PID on
    theta gives phi_d = phi_p + [phi_c, 0] (Eq. 15; tracking=False:
    phi_d = phi_p), the balancing PID on phi gives the torque.  With
    break_loop "phi_compensation", phi_c is the output break_out_<plane>
    and the sum takes the input break_in_<plane>.  Returns the torque
    OutputPort.

    With plant "multibody" (discrete-time) the cascade is digital, at the
    plant's time step (simulation/digital.py).  design: the robot its
    braking curve is designed for (TrackingController; None: Table
    I's)."""
    if config.plant == "multibody":
        return add_digital_cascade(builder, plane, state, source, config,
                                   gains, part, log, design)
    opened = config.break_loop == "phi_compensation"
    cascade = builder.AddNamedSystem(f"pid_cascade_{plane}", PidCascade(
        gains, tracking=config.tracking, break_compensation=opened,
        torque_limit=config.torque_limit_Nm, parameters=design))
    part["pid_cascade"] = cascade
    builder.Connect(state, cascade.GetInputPort("state"))
    source.connect("phi_plan", cascade.GetInputPort("phi_plan"))
    if config.tracking:
        source.connect("theta_plan", cascade.GetInputPort("theta_plan"))
        log.add("phi_compensation",
                cascade.GetOutputPort("phi_compensation"))
    if opened:
        builder.ExportOutput(cascade.GetOutputPort("phi_compensation"),
                             f"break_out_{plane}")
        builder.ExportInput(cascade.GetInputPort("phi_compensation_in"),
                            f"break_in_{plane}")
    log.add("phi_desired", cascade.GetOutputPort("phi_desired"))
    return cascade.GetOutputPort("torque")


def add_controller(builder, plane, state, source, make_controller, part,
                   lqr=False, log=None):
    """make_controller(plane)'s System, fed the measured state and the
    plan_state; named "lqr_controller_<plane>" (lqr) or
    "controller_<plane>"; its "phi_compensation" output, where it has
    one (the DpController's cascade), logged in ``log``.  Returns its
    torque OutputPort."""
    system = make_controller(plane)
    if not all(hasattr(system, name) for name in (
            "HasInputPort", "HasOutputPort")):
        raise TypeError(f"make_controller({plane!r}) must return a Drake "
                        f"System, got {system!r}")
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
    if log is not None and controller.HasOutputPort("phi_compensation"):
        log.add("phi_compensation",
                controller.GetOutputPort("phi_compensation"))
    torque = controller.GetOutputPort(CONTROLLER_OUTPUT)
    if lqr:
        return torque
    finite = builder.AddNamedSystem(f"finite_torque_{plane}", FiniteTorque(
        torque.size(), f"{key}_{plane}"))
    builder.Connect(torque, finite.GetInputPort("torque_in"))
    return finite.GetOutputPort("torque")


def add_actuation(builder, plane, torque, source, config, saturate=True):
    """The motor torque command: the controller's torque (None: none) plus
    the plan's Eq. 14 torque (feedforward, or controller "none"), held at
    control_period_s and saturated at torque_limit_Nm, as configured (not
    ``saturate``: the torque is saturated already)."""
    torques = [] if torque is None else [torque]
    if source.has("feedforward_torque"):
        torques.append(source.port("feedforward_torque"))
    torque = torques[0]
    if len(torques) > 1:
        total = builder.AddNamedSystem(f"torque_sum_{plane}",
                                       Adder(len(torques), 1))
        for i, port in enumerate(torques):
            builder.Connect(port, total.get_input_port(i))
        torque = total.get_output_port()
    if config.control_period_s is not None:
        hold = builder.AddNamedSystem(
            f"torque_sample_hold_{plane}",
            ZeroOrderHold(config.control_period_s, 1))
        builder.Connect(torque, hold.get_input_port())
        torque = hold.get_output_port()
    if config.torque_limit_Nm is not None and saturate:
        limit = config.torque_limit_Nm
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


def _push_source(builder, plane, push):
    """The body force of the push ({start_s, duration_s, force_N}) as a
    pulse; its OutputPort."""
    t0, duration, force = (push[key] for key in PUSH_KEYS)
    pulse = PiecewisePolynomial.ZeroOrderHold(
        [0.0, t0, t0 + duration, t0 + duration + 1.0],
        [[0.0, force, 0.0, 0.0]])
    return builder.AddNamedSystem(f"push_{plane}", TrajectorySource(
        pulse)).get_output_port()
