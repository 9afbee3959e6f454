"""The hand-written Eq. 2-5 against an independent Euler-Lagrange
derivation (conftest.py's euler_lagrange), and the model's structural
properties."""

import numpy as np
import pytest

from pydrake.symbolic import Evaluate, Expression, Variable

from ballbot_drake import BallbotParameters
from ballbot_drake.model import dynamics, scalar

RNG_STATES = np.random.default_rng(1).uniform(
    [-20, -np.pi, -5, -5], [20, np.pi, 5, 5], size=(25, 4))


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
def test_acceleration_satisfies_equation_one(euler_lagrange, x):
    p, variables, M, C, G = euler_lagrange
    env = dict(zip(variables, x))
    tau = 3.7
    qdd = dynamics.generalized_acceleration(p, x[:2], x[2:], tau)
    friction = p.D_c * np.tanh(x[2] / 0.01) + p.D_v * x[2]  # Eq. 5
    residual = (Evaluate(M, env) @ qdd + Evaluate(C, env).ravel()
                + Evaluate(G, env).ravel() - [tau - friction, 0.0])
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)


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
