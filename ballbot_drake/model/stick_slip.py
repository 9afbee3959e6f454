"""The planar plant with exact Coulomb friction and stiction: the ball-body
joint either slips (friction D_c sgn + D_v thetadot with a fixed sign) or
sticks (thetaddot = 0 while the friction it needs stays within D_c),
switching at witness-function events.

Unlike the smoothed sgn of BallbotPlant (friction="coulomb"), there is no
stiff band at zero speed: in every mode the equations are smooth, so the
integrators take long steps (implicit or explicit), and a torque below D_c
holds the ball (no creep).

BallbotPlantStickSlip is a Diagram of two parts: the equations of both
modes evaluated in C++ (a SymbolicVectorSystem,
that reads the mode as an input), and StickSlipMode, a small LeafSystem
holding the mode as a discrete state with the two witness functions that
switch it.  It is float-only (the mode logic does not convert to
AutoDiffXd; use BallbotPlant for Linearize and gradients).
"""

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable, if_then_else
from pydrake.systems.framework import (
    Diagram, DiagramBuilder, EventStatus, LeafSystem,
    UnrestrictedUpdateEvent, WitnessFunctionDirection)
from pydrake.systems.primitives import (
    ConstantVectorSource, MatrixGain, Multiplexer, SymbolicVectorSystem)

from ballbot_drake.model import dynamics, scalar
from ballbot_drake.model.interface import (
    DiagramPlantInterface, check_parameters, require_parameters)
from ballbot_drake.model.parameters import (
    BallbotParameters, COEFFICIENT_NAMES, ModelCoefficients)

STICK = 0.0


def stuck_motion(p, x, tau, force=0.0):
    """(phiddot with the ball-body joint locked, the friction torque the
    lock needs) at x = [theta, phi, thetadot, phidot], for any scalar type
    and BallbotParameters or ModelCoefficients ``p``: the unactuated row of
    Eq. 1 with thetaddot = 0 gives phiddot, the actuated row the friction
    that closes it."""
    phi, thetadot, phidot = x[1], x[2], x[3]
    s, c = scalar.sin(phi), scalar.cos(phi)
    m12, m22 = dynamics.coupled_mass_entries(p, c)
    push = dynamics.body_force_generalized(p, phi, force)
    coriolis = dynamics.coriolis_entry(p, s, phidot)
    phiddot = (push[1] - coriolis - dynamics.gravity_entry(p, s)) / m22
    needed = tau + push[0] - m12 * phiddot - coriolis - p.D_v * thetadot
    return phiddot, needed


def hybrid_state_derivative(p, x, tau, force, mode):
    """xdot in a mode, as symbolic Expressions (``mode`` a symbol): STICK
    (0) holds thetadot; +1 / -1 slips with the Coulomb torque D_c * mode
    (Eq. 1-5 with sgn(thetadot) = mode)."""
    phiddot, _ = stuck_motion(p, x, tau, force)
    slip = dynamics.generalized_acceleration(
        p, x[:2], x[2:], tau - p.D_c * mode, "viscous", body_force=force)
    stuck = mode == STICK
    return np.array([x[2], x[3], if_then_else(stuck, 0.0 * x[2], slip[0]),
                     if_then_else(stuck, phiddot, slip[1])])


class StickSlipMode(LeafSystem):
    """The mode of the ball-body joint: +1 / -1 slipping forwards /
    backwards, 0 stuck, a discrete state set at initialization and switched
    by two witness functions (a slip stops when thetadot reaches zero; a
    stiction breaks when the friction it needs reaches D_c).

    Inputs "state" (the plant's x), "torque", "body_force" and
    "coefficients" (ModelCoefficients, so the thresholds follow the plant's
    context parameters); output "mode" (the discrete state itself, so it
    does not depend on the inputs)."""

    def __init__(self):
        LeafSystem.__init__(self)
        self._mode = self.DeclareDiscreteState(1)
        self._state = self.DeclareVectorInputPort("state", 4)
        self._torque = self.DeclareVectorInputPort("torque", 1)
        self._force = self.DeclareVectorInputPort("body_force", 1)
        self._coefficients = self.DeclareVectorInputPort(
            "coefficients", len(COEFFICIENT_NAMES))
        self.DeclareStateOutputPort("mode", self._mode)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        # Witnesses see sign changes within a continuous step only; an
        # input that jumps at a discrete update (sensor noise, a sampled
        # controller, a push) can carry the needed friction past D_c
        # between steps, so each step starts by checking the mode.
        self.DeclarePerStepUnrestrictedUpdateEvent(self._check)
        self._stop = self.MakeWitnessFunction(
            "slip stops", WitnessFunctionDirection.kPositiveThenNonPositive,
            self._slip_witness, UnrestrictedUpdateEvent(self._on_stop))
        self._break = self.MakeWitnessFunction(
            "stiction breaks",
            WitnessFunctionDirection.kPositiveThenNonPositive,
            self._stick_witness, UnrestrictedUpdateEvent(self._on_break))

    def mode(self, context):
        return context.get_discrete_state(self._mode).GetAtIndex(0)

    def _needed(self, context):
        """(x, the friction the locked joint needs, D_c)."""
        x = self._state.Eval(context)
        p = ModelCoefficients(*self._coefficients.Eval(context))
        _, needed = stuck_motion(p, x, self._torque.Eval(context)[0],
                                 self._force.Eval(context)[0])
        return x, needed, p.D_c

    def _choose(self, context):
        """The mode at rest: stuck if the lock needs no more than D_c, else
        slipping the way the torque pushes."""
        _, needed, D_c = self._needed(context)
        return STICK if abs(needed) <= D_c else float(np.sign(needed))

    def _set(self, state, mode):
        state.get_mutable_discrete_state().get_mutable_vector(
            self._mode).SetAtIndex(0, mode)

    def _initialize(self, context, state):
        thetadot = self._state.Eval(context)[2]
        self._set(state, float(np.sign(thetadot)) if thetadot != 0.0
                  else self._choose(context))

    def _check(self, context, state):
        mode = self.mode(context)
        if mode == STICK:
            _, needed, D_c = self._needed(context)
            if abs(needed) > D_c:
                self._set(state, float(np.sign(needed)))
                return EventStatus.Succeeded()
        else:
            thetadot = self._state.Eval(context)[2]
            if mode * thetadot < 0.0:
                self._set(state, float(np.sign(thetadot)))
                return EventStatus.Succeeded()
        return EventStatus.DidNothing()

    def _slip_witness(self, context):
        mode = self.mode(context)
        if mode == STICK:
            return 1.0
        return mode * self._state.Eval(context)[2]

    def _stick_witness(self, context):
        if self.mode(context) != STICK:
            return 1.0
        _, needed, D_c = self._needed(context)
        return D_c - abs(needed)

    def _on_stop(self, context, event, state):
        self._set(state, self._choose(context))

    def _on_break(self, context, event, state):
        _, needed, _ = self._needed(context)
        self._set(state, float(np.sign(needed)))

    def DoGetWitnessFunctions(self, context):
        return [self._stop, self._break]


class SymbolicPlantDiagram(Diagram, DiagramPlantInterface):
    """The stick-slip plant's frame, evaluated in C++: a Diagram with
    BallbotPlant's interface (PlantInterface).

    Input ports "torque" [tau] (N m) and "body_force" [F] (N), both must be
    connected; output ports "state" [theta, phi, thetadot, phidot] (rad,
    rad/s) and "position" [x, xdot] (m, m/s) with x = r (theta + phi).
    The state is the continuous state of the subsystem "dynamics".

    The parameters are context values: the ConstantVectorSource
    "coefficients" holds the ModelCoefficients the dynamics read (fewer
    symbols than the raw parameters, so cheaper to evaluate) and
    "parameters" the BallbotParameters they were computed from (a record
    for get_ballbot_parameters, read by no system); set_ballbot_parameters
    writes both.  The "position" output uses the
    ball radius the plant was built with, so r cannot be changed in a
    context.
    """

    def _build(self, parameters, state_derivative, num_extra=0,
               extra_systems=None):
        """Builds the diagram into self: a SymbolicVectorSystem "dynamics"
        (state x, input [tau, F, ModelCoefficients, extra]) whose
        derivative is state_derivative(coefficients, x, tau, F, extra)
        evaluated once on symbolic variables.  ``extra_systems(builder,
        core, mux, coefficients)`` adds what feeds the extra inputs (mux
        port 3)."""
        self._parameters = parameters
        builder = DiagramBuilder()
        x = MakeVectorVariable(4, "x")
        u = MakeVectorVariable(2, "u")
        cv = MakeVectorVariable(len(COEFFICIENT_NAMES), "c")
        extra = MakeVectorVariable(num_extra, "e") if num_extra else []
        xdot = state_derivative(
            ModelCoefficients(*[Expression(v) for v in cv]),
            [Expression(v) for v in x], Expression(u[0]), Expression(u[1]),
            [Expression(v) for v in extra])
        core = builder.AddNamedSystem("dynamics", SymbolicVectorSystem(
            state=x, input=np.concatenate([u, cv, extra]), dynamics=xdot,
            output=x))
        position = builder.AddNamedSystem("position", MatrixGain(
            parameters.r * np.array([[1.0, 1, 0, 0], [0, 0, 1, 1]])))
        coefficients = builder.AddNamedSystem(
            "coefficients", ConstantVectorSource(
                np.array(ModelCoefficients.of(parameters))))
        sizes = [1, 1, len(COEFFICIENT_NAMES)] + (
            [num_extra] if num_extra else [])
        mux = builder.AddNamedSystem("input_mux", Multiplexer(sizes))
        builder.Connect(coefficients.get_output_port(),
                        mux.get_input_port(2))
        builder.Connect(mux.get_output_port(), core.get_input_port())
        builder.Connect(core.get_output_port(), position.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "torque")
        builder.ExportInput(mux.get_input_port(1), "body_force")
        builder.ExportOutput(core.get_output_port(), "state")
        builder.ExportOutput(position.get_output_port(), "position")
        if extra_systems is not None:
            extra_systems(builder, core, mux, coefficients)
        self._core, self._coefficients = core, coefficients
        self._record = builder.AddNamedSystem(
            "parameters", ConstantVectorSource(parameters.to_vector()))
        builder.BuildInto(self)

    def set_ballbot_parameters(self, context, parameters):
        """Writes BallbotParameters into this plant's context (the model
        coefficients the dynamics read); r must be the built one."""
        require_parameters(parameters)
        if parameters.r != self._parameters.r:
            raise ValueError(
                f"the plant's position output is built for r = "
                f"{self._parameters.r}; build a new plant for r = "
                f"{parameters.r}")
        for source, value in (
                (self._record, parameters.to_vector()),
                (self._coefficients,
                 np.array(ModelCoefficients.of(parameters)))):
            source.get_mutable_source_value(self.GetMutableSubsystemContext(
                source, context)).SetFromVector(value)

    def get_ballbot_parameters(self, context) -> BallbotParameters:
        """The BallbotParameters in this plant's context."""
        return BallbotParameters.from_vector(self._record.get_source_value(
            self.GetSubsystemContext(self._record, context)).CopyToVector())


class BallbotPlantStickSlip(SymbolicPlantDiagram):
    """The planar plant with exact Coulomb friction and stiction (this
    module's docstring), a Diagram named "ballbot_plant_stick_slip".
    Ports and parameters as SymbolicPlantDiagram:
    inputs "torque" and "body_force" (N m, N; both must be connected),
    outputs "state" ([theta, phi, thetadot, phidot]) and "position" ([x,
    xdot], x = r (theta + phi)); friction is "coulomb" (the exact sgn, so
    friction_velocity_scale is None).

    When a slip stops, the witness isolates thetadot = 0 to the context's
    accuracy and the joint locks with whatever thetadot is left (below
    ~1e-6 rad/s at accuracy 1e-6; thetaddot = 0 holds it), so a stuck ball
    creeps at most at that speed; a run started at rest stays exactly at
    rest while stuck.  With runge_kutta5 the mode switches are missed
    (simulate refuses it)."""

    def __init__(self, parameters=None, friction="coulomb"):
        Diagram.__init__(self)
        p = check_parameters(parameters)
        if friction != "coulomb":
            raise ValueError(f"BallbotPlantStickSlip models Coulomb "
                             f"friction; got friction={friction!r}")
        self._friction, self._velocity_scale = friction, None

        def add_mode(builder, core, mux, coefficients):
            mode = builder.AddNamedSystem("stick_slip_mode", StickSlipMode())
            builder.Connect(mode.GetOutputPort("mode"),
                            mux.get_input_port(3))
            builder.Connect(core.get_output_port(),
                            mode.GetInputPort("state"))
            builder.Connect(coefficients.get_output_port(),
                            mode.GetInputPort("coefficients"))
            builder.ConnectInput("torque", mode.GetInputPort("torque"))
            builder.ConnectInput("body_force",
                                 mode.GetInputPort("body_force"))
            self._mode_system = mode

        self._build(p, lambda c, x, tau, force, extra:
                    hybrid_state_derivative(c, x, tau, force, extra[0]),
                    num_extra=1, extra_systems=add_mode)
        self.set_name("ballbot_plant_stick_slip")

    def mode(self, context):
        """The joint's mode in this plant's context: +1, -1 or 0 (stuck)."""
        return self._mode_system.mode(
            self.GetSubsystemContext(self._mode_system, context))
