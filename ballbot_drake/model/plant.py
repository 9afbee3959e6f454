"""The ballbot plant as Drake systems: the planar model (Eq. 1-5) and the
3D robot as two decoupled planes (the paper's assumptions (ii) and (iii))."""

import numpy as np

from pydrake.common.containers import namedview
from pydrake.systems.framework import (
    BasicVector_, DiagramBuilder, LeafSystem_, NumericParameterIndex)
from pydrake.systems.primitives import MatrixGain, Multiplexer
from pydrake.systems.scalar_conversion import TemplateSystem

from ballbot_drake.model import dynamics

from ballbot_drake.model.parameters import (
    BallbotParameters, PARAMETER_NAMES, PLANES)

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
        and body (N m).  See ballbot_drake.model.dynamics for M, C, G, D.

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

        def set_ballbot_parameters(self, context,
                                   parameters: BallbotParameters):
            """Writes BallbotParameters into this plant's context."""
            if not isinstance(parameters, BallbotParameters):
                raise TypeError(
                    f"parameters must be BallbotParameters, got "
                    f"{type(parameters).__name__}")
            context.get_mutable_numeric_parameter(
                self._parameter_index).SetFromVector(parameters.to_vector())

        def get_ballbot_parameters(self, context) -> BallbotParameters:
            """The BallbotParameters in this plant's context (float)."""
            return BallbotParameters.from_vector(np.asarray(
                self.get_parameters(context)[:], dtype=float))

        #: Integrators (simulate's names) this plant cannot be run with.
        refused_integrators = ()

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
