"""The small toolkit of the corridor planner: body-lean profiles whose
second derivative is linear between knots at arbitrary (non-uniform)
times, Eq. 8 integrated along them by Gauss-Legendre quadrature aligned
with the knots, and complex-step Jacobians for MathematicalProgram.

It repeats, for non-uniform knots, what the free-form planner does on
uniform ones (its QuadratureGrid and piecewise-linear integrals); the two
can merge into one shared toolkit.  Arrays are batched over leading axes
(complex values allowed, for the complex step)."""

import numpy as np

from pydrake.autodiffutils import (
    ExtractGradient, ExtractValue, InitializeAutoDiff)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import dynamics, scalar
from ballbot_drake.planning.body import (
    piecewise_polynomial_from_coefficients, quintic_hermite_coefficients)

NODES = 8  # Gauss-Legendre nodes per segment


class SegmentQuadrature:
    """Gauss-Legendre nodes x (NODES,) and weights w on [0, 1], and the
    matrices C1[k, g] = int_0^{s_k} l_g, C2[k, g] = int_0^{s_k} (s_k - u)
    l_g(u) du of the Lagrange basis l_g on the nodes, at fractions s_k."""

    def __init__(self, fractions, nodes=NODES):
        x, w = np.polynomial.legendre.leggauss(nodes)
        self.x, self.w = (x + 1) / 2, w / 2
        self.fractions = np.asarray(fractions, dtype=float)
        # l_g(u) = sum_n L[n, g] u^n
        L = np.linalg.inv(np.vander(self.x, nodes, increasing=True))
        n = np.arange(nodes)[:, None]
        s = np.asarray(fractions, dtype=float)[None, :]
        self.C1 = ((s**(n + 1) / (n + 1)).T) @ L
        self.C2 = ((s**(n + 2) / ((n + 1) * (n + 2))).T) @ L


def knot_states(a, h, phi0=0.0, phidot0=0.0):
    """phi and phidot at the K + 1 knots for knot accelerations a
    (..., K + 1) and segment widths h (..., K): phi'' linear on each."""
    dv = h * (a[..., :-1] + a[..., 1:]) / 2
    zero = np.zeros(a.shape[:-1] + (1,), dtype=a.dtype)
    phidot = phidot0 + np.concatenate([zero, np.cumsum(dv, -1)], -1)
    dp = phidot[..., :-1] * h + h**2 * (2 * a[..., :-1] + a[..., 1:]) / 6
    phi = phi0 + np.concatenate([zero, np.cumsum(dp, -1)], -1)
    return phi, phidot


def lean_on_segments(a, h, s, phi0=0.0, phidot0=0.0):
    """(phi, phidot, phiddot) at fractions s (S,) of every segment: arrays
    (..., K, S)."""
    phi_k, dphi_k = knot_states(a, h, phi0, phidot0)
    a0, a1 = a[..., :-1, None], a[..., 1:, None]
    H = h[..., None]
    tau = s * H
    ddphi = a0 + (a1 - a0) * s
    dphi = dphi_k[..., :-1, None] + a0 * tau + (a1 - a0) * s * tau / 2
    phi = (phi_k[..., :-1, None] + dphi_k[..., :-1, None] * tau
           + a0 * tau**2 / 2 + (a1 - a0) * s * tau**2 / 6)
    return phi, dphi, ddphi


def ball_on_segments(p, a, h, theta0, quadrature, thetadot0=0.0):
    """Eq. 8 integrated along the lean of knot accelerations a: theta and
    thetadot at the knots (..., K + 1) and at the quadrature's fractions
    (..., K, S), and f = thetaddot at the nodes (..., K, NODES)."""
    phi, dphi, ddphi = lean_on_segments(a, h, quadrature.x)
    trig = (scalar.sin(phi), scalar.cos(phi))
    f = dynamics.ball_acceleration(p, phi, dphi, ddphi, trig)
    H = h[..., None]
    zero = np.zeros(a.shape[:-1] + (1,), dtype=f.dtype)
    dv = h * (f @ quadrature.w)
    thetadot = thetadot0 + np.concatenate([zero, np.cumsum(dv, -1)], -1)
    dtheta = thetadot[..., :-1] * h + h**2 * (f @ (quadrature.w
                                                   * (1 - quadrature.x)))
    theta = theta0 + np.concatenate([zero, np.cumsum(dtheta, -1)], -1)
    s = quadrature.fractions
    theta_s = (theta[..., :-1, None] + thetadot[..., :-1, None] * s * H
               + H**2 * (f @ quadrature.C2.T))
    thetadot_s = thetadot[..., :-1, None] + H * (f @ quadrature.C1.T)
    return theta, thetadot, theta_s, thetadot_s, f


class PiecewiseCubicLean:
    """phi(t) on [0, tf] with phi'' linear between knot values
    ``accelerations`` (rad/s^2) at ``breaks`` (s), from phi = phidot = 0:
    the body trajectory of one plane of a corridor plan.  evaluate(t)
    returns (phi, phidot, phiddot), held at the end values outside."""

    def __init__(self, breaks, accelerations):
        self.breaks = np.asarray(breaks, dtype=float)
        self.accelerations = np.asarray(accelerations, dtype=float)
        self.t0, self.tf = float(self.breaks[0]), float(self.breaks[-1])
        h = np.diff(self.breaks)
        self.phi_knots, self.phidot_knots = knot_states(self.accelerations,
                                                        h)

    @property
    def duration(self):
        return self.tf - self.t0

    def evaluate(self, times):
        t = np.clip(np.asarray(times, dtype=float), self.t0, self.tf)
        i = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0,
                    self.breaks.size - 2)
        h = self.breaks[i + 1] - self.breaks[i]
        tau = t - self.breaks[i]
        a0, a1 = self.accelerations[i], self.accelerations[i + 1]
        slope = (a1 - a0) / h
        phi = (self.phi_knots[i] + self.phidot_knots[i] * tau
               + a0 * tau**2 / 2 + slope * tau**3 / 6)
        phidot = self.phidot_knots[i] + a0 * tau + slope * tau**2 / 2
        phiddot = a0 + slope * tau
        outside = (np.asarray(times) < self.t0) | (np.asarray(times)
                                                   > self.tf)
        return (phi, np.where(outside, 0.0, phidot),
                np.where(outside, 0.0, phiddot))

    def to_piecewise_polynomial(self):
        """The exact piecewise cubic (1x1 Drake PiecewisePolynomial)."""
        return PiecewisePolynomial.CubicHermite(
            self.breaks, self.phi_knots[None], self.phidot_knots[None])


class ComplexStepFunction:
    """y = F(Z) batched over rows, with the Jacobian by the complex step,
    cached on z, as callables for MathematicalProgram constraints."""

    def __init__(self, F):
        self._F, self._key = F, None

    def value_and_jacobian(self, z):
        z = np.asarray(z, dtype=float)
        if z.tobytes() != self._key:
            Z = np.vstack([z[None], z[None] + 1e-30j * np.eye(z.size)])
            Y = np.asarray(self._F(Z))
            self._key = z.tobytes()
            self._y, self._J = Y[0].real.copy(), (Y[1:].imag / 1e-30).T
        return self._y, self._J

    def view(self, rows):
        def function(z):
            if z.dtype == object:
                y, J = self.value_and_jacobian(ExtractValue(z).ravel())
                return InitializeAutoDiff(
                    y[rows], J[rows] @ ExtractGradient(z)).ravel()
            return self.value_and_jacobian(z)[0][rows]
        return function


def quintic_ball_trajectory(times, theta, thetadot, thetaddot):
    """[theta; thetadot] as a 2x1 PiecewisePolynomial: theta the quintic
    Hermite interpolant of theta, thetadot, thetaddot at ``times``
    (body.quintic_hermite_coefficients), and thetadot its derivative."""
    c = quintic_hermite_coefficients(times, theta[None], thetadot[None],
                                     thetaddot[None])[0]
    dc = np.concatenate([c[:, 1:] * np.arange(1, 6),
                         np.zeros((len(c), 1))], axis=1)
    return piecewise_polynomial_from_coefficients(times, np.stack([c, dc]))
