"""The paper's controllers (Sec. VI) as Drake Diagrams around Drake's
PidController.

Balancing controller (Sec. VI-A, Fig. 4): a PID on the body angle,
    tau = Kp (phi - phi_d) + Ki int (phi - phi_d) dt + Kd (phidot - phidot_d).
Sign convention: Drake's PidController computes
    u = kp (q_d - q) + ki int (q_d - q) dt + kd (qdot_d - qdot),
so the balancing PID is built with kp = -Kp, ki = -Ki, kd = -Kd, and
Kp, Ki, Kd > 0 here (a positive torque accelerates the body angle
negatively, the upright linearization's B[3] < 0, so phi > phi_d needs
tau > 0: the wheel drives the ball back under the body).

Tracking controller (Sec. VI-B, Fig. 5): a PID on the ball-angle error,
    phi_c = sat(Kp_t e + Ki_t int e dt + Kd_t edot),  e = theta_p - theta,
saturated at +-compensation_limit and added to the planned body angle:
phi_d = phi_p + phi_c (Eq. 15).  Here Drake's signs are the paper's
(kp = Kp_t, ...).

Plant state x = [theta, phi, thetadot, phidot]; units: angles rad, rates
rad/s, torques N m.
"""

import numpy as np

from pydrake.systems.controllers import PidController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, MatrixGain, Saturation

from ballbot_drake.control.base import ControllerDiagram
from ballbot_drake.control.gains import ControllerGains, as_gains

# Rows of the plant state x = [theta, phi, thetadot, phidot] each PID
# feeds back as its [q, qdot].
SELECT_PHI = np.array([[0.0, 1, 0, 0], [0, 0, 0, 1]])
SELECT_THETA = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0]])


class BalancingController(ControllerDiagram):
    """The balancing PID (Sec. VI-A, Fig. 4), a Diagram named
    "balancing_controller":

        tau = Kp (phi - phi_d) + Ki int (phi - phi_d) dt
              + Kd (phidot - phidot_d)

    with Kp, Ki, Kd = gains.balance_kp, balance_ki, balance_kd.

    .. pydrake_system::

        name: balancing_controller
        input_ports:
        - phi_desired
        - state
        output_ports:
        - torque

    phi_desired: [phi_d, phidot_d] (rad, rad/s); state: the plant's
    [theta, phi, thetadot, phidot]; torque: [tau] (N m).  The integral of
    phi_d - phi is the one continuous state (of Drake's PidController
    "phi_pid", whose gains are -Kp, -Ki, -Kd; see the module docstring).
    """

    def __init__(self, gains: ControllerGains):
        super().__init__()
        g = as_gains(gains)
        builder = DiagramBuilder()
        pid = builder.AddNamedSystem(
            "phi_pid", PidController(
                state_projection=SELECT_PHI, kp=[-g.balance_kp],
                ki=[-g.balance_ki], kd=[-g.balance_kd]))
        builder.ExportInput(pid.get_input_port_desired_state(),
                            "phi_desired")
        builder.ExportInput(pid.get_input_port_estimated_state(), "state")
        builder.ExportOutput(pid.get_output_port_control(), "torque")
        self.finish(builder, "balancing_controller", g)

    def get_phi_desired_input_port(self):
        return self.GetInputPort("phi_desired")

    def get_torque_output_port(self):
        return self.GetOutputPort("torque")


class TrackingController(ControllerDiagram):
    """The feedback trajectory tracking controller (Sec. VI-B, Fig. 5), a
    Diagram named "tracking_controller":

        e = theta_p - theta,
        phi_c = sat(Kp_t e + Ki_t int e dt + Kd_t (thetadot_p - thetadot)),
        phi_d = phi_p + phi_c                                   (Eq. 15)

    with Kp_t, Ki_t, Kd_t = gains.track_kp, track_ki, track_kd and sat the
    clip to +-gains.compensation_limit.

    .. pydrake_system::

        name: tracking_controller
        input_ports:
        - theta_plan
        - phi_plan
        - state
        output_ports:
        - phi_desired
        - phi_compensation

    theta_plan: [theta_p, thetadot_p]; phi_plan: [phi_p, phidot_p]; state:
    the plant's state; phi_compensation: [phi_c]; phi_desired: [phi_p +
    phi_c, phidot_p] (rad, rad/s).  The rate of phi_c is not fed forward,
    so the balancing PID's D term acts on the measured rate for the
    compensation part.  The integral of e is the one continuous state.
    """

    def __init__(self, gains: ControllerGains):
        super().__init__()
        g = as_gains(gains)
        builder = DiagramBuilder()
        pid = builder.AddNamedSystem(
            "theta_pid", PidController(
                state_projection=SELECT_THETA, kp=[g.track_kp],
                ki=[g.track_ki], kd=[g.track_kd]))
        limit = g.compensation_limit
        saturation = builder.AddNamedSystem(
            "compensation_saturation", Saturation([-limit], [limit]))
        # [phi_c] -> [phi_c, 0]: the compensation's rate is not fed forward.
        lift = builder.AddNamedSystem(
            "compensation_lift", MatrixGain(np.array([[1.0], [0.0]])))
        adder = builder.AddNamedSystem("eq15_sum", Adder(2, 2))
        builder.Connect(pid.get_output_port_control(),
                        saturation.get_input_port())
        builder.Connect(saturation.get_output_port(), lift.get_input_port())
        builder.Connect(lift.get_output_port(), adder.get_input_port(0))
        builder.ExportInput(pid.get_input_port_desired_state(), "theta_plan")
        builder.ExportInput(adder.get_input_port(1), "phi_plan")
        builder.ExportInput(pid.get_input_port_estimated_state(), "state")
        builder.ExportOutput(adder.get_output_port(), "phi_desired")
        builder.ExportOutput(saturation.get_output_port(),
                             "phi_compensation")
        self.finish(builder, "tracking_controller", g)

    def get_theta_plan_input_port(self):
        return self.GetInputPort("theta_plan")

    def get_phi_plan_input_port(self):
        return self.GetInputPort("phi_plan")

    def get_phi_desired_output_port(self):
        return self.GetOutputPort("phi_desired")

    def get_phi_compensation_output_port(self):
        return self.GetOutputPort("phi_compensation")
