"""The paper's PID cascade (Sec. VI, Fig. 5) as a digital controller for
the discrete-time MultibodyPlant (build_closed_loop wires it for
plant="multibody" at the plant's time step h): control.PidCascade with
time_period h, the continuous cascade's laws with each integral a
DiscreteTimeIntegrator (control/antiwindup.py): the sum z[n+1] = z[n] +
h z'[n] of the integrand (the error, and the back-calculation of its
saturation) sampled at t_n = n h, and the
torque at t_n is the continuous cascade's at the state sampled at t_n
(no delay): a 1/h Hz digital controller whose zero-order-held output
drives the plant's step from t_n.  (The MultibodyPlant's step is an
unrestricted update, which a Simulator applies before the discrete
updates of the same time: the sums take the errors at the state the
plant's step from t_n reached, as the encoder's sum does, and the
plant's positions.)  The loop then has no continuous state of its own,
so a Simulator only takes the discrete steps.

In the loop each plane's cascade (with its torque saturation) is ONE
discrete-time SymbolicVectorSystem generated from that Diagram
(digital_cascade_system: its update and output on symbolic inputs);
opened at phi_c (break_loop "phi_compensation") it is the
Diagram itself.
"""

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer, MatrixGain, SymbolicVectorSystem)

from ballbot_drake.control import PidCascade
from ballbot_drake.control.antiwindup import mux as _mux

#: The rows of the cascade's output (cascade_diagram).
CASCADE_ROWS = {"torque": slice(0, 1), "phi_desired": slice(1, 3),
                "phi_compensation": slice(3, 4)}


def cascade_diagram(gains, period, tracking=True, torque_limit=None,
                    break_compensation=False, design=None):
    """One plane's digital cascade (PidCascade of period ``period``; None:
    the continuous cascade), its torque saturated at +-torque_limit
    (None: not), as a Diagram with the input "inputs" [theta, phi,
    thetadot, phidot, phi_p, phidot_p, theta_p, thetadot_p] (the state
    and the plan [phi_p, phidot_p, theta_p, thetadot_p]), with
    break_compensation also
    "phi_compensation_in" [phi_c], and the output "outputs" [tau, phi_d,
    phidot_d(, phi_c with tracking)] (CASCADE_ROWS); design: the robot
    its braking curve is designed for (None: Table I's)."""
    builder = DiagramBuilder()
    inputs = builder.AddNamedSystem("inputs", Demultiplexer([4, 2, 2]))
    cascade = builder.AddNamedSystem("pid_cascade", PidCascade(
        gains, tracking, period, break_compensation, torque_limit,
        design))
    names = ("state", "phi_plan", "theta_plan")[:3 if tracking else 2]
    for i, name in enumerate(names):
        builder.Connect(inputs.get_output_port(i),
                        cascade.GetInputPort(name))
    rows = [cascade.GetOutputPort(name) for name in (
        "torque", "phi_desired", "phi_compensation")[:3 if tracking else 2]]
    builder.ExportInput(inputs.get_input_port(), "inputs")
    if break_compensation:
        builder.ExportInput(cascade.GetInputPort("phi_compensation_in"),
                            "phi_compensation_in")
    builder.ExportOutput(_mux(builder, "outputs", rows), "outputs")
    return builder.Build()


def digital_cascade_system(gains, period, tracking=True,
                           torque_limit=None, design=None):
    """cascade_diagram as ONE discrete-time SymbolicVectorSystem of
    period ``period`` (the same input and output; its state the
    integrals [z_b, z_t], or [z_b] without tracking): its update and
    output are the Diagram's own, evaluated on symbolic inputs and
    state (ToSymbolic), so the same laws in one System."""
    diagram = cascade_diagram(gains, period, tracking, torque_limit,
                              design=design).ToSymbolic()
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


def folds_torque_limit(config):
    """Whether the loop's controller saturates the torque itself at
    torque_limit, with its anti-windup (then add_actuation must not
    saturate again): the PID cascade or the LQR with a torque_limit and
    no feedforward added after it."""
    return (config.controller in ("pid", "lqr") and not config.feedforward
            and config.torque_limit_Nm is not None)


def add_digital_cascade(builder, plane, state, source, config, gains,
                        part, log, design=None):
    """add_pid_cascade's digital cascade (the same ports, logs and loop
    break) on the measured ``state`` and ``source`` (the loop's inputs:
    its "plan"), as ONE SymbolicVectorSystem "digital_cascade_<plane>"
    (digital_cascade_system, saturated at the torque limit), or with
    phi_compensation broken the cascade_diagram, whose phi_c is the
    output break_out_<plane> and whose sum takes the input
    break_in_<plane>.  ``log`` records phi_desired (and
    phi_compensation) as the loop's signals.  part["balancing_controller"]
    / ["tracking_controller"] are that System.  Returns the torque
    port."""
    period = config.multibody_parameters().time_step_s
    limit = config.torque_limit_Nm
    if config.break_loop == "phi_compensation":
        cascade = builder.AddNamedSystem(
            f"digital_cascade_{plane}", cascade_diagram(
                gains, period, config.tracking, limit,
                break_compensation=True, design=design))
        inputs = cascade.GetInputPort("inputs")
        outputs = cascade.GetOutputPort("outputs")
        builder.ExportInput(cascade.GetInputPort("phi_compensation_in"),
                            f"break_in_{plane}")
        builder.ExportOutput(_rows(
            builder, f"break_out_rows_{plane}", outputs,
            CASCADE_ROWS["phi_compensation"]), f"break_out_{plane}")
    else:
        cascade = builder.AddNamedSystem(
            f"digital_cascade_{plane}", digital_cascade_system(
                gains, period, config.tracking, limit, design))
        inputs, outputs = cascade.get_input_port(), cascade.get_output_port()
    builder.Connect(_mux(builder, f"digital_cascade_inputs_{plane}", [
        state, source.port("plan")]), inputs)
    part["balancing_controller"] = cascade
    if config.tracking:
        part["tracking_controller"] = cascade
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
