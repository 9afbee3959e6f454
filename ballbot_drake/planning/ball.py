"""The ball trajectory a body trajectory forces (paper Eq. 8, Eq. 11) and
the Eq. 14 torque along a plan.

The paper plans the body angle phi (unactuated) and obtains the ball angle
theta from the dynamic constraint Eq. 8, thetaddot = f(phi, phidot,
phiddot).  Theta does not appear on the right side, so for a body
trajectory the ball trajectory is a double quadrature (Eq. 11):

    thetadot(t) = thetadot0 + int_t0^t f dt',
    theta(tf)   = theta0 + thetadot0 T + T^2 int_0^1 (1 - s) f(s) ds,

with s = (t - t0) / T.  Every planner evaluates these integrals with
composite Gauss-Legendre quadrature on fixed nodes in s (spectrally
accurate: see QuadratureGrid), so the terminal state is a smooth
closed-form function of the trajectory parameters; its exact derivatives
come from the complex step (the dynamics functions are complex-safe).
"""

import functools

import numpy as np

from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import dynamics
from ballbot_drake.planning.body import (
    DEFAULT_K, default_segment_count, lean_on_segments,
    piecewise_polynomial_from_coefficients, quintic_hermite_coefficients)
from ballbot_drake.planning.checks import check_finite_value
from ballbot_drake.planning.complex_step import (
    feedforward_torque, sin_cos)


class QuadratureGrid:
    """Composite Gauss-Legendre quadrature on [0, 1].

    ``num_panels`` equal panels, ``nodes_per_panel`` Gauss-Legendre nodes
    each.  integral(f) is exact for piecewise polynomials of degree
    2 n - 1; cumulative(f) integrates the degree n - 1 interpolant of f on
    each panel exactly, giving int_0^{s_i} f at every node.
    """

    def __init__(self, num_panels, nodes_per_panel=8):
        if num_panels < 1 or nodes_per_panel < 2:
            raise ValueError(
                f"need num_panels >= 1 and nodes_per_panel >= 2, got "
                f"{num_panels}, {nodes_per_panel}")
        x, w = np.polynomial.legendre.leggauss(nodes_per_panel)
        h = 1.0 / num_panels
        starts = np.arange(num_panels) * h
        self.num_panels = num_panels
        self.nodes_per_panel = nodes_per_panel
        self.panel_width = h
        #: A panel's nodes as fractions of it.
        self.nodes = (x + 1) / 2
        self.s = (starts[:, None] + self.nodes[None, :] * h).ravel()
        self.w = np.tile(w / 2 * h, num_panels)
        # Lagrange basis l_g on the nodes (columns of Legendre
        # coefficients), its single and double integrals from -1 as
        # Legendre series, side by side.
        legendre = np.polynomial.legendre
        lagrange = np.linalg.inv(legendre.legvander(x, nodes_per_panel - 1))
        self._integrals = np.hstack([np.pad(legendre.legint(
            lagrange, m, lbnd=-1) / 2**m, ((0, 2 - m), (0, 0)))
            for m in (1, 2)])
        self._local = self.antiderivatives(self.nodes)[0] * h

    def antiderivatives(self, fractions):
        """(C1, C2) of one panel mapped to [0, 1] at its fractions u_k:
        C1[k, g] = int_0^{u_k} l_g and C2[k, g] = int_0^{u_k} (u_k - v)
        l_g(v) dv for the Lagrange basis l_g on its nodes, so that for f at
        the nodes f @ C1.T and f @ C2.T are its single and double integrals
        from the panel's start."""
        x = 2 * np.asarray(fractions, dtype=float) - 1
        both = np.polynomial.legendre.legvander(
            x, self._integrals.shape[0] - 1) @ self._integrals
        return both[:, :self.nodes_per_panel], both[:, self.nodes_per_panel:]

    def integral(self, f):
        """int_0^1 f ds for f sampled at the nodes (last axis)."""
        return f @ self.w

    def panel_integrals(self, f):
        """int over each panel, shape (..., num_panels)."""
        shape = f.shape[:-1] + (self.num_panels, self.nodes_per_panel)
        return (f.reshape(shape) * self.w[:self.nodes_per_panel]).sum(-1)

    def cumulative(self, f):
        """int_0^{s_i} f ds at every node s_i (last axis)."""
        shape = f.shape[:-1] + (self.num_panels, self.nodes_per_panel)
        fp = f.reshape(shape)
        local = fp @ self._local.T
        totals = (fp * self.w[:self.nodes_per_panel]).sum(-1)
        offsets = np.cumsum(totals, axis=-1) - totals
        return (local + offsets[..., None]).reshape(f.shape)


@functools.lru_cache(maxsize=32)
def quadrature_grid(num_panels, nodes_per_panel=8):
    """A shared QuadratureGrid of (num_panels, nodes_per_panel), built
    once per process (the planners only read it)."""
    return QuadratureGrid(num_panels, nodes_per_panel)


@functools.lru_cache(maxsize=8)
def planner_grid(k):
    """The sech planners' grid: 4 panels per sech width (1 / (4k) in s),
    8 nodes each: theta(tf) to ~3e-11 rad for the 1 m move
    (tests/test_planning.py); every plan is then replayed on the finer grid
    of solve_ball_trajectory and checked."""
    return quadrature_grid(int(np.ceil(4 * k)), 8)


def as_column(x):
    """(m,) -> (m, 1); scalars unchanged."""
    x = np.asarray(x)
    return x[:, None] if x.ndim == 1 else x


def as_row(x):
    """(m, 1) -> (m,); scalars unchanged."""
    x = np.asarray(x)
    return x[:, 0] if x.ndim == 2 else x


def ball_acceleration_on_shape(p, phi, dphi, ddphi, T):
    """Eq. 8 on normalised time: from phi and its s-derivatives for a move
    of duration T, returns (phidot, phiddot, (sin phi, cos phi), f) with
    f = thetaddot (rad/s^2).  Scalars, arrays or (m, N) complex-step
    batches (T then an (m, 1) column)."""
    phidot, phiddot = dphi / T, ddphi / T**2
    trig = sin_cos(phi)
    return phidot, phiddot, trig, dynamics.ball_acceleration(
        p, phi, phidot, phiddot, trig)


def terminal_ball_state(grid, f, T, theta0, thetadot0):
    """Eq. 11: (theta(tf), thetadot(tf)) from the Eq. 8 acceleration f at
    ``grid``'s nodes (last axis) by the double quadrature

        thetadot(tf) = thetadot0 + T int_0^1 f ds,
        theta(tf)    = theta0 + thetadot0 T + T^2 int_0^1 (1 - s) f ds.

    T: a scalar or an (m, 1) column (then the results are (m,))."""
    Tr = as_row(T)
    thetadot_f = thetadot0 + Tr * grid.integral(f)
    theta_f = (theta0 + thetadot0 * Tr
               + Tr**2 * grid.integral((1.0 - grid.s) * f))
    return theta_f, thetadot_f


def torque_on_grid(p, grid, phi, phidot, phiddot, trig, f, T, thetadot0,
                   friction,
                   velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """Eq. 14 at ``grid``'s nodes along a body motion whose Eq. 8
    acceleration there is f, with thetadot = thetadot0 + T int_0^s f
    (N m)."""
    thetadot = as_column(thetadot0) + T * grid.cumulative(f)
    return feedforward_torque(p, phi, phidot, phiddot, thetadot, f,
                              friction, velocity_scale, trig)


def ball_at_knots(p, a, h, theta0, thetadot0=0.0):
    """Eq. 8 integrated along the lean whose phi'' is linear between the
    knot values a (..., K + 1) on segments of widths h (..., K), from
    upright rest (body.lean_on_segments), by Gauss-Legendre quadrature on
    each segment: theta and thetadot at the knots (..., K + 1) and Eq. 8's
    thetaddot at each segment's nodes (..., K, 8)."""
    rule = quadrature_grid(1, 8)
    phi, dphi, ddphi = lean_on_segments(a, h, rule.nodes)
    f = dynamics.ball_acceleration(p, phi, dphi, ddphi, sin_cos(phi))
    zero = np.zeros(a.shape[:-1] + (1,), dtype=f.dtype)
    thetadot = thetadot0 + np.concatenate(
        [zero, np.cumsum(h * (f @ rule.w), -1)], -1)
    dtheta = thetadot[..., :-1] * h + h**2 * (f @ (rule.w
                                                   * (1 - rule.nodes)))
    theta = theta0 + np.concatenate([zero, np.cumsum(dtheta, -1)], -1)
    return theta, thetadot, f


def ball_at(knots, h, segment, fractions):
    """theta and thetadot (..., P) at the ``fractions`` (P,) of the
    segments ``segment`` (P,) from ball_at_knots' (theta, thetadot, f)."""
    theta, thetadot, f = knots
    C1, C2 = quadrature_grid(1, 8).antiderivatives(fractions)
    H, fs = h[..., segment], f[..., segment, :]
    return (theta[..., segment] + thetadot[..., segment] * fractions * H
            + H**2 * np.einsum("...pg,pg->...p", fs, C2),
            thetadot[..., segment] + H * np.einsum("...pg,pg->...p", fs, C1))


def ball_on_segments(p, a, h, theta0, fractions, thetadot0=0.0):
    """ball_at_knots' theta and thetadot at the knots (..., K + 1) and
    theirs at the ``fractions`` (S,) of every segment (..., K, S)."""
    knots = ball_at_knots(p, a, h, theta0, thetadot0)
    K, S = h.shape[-1], len(fractions)
    theta_s, thetadot_s = ball_at(knots, h, np.repeat(np.arange(K), S),
                                  np.tile(fractions, K))
    return (knots[0], knots[1], theta_s.reshape(h.shape + (S,)),
            thetadot_s.reshape(h.shape + (S,)))


def quintic_ball_trajectory(times, theta, thetadot, thetaddot):
    """[theta; thetadot] as a 2x1 PiecewisePolynomial: theta the quintic
    Hermite interpolant of theta, thetadot, thetaddot at ``times``
    (body.quintic_hermite_coefficients), thetadot its derivative.  Returns
    (it, theta's coefficients, thetadot's), per segment in ascending
    powers."""
    c = quintic_hermite_coefficients(times, theta[None], thetadot[None],
                                     thetaddot[None])[0]
    dc = np.zeros_like(c)
    dc[:, :-1] = c[:, 1:] * np.arange(1, c.shape[1])
    return (piecewise_polynomial_from_coefficients(times, np.stack([c, dc])),
            c, dc)


def _ball_at_breaks(p, body_trajectory, theta0, thetadot0, grid,
                    nodes_per_segment):
    """theta, thetadot (Eq. 11 restarted on each of ``grid``'s panels, so
    at every panel end) and thetaddot (Eq. 8) at the panel ends."""
    T = body_trajectory.duration
    f = ball_acceleration_on_shape(p, *body_trajectory.shape(grid.s), T)[3]
    s_breaks = np.linspace(0.0, 1.0, grid.num_panels + 1)
    # Per segment: dv = T int f ds, dtheta = v_start T h + T^2 int (s_end-s) f.
    seg_f = grid.panel_integrals(f)
    seg_end = s_breaks[1:]
    seg_sf = grid.panel_integrals((np.repeat(seg_end, nodes_per_segment)
                                   - grid.s) * f)
    thetadot = np.concatenate([[thetadot0], thetadot0 + T * np.cumsum(seg_f)])
    dtheta = thetadot[:-1] * T * grid.panel_width + T**2 * seg_sf
    theta = np.concatenate([[theta0], theta0 + np.cumsum(dtheta)])
    thetaddot = ball_acceleration_on_shape(
        p, *body_trajectory.shape(s_breaks), T)[3]
    return s_breaks, theta, thetadot, thetaddot


def ball_quintic(parameters, body_trajectory, theta0, thetadot0,
                 num_segments=None, nodes_per_segment=8):
    """solve_ball_trajectory with its pieces: (the trajectory, the breaks,
    theta's quintic coefficients, thetadot's), per segment in ascending
    powers."""
    check_finite_value("theta0", theta0)
    check_finite_value("thetadot0", thetadot0)
    k = getattr(body_trajectory, "k", DEFAULT_K)
    if num_segments is None:
        num_segments = default_segment_count(k)
        if getattr(body_trajectory, "uniform", False):
            # Align the quadrature with the trajectory's own breaks.
            pieces = body_trajectory.accelerations.size - 1
            num_segments = pieces * int(np.ceil(num_segments / pieces))
    grid = quadrature_grid(num_segments, nodes_per_segment)
    s_breaks, theta, thetadot, thetaddot = _ball_at_breaks(
        parameters, body_trajectory, theta0, thetadot0, grid,
        nodes_per_segment)
    breaks = body_trajectory.t0 + body_trajectory.duration * s_breaks
    trajectory, c, dc = quintic_ball_trajectory(breaks, theta, thetadot,
                                                thetaddot)
    return trajectory, breaks, c, dc


def solve_ball_trajectory(parameters, body_trajectory, theta0=0.0,
                          thetadot0=0.0, *, num_segments=None,
                          nodes_per_segment=8):
    """The planned ball trajectory [theta_p(t), thetadot_p(t)] for a body
    trajectory, by integrating Eq. 8 (rad, rad/s).

    Returns a 2x1 Drake PiecewisePolynomial on [t0, tf] (held constant
    outside).  theta and thetadot at the breaks come from Gauss-Legendre
    quadrature of Eq. 8 on each segment (error ~1e-13 rad); between breaks
    theta is the quintic Hermite interpolant through the exact theta,
    thetadot and thetaddot = f at the breaks (error below 1e-11 rad with
    the default segment count), and thetadot is its derivative.
    """
    return ball_quintic(parameters, body_trajectory, theta0, thetadot0,
                        num_segments, nodes_per_segment)[0]


def piecewise_values(breaks, coefficients, times):
    """A piecewise polynomial (coefficients (segments, degree + 1),
    ascending powers of t - breaks[i]) at times inside [breaks[0],
    breaks[-1]], by Horner's rule."""
    i = np.clip(np.searchsorted(breaks, times, side="right") - 1, 0,
                len(breaks) - 2)
    local = times - breaks[i]
    out = coefficients[i, -1].copy()
    for q in range(coefficients.shape[1] - 2, -1, -1):
        out = out * local + coefficients[i, q]
    return out


def torque_along(parameters, body_trajectory, times, body_values, thetadot,
                 friction="coulomb",
                 velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """Eq. 14 along a plan from the body's (phi, phidot, phiddot) and the
    ball's thetadot at ``times`` (N m); thetaddot is Eq. 8 inside the move
    and 0 outside it."""
    phi, phidot, phiddot = body_values
    thetaddot = dynamics.ball_acceleration(parameters, phi, phidot, phiddot)
    inside = (times >= body_trajectory.t0) & (times <= body_trajectory.tf)
    thetaddot = np.where(inside, thetaddot, 0.0)
    return dynamics.feedforward_torque(
        parameters, phi, phidot, phiddot, thetadot, thetaddot, friction,
        velocity_scale)


def planned_torque(parameters, body_trajectory, ball_trajectory, times,
                   friction="coulomb",
                   velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """Eq. 14 along a plan at the given times (N m)."""
    times = np.asarray(times, dtype=float)
    return torque_along(parameters, body_trajectory, times,
                        body_trajectory.evaluate(times),
                        ball_trajectory.vector_values(times)[1], friction,
                        velocity_scale)


def torque_trajectory(parameters, body_trajectory, ball_trajectory,
                      friction="coulomb",
                      velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE,
                      num_segments=None):
    """Eq. 14 along the plan as a 1x1 PiecewisePolynomial (a C2 cubic
    spline through dense samples), for a feedforward TrajectorySource."""
    if num_segments is None:
        num_segments = 4 * default_segment_count(
            getattr(body_trajectory, "k", DEFAULT_K))
    times = np.linspace(body_trajectory.t0, body_trajectory.tf,
                        num_segments + 1)
    tau = planned_torque(parameters, body_trajectory, ball_trajectory, times,
                         friction, velocity_scale)
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times, tau[None, :], np.zeros(1), np.zeros(1))
