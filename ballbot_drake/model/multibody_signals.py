"""The C++ signal chain around the ballbot's MultibodyPlant (see
ballbot_drake.model.multibody): the drive and friction forces it applies
and the encoder and IMU measures it outputs, as small SymbolicVectorSystem
stages and MatrixGains (no Python runs per step).

Each stage is a short expression over few inputs (a SymbolicVectorSystem
evaluates its expression tree without common-subexpression elimination and
fills an environment with every input, so one big expression of the whole
state costs several times more than the same sums split in stages).
"""

import numpy as np

from pydrake.symbolic import (
    Expression, MakeVectorVariable, atan2, cos, tanh)
from pydrake.systems.primitives import (
    DiscreteTimeIntegrator, MatrixGain, Multiplexer, SymbolicVectorSystem)

from ballbot_drake.model.parameters import PLANES


def rotation_from_quaternion(quaternion):
    """R_WB (3x3 object array) of an unnormalized [w, x, y, z]."""
    w, x, y, z = quaternion
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def body_lean(R, w_body):
    """[phi_x, phi_y, phidot_x, phidot_y, yaw] of the body from R_WB and
    its angular velocity in world: phi_i = atan2(z_i, z_z) of the body's z
    axis z = R e_z, the exact rates from zdot = w x z, and the heading
    atan2(R_yx, R_xx)."""
    z_axis = R[:, 2]
    z_rate = np.cross(w_body, z_axis)
    lean, rate = [], []
    for i in range(2):
        a, c = z_axis[i], z_axis[2]
        lean.append(atan2(a, c))
        rate.append((c * z_rate[i] - a * z_rate[2]) / (a * a + c * c))
    return np.array(lean + rate + [atan2(R[1, 0], R[0, 0])])


def drive_torque(R, w_rel, drive, v_s):
    """The torque on the ball in world, R tau_B, with tau_B the drive
    [-tau_y, tau_x, 0] minus Eq. 5's friction D_c tanh(w / v_s) + D_v w on
    the relative rate w_rel (body frame) about the body's x and y axes and
    D_v w alone about its z axis; the body takes the reaction.
    drive = [tau_x, tau_y, F_x, F_y, D_c, D_v]."""
    tau_x, tau_y, _, _, d_c, d_v = drive
    torque_B = np.array([
        -tau_y - d_c * tanh(w_rel[0] / v_s) - d_v * w_rel[0],
        tau_x - d_c * tanh(w_rel[1] / v_s) - d_v * w_rel[1],
        -d_v * w_rel[2]])
    return R @ torque_B


def coupler_generalized_force(plant, chains, l, x, drive, v_s):
    """The applied generalized force of the coupler variant at the
    plant's state x: Eq. 5's friction -(D_c tanh(thetadot / v_s) + D_v
    thetadot) on each theta joint, and the push F at the body's centre of
    mass, x_c = slide + l sin(psi - theta): J^T F on (slide, psi, theta).
    drive = [tau_x, tau_y, F_x, F_y, D_c, D_v] (the torques go to the
    actuators)."""
    f = dict(zip(PLANES, drive[2:4]))
    d_c, d_v = drive[4:]
    nq = plant.num_positions()
    force = np.full(plant.num_velocities(), Expression(0.0))
    for plane, (slide, psi, theta, _, _) in chains.items():
        phi = x[psi.position_start()] - x[theta.position_start()]
        thetadot = x[nq + theta.velocity_start()]
        push = l * cos(phi) * f[plane]
        force[slide.velocity_start()] = f[plane]
        force[psi.velocity_start()] = push
        force[theta.velocity_start()] = -push - d_c * tanh(
            thetadot / v_s) - d_v * thetadot
    return force


def free_body_slices(plant, body):
    """(quaternion, position, angular velocity, velocity) index arrays of
    a free body in the plant's state [q; v] (velocities in world)."""
    q0 = body.floating_positions_start()
    v0 = plant.num_positions() + body.floating_velocities_start_in_v()
    return (np.arange(q0, q0 + 4), np.arange(q0 + 4, q0 + 7),
            np.arange(v0, v0 + 3), np.arange(v0 + 3, v0 + 6))


def rows(size, *entries):
    """A MatrixGain matrix with one row per {column: coefficient}."""
    matrix = np.zeros((len(entries), size))
    for row, entry in enumerate(entries):
        for column, value in entry.items():
            matrix[row, column] += value
    return matrix


def add_symbolic(builder, name, inputs, output_of):
    """A SymbolicVectorSystem named ``name`` whose output is
    output_of(input expressions), fed by a Multiplexer of ``inputs``
    (output ports); returns its output port."""
    sizes = [port.size() for port in inputs]
    u = MakeVectorVariable(sum(sizes), name)
    system = builder.AddNamedSystem(name, SymbolicVectorSystem(
        input=u, output=output_of(np.array([Expression(v) for v in u]))))
    mux = builder.AddNamedSystem(f"{name}_inputs", Multiplexer(sizes))
    for i, port in enumerate(inputs):
        builder.Connect(port, mux.get_input_port(i))
    builder.Connect(mux.get_output_port(), system.get_input_port())
    return system.get_output_port()


def add_gain(builder, name, port, matrix, export=False):
    """A MatrixGain named ``name`` on ``port`` (exported under the same
    name if asked); returns its output port."""
    gain = builder.AddNamedSystem(name, MatrixGain(matrix))
    builder.Connect(port, gain.get_input_port())
    if export:
        builder.ExportOutput(gain.get_output_port(), name)
    return gain.get_output_port()


def _one_hot(indices, sign=1.0):
    return [{int(i): sign} for i in indices]


def _contact_forces(builder, plant, ball, body, drive, v_s):
    """The drive and friction stages; returns (R, w_rel) ports."""
    n, nq = plant.num_multibody_states(), plant.num_positions()
    state = plant.get_state_output_port()
    ball_s, body_s = free_body_slices(plant, ball), free_body_slices(
        plant, body)
    quaternion = add_gain(builder, "body_quaternion", state,
                          rows(n, *_one_hot(body_s[0])))
    R = add_symbolic(builder, "body_rotation", [quaternion], lambda u:
                     rotation_from_quaternion(u).ravel())
    difference = add_gain(builder, "rate_difference", state, rows(
        n, *[{i: 1.0, j: -1.0} for i, j in zip(ball_s[2], body_s[2])]))
    w_rel = add_symbolic(builder, "relative_rate", [R, difference],
                         lambda u: u[:9].reshape(3, 3).T @ u[9:])
    torque = add_symbolic(builder, "drive_torque", [R, w_rel, drive],
                          lambda u: drive_torque(u[:9].reshape(3, 3),
                                                 u[9:12], u[12:], v_s))
    mux = builder.AddNamedSystem("applied_inputs", Multiplexer([3, 6]))
    builder.Connect(torque, mux.get_input_port(0))
    builder.Connect(drive, mux.get_input_port(1))
    entries = [{}] * plant.num_velocities()
    for k in range(3):
        entries[ball_s[2][k] - nq] = {k: 1.0}
        entries[body_s[2][k] - nq] = {k: -1.0}
    for k in range(2):  # the push [F_x, F_y] at the body's centre of mass
        entries[body_s[3][k] - nq] = {3 + 2 + k: 1.0}
    applied = add_gain(builder, "applied_force", mux.get_output_port(),
                       rows(9, *entries))
    builder.Connect(applied,
                    plant.get_applied_generalized_force_input_port())
    return R, w_rel


def wire_contact(builder, plant, ball, body, r, time_step, v_s, drive):
    """The contact variant's stages and output ports (see BallbotMultibody)
    around ``plant``; ``drive`` is the port of [tau_x, tau_y, F_x, F_y,
    D_c, D_v].  Returns the encoder (a DiscreteTimeIntegrator of the
    relative rates)."""
    n = plant.num_multibody_states()
    state = plant.get_state_output_port()
    ball_s, body_s = free_body_slices(plant, ball), free_body_slices(
        plant, body)
    R, w_rel = _contact_forces(builder, plant, ball, body, drive, v_s)
    w_body = add_gain(builder, "body_rate", state,
                      rows(n, *_one_hot(body_s[2])))
    lean = add_symbolic(builder, "lean", [R, w_body], lambda u:
                        body_lean(u[:9].reshape(3, 3), u[9:]))
    rates = add_gain(builder, "encoder_rates", w_rel,
                     rows(3, {1: 1.0}, {0: -1.0}))
    encoder = builder.AddNamedSystem("encoder",
                                     DiscreteTimeIntegrator(2, time_step))
    builder.Connect(rates, encoder.get_input_port())
    measured = builder.AddNamedSystem("measured", Multiplexer([2, 5, 3, n]))
    for i, port in enumerate((encoder.get_output_port(), lean, w_rel,
                              state)):
        builder.Connect(port, measured.get_input_port(i))
    out, size, s0 = measured.get_output_port(), 10 + n, 10
    add_gain(builder, "state_x", out, rows(
        size, {0: 1.0}, {2: 1.0}, {8: 1.0}, {4: 1.0}), export=True)
    add_gain(builder, "state_y", out, rows(
        size, {1: 1.0}, {3: 1.0}, {7: -1.0}, {5: 1.0}), export=True)
    add_gain(builder, "position", out, rows(size, *_one_hot(
        s0 + np.r_[ball_s[1][:2], ball_s[3][:2]])), export=True)
    add_gain(builder, "yaw", out, rows(
        size, {6: 1.0}, {s0 + body_s[2][2]: 1.0}), export=True)
    add_gain(builder, "slip_velocity", out, rows(
        size, {s0 + ball_s[3][0]: 1.0, s0 + ball_s[2][1]: -r},
        {s0 + ball_s[3][1]: 1.0, s0 + ball_s[2][0]: r}), export=True)
    add_gain(builder, "contact_force",
             plant.get_generalized_contact_forces_output_port(
                 ball.model_instance()), rows(6, *_one_hot([3, 4, 5])),
             export=True)
    return encoder


def wire_coupler(builder, plant, chains, l, v_s, drive):
    """The coupler variant's friction and push forces and output ports;
    ``drive`` as wire_contact (the torques go to the actuators)."""
    n, nq = plant.num_multibody_states(), plant.num_positions()
    state = plant.get_state_output_port()
    forces = add_symbolic(builder, "drive", [state, drive], lambda u:
                          coupler_generalized_force(plant, chains, l, u[:n],
                                                    u[n:], v_s))
    builder.Connect(forces, plant.get_applied_generalized_force_input_port())
    for plane, (slide, psi, theta, _, _) in chains.items():
        t, s = theta.position_start(), psi.position_start()
        td, sd = nq + theta.velocity_start(), nq + psi.velocity_start()
        add_gain(builder, f"state_{plane}", state, rows(
            n, {t: 1.0}, {s: 1.0, t: -1.0}, {td: 1.0}, {sd: 1.0, td: -1.0}),
            export=True)
    slides = [chains[plane][0] for plane in PLANES]
    add_gain(builder, "position", state, rows(n, *_one_hot(
        [j.position_start() for j in slides]
        + [nq + j.velocity_start() for j in slides])), export=True)
