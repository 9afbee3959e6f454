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
(kp = Kp_t, ...).  With gains.braking_share > 0 (the default) its error
passes through a BrakingCurve first: g(e) = e + O(e^3) near 0 (the same
linearization), so that far from the plan the loop brakes in time under
the compensation limit, and integrated only near the plan.

The balancing PID's integral is back-calculated from the drive limit
with T_t = sqrt(T_i T_d) (antiwindup.tracking_time); so is the tracking
PID's from the compensation limit when it has no braking curve.  Inside
the limits and near the plan: the plain PIDs.

PidCascade wires the two (Fig. 5).  Each takes time_period: None (the
default) keeps the integral continuous; h > 0 samples it, a digital
controller whose integral is the sum z[n+1] = z[n] + h z'[n] and whose
output at t_n is the continuous law's at the sampled input.

Plant state x = [theta, phi, thetadot, phidot]; units: angles rad, rates
rad/s, torques N m.
"""

import numpy as np

import pydrake.math as drake_math
from pydrake.systems.framework import DiagramBuilder, LeafSystem_
from pydrake.systems.primitives import Adder, MatrixGain, PassThrough
from pydrake.systems.scalar_conversion import TemplateSystem

from ballbot_drake.control.antiwindup import (
    add_integral_law, tracking_time)
from ballbot_drake.control.base import ControllerDiagram
from ballbot_drake.control.gains import ControllerGains, as_gains
from ballbot_drake.model import BallbotParameters
from ballbot_drake.model.dynamics import ball_acceleration

# Rows of the plant state x = [theta, phi, thetadot, phidot] each PID
# feeds back as its [q, qdot].
SELECT_PHI = np.array([[0.0, 1, 0, 0], [0, 0, 0, 1]])
SELECT_THETA = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0]])


@TemplateSystem.define("BrakingCurve_")
def BrakingCurve_(T):

    class Impl(LeafSystem_[T]):
        """The tracking PID's error shaping: [e, edot] -> [g(e), edot,
        h(e)] with

            g(e) = e / (1 + (e / (4 e_l))^2)^(1/4),
            h(e) = e / (1 + (e / e_l)^2),         e_l = a / (2 k^2),

        for the PD kp g(e) + kd edot, kp / kd = k ("slope", 1/s), and a
        deceleration a > 0 ("acceleration", in e's units per s^2) that the
        saturated loop holds.  g(e) = e + O(e^3) near 0 (the PD's
        linearization is unchanged) and sqrt(2 a |e|) / k far from it,
        and k g(e) <= sqrt(2 a |e|) everywhere: the PD switches to braking
        inside the curve edot^2 = 2 a |e| along which the deceleration a
        comes to rest at e = 0 (the plain PD's line edot = -k e brakes too
        late from any speed above 2 a / k).  h, the integrand, is e near 0
        and vanishes far from it (conditional integration, smooth): the
        integral acts on the errors near the plan only, so it does not
        wind up while the robot is far from it.  Scalar-generic (float,
        AutoDiffXd, Expression).

        .. pydrake_system::

            name: BrakingCurve
            input_ports:
            - error
            output_ports:
            - shaped_error
        """

        def _construct(self, slope, acceleration, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            if not (0 < slope < np.inf and 0 < acceleration < np.inf):
                raise ValueError(
                    f"the braking curve needs a finite slope > 0 and a "
                    f"finite acceleration > 0, got slope {slope!r} and "
                    f"acceleration {acceleration!r}")
            self._slope, self._acceleration = slope, acceleration
            self._near = acceleration / (2 * slope**2)
            self.DeclareVectorInputPort("error", 2)
            self.DeclareVectorOutputPort("shaped_error", 3, self._calc)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._slope, other._acceleration,
                            converter=converter)

        def _calc(self, context, output):
            e, edot = self.get_input_port().Eval(context)
            s = e / self._near
            output.SetAtIndex(0, e / drake_math.sqrt(drake_math.sqrt(
                1 + s * s / 16)))
            output.SetAtIndex(1, edot)
            output.SetAtIndex(2, e / (1 + s * s))

    return Impl


BrakingCurve = BrakingCurve_[None]


def braking_acceleration(gains, parameters=None):
    """The tracking loop's braking deceleration a (rad/s^2 of theta):
    gains.braking_share of the ball acceleration that a lean at the
    compensation limit holds on the robot ``parameters`` (Eq. 8 at rest;
    None: Table I's)."""
    g = as_gains(gains)
    p = BallbotParameters() if parameters is None else parameters
    return g.braking_share * abs(float(ball_acceleration(
        p, g.compensation_limit, 0.0, 0.0)))


def _add_pid(builder, name, time_period, select, kp, ki, kd, limit,
             saturation_name, shape=None):
    """One PID in Drake's sign convention, u = kp e + ki z + kd edot with
    e = q_d - q, edot = qdot_d - qdot, [q, qdot] = select x, its output
    saturated at +-limit with back-calculation (antiwindup.py; limit
    None: none).  With ``shape`` (a BrakingCurve) u = kp g(e) + ki z +
    kd edot, z' = h(e), not back-calculated.  Returns the (desired [q_d,
    qdot_d], state x) InputPorts and the OutputPort of the (saturated)
    output."""
    plain = shape is None
    (desired, state), output = add_integral_law(
        builder, name, input_sizes=(2, 4),
        error=np.hstack([np.eye(2), -select]),
        gain=[kp, kd] if plain else [kp, kd, 0.0], integral_gain=ki,
        integrand=[1.0, 0.0] if plain else [0.0, 0.0, 1.0],
        time_period=time_period, limit=limit,
        saturation_name=saturation_name,
        time_constant=tracking_time(kp, ki, kd) if ki and plain else 0.0,
        shape=shape)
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
    clip to +-gains.compensation_limit.  With gains.braking_share > 0 the
    error goes through a BrakingCurve of slope Kp_t / Kd_t and the
    deceleration braking_acceleration(gains, parameters) (the robot the
    loop is designed for; None: Table I's): e in the P term is g(e), the
    integrand h(e); with braking_share 0, the paper's law, the integral
    back-calculated from the clip.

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
                 break_compensation=False, parameters=None):
        super().__init__()
        g = as_gains(gains)
        builder = DiagramBuilder()
        shape = BrakingCurve(g.track_kp / g.track_kd, braking_acceleration(
            g, parameters)) if (g.braking_share and g.track_kp > 0
                                and g.track_kd > 0) else None
        plan, state, compensation = _add_pid(
            builder, "theta_pid", time_period, SELECT_THETA, g.track_kp,
            g.track_ki, g.track_kd, g.compensation_limit,
            "compensation_saturation", shape)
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
                 torque_limit=None, parameters=None):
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
                TrackingController(g, time_period, break_compensation,
                                   parameters))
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
