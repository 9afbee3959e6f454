"""The paper's PID cascade (Sec. VI, Fig. 5) as a digital controller:
discrete-time LinearSystems at a fixed sample period h, for the
discrete-time MultibodyPlant (build_closed_loop wires it for
plant="multibody" at the plant's time step).

The same laws as ballbot_drake.control's BalancingController and
TrackingController (Drake PidControllers), with each integral a forward
Euler sum sampled with the state at t_n = n h:

    e_t[n] = theta_p - theta,   z_t[n+1] = z_t[n] + h e_t[n]
    phi_c[n] = sat(Kp_t e_t[n] + Ki_t z_t[n] + Kd_t (thetadot_p - thetadot))
    e_b[n] = phi_p + phi_c[n] - phi,   z_b[n+1] = z_b[n] + h e_b[n]
    tau[n] = -Kp e_b[n] - Ki z_b[n] - Kd (phidot_p - phidot)      (Eq. 15)

(sat: the clip to +-compensation_limit; the signs are those of
control/pid.py's module docstring: tau = Kp (phi - phi_d) + ...).  The
torque at t_n depends on the state at t_n (no delay): a 1/h Hz digital
controller whose zero-order-held output drives the plant's step from t_n.
(The MultibodyPlant's step is an unrestricted update, which a Simulator
applies before the discrete updates of the same time: the sums take the
errors at the state the plant's step from t_n reached, as the encoder's
sum does, and the plant's positions.)  The loop then has no continuous
state of its own, so a Simulator only takes the discrete steps.

In the loop each plane's cascade (with the torque saturation) is ONE
discrete-time SymbolicVectorSystem generated from these Systems
(digital_cascade_system: their update and output on symbolic inputs),
which costs a few microseconds less per step than the seven Systems.
"""

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    LinearSystem, MatrixGain, Multiplexer, PassThrough, Saturation,
    SymbolicVectorSystem)


#: Columns of the tracking stage's input [theta, phi, thetadot, phidot,
#: phi_p, phidot_p, theta_p, thetadot_p] (the state and PlanPorts "plan").
_TRACK_ERROR = np.array([-1.0, 0, 0, 0, 0, 0, 1, 0])       # e_t
_TRACK_RATE_ERROR = np.array([0.0, 0, -1, 0, 0, 0, 0, 1])  # thetadot_p - ..
#: Columns of the balancing stage's input, the tracking stage's and phi_c.
_BALANCE_ERROR = np.array([0.0, -1, 0, 0, 1, 0, 0, 0, 1])      # e_b
_BALANCE_RATE_ERROR = np.array([0.0, 0, 0, -1, 0, 1, 0, 0, 0])  # phidot_p - ..


def _pid_stage(error, rate_error, kp, ki, kd, period):
    """One discrete PID stage: the LinearSystem z[n+1] = z[n] + h e[n],
    y[n] = ki z[n] + kp e[n] + kd edot[n], with e and edot the rows
    ``error`` and ``rate_error`` of its input."""
    return LinearSystem(
        A=np.ones((1, 1)), B=period * error[None, :],
        C=np.array([[ki]]), D=(kp * error + kd * rate_error)[None, :],
        time_period=period)


def _mux(builder, name, ports):
    mux = builder.AddNamedSystem(name, Multiplexer(
        [port.size() for port in ports]))
    for i, port in enumerate(ports):
        builder.Connect(port, mux.get_input_port(i))
    return mux.get_output_port()


def add_digital_pid_cascade(builder, plane, state, source, gains, period,
                            tracking=True, break_loop=""):
    """Wires the digital cascade of one plane (module docstring) on the
    measured ``state`` port and the plan (``source``, a PlanPorts: its
    "plan" [phi_p, phidot_p, theta_p, thetadot_p]) into
    ``builder``, as "tracking_pid_<plane>" (tracking only) and
    "balancing_pid_<plane>" (LinearSystems of period ``period``), and
    returns {name: OutputPort} of "torque", "phi_desired" ([phi_p + phi_c,
    phidot_p]), "phi_compensation" (tracking only) and, with break_loop
    "phi_compensation", "break_in" (an InputPort [phi_c] replacing the
    tracking stage's output)."""
    out, g = {}, gains
    phi_c = None
    if tracking:
        track = builder.AddNamedSystem(
            f"tracking_pid_{plane}", _pid_stage(
                _TRACK_ERROR, _TRACK_RATE_ERROR, g.track_kp, g.track_ki,
                g.track_kd, period))
        builder.Connect(_mux(builder, f"tracking_inputs_{plane}", [
            state, source.port("plan")]), track.get_input_port())
        limit = g.compensation_limit
        saturation = builder.AddNamedSystem(
            f"compensation_saturation_{plane}",
            Saturation([-limit], [limit]))
        builder.Connect(track.get_output_port(),
                        saturation.get_input_port())
        phi_c = out["phi_compensation"] = saturation.get_output_port()
    columns = slice(None) if tracking else slice(0, 8)
    balance = builder.AddNamedSystem(
        f"balancing_pid_{plane}", _pid_stage(
            _BALANCE_ERROR[columns], _BALANCE_RATE_ERROR[columns],
            -g.balance_kp, -g.balance_ki, -g.balance_kd, period))
    inputs = [state, source.port("plan")]
    if break_loop == "phi_compensation":
        lift = builder.AddNamedSystem(f"break_lift_{plane}",
                                      MatrixGain(np.ones((1, 1))))
        out["break_in"] = lift.get_input_port()
        inputs.append(lift.get_output_port())
    elif tracking:
        inputs.append(phi_c)
    balance_inputs = _mux(builder, f"balancing_inputs_{plane}", inputs)
    builder.Connect(balance_inputs, balance.get_input_port())
    out["torque"] = balance.get_output_port()
    desired = np.zeros((2, 9))
    desired[0, [4, 8]] = 1.0
    desired[1, 5] = 1.0
    phi_desired = builder.AddNamedSystem(
        f"phi_desired_{plane}", MatrixGain(desired[:, columns]))
    builder.Connect(balance_inputs, phi_desired.get_input_port())
    out["phi_desired"] = phi_desired.get_output_port()
    return out


def folds_torque_limit(config):
    """Whether the loop's digital cascade saturates the torque itself
    (add_digital_cascade; then add_actuation must not): the multibody
    PID loop without a feedforward, a control_period or a break of
    phi_compensation, with a torque_limit."""
    return (config.plant == "multibody" and config.controller == "pid"
            and config.break_loop != "phi_compensation"
            and not config.feedforward and config.control_period is None
            and config.torque_limit is not None)


def add_digital_cascade(builder, plane, state, source, config, gains,
                        part, log):
    """add_pid_cascade's digital cascade (the same ports, logs and loop
    break), as ONE SymbolicVectorSystem "digital_cascade_<plane>"
    (digital_cascade_system, with the torque limit where
    folds_torque_limit) unless phi_compensation is broken;
    part["balancing_controller"] / ["tracking_controller"] are its
    System(s).  Returns the torque port."""
    period = config.multibody_parameters().time_step
    if config.break_loop == "phi_compensation":
        return _add_split_cascade(builder, plane, state, source, config,
                                  gains, part, log, period)
    limit = config.torque_limit if folds_torque_limit(config) else None
    cascade = builder.AddNamedSystem(
        f"digital_cascade_{plane}", digital_cascade_system(
            gains, period, config.tracking, limit))
    builder.Connect(_mux(builder, f"digital_cascade_inputs_{plane}", [
        state, source.port("plan")]), cascade.get_input_port())
    part["balancing_controller"] = cascade
    if config.tracking:
        part["tracking_controller"] = cascade
    outputs = cascade.get_output_port()
    names = ["phi_desired"] + (["phi_compensation"] if config.tracking
                               else [])
    for name in names:
        log.add(name, _rows(builder, f"{name}_{plane}", outputs,
                            CASCADE_ROWS[name]))
    return _rows(builder, f"digital_torque_{plane}", outputs,
                 CASCADE_ROWS["torque"])


def _rows(builder, name, port, rows):
    """A MatrixGain of some rows of ``port``; its output port."""
    gain = builder.AddNamedSystem(name, MatrixGain(
        np.eye(port.size())[rows]))
    builder.Connect(port, gain.get_input_port())
    return gain.get_output_port()


def _add_split_cascade(builder, plane, state, source, config, gains, part,
                       log, period):
    """add_digital_cascade as separate Systems (add_digital_pid_cascade),
    for break_loop "phi_compensation"."""
    out = add_digital_pid_cascade(
        builder, plane, state, source, gains, period,
        tracking=config.tracking, break_loop=config.break_loop)
    part["balancing_controller"] = builder.GetSubsystemByName(
        f"balancing_pid_{plane}")
    if config.tracking:
        part["tracking_controller"] = builder.GetSubsystemByName(
            f"tracking_pid_{plane}")
        log.add("phi_compensation", out["phi_compensation"])
    if "break_in" in out:
        builder.ExportOutput(out["phi_compensation"], f"break_out_{plane}")
        builder.ExportInput(out["break_in"], f"break_in_{plane}")
    log.add("phi_desired", out["phi_desired"])
    return out["torque"]


#: The rows of the fused cascade's output (digital_cascade_system).
CASCADE_ROWS = {"torque": slice(0, 1), "phi_desired": slice(1, 3),
                "phi_compensation": slice(3, 4)}


class _PlanInput:
    """The PlanPorts interface of add_digital_pid_cascade on one port."""

    def __init__(self, plan):
        self._plan = plan

    def port(self, name):
        if name != "plan":
            raise KeyError(f"the fused cascade reads only 'plan', not "
                           f"{name!r}")
        return self._plan


def cascade_diagram(gains, period, tracking=True, torque_limit=None):
    """One plane's digital cascade (add_digital_pid_cascade) and the
    torque saturation at +-torque_limit (None: none) as a Diagram with
    the input "inputs" [theta, phi, thetadot, phidot, phi_p, phidot_p,
    theta_p, thetadot_p] and the output "outputs" [tau, phi_p + phi_c,
    phidot_p(, phi_c with tracking)] (CASCADE_ROWS)."""
    builder = DiagramBuilder()
    inputs = builder.AddNamedSystem("inputs", PassThrough(8))
    state = builder.AddNamedSystem("state", MatrixGain(np.eye(8)[:4]))
    plan = builder.AddNamedSystem("plan", MatrixGain(np.eye(8)[4:]))
    for system in (state, plan):
        builder.Connect(inputs.get_output_port(), system.get_input_port())
    out = add_digital_pid_cascade(
        builder, "plane", state.get_output_port(),
        _PlanInput(plan.get_output_port()), gains, period, tracking)
    torque = out["torque"]
    if torque_limit is not None:
        saturation = builder.AddNamedSystem(
            "torque_limit", Saturation([-torque_limit], [torque_limit]))
        builder.Connect(torque, saturation.get_input_port())
        torque = saturation.get_output_port()
    rows = [torque, out["phi_desired"]] + (
        [out["phi_compensation"]] if tracking else [])
    builder.ExportInput(inputs.get_input_port(), "inputs")
    builder.ExportOutput(_mux(builder, "outputs", rows), "outputs")
    return builder.Build()


def digital_cascade_system(gains, period, tracking=True,
                           torque_limit=None):
    """cascade_diagram as ONE discrete-time SymbolicVectorSystem of
    period ``period`` (the same input and output; its state the
    integrals [z_t, z_b], or [z_b] without tracking): its update and
    output are the Diagram's own, evaluated on symbolic inputs and
    state (ToSymbolic), so the same laws in one System."""
    diagram = cascade_diagram(gains, period, tracking,
                              torque_limit).ToSymbolic()
    context = diagram.CreateDefaultContext()
    u = MakeVectorVariable(8, "u")
    z = MakeVectorVariable(
        context.num_discrete_state_groups(), "z")
    diagram.get_input_port().FixValue(context, [Expression(v) for v in u])
    state = context.get_mutable_discrete_state()
    for i in range(state.num_groups()):
        state.get_mutable_vector(i).SetFromVector([Expression(z[i])])
    update = diagram.EvalUniquePeriodicDiscreteUpdate(context)
    dynamics = np.concatenate([update.get_vector(i).CopyToVector()
                               for i in range(update.num_groups())])
    return SymbolicVectorSystem(
        state=z, input=u, dynamics=dynamics,
        output=diagram.get_output_port().Eval(context),
        time_period=period)
