"""The paper's controllers (Sec. VI) as Drake Diagrams of one law, a PID
whose integral does not wind up behind its saturation (antiwindup.py).

Balancing controller (Sec. VI-A, Fig. 4): a PID on the body angle,
    tau = Kp (phi - phi_d) + Ki int (phi - phi_d) dt + Kd (phidot - phidot_d),
saturated at the drive's +-torque_limit where one is given.
Sign convention: as Drake's PidController,
    u = kp (q_d - q) + ki int (q_d - q) dt + kd (qdot_d - qdot),
so the balancing PID is built with kp = -Kp, ki = -Ki, kd = -Kd, and
Kp, Ki, Kd > 0 here (a positive torque accelerates the body angle
negatively, the upright linearization's B[3] < 0, so phi > phi_d needs
tau > 0: the wheel drives the ball back under the body).

Tracking controller (Sec. VI-B, Fig. 5): a PID on the ball-angle error,
    phi_c = sat(Kp_t e + Ki_t int e dt + Kd_t edot),  e = theta_p - theta,
saturated at +-compensation_limit and added to the planned body angle:
phi_d = phi_p + phi_c (Eq. 15).  Here the signs are the paper's
(kp = Kp_t, ...).

Each integral is back-calculated from its own saturation (the drive
limit, the compensation limit) with T_t = sqrt(T_i T_d)
(antiwindup.tracking_time): inside the limits the plain PIDs.

PidCascade wires the two (Fig. 5).  Each takes time_period: None (the
default) keeps the integral continuous; h > 0 samples it, a digital
controller whose integral is the sum z[n+1] = z[n] + h z'[n] and whose
output at t_n is the continuous law's at the sampled input.

Plant state x = [theta, phi, thetadot, phidot]; units: angles rad, rates
rad/s, torques N m.
"""

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, MatrixGain, PassThrough

from ballbot_drake.control.antiwindup import (
    add_integral_law, tracking_time)
from ballbot_drake.control.base import ControllerDiagram
from ballbot_drake.control.gains import ControllerGains, as_gains

# Rows of the plant state x = [theta, phi, thetadot, phidot] each PID
# feeds back as its [q, qdot].
SELECT_PHI = np.array([[0.0, 1, 0, 0], [0, 0, 0, 1]])
SELECT_THETA = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0]])


def _add_pid(builder, name, time_period, select, kp, ki, kd, limit,
             saturation_name):
    """One PID in Drake's sign convention, u = kp e + ki z + kd edot with
    e = q_d - q, edot = qdot_d - qdot, [q, qdot] = select x, its output
    saturated at +-limit with back-calculation (antiwindup.py; limit
    None: none).  Returns the (desired [q_d, qdot_d], state x)
    InputPorts and the OutputPort of the (saturated) output."""
    (desired, state), output = add_integral_law(
        builder, name, input_sizes=(2, 4),
        error=np.hstack([np.eye(2), -select]), gain=[kp, kd],
        integral_gain=ki, integrand=[1.0, 0.0], time_period=time_period,
        limit=limit, saturation_name=saturation_name,
        time_constant=tracking_time(kp, ki, kd) if ki else 0.0)
    return desired, state, output


class BalancingController(ControllerDiagram):
    """The balancing PID (Sec. VI-A, Fig. 4), a Diagram named
    "balancing_controller":

        tau = Kp (phi - phi_d) + Ki int (phi - phi_d) dt
              + Kd (phidot - phidot_d)

    with Kp, Ki, Kd = gains.balance_kp, balance_ki, balance_kd, saturated
    at +-torque_limit (N m; None: not saturated) with back-calculation.

    .. pydrake_system::

        name: balancing_controller
        input_ports:
        - phi_desired
        - state
        output_ports:
        - torque

    phi_desired: [phi_d, phidot_d] (rad, rad/s); state: the plant's
    [theta, phi, thetadot, phidot]; torque: [tau] (N m).  The integral of
    phi_d - phi is the one state (of "phi_pid_integral", whose gains are
    -Kp, -Ki, -Kd, see the module docstring; continuous, or discrete of
    period time_period).
    """

    def __init__(self, gains: ControllerGains, time_period=None,
                 torque_limit=None):
        super().__init__()
        g = as_gains(gains)
        builder = DiagramBuilder()
        desired, state, torque = _add_pid(
            builder, "phi_pid", time_period, SELECT_PHI, -g.balance_kp,
            -g.balance_ki, -g.balance_kd, torque_limit, "torque_limit")
        builder.ExportInput(desired, "phi_desired")
        builder.ExportInput(state, "state")
        builder.ExportOutput(torque, "torque")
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
    clip to +-gains.compensation_limit, the integral back-calculated from
    it.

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
    compensation part.  The integral of e is the one state (continuous,
    or discrete of period time_period).  With break_compensation the loop
    is opened at phi_c: the sum takes phi_c from an input port
    "phi_compensation_in" ([phi_c], after the others) instead.
    """

    def __init__(self, gains: ControllerGains, time_period=None,
                 break_compensation=False):
        super().__init__()
        g = as_gains(gains)
        builder = DiagramBuilder()
        plan, state, compensation = _add_pid(
            builder, "theta_pid", time_period, SELECT_THETA, g.track_kp,
            g.track_ki, g.track_kd, g.compensation_limit,
            "compensation_saturation")
        # [phi_c] -> [phi_c, 0]: the compensation's rate is not fed forward.
        lift = builder.AddNamedSystem(
            "compensation_lift", MatrixGain(np.array([[1.0], [0.0]])))
        adder = builder.AddNamedSystem("eq15_sum", Adder(2, 2))
        builder.Connect(lift.get_output_port(), adder.get_input_port(0))
        builder.ExportInput(plan, "theta_plan")
        builder.ExportInput(adder.get_input_port(1), "phi_plan")
        builder.ExportInput(state, "state")
        if break_compensation:
            builder.ExportInput(lift.get_input_port(), "phi_compensation_in")
        else:
            builder.Connect(compensation, lift.get_input_port())
        builder.ExportOutput(adder.get_output_port(), "phi_desired")
        builder.ExportOutput(compensation, "phi_compensation")
        self.finish(builder, "tracking_controller", g)

    def get_theta_plan_input_port(self):
        return self.GetInputPort("theta_plan")

    def get_phi_plan_input_port(self):
        return self.GetInputPort("phi_plan")

    def get_phi_desired_output_port(self):
        return self.GetOutputPort("phi_desired")

    def get_phi_compensation_output_port(self):
        return self.GetOutputPort("phi_compensation")


class PidCascade(ControllerDiagram):
    """The paper's cascade (Fig. 5), a Diagram named "pid_cascade": the
    TrackingController's phi_desired drives the BalancingController
    (tracking=False: phi_d = phi_p, the balancing PID alone), both of
    period time_period (None: continuous), the tracking loop opened at
    phi_c with break_compensation (see TrackingController), the torque
    saturated at +-torque_limit (None: not; see BalancingController).

    .. pydrake_system::

        name: pid_cascade
        input_ports:
        - theta_plan (tracking only)
        - phi_plan
        - state
        - phi_compensation_in (break_compensation only)
        output_ports:
        - torque
        - phi_desired
        - phi_compensation (tracking only)

    The ports are the two controllers' (their docstrings).
    """

    def __init__(self, gains: ControllerGains, tracking=True,
                 time_period=None, break_compensation=False,
                 torque_limit=None):
        super().__init__()
        g = as_gains(gains)
        if break_compensation and not tracking:
            raise ValueError("break_compensation opens the tracking loop: "
                             "it needs tracking=True")
        builder = DiagramBuilder()
        balance = builder.AddNamedSystem(
            "balancing_controller",
            BalancingController(g, time_period, torque_limit))
        if tracking:
            track = builder.AddNamedSystem(
                "tracking_controller",
                TrackingController(g, time_period, break_compensation))
            builder.ExportInput(track.get_theta_plan_input_port(),
                                "theta_plan")
            builder.ExportInput(track.get_phi_plan_input_port(), "phi_plan")
            builder.ExportInput(track.get_state_input_port(), "state")
            phi_desired = track.get_phi_desired_output_port()
            builder.ConnectInput("state", balance.get_state_input_port())
        else:
            plan = builder.AddNamedSystem("phi_plan", PassThrough(2))
            builder.ExportInput(plan.get_input_port(), "phi_plan")
            builder.ExportInput(balance.get_state_input_port(), "state")
            phi_desired = plan.get_output_port()
        if break_compensation:
            builder.ExportInput(track.GetInputPort("phi_compensation_in"),
                                "phi_compensation_in")
        builder.Connect(phi_desired, balance.get_phi_desired_input_port())
        builder.ExportOutput(balance.get_torque_output_port(), "torque")
        builder.ExportOutput(phi_desired, "phi_desired")
        if tracking:
            builder.ExportOutput(track.get_phi_compensation_output_port(),
                                 "phi_compensation")
        self.finish(builder, "pid_cascade", g)
