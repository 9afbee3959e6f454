"""The ballbot plant as Drake systems: the planar model (Eq. 1-5) and the
3D robot as two decoupled planes (the paper's assumptions (ii) and (iii))."""

import numpy as np

from pydrake.common.containers import namedview
from pydrake.systems.framework import (
    BasicVector_, DiagramBuilder, LeafSystem_, NumericParameterIndex)
from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.primitives import (
    ConstantVectorSource, MatrixGain, Multiplexer, SymbolicVectorSystem)
from pydrake.systems.scalar_conversion import TemplateSystem

from ballbot_drake import dynamics
from ballbot_drake.parameters import (
    BallbotParameters, COEFFICIENT_NAMES, ModelCoefficients, PARAMETER_NAMES)

#: A view of the plant's numeric-parameter vector with the fields of
#: BallbotParameters, for any scalar type.
ParameterView = namedview("ParameterView", PARAMETER_NAMES)

#: A view of the planar state x = [theta, phi, thetadot, phidot].
BallbotState = namedview("BallbotState",
                         ["theta", "phi", "thetadot", "phidot"])


@TemplateSystem.define("BallbotPlant_")
def BallbotPlant_(T):

    class Impl(LeafSystem_[T]):
        r"""The planar ballbot of Nagarajan, Kantor and Hollis (2009), Eq. 1-5:

            M(q) qddot + C(q, qdot) + G(q) + D(qdot) = [tau, 0]

        with q = [theta, phi] (theta: ball angle relative to the body, phi:
        body lean from vertical, rad) and tau the motor torque between ball
        and body (N m).  See ballbot_drake.dynamics for M, C, G, D.

        .. pydrake_system::

            name: BallbotPlant
            input_ports:
            - torque
            - body_force
            output_ports:
            - state
            - position

        - ``torque``: [tau] (N m); unconnected means zero.
        - ``body_force``: [F] (N), a horizontal push at the body's centre
          of mass (a disturbance); unconnected means zero.
        - ``state``: x = [theta, phi, thetadot, phidot] (rad, rad/s),
          declared as 2 positions and 2 velocities.
        - ``position``: [x, xdot] of the ball centre on the floor, with
          x = r (theta + phi) (m, m/s).

        The physical parameters are a numeric parameter of the context (in
        ballbot_drake.parameters.PARAMETER_NAMES order), so one plant can be
        simulated with other parameters without rebuilding; they default to
        ``parameters``.

        Args:
            parameters: the default BallbotParameters (Table I).
            friction: "none", "viscous" (D_v only) or "coulomb" (Eq. 5 with
                sgn smoothed to tanh(thetadot / friction_velocity_scale)).
            friction_velocity_scale: v_s > 0 of the smoothed sgn (rad/s).
        """

        def _construct(self, parameters=None, friction="coulomb",
                       friction_velocity_scale=(
                           dynamics.DEFAULT_FRICTION_VELOCITY_SCALE),
                       converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            if parameters is None:
                parameters = BallbotParameters()
            if not isinstance(parameters, BallbotParameters):
                raise TypeError(
                    f"parameters must be BallbotParameters, got "
                    f"{type(parameters).__name__}")
            dynamics.check_friction_model(friction)
            v_s = float(friction_velocity_scale)
            if not (np.isfinite(v_s) and v_s > 0.0):
                raise ValueError(
                    f"friction_velocity_scale must be finite and > 0, got "
                    f"{friction_velocity_scale!r}")
            self._parameters = parameters
            self._friction = friction
            self._velocity_scale = v_s

            state_index = self.DeclareContinuousState(2, 2, 0)
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](parameters.to_vector()))
            self._torque_port = self.DeclareVectorInputPort("torque", 1)
            self._force_port = self.DeclareVectorInputPort("body_force", 1)
            self._state_port = self.DeclareStateOutputPort(
                "state", state_index)
            self._position_port = self.DeclareVectorOutputPort(
                "position", 2, self._calc_position,
                prerequisites_of_calc={
                    self.xc_ticket(), self.numeric_parameter_ticket(
                        NumericParameterIndex(self._parameter_index))})

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self, parameters=other._parameters, friction=other._friction,
                friction_velocity_scale=other._velocity_scale,
                converter=converter)

        # ---- accessors ------------------------------------------------
        @property
        def default_parameters(self) -> BallbotParameters:
            return self._parameters

        @property
        def friction(self) -> str:
            return self._friction

        @property
        def friction_velocity_scale(self) -> float:
            return self._velocity_scale

        def get_torque_input_port(self):
            return self._torque_port

        def get_body_force_input_port(self):
            return self._force_port

        def get_state_output_port(self):
            return self._state_port

        def get_position_output_port(self):
            return self._position_port

        def get_parameters(self, context) -> ParameterView:
            """The context's parameters as a ParameterView of T."""
            return ParameterView(context.get_numeric_parameter(
                self._parameter_index).CopyToVector())

        def set_parameters(self, context, parameters: BallbotParameters):
            """Writes validated BallbotParameters into the context."""
            if not isinstance(parameters, BallbotParameters):
                raise TypeError(
                    f"parameters must be BallbotParameters, got "
                    f"{type(parameters).__name__}")
            context.get_mutable_numeric_parameter(
                self._parameter_index).SetFromVector(parameters.to_vector())

        def get_state(self, context) -> BallbotState:
            return BallbotState(
                context.get_continuous_state_vector().CopyToVector())

        def set_state(self, context, x):
            x = np.asarray(x)
            if x.shape != (4,):
                raise ValueError(
                    f"the ballbot state is [theta, phi, thetadot, phidot]; "
                    f"got shape {x.shape}")
            context.SetContinuousState(x)

        def kinetic_energy(self, context):
            x = self.get_state(context)
            return dynamics.kinetic_energy(
                self.get_parameters(context), [x.theta, x.phi],
                [x.thetadot, x.phidot])

        def potential_energy(self, context):
            x = self.get_state(context)
            return dynamics.potential_energy(
                self.get_parameters(context), [x.theta, x.phi])

        def total_energy(self, context):
            return self.kinetic_energy(context) + self.potential_energy(
                context)

        # ---- computations ---------------------------------------------
        @staticmethod
        def _input(port, context):
            if port.HasValue(context):
                return port.Eval(context)[0]
            return T(0.0)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            p = self.get_parameters(context)
            xdot = dynamics.state_derivative(
                p, x, self._input(self._torque_port, context),
                self._friction, self._velocity_scale,
                self._input(self._force_port, context))
            derivatives.get_mutable_vector().SetFromVector(xdot)

        def _calc_position(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            r = context.get_numeric_parameter(
                self._parameter_index).GetAtIndex(PARAMETER_NAMES.index("r"))
            output.SetFromVector([r * (x[0] + x[1]), r * (x[2] + x[3])])

    return Impl


#: The default (float) instantiation.
BallbotPlant = BallbotPlant_[None]

def BallbotPlantSymbolic(parameters=None, friction="coulomb",
                         friction_velocity_scale=(
                             dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
    """The same planar plant, evaluated in C++: a Diagram named
    "ballbot_plant_symbolic" around a Drake SymbolicVectorSystem whose
    dynamics are ballbot_drake.dynamics.state_derivative evaluated once on
    symbolic state, input and coefficient variables (so it is the very same
    equation as BallbotPlant, and tests check they agree).  About 4 times
    cheaper per evaluation than the Python LeafSystem, and its AutoDiff
    Jacobians (for implicit integrators and Linearize) run in C++.

    Ports as BallbotPlant: inputs "torque", "body_force" (both must be
    connected), outputs "state" and "position".  The parameters are
    context values: the ConstantVectorSource "parameters" inside it holds
    BallbotParameters and "coefficients" their ModelCoefficients, which
    the dynamics read (fewer symbols than the raw parameters, so cheaper
    to evaluate); set_plant_parameters writes both.  The "position"
    output uses the ball radius the plant was built with, so
    set_plant_parameters refuses to change r.
    """
    if parameters is None:
        parameters = BallbotParameters()
    if not isinstance(parameters, BallbotParameters):
        raise TypeError(f"parameters must be BallbotParameters, got "
                        f"{type(parameters).__name__}")
    dynamics.check_friction_model(friction)
    v_s = float(friction_velocity_scale)
    if not (np.isfinite(v_s) and v_s > 0.0):
        raise ValueError(f"friction_velocity_scale must be finite and > 0, "
                         f"got {friction_velocity_scale!r}")
    builder = DiagramBuilder()
    add_symbolic_core(builder, parameters, lambda c, x, tau, force, extra:
                      dynamics.state_derivative(c, x, tau, friction, v_s,
                                                force))
    diagram = builder.Build()
    diagram.set_name("ballbot_plant_symbolic")
    return diagram


def add_symbolic_core(builder, parameters, state_derivative, num_extra=0):
    """Adds to ``builder`` the parts of a plant evaluated in C++: a
    SymbolicVectorSystem "dynamics" (state x = [theta, phi, thetadot,
    phidot], input [tau, F, ModelCoefficients, extra]) whose derivative is
    state_derivative(coefficients, x, tau, F, extra) evaluated once on
    symbolic variables; the ConstantVectorSources "parameters"
    (BallbotParameters, a record that is not connected) and "coefficients"
    (their ModelCoefficients, connected); its "input_mux"; and "position"
    (x = r (theta + phi), with the r it is built with).  Exports the inputs
    "torque" and "body_force" (mux ports 0 and 1; extra inputs are mux port
    3) and the outputs "state" and "position".  Returns (dynamics,
    input_mux, coefficients)."""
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
    builder.AddNamedSystem(
        "parameters", ConstantVectorSource(parameters.to_vector()))
    source = builder.AddNamedSystem("coefficients", ConstantVectorSource(
        np.array(ModelCoefficients.of(parameters))))
    sizes = [1, 1, len(COEFFICIENT_NAMES)] + ([num_extra] if num_extra
                                               else [])
    mux = builder.AddNamedSystem("input_mux", Multiplexer(sizes))
    builder.Connect(source.get_output_port(), mux.get_input_port(2))
    builder.Connect(mux.get_output_port(), core.get_input_port())
    builder.Connect(core.get_output_port(), position.get_input_port())
    builder.ExportInput(mux.get_input_port(0), "torque")
    builder.ExportInput(mux.get_input_port(1), "body_force")
    builder.ExportOutput(core.get_output_port(), "state")
    builder.ExportOutput(position.get_output_port(), "position")
    return core, mux, source


def set_plant_parameters(plant, context, parameters):
    """Writes BallbotParameters into the context of either plant
    (BallbotPlant or BallbotPlantSymbolic); ``context`` is the plant's."""
    if not isinstance(parameters, BallbotParameters):
        raise TypeError(f"parameters must be BallbotParameters, got "
                        f"{type(parameters).__name__}")
    if hasattr(plant, "set_parameters"):
        plant.set_parameters(context, parameters)
        return
    built = get_plant_parameters(plant, context)
    if parameters.r != built.r:
        raise ValueError(
            f"the symbolic plant's position output is built for r = "
            f"{built.r}; build a new plant for r = {parameters.r}")
    for name, value in (
            ("parameters", parameters.to_vector()),
            ("coefficients", np.array(ModelCoefficients.of(parameters)))):
        source = plant.GetSubsystemByName(name)
        source.get_mutable_source_value(plant.GetMutableSubsystemContext(
            source, context)).SetFromVector(value)


def get_plant_parameters(plant, context) -> BallbotParameters:
    """The BallbotParameters in a plant's context (either plant)."""
    if hasattr(plant, "get_parameters"):
        return BallbotParameters.from_vector(
            np.asarray(plant.get_parameters(context)[:], dtype=float))
    source = plant.GetSubsystemByName("parameters")
    return BallbotParameters.from_vector(source.get_source_value(
        plant.GetSubsystemContext(source, context)).CopyToVector())


#: Plane names of the 3D robot, in order.
PLANES = ("x", "y")


def build_ballbot_3d(builder: DiagramBuilder, *, parameters=None,
                     friction="coulomb",
                     friction_velocity_scale=(
                         dynamics.DEFAULT_FRICTION_VELOCITY_SCALE),
                     parameters_y=None):
    """Adds the 3D ballbot as two decoupled planar plants to ``builder``.

    Sign convention (right-handed world frame, z up):
      - plane "x" (sagittal, x-z): theta_x, phi_x; phi_x > 0 leans the body
        towards +x, which is a rotation about +y: pitch = +phi_x.  The ball
        centre is at x = r (theta_x + phi_x).
      - plane "y" (coronal, y-z): theta_y, phi_y; phi_y > 0 leans the body
        towards +y, which is a rotation about -x: roll = -phi_y.  The ball
        centre is at y = r (theta_y + phi_y).

    Returns a dict with the two plants ("plant_x", "plant_y") and the
    "position" system whose output is [x, y, xdot, ydot].
    """
    parameters_y = parameters if parameters_y is None else parameters_y
    plants = {}
    for plane, p in zip(PLANES, (parameters, parameters_y)):
        plants[plane] = builder.AddNamedSystem(
            f"plant_{plane}",
            BallbotPlant(parameters=p, friction=friction,
                         friction_velocity_scale=friction_velocity_scale))
    mux = builder.AddNamedSystem("position_mux", Multiplexer([2, 2]))
    # [x, xdot, y, ydot] -> [x, y, xdot, ydot]
    permutation = np.array([[1., 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0],
                            [0, 0, 0, 1]])
    position = builder.AddNamedSystem("position", MatrixGain(permutation))
    for i, plane in enumerate(PLANES):
        builder.Connect(plants[plane].get_position_output_port(),
                        mux.get_input_port(i))
    builder.Connect(mux.get_output_port(), position.get_input_port())
    return {"plant_x": plants["x"], "plant_y": plants["y"],
            "position": position}


def BallbotPlant3D(*, parameters=None, friction="coulomb",
                   friction_velocity_scale=(
                       dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
    """The 3D ballbot as a Diagram named "ballbot_3d" with input ports
    "torque_x", "torque_y" (N m) and output ports "state_x", "state_y"
    (each [theta, phi, thetadot, phidot]) and "position" ([x, y, xdot, ydot],
    m and m/s).  See build_ballbot_3d for the sign convention."""
    builder = DiagramBuilder()
    parts = build_ballbot_3d(
        builder, parameters=parameters, friction=friction,
        friction_velocity_scale=friction_velocity_scale)
    for plane in PLANES:
        plant = parts[f"plant_{plane}"]
        builder.ExportInput(plant.get_torque_input_port(), f"torque_{plane}")
        builder.ExportOutput(plant.get_state_output_port(), f"state_{plane}")
    builder.ExportOutput(parts["position"].get_output_port(), "position")
    diagram = builder.Build()
    diagram.set_name("ballbot_3d")
    return diagram
