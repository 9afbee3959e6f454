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

from pydrake.symbolic import Expression, MakeVectorVariable, cos, sin, tanh
from pydrake.systems.primitives import (
    DiscreteTimeIntegrator, MatrixGain, Multiplexer, SymbolicVectorSystem)

from ballbot_drake.model.parameters import PLANES
from ballbot_drake.model.scalar import sin_cos


def slip_velocity(r, u):
    """The ball's velocity at its contact point, v + w_ball x (-r e_z),
    in world [m/s], from u = [xdot, ydot, pitch, roll, yaw, pitchdot,
    rolldot, yawdot, w_rel (3, body frame)] (floats or numpy arrays of
    samples), with R_WB = R_y(pitch) R_x(-roll) R_z(yaw) and w_ball =
    w_body + R_WB w_rel."""
    (xdot, ydot, a, b, c, ad, bd, cd), w = u[:8], u[8:]
    (sa, ca), (sb, cb), (sc, cc) = sin_cos(a), sin_cos(b), sin_cos(c)
    # The columns of R_y(a) R_x(-b) and R_z(c) w_rel.
    columns = ((ca, 0.0, -sa), (-sb * sa, cb, -sb * ca),
               (cb * sa, sb, cb * ca))
    w_yawed = (cc * w[0] - sc * w[1], sc * w[0] + cc * w[1], w[2])
    w_body = (-bd * ca + cd * cb * sa, ad + cd * sb, bd * sa + cd * cb * ca)
    w_ball = [w_body[i] + sum(columns[k][i] * w_yawed[k] for k in range(3))
              for i in range(3)]
    return np.array([xdot - r * w_ball[1], ydot + r * w_ball[0]])


def contact_drive(l, u, v_s):
    """The contact variant's applied generalized forces [torque on the
    ball (3, body frame; the reaction is the body's), Q_pitch, Q_roll]
    from u = [w_rel (3), pitch, roll, tau_x, tau_y, F_x, F_y, D_c, D_v]:
    the drive [-tau_y, tau_x, 0] minus Eq. 5's friction D_c tanh(w / v_s)
    + D_v w about the body's x and y axes (D_v w alone about z), and the
    push F at the body's centre of mass, l R_y(pitch) R_x(-roll) e_z above
    the ball centre (its slide components are F itself)."""
    w, (a, b), (tau_x, tau_y, f_x, f_y, d_c, d_v) = u[:3], u[3:5], u[5:]
    return np.array([
        -tau_y - d_c * tanh(w[0] / v_s) - d_v * w[0],
        tau_x - d_c * tanh(w[1] / v_s) - d_v * w[1],
        -d_v * w[2],
        l * cos(b) * cos(a) * f_x,
        l * (cos(b) * f_y - sin(b) * sin(a) * f_x)])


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


def rows(size, *entries):
    """A MatrixGain matrix with one row per {column: coefficient}."""
    matrix = np.zeros((len(entries), size))
    for row, entry in enumerate(entries):
        for column, value in entry.items():
            matrix[row, column] += value
    return matrix


def add_symbolic(builder, name, inputs, output_of, dummy_state=True):
    """A SymbolicVectorSystem named ``name`` whose output is
    output_of(input expressions), fed by a Multiplexer of ``inputs``
    (output ports); returns its output port.

    A stateless SymbolicVectorSystem aborts (Drake 1.51) when a Diagram
    with continuous states asks it for its time derivatives: with
    ``dummy_state`` it carries one constant continuous state (which makes
    a Simulator integrate the Diagram between discrete updates); without,
    it may only sit in Diagrams without continuous states."""
    sizes = [port.size() for port in inputs]
    u = MakeVectorVariable(sum(sizes), name)
    output = output_of(np.array([Expression(v) for v in u]))
    if dummy_state:
        system = SymbolicVectorSystem(
            state=MakeVectorVariable(1, f"{name}_constant"), input=u,
            dynamics=[Expression(0.0)], output=output)
    else:
        system = SymbolicVectorSystem(input=u, output=output)
    system = builder.AddNamedSystem(name, system)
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


def _contact_indices(plant, joints):
    """{name: (position index, velocity index in [q; v])} of the contact
    variant's single-dof joints, and the ball joint's angular velocity
    indices."""
    nq = plant.num_positions()
    single = {name: (j.position_start(), nq + j.velocity_start())
              for name, j in joints.items() if name != "ball"}
    w0 = nq + joints["ball"].velocity_start()
    return single, np.arange(w0, w0 + 3)


def _wire_contact_forces(builder, plant, joints, l, v_s, drive,
                         dummy_state):
    """The SymbolicVectorSystem "drive": the plant's applied generalized
    force from contact_drive and the push's slide components."""
    n, nq = plant.num_multibody_states(), plant.num_positions()
    state = plant.get_state_output_port()
    index, w_rel = _contact_indices(plant, joints)
    picked = add_gain(builder, "drive_state", state, rows(n, *_one_hot(
        list(w_rel) + [index["pitch"][0], index["roll"][0]])))

    def applied(u):
        forces = contact_drive(l, u, v_s)
        out = [Expression(0.0)] * plant.num_velocities()
        for k in range(3):
            out[w_rel[k] - nq] = forces[k]
        for k, name in enumerate(("pitch", "roll")):
            out[index[name][1] - nq] = forces[3 + k]
        for k, name in enumerate(("slide_x", "slide_y")):
            out[index[name][1] - nq] = u[5 + 2 + k]  # F_x, F_y
        return np.array(out)
    builder.Connect(add_symbolic(builder, "drive", [picked, drive], applied,
                                 dummy_state),
                    plant.get_applied_generalized_force_input_port())


def wire_contact(builder, plant, joints, p, time_step, v_s, drive,
                 dummy_state=True):
    """The contact variant's forces and output ports (see
    BallbotMultibody) around ``plant`` with the joints of
    add_contact_robot; ``drive`` is the port of [tau_x, tau_y, F_x, F_y,
    D_c, D_v]; dummy_state as add_symbolic's.  Returns the encoder (a
    DiscreteTimeIntegrator of the relative rates)."""
    n = plant.num_multibody_states()
    state = plant.get_state_output_port()
    index, w_rel = _contact_indices(plant, joints)
    _wire_contact_forces(builder, plant, joints, p.l, v_s, drive,
                         dummy_state)
    rates = add_gain(builder, "encoder_rates", state, rows(
        n, {w_rel[1]: 1.0}, {w_rel[0]: -1.0}))
    encoder = builder.AddNamedSystem("encoder",
                                     DiscreteTimeIntegrator(2, time_step))
    builder.Connect(rates, encoder.get_input_port())
    measured = builder.AddNamedSystem("measured", Multiplexer([2, n]))
    builder.Connect(encoder.get_output_port(), measured.get_input_port(0))
    builder.Connect(state, measured.get_input_port(1))
    out, size = measured.get_output_port(), n + 2
    q = {name: i + 2 for name, (i, _) in index.items()}
    v = {name: i + 2 for name, (_, i) in index.items()}
    w = w_rel + 2
    add_gain(builder, "state_x", out, rows(
        size, {0: 1.0}, {q["pitch"]: 1.0}, {w[1]: 1.0}, {v["pitch"]: 1.0}),
        export=True)
    add_gain(builder, "state_y", out, rows(
        size, {1: 1.0}, {q["roll"]: 1.0}, {w[0]: -1.0}, {v["roll"]: 1.0}),
        export=True)
    add_gain(builder, "position", out, rows(size, *_one_hot(
        [q["slide_x"], q["slide_y"], v["slide_x"], v["slide_y"]])),
        export=True)
    add_gain(builder, "yaw", out, rows(size, *_one_hot([q["yaw"],
                                                        v["yaw"]])),
             export=True)
    add_gain(builder, "contact_force",
             plant.get_generalized_contact_forces_output_port(
                 joints["ball"].model_instance()),
             rows(plant.num_velocities(), *_one_hot(
                 [index[k][1] - plant.num_positions()
                  for k in ("slide_x", "slide_y", "slide_z")])),
             export=True)
    return encoder


def floor_signals(plant, joints, r, states):
    """From logged MultibodyPlant states (n_states, samples) of the
    contact variant: {"position": [x, y, xdot, ydot], "yaw": [yaw,
    yawdot], "slip_velocity": [vx, vy]} (each (k, samples))."""
    index, w_rel = _contact_indices(plant, joints)
    x = np.asarray(states, dtype=float)
    slides = [index[k] for k in ("slide_x", "slide_y")]
    pick = [index["slide_x"][1], index["slide_y"][1]] + [
        index[k][0] for k in ("pitch", "roll", "yaw")] + [
        index[k][1] for k in ("pitch", "roll", "yaw")] + list(w_rel)
    return {"position": x[[i for i, _ in slides] + [j for _, j in slides]],
            "yaw": x[list(index["yaw"])],
            "slip_velocity": slip_velocity(r, x[pick])}


def wire_coupler(builder, plant, chains, l, v_s, drive, dummy_state=True):
    """The coupler variant's friction and push forces and output ports;
    ``drive`` and dummy_state as wire_contact's (the torques go to the
    actuators)."""
    n, nq = plant.num_multibody_states(), plant.num_positions()
    state = plant.get_state_output_port()
    forces = add_symbolic(
        builder, "drive", [state, drive], lambda u: coupler_generalized_force(
            plant, chains, l, u[:n], u[n:], v_s), dummy_state)
    builder.Connect(forces, plant.get_applied_generalized_force_input_port())
    for plane, (_, psi, theta, _, _) in chains.items():
        t, s = theta.position_start(), psi.position_start()
        td, sd = nq + theta.velocity_start(), nq + psi.velocity_start()
        add_gain(builder, f"state_{plane}", state, rows(
            n, {t: 1.0}, {s: 1.0, t: -1.0}, {td: 1.0}, {sd: 1.0, td: -1.0}),
            export=True)
    slides = [chains[plane][0] for plane in PLANES]
    add_gain(builder, "position", state, rows(n, *_one_hot(
        [j.position_start() for j in slides]
        + [nq + j.velocity_start() for j in slides])), export=True)


def planar_floor_force(p, states, torques, friction="coulomb"):
    """(F_t, F_n - m g) [N] along a planar run (exact rolling): the floor's
    tangential force and its normal force's excess over the weight, per
    sample, from the logged states (4, n) [theta, phi, thetadot, phidot]
    and torques (n,) (N m), with the accelerations of Eq. 1 and the
    momentum balance of the whole robot,

        F_t = (m_ball + m_body) r psi'' + m_body l (phi'' cos phi
              - phidot^2 sin phi),                      psi = theta + phi
        F_n - m g = -m_body l (phi'' sin phi + phidot^2 cos phi).
    """
    from ballbot_drake.model import dynamics
    x = np.asarray(states, dtype=float)
    qdd = dynamics.generalized_acceleration(
        p, x[:2], x[2:], np.asarray(torques, dtype=float), friction,
        body_force=np.zeros(x.shape[1]))
    phi, phidot = x[1], x[3]
    phidd, psidd = qdd[1], qdd[0] + qdd[1]
    tangential = (p.m_ball + p.m_body) * p.r * psidd + p.m_body * p.l * (
        phidd * np.cos(phi) - phidot**2 * np.sin(phi))
    excess = -p.m_body * p.l * (phidd * np.sin(phi)
                                + phidot**2 * np.cos(phi))
    return tangential, excess


def planar_friction_demand(p, states, torques, friction="coulomb"):
    """|F_t| / F_n per sample of a planar run (planar_floor_force): the
    floor friction the planar model needs.  ``states`` and ``torques``
    are one plane's arrays, or {plane: array} of the planes of a 3D run
    sampled at the same times (their tangential forces add as vectors,
    their normal excesses as scalars)."""
    if not isinstance(states, dict):
        states, torques = {"x": states}, {"x": torques}
    forces = [planar_floor_force(p, states[k], torques[k], friction)
              for k in states]
    tangential = np.sqrt(sum(f[0]**2 for f in forces))
    normal = (p.m_ball + p.m_body) * p.g + sum(f[1] for f in forces)
    return tangential / normal
