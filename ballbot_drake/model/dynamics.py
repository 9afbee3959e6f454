"""The planar ballbot's equations of motion (paper Eq. 1-5, 8 and 14),
written once for every scalar type, and nothing else.

Every function here works on floats, numpy float (or complex) arrays,
AutoDiffXd and symbolic Expression (scalars or object arrays): it uses only
arithmetic and the sin, cos and tanh of ballbot_drake.model.scalar, which
send numbers to numpy and Drake scalars to pydrake.math.  The plants, the
planners, the feedforward torque and the analysis all call these.

Coordinates (SI units):
    q = [theta, phi]     theta: ball angle relative to the body, phi: body
                         lean from vertical (rad); the ball's absolute
                         rotation is theta + phi, so x = r (theta + phi).
    v = [thetadot, phidot]  (rad/s)

``p`` is any object with the fields of BallbotParameters (the dataclass
itself, or the plant's numeric-parameter view of AutoDiffXd/Expression).

    M(q) qddot + C(q, v) + G(q) + D(v) = [tau, 0]                   (Eq. 1)
"""

import numpy as np

from ballbot_drake.model.parameters import inertia_coefficients
from ballbot_drake.model.scalar import cos, sin, sin_cos, tanh

FRICTION_MODELS = ("none", "viscous", "coulomb")

# Default velocity scale of the smoothed Coulomb friction: sgn(v) is
# replaced by tanh(v / v_s).  See friction_torque().
DEFAULT_FRICTION_VELOCITY_SCALE = 0.01  # rad/s


def check_friction_model(friction: str) -> str:
    """``friction`` if it names a model of D (Eq. 5) in FRICTION_MODELS;
    ValueError naming it otherwise."""
    if friction not in FRICTION_MODELS:
        raise ValueError(
            f"unknown friction model {friction!r}; expected one of "
            f"{FRICTION_MODELS}")
    return friction


def coupled_mass_entries(p, cos_phi):
    """(M12, M22) of Eq. 2 for cos(phi) (scalars or arrays) [kg m^2]:
    M12 = alpha + beta cos(phi), M22 = alpha + gamma + 2 beta cos(phi);
    M11 = alpha is constant."""
    alpha, beta, gamma = inertia_coefficients(p)
    return alpha + beta * cos_phi, alpha + gamma + 2 * beta * cos_phi


def coriolis_entry(p, sin_phi, phidot):
    """Both entries of C of Eq. 3 (they are equal): -beta sin(phi)
    phidot^2 [N m]."""
    _, beta, _ = inertia_coefficients(p)
    return -beta * sin_phi * phidot**2


def gravity_entry(p, sin_phi):
    """G_u of Eq. 4 (G_a = 0): -beta g sin(phi) / r [N m]."""
    _, beta, _ = inertia_coefficients(p)
    return -beta * p.g * sin_phi / p.r


def mass_matrix(p, phi, cos_phi=None):
    """M(q) of Eq. 2 as a 2x2 numpy array [kg m^2] (cos_phi: cos(phi) if
    already computed)."""
    c = cos(phi) if cos_phi is None else cos_phi
    m12, m22 = coupled_mass_entries(p, c)
    m11 = inertia_coefficients(p)[0] + 0.0 * c  # broadcasts with phi
    return np.array([[m11, m12], [m12, m22]])


def coriolis_vector(p, phi, phidot, sin_phi=None):
    """C(q, qdot) of Eq. 3 [N m]."""
    c = coriolis_entry(p, sin(phi) if sin_phi is None else sin_phi, phidot)
    return np.array([c, c])


def gravity_vector(p, phi, sin_phi=None):
    """G(q) of Eq. 4 [N m]: dV/dq with V the potential energy."""
    g = gravity_entry(p, sin(phi) if sin_phi is None else sin_phi)
    return np.array([0.0 * g, g])


def friction_torque(p, thetadot, friction="coulomb",
                    velocity_scale=DEFAULT_FRICTION_VELOCITY_SCALE):
    """The first element of D(qdot) of Eq. 5 [N m].

    friction="none": 0;  "viscous": D_v thetadot;
    "coulomb": D_c tanh(thetadot / velocity_scale) + D_v thetadot.

    The paper's D_c sgn(thetadot) is smoothed to tanh(thetadot / v_s): for
    |thetadot| >> v_s the two agree to exp(-2|thetadot|/v_s); inside the band
    the friction acts as a stiff damper of slope D_c / v_s, so a torque
    below D_c lets the ball creep at v_s atanh(tau / D_c) instead of sticking
    exactly.  With the default v_s = 0.01 rad/s that creep is at most about
    1 mm/s of ball surface speed for |tau| < 0.76 D_c.
    """
    check_friction_model(friction)
    if friction == "none":
        return 0.0 * thetadot
    viscous = p.D_v * thetadot
    if friction == "viscous":
        return viscous
    return p.D_c * tanh(thetadot / velocity_scale) + viscous


def body_force_generalized(p, phi, force):
    """Generalized force [N m] of a horizontal force ``force`` [N] at the
    body's centre of mass (a disturbance added to the right side of Eq. 1;
    not in the paper), x_c = r (theta + phi) + l sin(phi):
    J^T F = [r F, (r + l cos(phi)) F]."""
    return np.array([p.r * force, (p.r + p.l * cos(phi)) * force])


def generalized_acceleration(p, q, v, tau, friction="coulomb",
                             velocity_scale=DEFAULT_FRICTION_VELOCITY_SCALE,
                             body_force=0.0):
    """Eq. 1 solved for the accelerations:
    qddot = M(q)^-1 ([tau, 0] + Q_F - C - G - D), as a length-2 array
    [rad/s^2], with Q_F the generalized force of a horizontal ``body_force``
    [N] at the body's centre of mass; the 2x2 inverse is written out so
    every scalar type works."""
    _, phi = q
    thetadot, phidot = v
    M = mass_matrix(p, phi)
    # Element by element: no numpy arithmetic on object arrays (which can
    # raise spurious floating-point-status warnings on Drake's scalars).
    c = coriolis_vector(p, phi, phidot)
    g = gravity_vector(p, phi)
    push = body_force_generalized(p, phi, body_force)
    rhs0 = tau + push[0] - c[0] - g[0] - friction_torque(
        p, thetadot, friction, velocity_scale)
    rhs1 = push[1] - c[1] - g[1]
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return np.array([
        (M[1, 1] * rhs0 - M[0, 1] * rhs1) / det,
        (M[0, 0] * rhs1 - M[1, 0] * rhs0) / det,
    ])


def state_derivative(p, x, tau, friction="coulomb",
                     velocity_scale=DEFAULT_FRICTION_VELOCITY_SCALE,
                     body_force=0.0):
    """Eq. 1 as a first-order system: xdot = [thetadot, phidot, qddot]
    for x = [theta, phi, thetadot, phidot] (generalized_acceleration)."""
    qdd = generalized_acceleration(p, x[:2], x[2:], tau, friction,
                                   velocity_scale, body_force)
    return np.array([x[2], x[3], qdd[0], qdd[1]])


def kinetic_energy(p, q, v):
    """The kinetic energy 1/2 v^T M(q) v [J], M of Eq. 2."""
    M = mass_matrix(p, q[1])
    return 0.5 * (M[0, 0] * v[0]**2 + 2 * M[0, 1] * v[0] * v[1]
                  + M[1, 1] * v[1]**2)


def potential_energy(p, q):
    """The potential energy m_body g l cos(phi) [J] (zero reference at
    the ball centre height), whose gradient is G of Eq. 4."""
    _, beta, _ = inertia_coefficients(p)
    return beta * p.g / p.r * cos(q[1])


def ball_acceleration(p, phi, phidot, phiddot, trig=None):
    """Eq. 8: the thetaddot that the unactuated row of Eq. 1 (Eq. 7) forces
    for a body trajectory (phi, phidot, phiddot) [rad/s^2].  Vectorizes over
    numpy arrays; ``trig`` = (sin(phi), cos(phi)) if already computed.

        thetaddot = -(M_u2 phiddot + C_u + G_u) / M_u1
    """
    s, c = sin_cos(phi) if trig is None else trig
    m12, m22 = coupled_mass_entries(p, c)
    return -(m22 * phiddot + coriolis_entry(p, s, phidot)
             + gravity_entry(p, s)) / m12


def feedforward_torque(p, phi, phidot, phiddot, thetadot, thetaddot,
                       friction="coulomb",
                       velocity_scale=DEFAULT_FRICTION_VELOCITY_SCALE,
                       trig=None):
    """Eq. 14: tau = M_a qddot + C_a + G_a + D_a along a planned motion
    [N m].  Vectorizes over numpy arrays; ``trig`` as ball_acceleration."""
    s, c = sin_cos(phi) if trig is None else trig
    m11 = inertia_coefficients(p)[0]
    m12, _ = coupled_mass_entries(p, c)
    # G_a = 0 (Eq. 4).
    return (m11 * thetaddot + m12 * phiddot + coriolis_entry(p, s, phidot)
            + friction_torque(p, thetadot, friction, velocity_scale))
