"""An LQR alternative to the paper's PID cascade, from Drake's
LinearQuadraticRegulator on the upright linearization augmented with the
integral of the ball-angle error (for the Coulomb bias).

Augmented state [x - x_p, z] with x = [theta, phi, thetadot, phidot]
(rad, rad/s) and z = int(theta_p - theta) dt (rad s); input tau (N m).
"""

import numpy as np

from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder, Integrator, MatrixGain, Multiplexer)

from ballbot_drake.control.base import ControllerDiagram
from ballbot_drake.control.design import upright_linearization
from ballbot_drake.control.gains import as_gains
from ballbot_drake.model import BallbotParameters


def lqr_gain(parameters=None, gains=None):
    """(K, S): the LQR gain K (1 x 5) on [x - x_p, z] and the Riccati
    solution S (5 x 5) from Drake's LinearQuadraticRegulator, minimizing
    int (xa' Q xa + R tau^2) dt with Q = diag(gains.lqr_q), R =
    gains.lqr_r, for the upright linearization (viscous friction)
    augmented with z' = theta_p - theta = -(x - x_p)[0]."""
    p = BallbotParameters() if parameters is None else parameters
    g = as_gains(gains)
    A, B = upright_linearization(p, "viscous")
    Aa = np.zeros((5, 5))
    Aa[:4, :4] = A
    Aa[4, 0] = -1.0
    Ba = np.vstack([B, [[0.0]]])
    K, S = LinearQuadraticRegulator(Aa, Ba, np.diag(g.lqr_q),
                                    np.array([[g.lqr_r]]))
    return K, S


class LqrController(ControllerDiagram):
    """The LQR controller, a Diagram named "lqr_controller":

        tau = -K [x - x_p, z],   z = int (theta_p - theta) dt,

    with K from lqr_gain(parameters, gains).

    .. pydrake_system::

        name: lqr_controller
        input_ports:
        - plan_state
        - state
        output_ports:
        - torque

    plan_state: the planned x_p = [theta_p, phi_p, thetadot_p, phidot_p];
    state: the plant's x; torque: [tau] (N m).  z is the one continuous
    state (the Integrator "theta_error_integral").
    """

    def __init__(self, parameters=None, gains=None):
        super().__init__()
        K, _ = lqr_gain(parameters, gains)
        self._K = K
        builder = DiagramBuilder()
        # error = x - x_p
        error = builder.AddNamedSystem("state_error", Adder(2, 4))
        negate = builder.AddNamedSystem("negate_plan",
                                        MatrixGain(-np.eye(4)))
        builder.Connect(negate.get_output_port(), error.get_input_port(1))
        integrand = builder.AddNamedSystem(
            "theta_error", MatrixGain(np.array([[-1.0, 0, 0, 0]])))
        integrator = builder.AddNamedSystem("theta_error_integral",
                                            Integrator(1))
        builder.Connect(error.get_output_port(), integrand.get_input_port())
        builder.Connect(integrand.get_output_port(),
                        integrator.get_input_port())
        mux = builder.AddNamedSystem("lqr_mux", Multiplexer([4, 1]))
        builder.Connect(error.get_output_port(), mux.get_input_port(0))
        builder.Connect(integrator.get_output_port(), mux.get_input_port(1))
        gain = builder.AddNamedSystem("lqr_gain", MatrixGain(-K))
        builder.Connect(mux.get_output_port(), gain.get_input_port())
        builder.ExportInput(negate.get_input_port(), "plan_state")
        builder.ExportInput(error.get_input_port(0), "state")
        builder.ExportOutput(gain.get_output_port(), "torque")
        self.finish(builder, "lqr_controller", gains)

    @property
    def K(self) -> np.ndarray:
        """The gain (1 x 5) on [x - x_p, z]."""
        return self._K.copy()

    def get_plan_state_input_port(self):
        return self.GetInputPort("plan_state")

    def get_torque_output_port(self):
        return self.GetOutputPort("torque")
