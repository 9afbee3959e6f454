"""The planar ballbot plant (Eq. 1-5) as a scalar-generic Drake
LeafSystem."""

import numpy as np

from pydrake.common.containers import namedview
from pydrake.systems.framework import (
    BasicVector_, LeafSystem_, NumericParameterIndex)
from pydrake.systems.scalar_conversion import TemplateSystem

from ballbot_drake.model import dynamics
from ballbot_drake.model.interface import (
    PlantInterface, check_parameters, check_velocity_scale,
    require_parameters)
from ballbot_drake.model.parameters import (
    COEFFICIENT_NAMES, ModelCoefficients)

#: A view of the plant's numeric-parameter vector: the ModelCoefficients
#: fields (alpha, beta, gamma, g, r, l, D_c, D_v), for any scalar type.
CoefficientView = namedview("CoefficientView", COEFFICIENT_NAMES)


def coefficients_vector(parameters):
    """The plant's numeric-parameter vector of BallbotParameters: its
    ModelCoefficients in COEFFICIENT_NAMES order."""
    return np.array(ModelCoefficients.of(require_parameters(parameters)),
                    dtype=float)


@TemplateSystem.define("BallbotPlant_")
def BallbotPlant_(T):

    class Impl(LeafSystem_[T], PlantInterface):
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

        The model coefficients of the physical parameters
        (ModelCoefficients: alpha, beta, gamma of Eq. 2 and g, r, l, D_c,
        D_v, what Eq. 1-5 depend on) are a numeric parameter of the
        context, so one plant can be simulated with other parameters
        without rebuilding (set_ballbot_parameters); they default to
        those of ``parameters``.
        The rest of the interface (port accessors, get_state, energies) is
        PlantInterface's.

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
            parameters = check_parameters(parameters)
            self._parameters = parameters
            self._friction = dynamics.check_friction_model(friction)
            self._velocity_scale = check_velocity_scale(
                friction_velocity_scale)

            state_index = self.DeclareContinuousState(2, 2, 0)
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](coefficients_vector(parameters)))
            self._torque_port = self.DeclareVectorInputPort("torque", 1)
            self._force_port = self.DeclareVectorInputPort("body_force", 1)
            self.DeclareStateOutputPort("state", state_index)
            self.DeclareVectorOutputPort(
                "position", 2, self._calc_position,
                prerequisites_of_calc={
                    self.xc_ticket(), self.numeric_parameter_ticket(
                        NumericParameterIndex(self._parameter_index))})

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self, parameters=other._parameters, friction=other._friction,
                friction_velocity_scale=other._velocity_scale,
                converter=converter)

        # ---- the parameters in a context --------------------------
        def get_parameters(self, context) -> CoefficientView:
            """The context's model coefficients as a CoefficientView of
            T."""
            return CoefficientView(context.get_numeric_parameter(
                self._parameter_index).CopyToVector())

        def set_ballbot_parameters(self, context, parameters):
            """Writes the model coefficients of BallbotParameters into
            this plant's context."""
            context.get_mutable_numeric_parameter(
                self._parameter_index).SetFromVector(
                    coefficients_vector(parameters))

        def get_coefficients(self, context) -> ModelCoefficients:
            """The ModelCoefficients in this plant's context (float)."""
            return ModelCoefficients(*np.asarray(
                self.get_parameters(context)[:], dtype=float))

        # PlantInterface: the state and the parameters the energies read.
        def _state_context(self, context):
            return context

        _mutable_state_context = _state_context

        def _model_parameters(self, context):
            return ModelCoefficients(*self.get_parameters(context)[:])

        # ---- computations ---------------------------------------------
        @staticmethod
        def _input(port, context):
            if port.HasValue(context):
                return port.Eval(context)[0]
            return T(0.0)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            xdot = dynamics.state_derivative(
                self._model_parameters(context), x,
                self._input(self._torque_port, context),
                self._friction, self._velocity_scale,
                self._input(self._force_port, context))
            derivatives.get_mutable_vector().SetFromVector(xdot)

        def _calc_position(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            r = context.get_numeric_parameter(
                self._parameter_index).GetAtIndex(COEFFICIENT_NAMES.index("r"))
            output.SetFromVector([r * (x[0] + x[1]), r * (x[2] + x[3])])

    return Impl


#: The default (float) instantiation.
BallbotPlant = BallbotPlant_[None]

