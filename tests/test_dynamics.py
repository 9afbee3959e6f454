"""The hand-written Eq. 2-5 against an independent Euler-Lagrange
derivation, and the model's structural properties."""

import numpy as np
import pytest

from pydrake.symbolic import (
    Evaluate, Expression, Jacobian, Variable, cos, sin)

from ballbot_drake import BallbotParameters
from ballbot_drake.model import dynamics, scalar

RNG_STATES = np.random.default_rng(1).uniform(
    [-20, -np.pi, -5, -5], [20, np.pi, 5, 5], size=(25, 4))


@pytest.fixture(scope="module")
def euler_lagrange():
    """M, C, G from the Cartesian kinematics (not from Eq. 2) by symbolic
    differentiation of the Lagrangian."""
    p = BallbotParameters()
    th, ph, thd, phd = (Variable(n) for n in ("th", "ph", "thd", "phd"))
    q = np.array([th, ph])
    v = np.array([thd, phd])
    # Ball centre x_b = r (theta + phi) (absolute ball rotation theta + phi,
    # rolling without slip); body centre of mass l above it, leaning phi.
    xb_dot = p.r * (thd + phd)
    xc_dot = xb_dot + p.l * cos(ph) * phd
    zc_dot = -p.l * sin(ph) * phd
    T = (0.5 * p.m_ball * xb_dot**2 + 0.5 * p.I_ball * (thd + phd)**2
         + 0.5 * p.m_body * (xc_dot**2 + zc_dot**2)
         + 0.5 * p.I_body * phd**2)
    V = p.m_body * p.g * (p.r + p.l * cos(ph))
    dT_dv = Jacobian([T], v)[0]
    M = Jacobian(dT_dv, v)
    # d/dt dT/dv = M vdot + (d(dT/dv)/dq) v;  C = that second part - dT/dq.
    # (Sums written out: numpy's object-dtype matmul can raise a spurious
    # floating-point-status warning on Drake's symbolic scalars.)
    dTv_dq = Jacobian(dT_dv, q)
    dT_dq = Jacobian([T], q)[0]
    C = np.array([dTv_dq[i, 0] * v[0] + dTv_dq[i, 1] * v[1] - dT_dq[i]
                  for i in range(2)])
    G = Jacobian([V], q)[0]
    return p, (th, ph, thd, phd), M, C, G


@pytest.mark.parametrize("x", RNG_STATES)
def test_matrices_match_euler_lagrange(euler_lagrange, x):
    p, variables, M_el, C_el, G_el = euler_lagrange
    env = dict(zip(variables, x))
    np.testing.assert_allclose(dynamics.mass_matrix(p, x[1]),
                               Evaluate(M_el, env), rtol=0, atol=1e-9)
    np.testing.assert_allclose(dynamics.coriolis_vector(p, x[1], x[3]),
                               Evaluate(C_el, env).ravel(), rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(dynamics.gravity_vector(p, x[1]),
                               Evaluate(G_el, env).ravel(), rtol=0,
                               atol=1e-9)


def test_gravity_is_gradient_of_potential():
    p = BallbotParameters()
    ph = Variable("ph")
    V = dynamics.potential_energy(p, [Expression(0.0), Expression(ph)])
    for phi in np.linspace(-3, 3, 13):
        np.testing.assert_allclose(
            V.Differentiate(ph).Evaluate({ph: phi}),
            dynamics.gravity_vector(p, phi)[1], atol=1e-12)


@pytest.mark.parametrize("phi", np.linspace(-np.pi, np.pi, 37))
def test_mass_matrix_symmetric_positive_definite(phi):
    M = dynamics.mass_matrix(BallbotParameters(), phi)
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0.0)


@pytest.mark.parametrize("x", RNG_STATES[:8])
def test_acceleration_satisfies_equation_one(x):
    p = BallbotParameters()
    tau = 3.7
    qdd = dynamics.generalized_acceleration(p, x[:2], x[2:], tau)
    residual = (dynamics.mass_matrix(p, x[1]) @ qdd
                + dynamics.coriolis_vector(p, x[1], x[3])
                + dynamics.gravity_vector(p, x[1])
                + [dynamics.friction_torque(p, x[2]), 0.0] - [tau, 0.0])
    np.testing.assert_allclose(residual, 0.0, atol=1e-10)


def test_ball_acceleration_is_unactuated_row():
    p = BallbotParameters()
    phi, phidot, phiddot = 0.3, -0.7, 1.9
    thetaddot = dynamics.ball_acceleration(p, phi, phidot, phiddot)
    M = dynamics.mass_matrix(p, phi)
    residual = (M[1] @ [thetaddot, phiddot]
                + dynamics.coriolis_vector(p, phi, phidot)[1]
                + dynamics.gravity_vector(p, phi)[1])
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)
    # Eq. 8 as printed in the paper.
    a, b, g = p.alpha, p.beta, p.gamma
    printed = ((b * p.g / p.r * np.sin(phi) + b * np.sin(phi) * phidot**2
                - (a + g + 2 * b * np.cos(phi)) * phiddot)
               / (a + b * np.cos(phi)))
    np.testing.assert_allclose(thetaddot, printed, rtol=1e-14)


def test_feedforward_torque_reproduces_dynamics():
    """Eq. 14 along (q, v, qdd) from the forward dynamics gives back tau."""
    p = BallbotParameters()
    x = np.array([0.2, 0.05, 1.5, -0.3])
    tau = -2.5
    qdd = dynamics.generalized_acceleration(p, x[:2], x[2:], tau)
    np.testing.assert_allclose(
        dynamics.feedforward_torque(p, x[1], x[3], qdd[1], x[2], qdd[0]),
        tau, rtol=1e-12)


@pytest.mark.parametrize("friction, expected", [
    ("none", 0.0),
    ("viscous", 0.1772 * 2.0),
    ("coulomb", 4.39 * np.tanh(2.0 / 0.01) + 0.1772 * 2.0),
])
def test_friction_models(friction, expected):
    np.testing.assert_allclose(
        dynamics.friction_torque(BallbotParameters(), 2.0, friction),
        expected, rtol=1e-15)


def test_smoothed_coulomb_approaches_sign():
    p = BallbotParameters()
    for v in (-0.5, -0.1, 0.1, 0.5):
        assert abs(dynamics.friction_torque(p, v, "coulomb", 1e-3)
                   - (p.D_c * np.sign(v) + p.D_v * v)) < 1e-12


def test_unknown_friction_rejected():
    with pytest.raises(ValueError, match="'stribeck'"):
        dynamics.friction_torque(BallbotParameters(), 1.0, "stribeck")


def test_sin_cos_matches_sin_and_cos():
    rng = np.random.default_rng(4)
    x = np.tile(rng.uniform(-5, 5, 30), (6, 1)).astype(complex)
    x[3:] += 0.25
    x[np.arange(6), np.arange(6)] += 1e-30j
    for value in (x, x + np.arange(6)[:, None], 0.3, x.real):
        s, c = scalar.sin_cos(value)
        np.testing.assert_array_equal(s, scalar.sin(value))
        np.testing.assert_array_equal(c, scalar.cos(value))
