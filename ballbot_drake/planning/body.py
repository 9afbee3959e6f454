"""Parametric body-angle trajectories of the paper (Eq. 9 and Eq. 12) and
their conversion to Drake trajectories.

Time is normalised on each move: s = (t - t0) / (tf - t0) in [0, 1], so the
sech peaks of Eq. 9 sit at s = 1/4 and s = 3/4:

    Eq. 9:   phi(s) = a1 sech(k (4 s - 1)) + a2 sech(k (4 s - 3))

(t_m = (t0 + tf) / 2 gives (2t - t_m - t0)/(t_m - t0) = 4 s - 1 and
(2t - tf - t_m)/(tf - t_m) = 4 s - 3).  Angles in rad, times in s.  All
evaluations vectorize over numpy arrays of t (floats or complex, the latter
for complex-step derivatives in the planners).
"""

import numpy as np

from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

DEFAULT_K = 9.0


def sech_basis(s, k=DEFAULT_K):
    """The two sech bumps of Eq. 9 and their first and second derivatives
    with respect to s: returns (g, dg, ddg), each of shape (2,) + s.shape.
    """
    s = np.asarray(s)
    u = np.stack([k * (4 * s - 1), k * (4 * s - 3)])
    sech = 1.0 / np.cosh(u)
    tanh = np.tanh(u)
    du = 4 * k
    g = sech
    dg = -sech * tanh * du
    ddg = sech * (tanh**2 - sech**2) * du**2
    return g, dg, ddg


def hermite_cubic_basis(s):
    """Cubic Hermite basis on [0, 1] and its s-derivatives:
    returns (h, dh, ddh), each (4,) + s.shape, ordered (h00, h10, h01, h11)
    so that p(s) = h00 p0 + h10 m0 + h01 p1 + h11 m1."""
    s = np.asarray(s)
    h = np.stack([2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s,
                  -2 * s**3 + 3 * s**2, s**3 - s**2])
    dh = np.stack([6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1,
                   -6 * s**2 + 6 * s, 3 * s**2 - 2 * s])
    ddh = np.stack([12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2])
    return h, dh, ddh


def _check_times(t0, tf):
    for name, value in (("t0", t0), ("tf", tf)):
        if not np.isfinite(np.real(value)):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if not np.real(tf) > np.real(t0):
        raise ValueError(
            f"the move needs tf > t0, got t0 = {t0!r}, tf = {tf!r}")


def _check_finite(**values):
    for name, value in values.items():
        if not np.isfinite(np.real(value)):
            raise ValueError(f"{name} must be finite, got {value!r}")


class BodyTrajectory:
    """The body-angle trajectories' shared evaluation (the sech classes
    here, planning.freeform's piecewise cubic): subclasses provide
    _shape(s) -> (phi, dphi/ds, d2phi/ds2) on s in [0, 1].  Outside
    [t0, tf] the trajectory holds its end values with zero rates."""

    t0: float
    tf: float

    @property
    def duration(self):
        return self.tf - self.t0

    def start_time(self):
        return self.t0

    def end_time(self):
        return self.tf

    def evaluate(self, t):
        """Returns (phi, phidot, phiddot) at times t (rad, rad/s, rad/s^2)."""
        t = np.asarray(t)
        T = self.duration
        s = (t - self.t0) / T
        inside = (np.real(s) >= 0.0) & (np.real(s) <= 1.0)
        s_clamped = np.clip(np.real(s), 0.0, 1.0) + (s - np.real(s))
        phi, dphi, ddphi = self._shape(s_clamped)
        return (phi, np.where(inside, dphi / T, 0.0 * dphi),
                np.where(inside, ddphi / T**2, 0.0 * ddphi))

    def value(self, t):
        """phi(t) (rad)."""
        return self.evaluate(t)[0]

    def derivative(self, t, order=1):
        """d^order phi / dt^order at t, exact (order 0, 1 or 2)."""
        if order not in (0, 1, 2):
            raise ValueError(f"derivative order must be 0, 1 or 2, got "
                             f"{order!r}")
        return self.evaluate(t)[order]

    def shape(self, s):
        """(phi, dphi/ds, d2phi/ds2) at normalised times s in [0, 1]."""
        return self._shape(np.asarray(s))

    def to_piecewise_polynomial(self, num_segments=None):
        """A Drake PiecewisePolynomial (1x1) of phi on [t0, tf]: quintic
        Hermite segments through the exact phi, phidot, phiddot at the
        breaks (error O(h^6)); the default segment count keeps the
        interpolation error below 1e-12 rad for the sech class."""
        if num_segments is None:
            num_segments = default_segment_count(self.k)
        breaks = np.linspace(self.t0, self.tf, num_segments + 1)
        phi, dphi, ddphi = self.evaluate(breaks)
        return quintic_hermite(breaks, phi[None, :], dphi[None, :],
                               ddphi[None, :])


def default_segment_count(k):
    # The sech bumps have width ~ 1 / (4k) in s; 60 segments per width.
    return int(np.ceil(60 * k))


class SechBodyTrajectory(BodyTrajectory):
    """Eq. 9: phi_p(t) = a1 sech(k (2t - t_m - t0)/(t_m - t0))
                        + a2 sech(k (2t - tf - t_m)/(tf - t_m)),
    t_m = (t0 + tf)/2; a1, a2 in rad; exact analytic derivatives.

    Note that Eq. 9 is not exactly zero at t0 and tf: it is
    a1 sech(k) + a2 sech(3k) there (2.5e-4 a1 for k = 9).
    """

    def __init__(self, a1, a2, tf, t0=0.0, k=DEFAULT_K):
        _check_finite(a1=a1, a2=a2, k=k)
        _check_times(t0, tf)
        if not np.real(k) > 0:
            raise ValueError(f"k must be > 0, got {k!r}")
        self.a1, self.a2, self.t0, self.tf, self.k = a1, a2, t0, tf, k

    def _shape(self, s):
        g, dg, ddg = sech_basis(s, self.k)
        a = np.array([self.a1, self.a2]).reshape((2,) + (1,) * s.ndim)
        return (a * g).sum(0), (a * dg).sum(0), (a * ddg).sum(0)

    def __repr__(self):
        return (f"SechBodyTrajectory(a1={self.a1!r}, a2={self.a2!r}, "
                f"tf={self.tf!r}, t0={self.t0!r}, k={self.k!r})")


class SplineSechBodyTrajectory(BodyTrajectory):
    """Eq. 12: Eq. 9 plus a cubic a0 + a1 t + a2 t^2 + a3 t^3 chosen so the
    sum starts at (phi0, phidot0) at t0 and ends at (phif, phidotf) at tf
    exactly (the cubic absorbs the sech terms' small end values).
    """

    def __init__(self, a1, a2, tf, t0=0.0, phi0=0.0, phidot0=0.0,
                 phif=0.0, phidotf=0.0, k=DEFAULT_K):
        _check_finite(a1=a1, a2=a2, k=k, phi0=phi0, phidot0=phidot0,
                      phif=phif, phidotf=phidotf)
        _check_times(t0, tf)
        if not np.real(k) > 0:
            raise ValueError(f"k must be > 0, got {k!r}")
        self.a1, self.a2, self.t0, self.tf, self.k = a1, a2, t0, tf, k
        self.phi0, self.phidot0 = phi0, phidot0
        self.phif, self.phidotf = phif, phidotf

    def _shape(self, s):
        return spline_sech_shape(
            s, self.a1, self.a2, self.duration, self.phi0, self.phidot0,
            self.phif, self.phidotf, self.k)

    def __repr__(self):
        return (f"SplineSechBodyTrajectory(a1={self.a1!r}, a2={self.a2!r}, "
                f"tf={self.tf!r}, t0={self.t0!r}, phi0={self.phi0!r}, "
                f"phidot0={self.phidot0!r}, phif={self.phif!r}, "
                f"phidotf={self.phidotf!r}, k={self.k!r})")


def knot_states(a, h, phi0=0.0, phidot0=0.0):
    """phi and phidot at the K + 1 knots of the lean whose phi'' is linear
    between the knot values a (..., K + 1) on segments of widths h
    (..., K), from phi0 and phidot0."""
    dv = h * (a[..., :-1] + a[..., 1:]) / 2
    zero = np.zeros(a.shape[:-1] + (1,), dtype=np.result_type(a, h))
    phidot = phidot0 + np.concatenate([zero, np.cumsum(dv, -1)], -1)
    dp = phidot[..., :-1] * h + h**2 * (2 * a[..., :-1] + a[..., 1:]) / 6
    phi = phi0 + np.concatenate([zero, np.cumsum(dp, -1)], -1)
    return phi, phidot


def lean_at(a, h, segment, tau, phi0=0.0, phidot0=0.0, knots=None):
    """(phi, phidot, phiddot) of that lean (knot_states, or ``knots`` if
    given) at the times tau (..., P) after the starts of the segments
    ``segment`` (P,): an exact cubic on each segment."""
    phi_k, dphi_k = knots or knot_states(a, h, phi0, phidot0)
    a0 = a[..., segment]
    slope = (a[..., segment + 1] - a0) / h[..., segment]
    return (phi_k[..., segment] + dphi_k[..., segment] * tau
            + a0 * tau**2 / 2 + slope * tau**3 / 6,
            dphi_k[..., segment] + a0 * tau + slope * tau**2 / 2,
            a0 + slope * tau)


def lean_on_segments(a, h, s, phi0=0.0, phidot0=0.0):
    """lean_at at the fractions s (S,) of every segment: arrays
    (..., K, S)."""
    K = h.shape[-1]
    segment = np.repeat(np.arange(K), len(s))
    tau = h[..., segment] * np.tile(s, K)
    return tuple(v.reshape(v.shape[:-1] + (K, len(s)))
                 for v in lean_at(a, h, segment, tau, phi0, phidot0))


def freeform_shape(accelerations, T, s, phi0, phidot0, knots=None):
    """phi, dphi/ds, d2phi/ds2 at s in [0, 1] of the move of duration T
    whose phi'' (rad/s^2) is linear between the knot ``accelerations``
    (last axis, N + 1 values; rows of a batch with T an (m, 1) column) at
    the fractions ``knots`` of the move (default uniform), from phi0 and
    phidot0 (rad/s)."""
    N = accelerations.shape[-1] - 1
    knots = np.linspace(0.0, 1.0, N + 1) if knots is None else knots
    segment = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, N - 1)
    h = np.diff(knots) * np.asarray(T)
    phi, phidot, phiddot = lean_at(accelerations, h, segment,
                                   (s - knots[segment]) * T, phi0, phidot0)
    return phi, phidot * T, phiddot * T**2


class FreeformBodyTrajectory(BodyTrajectory):
    """phi(t) on [t0, tf] with phi'' linear between the knot accelerations
    ``accelerations`` (rad/s^2, N + 1 values) at the times ``breaks``
    (N + 1 increasing, from t0 to tf; default uniform), phi(t0) = phi0 and
    phidot(t0) = phidot0: an exact piecewise cubic, the free-form and
    corridor planners' body trajectory.  Same interface as the sech
    trajectories (evaluate, shape, value, derivative,
    to_piecewise_polynomial)."""

    def __init__(self, accelerations, tf, t0=0.0, phi0=0.0, phidot0=0.0,
                 breaks=None):
        self.accelerations = np.asarray(accelerations, dtype=float)
        if self.accelerations.ndim != 1 or self.accelerations.size < 2:
            raise ValueError("accelerations must be N + 1 >= 2 knot values")
        _check_finite(tf=tf, t0=t0, phi0=phi0, phidot0=phidot0)
        if not np.all(np.isfinite(self.accelerations)):
            raise ValueError("accelerations must be finite")
        _check_times(t0, tf)
        self.t0, self.tf = float(t0), float(tf)
        self.phi0, self.phidot0 = float(phi0), float(phidot0)
        N = self.accelerations.size - 1
        self.breaks = (np.linspace(self.t0, self.tf, N + 1) if breaks is None
                       else np.asarray(breaks, dtype=float))
        if self.breaks.shape != (N + 1,) or not (
                self.breaks[0] == self.t0 and self.breaks[-1] == self.tf
                and np.all(np.diff(self.breaks) > 0)):
            raise ValueError(f"breaks must be {N + 1} increasing times from "
                             f"t0 to tf, got {breaks!r}")
        self.knots = (self.breaks - self.t0) / self.duration
        self.uniform = breaks is None

    def _shape(self, s):
        s = np.clip(np.real(np.asarray(s, dtype=float)), 0.0, 1.0)
        return freeform_shape(self.accelerations, self.duration, s,
                              self.phi0, self.phidot0, self.knots)

    def to_piecewise_polynomial(self, num_segments=None):
        """The exact piecewise cubic as a Drake PiecewisePolynomial."""
        a, h = self.accelerations, np.diff(self.breaks)
        phi, phidot = knot_states(a, h, self.phi0, self.phidot0)
        coefficients = np.stack([phi[:-1], phidot[:-1], a[:-1] / 2,
                                 np.diff(a) / h / 6], axis=-1)[None]
        return piecewise_polynomial_from_coefficients(self.breaks,
                                                      coefficients)


def spline_sech_shape(s, a1, a2, T, phi0, phidot0, phif, phidotf,
                      k=DEFAULT_K):
    """Eq. 12, the one place it is written: (phi, dphi/ds, d2phi/ds2) on
    s in [0, 1] for a move of duration T, Eq. 9's sech pair plus the cubic
    (in Hermite form) that takes the sum from (phi0, phidot0) to (phif,
    phidotf) exactly.  Vectorizes over s, broadcasts parameters of shape
    (m, 1) against s of shape (N,), and works with complex parameters."""
    s = np.asarray(s)
    g, dg, ddg = sech_basis(s, k)
    (g10, g11), (g20, g21) = sech_basis(np.array([0.0, 1.0]), k)[0]
    (d10, d11), (d20, d21) = sech_basis(np.array([0.0, 1.0]), k)[1]
    S = a1 * g[0] + a2 * g[1]
    dS = a1 * dg[0] + a2 * dg[1]
    ddS = a1 * ddg[0] + a2 * ddg[1]
    p0 = phi0 - (a1 * g10 + a2 * g20)
    m0 = phidot0 * T - (a1 * d10 + a2 * d20)
    p1 = phif - (a1 * g11 + a2 * g21)
    m1 = phidotf * T - (a1 * d11 + a2 * d21)
    h, dh, ddh = hermite_cubic_basis(s)
    return (S + h[0] * p0 + h[1] * m0 + h[2] * p1 + h[3] * m1,
            dS + dh[0] * p0 + dh[1] * m0 + dh[2] * p1 + dh[3] * m1,
            ddS + ddh[0] * p0 + ddh[1] * m0 + ddh[2] * p1 + ddh[3] * m1)


#: The coefficients Eq. 12 is linear in: c = [a1, a2, phi0, T phidot0,
#: phif, T phidotf].
SPLINE_COEFFICIENTS = 6


def spline_sech_basis(s, k=DEFAULT_K):
    """Eq. 12 as matrices: [B0, B1, B2], each (6, len(s)), with
    d^d phi / ds^d = c @ B_d for the coefficients c = [a1, a2, phi0,
    T phidot0, phif, T phidotf].  Row i is spline_sech_shape at the i-th
    unit coefficient vector (so the planners' matrix form is Eq. 12 itself,
    to the last bit)."""
    rows = [spline_sech_shape(s, u[0], u[1], 1.0, u[2], u[3], u[4], u[5], k)
            for u in np.eye(SPLINE_COEFFICIENTS)]
    return [np.vstack([row[d] for row in rows]) for d in range(3)]


def quintic_hermite(breaks, values, first, second):
    """A PiecewisePolynomial whose segments are the quintic Hermite
    interpolants of the given values and first and second time derivatives
    at the breaks.  values, first, second: (rows, len(breaks)) arrays."""
    return piecewise_polynomial_from_coefficients(
        breaks, quintic_hermite_coefficients(breaks, values, first, second))


def quintic_hermite_coefficients(breaks, values, first, second):
    """The (rows, segments, 6) local-time coefficients of quintic_hermite."""
    breaks = np.asarray(breaks, dtype=float)
    y0, y1 = values[:, :-1], values[:, 1:]
    d0, d1 = first[:, :-1], first[:, 1:]
    s0, s1 = second[:, :-1], second[:, 1:]
    h = np.diff(breaks)
    c3 = (20 * (y1 - y0) - (8 * d1 + 12 * d0) * h
          - (3 * s0 - s1) * h**2) / (2 * h**3)
    c4 = (30 * (y0 - y1) + (14 * d1 + 16 * d0) * h
          + (3 * s0 - 2 * s1) * h**2) / (2 * h**4)
    c5 = (12 * (y1 - y0) - 6 * (d1 + d0) * h
          - (s0 - s1) * h**2) / (2 * h**5)
    return np.stack([y0, d0, s0 / 2, c3, c4, c5], axis=-1)


def piecewise_polynomial_from_coefficients(breaks, coefficients):
    """coefficients: (rows, segments, degree + 1), ascending powers of the
    local time t - breaks[i].  Returns a (rows x 1) PiecewisePolynomial."""
    rows, segments, _ = coefficients.shape
    polynomials = np.empty((segments, rows, 1), dtype=object)
    for j in range(rows):
        polynomials[:, j, 0] = [Polynomial(c) for c in coefficients[j]]
    return PiecewisePolynomial(list(polynomials), list(breaks))
