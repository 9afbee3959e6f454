"""Trajectory planning of the paper (Sec. IV-V) with Drake's
MathematicalProgram.

The paper plans the body angle phi (unactuated) and obtains the ball angle
theta from the dynamic constraint Eq. 8, thetaddot = f(phi, phidot,
phiddot).  Theta does not appear on the right side, so for a body
trajectory the ball trajectory is a double quadrature:

    thetadot(t) = thetadot0 + int_t0^t f dt',
    theta(tf)   = theta0 + thetadot0 T + T^2 int_0^1 (1 - s) f(s) ds,

with s = (t - t0) / T.  Every planner here evaluates these integrals with
composite Gauss-Legendre quadrature on fixed nodes in s (spectrally
accurate: see QuadratureGrid), so the terminal state is a smooth closed-form
function of the trajectory parameters; its exact derivatives come from the
complex step (the dynamics functions are complex-safe).  No ODE solver is
involved except in the paper's own Nelder-Mead reference method.
"""

import copy
import dataclasses
import functools
import time

import numpy as np

from pydrake.autodiffutils import (
    ExtractGradient, ExtractValue, InitializeAutoDiff)
from pydrake.solvers import (
    IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import dynamics, scalar

from ballbot_drake.model import BallbotParameters, PLANES
from ballbot_drake.planning.body import (
    DEFAULT_K, SechBodyTrajectory, SplineSechBodyTrajectory,
    default_segment_count, hermite_cubic_basis,
    piecewise_polynomial_from_coefficients, quintic_hermite_coefficients,
    sech_basis)

METHODS = ("snopt", "ipopt", "nelder-mead")
OBJECTIVES = ("min_time", "penalty")


class PlanningError(RuntimeError):
    """A plan could not be found (infeasible request or solver failure)."""


# ---------------------------------------------------------------------------
# Quadrature.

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
        self.s = (starts[:, None] + (x[None, :] + 1) / 2 * h).ravel()
        self.w = np.tile(w / 2 * h, num_panels)
        # Within a panel (local x in [-1, 1]): C[i, j] = int_{-1}^{x_i}
        # l_j(x) dx for the Lagrange basis l_j on the nodes, scaled to s.
        V = np.polynomial.legendre.legvander(x, nodes_per_panel - 1)
        lagrange = np.linalg.inv(V)  # columns: Legendre coefficients of l_j
        C = np.empty((nodes_per_panel, nodes_per_panel))
        for j in range(nodes_per_panel):
            antiderivative = np.polynomial.legendre.legint(
                lagrange[:, j], lbnd=-1)
            C[:, j] = np.polynomial.legendre.legval(x, antiderivative)
        self._local = C * h / 2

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
def _quadrature_grid(num_panels, nodes_per_panel=8):
    """A shared QuadratureGrid (building one costs about 1 ms; the
    planners only read them)."""
    return QuadratureGrid(num_panels, nodes_per_panel)


@functools.lru_cache(maxsize=32)
def _shape_basis(grid, k):
    return _ShapeBasis(grid.s, k)


# Optimality tolerance of the coarse first stage of plan_waypoints.
COARSE_OPTIMALITY = 1e-3

# Optimality tolerance of plan_waypoints' final solve.  Measured on the
# arc and four variants: against 1e-6 it changed the cost by at most 6e-8
# relative and took up to 60 % fewer planner-grid evaluations (arc first
# segment: 12 against 23); the terminal equalities are exact either way.
WAYPOINT_OPTIMALITY = 1e-3

# How many local maxima of lean^2 or tau^2 are constrained.
_PEAKS = 8


@functools.lru_cache(maxsize=8)
def _planner_grid(k):
    # 4 panels per sech width (1 / (4k) in s), 8 nodes each: theta(tf) to
    # ~3e-11 rad for the 1 m move (tests/test_planning.py); every plan is
    # then replayed on the finer grid of solve_ball_trajectory and checked.
    return _quadrature_grid(int(np.ceil(4 * k)), 8)


# ---------------------------------------------------------------------------
# Ball trajectory from a body trajectory (Eq. 8 by quadrature).

def _ball_acceleration_on_shape(p, phi, dphi, ddphi, T):
    return dynamics.ball_acceleration(p, phi, dphi / T, ddphi / T**2)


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
    return _ball_quintic(parameters, body_trajectory, theta0, thetadot0,
                         num_segments, nodes_per_segment)[0]


def _ball_quintic(parameters, body_trajectory, theta0, thetadot0,
                  num_segments=None, nodes_per_segment=8):
    """solve_ball_trajectory with its pieces: (the trajectory, the breaks,
    theta's quintic coefficients, thetadot's), per segment in ascending
    powers."""
    p = parameters
    _check_finite_value("theta0", theta0)
    _check_finite_value("thetadot0", thetadot0)
    k = getattr(body_trajectory, "k", DEFAULT_K)
    if num_segments is None:
        num_segments = default_segment_count(k)
        pieces = getattr(body_trajectory, "num_segments", None)
        if pieces:
            # Align the quadrature with the trajectory's own breaks.
            num_segments = pieces * int(np.ceil(num_segments / pieces))
    grid = _quadrature_grid(num_segments, nodes_per_segment)
    T = body_trajectory.duration
    phi, dphi, ddphi = body_trajectory.shape(grid.s)
    f = _ball_acceleration_on_shape(p, phi, dphi, ddphi, T)
    s_breaks = np.linspace(0.0, 1.0, num_segments + 1)
    # Per segment: dv = T int f ds, dtheta = v_start T h + T^2 int (s_end-s) f.
    seg_f = grid.panel_integrals(f)
    seg_end = s_breaks[1:]
    seg_sf = grid.panel_integrals((np.repeat(seg_end, nodes_per_segment)
                                   - grid.s) * f)
    thetadot = np.concatenate([[thetadot0], thetadot0 + T * np.cumsum(seg_f)])
    dtheta = thetadot[:-1] * T * grid.panel_width + T**2 * seg_sf
    theta = np.concatenate([[theta0], theta0 + np.cumsum(dtheta)])
    phi_b, dphi_b, ddphi_b = body_trajectory.shape(s_breaks)
    thetaddot = _ball_acceleration_on_shape(p, phi_b, dphi_b, ddphi_b, T)
    breaks = body_trajectory.t0 + T * s_breaks
    c = quintic_hermite_coefficients(breaks, theta[None], thetadot[None],
                                     thetaddot[None])[0]
    # Row 1 is the derivative of row 0: [theta; thetadot].
    dc = np.zeros_like(c)
    dc[:, :-1] = c[:, 1:] * np.arange(1, c.shape[1])
    trajectory = piecewise_polynomial_from_coefficients(breaks,
                                                        np.stack([c, dc]))
    return trajectory, breaks, c, dc


def _piecewise_values(breaks, coefficients, times):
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


def planned_torque(parameters, body_trajectory, ball_trajectory, times,
                   friction="coulomb",
                   velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """Eq. 14 along a plan at the given times (N m)."""
    times = np.asarray(times, dtype=float)
    return _torque_along(parameters, body_trajectory, times,
                         body_trajectory.evaluate(times),
                         ball_trajectory.vector_values(times)[1], friction,
                         velocity_scale)


def _torque_along(parameters, body_trajectory, times, body_values, thetadot,
                  friction="coulomb",
                  velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """planned_torque from the body's (phi, phidot, phiddot) and the ball's
    thetadot at ``times``."""
    phi, phidot, phiddot = body_values
    thetaddot = dynamics.ball_acceleration(parameters, phi, phidot, phiddot)
    inside = (times >= body_trajectory.t0) & (times <= body_trajectory.tf)
    thetaddot = np.where(inside, thetaddot, 0.0)
    return dynamics.feedforward_torque(
        parameters, phi, phidot, phiddot, thetadot, thetaddot, friction,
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


# ---------------------------------------------------------------------------
# Plans.

@dataclasses.dataclass(frozen=True)
class PlaneTrajectories:
    """What one plane plays in closed loop: phi_p (1x1), [theta_p;
    thetadot_p] (2x1) and the Eq. 14 torque (1x1), as Drake trajectories.
    Every plan's plane_trajectories() returns {plane: PlaneTrajectories}."""
    body: PiecewisePolynomial
    ball: PiecewisePolynomial
    torque: PiecewisePolynomial

    @property
    def end_time(self):
        return self.body.end_time()


@dataclasses.dataclass(frozen=True)
class PlanarPlan:
    """A planned move in one plane.

    body: the body-angle trajectory (SechBodyTrajectory, Eq. 9, or
        SplineSechBodyTrajectory, Eq. 12), rad.
    ball: [theta_p, thetadot_p] as a 2x1 PiecewisePolynomial (rad, rad/s).
    theta_target, thetadot_target: the ball's goal at tf (rad, rad/s).
    terminal_position_error, terminal_velocity_error: theta_p(tf) minus
        goal and thetadot_p(tf) minus goal, from the replayed ball trajectory.
    peak_lean: max |phi_p| (rad), peak_torque: max |tau| of Eq. 14 (N m),
        both on a dense grid.
    """
    body: object
    ball: PiecewisePolynomial
    theta_start: float
    thetadot_start: float
    theta_target: float
    thetadot_target: float
    terminal_position_error: float
    terminal_velocity_error: float
    peak_lean: float
    peak_torque: float
    friction: str
    parameters: BallbotParameters

    @property
    def t0(self):
        return self.body.t0

    @property
    def tf(self):
        return self.body.tf

    def torque(self, times):
        """Eq. 14 along the plan at times (N m)."""
        return planned_torque(self.parameters, self.body, self.ball, times,
                              self.friction)

    def torque_trajectory(self):
        return torque_trajectory(self.parameters, self.body, self.ball,
                                 self.friction)

    def body_trajectory(self):
        """phi_p as a 1x1 PiecewisePolynomial."""
        return self.body.to_piecewise_polynomial()

    def plane_trajectories(self, plane="x"):
        """{plane: PlaneTrajectories}: a planar plan plays in ``plane``."""
        return {plane: PlaneTrajectories(
            self.body_trajectory(), self.ball, self.torque_trajectory())}

    def floor_position(self, times):
        """x = r (theta + phi) along the plan (m)."""
        times = np.asarray(times, dtype=float)
        return self.parameters.r * (self.ball.vector_values(times)[0]
                                    + self.body.value(times))


@dataclasses.dataclass(frozen=True)
class SolveInfo:
    solver: str
    iterations: int       # function evaluations of the solver's callbacks
    solve_time: float     # s, wall clock of the solve
    status: str


class PlaneResult:
    """Properties of a plan that live in its PlanarPlan ``plane``."""

    @property
    def body(self):
        return self.plane.body

    @property
    def ball(self):
        return self.plane.ball

    @property
    def terminal_position_error(self):
        return self.plane.terminal_position_error

    @property
    def terminal_velocity_error(self):
        return self.plane.terminal_velocity_error

    @property
    def peak_lean(self):
        return self.plane.peak_lean

    @property
    def peak_torque(self):
        return self.plane.peak_torque

    def plane_trajectories(self):
        """{"x": PlaneTrajectories}: a planar plan plays in plane x."""
        return self.plane.plane_trajectories()


@dataclasses.dataclass(frozen=True)
class StaticPlan(PlaneResult):
    """A static-to-static move in one plane (Sec. IV): Eq. 9 with
    a1, a2 (rad) and tf (s) from t0."""
    a1: float
    a2: float
    tf: float
    t0: float
    plane: PlanarPlan
    info: SolveInfo

    def to_dict(self):
        """JSON-ready summary in degrees and seconds."""
        return {
            "a1_deg": float(np.degrees(self.a1)),
            "a2_deg": float(np.degrees(self.a2)),
            "tf_s": float(self.tf - self.t0),
            "terminal_position_error_rad": float(
                self.terminal_position_error),
            "terminal_velocity_error_rad_per_s": float(
                self.terminal_velocity_error),
            "peak_lean_deg": float(np.degrees(self.peak_lean)),
            "peak_torque_Nm": float(self.peak_torque),
            "solver": self.info.solver,
            "iterations": self.info.iterations,
            "solve_time_s": self.info.solve_time,
        }


def _check_finite_value(name, value):
    try:
        ok = np.isfinite(float(value))
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a finite number, got {value!r}") from None
    if not ok:
        raise ValueError(f"{name} must be finite, got {value!r}")


def _check_positive(name, value, allow_none=True):
    if value is None and allow_none:
        return
    _check_finite_value(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def _dense_times(body, num=4001):
    return np.linspace(body.t0, body.tf, num)


def make_planar_plan(parameters, body, theta_start, thetadot_start,
                     theta_target, thetadot_target, friction="coulomb"):
    """Replays a body trajectory through solve_ball_trajectory and
    measures it: the terminal errors and peaks of a PlanarPlan."""
    ball, breaks, _, dc = _ball_quintic(parameters, body, theta_start,
                                        thetadot_start)
    end = ball.value(body.tf).ravel()
    times = _dense_times(body)
    body_values = body.evaluate(times)
    tau = _torque_along(parameters, body, times, body_values,
                        _piecewise_values(breaks, dc, times), friction)
    return PlanarPlan(
        body=body, ball=ball, theta_start=float(theta_start),
        thetadot_start=float(thetadot_start),
        theta_target=float(theta_target),
        thetadot_target=float(thetadot_target),
        terminal_position_error=float(end[0] - theta_target),
        terminal_velocity_error=float(end[1] - thetadot_target),
        peak_lean=float(np.max(np.abs(body_values[0]))),
        peak_torque=float(np.max(np.abs(tau))),
        friction=friction, parameters=parameters)


# ---------------------------------------------------------------------------
# Plane model: terminal state, lean and torque at the nodes, for trajectory
# parameters given as (possibly complex) numbers.

class _ShapeBasis:
    """Eq. 9 / Eq. 12 on fixed points s as matrix products: both are
    linear in c = [a1, a2, phi0, T phidot0, phif, T phidotf], so
    phi^(d) = c @ B_d with B_d precomputed (parameters scalars or (m, 1)
    columns, possibly complex)."""

    def __init__(self, s, k):
        self.s = s
        g = sech_basis(s, k)
        h = hermite_cubic_basis(s)
        g_end, dg_end, _ = sech_basis(np.array([0.0, 1.0]), k)
        self.sech_basis = [np.asarray(g[d]) for d in range(3)]
        self.spline_basis = []
        for d in range(3):
            rows = [g[d][j] - h[d][0] * g_end[j, 0] - h[d][1] * dg_end[j, 0]
                    - h[d][2] * g_end[j, 1] - h[d][3] * dg_end[j, 1]
                    for j in range(2)]
            self.spline_basis.append(np.vstack(rows + [h[d][i]
                                                       for i in range(4)]))

    @staticmethod
    def _coefficients(values):
        arrays = [np.asarray(v) for v in values]
        batched = any(a.ndim == 2 for a in arrays)
        m = max((a.shape[0] for a in arrays if a.ndim == 2), default=1)
        dtype = np.result_type(*arrays, float)
        c = np.empty((m, len(arrays)), dtype=dtype)
        for i, a in enumerate(arrays):
            c[:, i] = a.reshape(-1) if a.ndim == 2 else a
        return c, batched

    def _apply(self, c, batched, basis):
        out = tuple(c @ B for B in basis)
        return out if batched else tuple(o[0] for o in out)

    def sech(self, a1, a2):
        c, batched = self._coefficients([a1, a2])
        return self._apply(c, batched, self.sech_basis)

    def spline(self, a1, a2, T, phi0, phidot0, phif, phidotf):
        """Eq. 12 (see trajectories.spline_sech_shape)."""
        c, batched = self._coefficients(
            [a1, a2, phi0, _times(phidot0, T), phif, _times(phidotf, T)])
        return self._apply(c, batched, self.spline_basis)

    def angle(self, spline, a1, a2, T=None, phi0=None, phidot0=None,
              phif=None, phidotf=None):
        """phi alone, lazily: (its first row on every point, a function of
        point indices giving the whole batch (m, len(indices)) there);
        parameters as sech / spline, batched (m, 1)."""
        if spline:
            c, _ = self._coefficients(
                [a1, a2, phi0, _times(phidot0, T), phif,
                 _times(phidotf, T)])
            B = self.spline_basis[0]
        else:
            c, _ = self._coefficients([a1, a2])
            B = self.sech_basis[0]
        return c[0].real @ B, lambda columns: c @ B[:, columns]


def _times(a, b):
    """a * b for scalars or (m, 1) columns (the product stays a column)."""
    return np.asarray(a) * np.asarray(b)


class _PlaneModel:

    def __init__(self, parameters, grid, friction, theta0, thetadot0,
                 k=DEFAULT_K, phi0=0.0, phidot0=0.0, spline=False):
        self.p = parameters
        self.grid = grid
        self.friction = friction
        self.theta0, self.thetadot0 = theta0, thetadot0
        self.phi0, self.phidot0 = phi0, phidot0
        self.k = k
        self.spline = spline
        self.basis = _shape_basis(grid, k)

    def _start_lean(self, start):
        """(phi0, phidot0): the model's own, or ``start``'s as columns."""
        if start is None:
            return self.phi0, self.phidot0
        return _as_column(start[2]), _as_column(start[3])

    def angle(self, a1, a2, T, phif=0.0, phidotf=0.0, basis=None,
              start=None):
        """phi alone on ``basis``'s points, lazily (_ShapeBasis.angle)."""
        basis = self.basis if basis is None else basis
        if self.spline:
            return basis.angle(True, a1, a2, T, *self._start_lean(start),
                               phif, phidotf)
        return basis.angle(False, a1, a2)

    def shape(self, a1, a2, T, phif=0.0, phidotf=0.0, basis=None,
              start=None):
        basis = self.basis if basis is None else basis
        if self.spline:
            return basis.spline(a1, a2, T, *self._start_lean(start), phif,
                                phidotf)
        return basis.sech(a1, a2)

    def evaluate(self, a1, a2, T, phif=0.0, phidotf=0.0, torque=False,
                 start=None):
        """Parameters are scalars or (m, 1) columns (a batch of m
        parameter sets); node arrays come out (m, N), totals (m,).
        ``start`` = (theta0, thetadot0, phi0, phidot0), scalars or (m,)
        rows, overrides the model's own start."""
        grid = self.grid
        theta0, thetadot0 = ((self.theta0, self.thetadot0) if start is None
                             else (start[0], start[1]))
        phi, dphi, ddphi = self.shape(a1, a2, T, phif, phidotf, start=start)
        phidot, phiddot = dphi / T, ddphi / T**2
        trig = scalar.sin_cos(phi)
        f = dynamics.ball_acceleration(self.p, phi, phidot, phiddot, trig)
        Tr = _as_row(T)
        out = {
            "phi": phi,
            "thetadot_f": thetadot0 + Tr * grid.integral(f),
            "theta_f": (theta0 + thetadot0 * Tr
                        + Tr**2 * grid.integral((1.0 - grid.s) * f)),
        }
        if torque:
            thetadot = _as_column(thetadot0) + T * grid.cumulative(f)
            tau = dynamics.feedforward_torque(
                self.p, phi, phidot, phiddot, thetadot, f, self.friction,
                trig=trig)
            out["tau"] = tau
            out["effort"] = Tr * grid.integral(tau**2)
        return out


def _scalar(x):
    return float(np.real(np.asarray(x).ravel()[0]))


def _as_column(x):
    """(m,) -> (m, 1); scalars unchanged."""
    x = np.asarray(x)
    return x[:, None] if x.ndim == 1 else x


def _as_row(x):
    """(m, 1) -> (m,); scalars unchanged."""
    x = np.asarray(x)
    return x[:, 0] if x.ndim == 2 else x


def _peak_rows(values, count):
    """Smooth stand-ins for max over a dense grid: the parabola-refined
    values at the ``count`` largest local maxima of each row of ``values``
    (m, L) (end points count as maxima), chosen from the real part of the
    first row, so that complex-step perturbations of one batch share them.
    Returns (m, count)."""
    return _sparse_peak_rows(values[0].real, lambda columns:
                             values[:, columns], count)


def _sparse_peak_rows(first_row, values_at, count):
    """_peak_rows without the whole batch: ``first_row`` (L,) is the real
    first row, ``values_at(columns)`` returns the batch (m, len(columns))
    on the columns the refinement needs (the chosen maxima and their
    neighbours), so a batch is evaluated on a few columns, not all L."""
    real = first_row
    L = real.size
    interior = np.flatnonzero((real[1:-1] >= real[:-2])
                              & (real[1:-1] > real[2:])) + 1
    candidates = np.concatenate([[0, L - 1], interior])
    order = candidates[np.argsort(-real[candidates], kind="stable")]
    chosen = order[:count]
    if chosen.size < count:
        chosen = np.concatenate([chosen, np.full(count - chosen.size,
                                                 chosen[0])])
    inner = (chosen > 0) & (chosen < L - 1)
    below = np.where(inner, chosen - 1, chosen)
    above = np.where(inner, chosen + 1, chosen)
    columns, where = np.unique(np.concatenate([below, chosen, above]),
                               return_inverse=True)
    values = values_at(columns)
    ym, y0, yp = (values[:, where[q * count:(q + 1) * count]]
                  for q in range(3))
    curvature = ym - 2 * y0 + yp
    refine = inner & (curvature[0].real < -1e-300)
    out = y0.copy()
    if refine.any():
        out[:, refine] = y0[:, refine] - (yp[:, refine] - ym[:, refine])**2 \
            / (8 * curvature[:, refine])
    return out


class _SmoothFunction:
    """y = F(z) with its Jacobian by the complex step, cached on z, wrapped
    for MathematicalProgram (float or AutoDiffXd arguments).

    F is batched: it takes Z of shape (m, n) (m parameter vectors, complex)
    and returns (m, rows); the n complex-step perturbations are one batch.
    """

    _H = 1e-30

    def __init__(self, F):
        self._F = F
        self._key = None
        self.evaluations = 0

    def value_and_jacobian(self, z):
        z = np.asarray(z, dtype=float)
        key = z.tobytes()
        if key != self._key:
            self.evaluations += 1
            # Row 0: the point itself (real arithmetic in complex dtype);
            # rows 1..n: the complex-step perturbations.
            Z = np.vstack([z[None, :], z[None, :]
                           + 1j * self._H * np.eye(z.size)])
            Y = np.asarray(self._F(Z))
            self._key = key
            self._y = Y[0].real.copy()
            Y = Y[1:]
            self._J = (Y.imag / self._H).T.copy()
        return self._y, self._J

    def view(self, rows):
        """A callable for prog.AddConstraint / AddCost on some rows."""
        def function(z):
            if z.dtype == object:
                value = ExtractValue(z).ravel()
                gradient = ExtractGradient(z)
                y, J = self.value_and_jacobian(value)
                return InitializeAutoDiff(y[rows], J[rows] @ gradient).ravel()
            return self.value_and_jacobian(z)[0][rows]
        return function


def _solve(prog, method, guess, tolerance=1e-12, optimality=1e-6):
    if method == "snopt":
        solver = SnoptSolver()
        options = SolverOptions()
        sid = solver.solver_id()
        options.SetOption(sid, "Major feasibility tolerance", tolerance)
        options.SetOption(sid, "Major optimality tolerance", optimality)
        options.SetOption(sid, "Minor feasibility tolerance", tolerance)
        # SNOPT's derivative line search stalls (info 41) once the
        # terminal residual is at round-off; the non-derivative one does not.
        options.SetOption(sid, "Nonderivative linesearch", 0)
        # No gradient check at the start (it costs an evaluation; the
        # complex-step Jacobians are tested against central differences).
        options.SetOption(sid, "Verify level", -1)
    elif method == "ipopt":
        solver = IpoptSolver()
        options = SolverOptions()
        sid = solver.solver_id()
        options.SetOption(sid, "tol", 1e-10)
        options.SetOption(sid, "constr_viol_tol", tolerance)
        options.SetOption(sid, "print_level", 0)
    else:
        raise ValueError(f"unknown method {method!r}; expected one of "
                         f"{METHODS}")
    if not solver.available():
        raise PlanningError(f"solver {method} is not available")
    start = time.perf_counter()
    result = solver.Solve(prog, guess, options)
    details = result.get_solver_details()
    status = (f"info {details.info}" if method == "snopt"
              else details.ConvertStatusToString())
    if method == "snopt" and not result.is_success() and details.info == 41:
        # "Current point cannot be improved": SNOPT's line search stalls
        # near round-off or where the lean-peak rows switch; IPOPT, started
        # where SNOPT stopped, finishes the solve (the plan says so).
        retry, _, retry_status = _solve(prog, "ipopt",
                                        result.GetSolution(), tolerance,
                                        optimality)
        status = f"{status}; then ipopt: {retry_status}"
        result = retry
    elapsed = time.perf_counter() - start
    return result, elapsed, status


# ---------------------------------------------------------------------------
# Static-to-static planner (Sec. IV).

def static_guess(parameters, distance, max_lean=None, tf=None, k=DEFAULT_K):
    """An initial (a1, a2, tf) from the small-angle relation
    theta(tf) ~ kappa a T^2 of Eq. 9 with a2 = -a1 (rad, rad, s)."""
    p = parameters
    grid = _planner_grid(k)
    model = _PlaneModel(p, grid, "none", 0.0, 0.0, k)
    kappa = model.evaluate(1e-6, -1e-6, 1.0)["theta_f"] / 1e-6
    distance = float(distance)
    sign = 1.0 if distance >= 0 else -1.0
    if tf is not None:
        a = abs(distance) / (kappa * tf**2)
        return sign * a, -sign * a, tf
    a = max_lean if max_lean is not None else np.radians(0.5)
    a = min(a, np.radians(5.0))
    T = np.sqrt(max(abs(distance), 1e-6) / (kappa * a))
    return sign * a, -sign * a, T


def plan_static_move(parameters=None, theta_start=0.0, theta_target=None, *,
                     tf=None, objective="min_time", max_lean=None,
                     max_torque=None, tf_bounds=(0.5, 120.0),
                     weights=(1e4, 1e4, 1e-3, 0.0), method="snopt",
                     initial_guess=None, friction="coulomb", k=DEFAULT_K,
                     t0=0.0, tolerance=1e-3):
    """Plans a static-to-static move theta_start -> theta_target (rad, the
    ball angle; x = r theta at rest) with the body trajectory of Eq. 9.

    Decision variables a1, a2 (and tf unless fixed) in a MathematicalProgram.

    Goals:
      - ``tf`` given: solves a1, a2 for theta(tf) = target, thetadot(tf) = 0
        (two equations, two unknowns).
      - ``objective="min_time"`` (default): the shortest tf in ``tf_bounds``
        with the exact terminal equalities theta(tf) = target,
        thetadot(tf) = 0, subject to |phi| <= max_lean and |tau| <=
        max_torque (Eq. 14) along the plan; at least one limit is needed.
      - ``objective="penalty"``: the paper's Eq. 10,
        J = w1 (theta(tf) - target)^2 + w2 thetadot(tf)^2
            + int_0^tf (w3 t + w4 t^2) dt,
        with ``weights = (w1, w2, w3, w4)`` and the optional limits as
        constraints.  Without a lean or torque limit the time terms push tf
        down and the lean up until the sech no longer fits the sin(phi)
        dynamics: the problem is only well posed with a limit (or, as in
        Eq. 13, a torque-effort weight).
      - ``method="nelder-mead"``: the paper's procedure (see
        plan_static_move_nelder_mead).

    Args:
        max_lean: rad, max_torque: N m, tf_bounds: (min, max) s.
        tolerance: the largest terminal errors (rad, rad/s) a solver result
            may have and still be returned (Nelder-Mead's are ~1e-4; the
            MathematicalProgram plans' are below 1e-9).

    Returns a StaticPlan.  Raises ValueError for bad input and PlanningError
    for an infeasible request or a solver failure.
    """
    p = BallbotParameters() if parameters is None else parameters
    if theta_target is None:
        raise ValueError("theta_target is required")
    _check_finite_value("theta_start", theta_start)
    _check_finite_value("theta_target", theta_target)
    _check_positive("tf", tf)
    _check_positive("max_lean", max_lean)
    _check_positive("max_torque", max_torque)
    dynamics.check_friction_model(friction)
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; expected one of "
                         f"{OBJECTIVES}")
    tf_min, tf_max = (float(b) for b in tf_bounds)
    if not (0 < tf_min < tf_max and np.isfinite(tf_max)):
        raise ValueError(f"tf_bounds must satisfy 0 < min < max, got "
                         f"{tf_bounds!r}")
    if len(weights) != 4 or not all(np.isfinite(w) and w >= 0
                                    for w in weights):
        raise ValueError(f"weights must be four finite numbers >= 0, got "
                         f"{weights!r}")
    if max_lean is not None and max_lean >= np.pi / 2:
        raise ValueError(f"max_lean must be < pi/2 rad, got {max_lean!r}")
    if method == "nelder-mead":
        return plan_static_move_nelder_mead(
            p, theta_start, theta_target, weights=weights,
            max_lean=max_lean, max_torque=max_torque,
            initial_guess=initial_guess, friction=friction, k=k, t0=t0,
            tf=tf, tolerance=tolerance)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of "
                         f"{METHODS}")
    if tf is None and objective == "min_time" and max_lean is None \
            and max_torque is None:
        raise ValueError(
            "objective='min_time' needs max_lean or max_torque: without a "
            "limit the shortest move has no bound")
    distance = theta_target - theta_start
    if distance == 0.0:
        raise ValueError("theta_target equals theta_start: nothing to plan")

    grid = _planner_grid(k)
    model = _PlaneModel(p, grid, friction, theta_start, 0.0, k)
    deg = np.pi / 180.0
    fixed_tf = tf is not None
    needs_torque = max_torque is not None

    def F(Z):
        a1, a2 = Z[:, 0:1] * deg, Z[:, 1:2] * deg
        T = tf if fixed_tf else Z[:, 2:3]
        out = model.evaluate(a1, a2, T, torque=needs_torque)
        rows = [(out["theta_f"] - theta_target)[:, None],
                out["thetadot_f"][:, None]]
        if needs_torque:
            rows.append(_peak_rows(out["tau"]**2, _PEAKS))
        return np.concatenate(rows, axis=1)

    function = _SmoothFunction(F)
    prog = MathematicalProgram()
    n = 2 if fixed_tf else 3
    z = prog.NewContinuousVariables(n, "z")
    terminal = function.view(slice(0, 2))
    if objective == "min_time" or fixed_tf:
        prog.AddConstraint(terminal, np.zeros(2), np.zeros(2), z)

    else:
        w1, w2, w3, w4 = weights

        def cost(zz):
            e = terminal(zz)
            T = tf if fixed_tf else zz[2]
            return (w1 * e[0]**2 + w2 * e[1]**2 + w3 * T**2 / 2
                    + w4 * T**3 / 3)
        prog.AddCost(cost, z)
    if not fixed_tf:
        prog.AddBoundingBoxConstraint(tf_min, tf_max, z[2])
        if objective == "min_time":
            prog.AddLinearCost([1.0], 0.0, [z[2]])
    if max_lean is not None:
        # phi = a1 g1 + a2 g2 peaks at s = 1/4 and 3/4 (shifted by ~1e-9
        # by the other bump's tail): dense there, coarse elsewhere.
        near = np.linspace(-0.004, 0.004, 17)
        s_dense = np.union1d(np.linspace(0, 1, 201),
                             np.concatenate([0.25 + near, 0.75 + near]))
        g, _, _ = sech_basis(s_dense, k)
        A = g.T
        bound = np.full(len(s_dense), max_lean / deg)
        prog.AddLinearConstraint(A, -bound, bound, z[:2])
    if needs_torque:
        # |tau| <= max_torque as tau^2 at the largest local maxima of tau^2
        # over the quadrature nodes.
        prog.AddConstraint(function.view(slice(2, 2 + _PEAKS)),
                           np.zeros(_PEAKS),
                           np.full(_PEAKS, float(max_torque)**2), z)

    if initial_guess is None:
        # Multi-start: the guess from the lean bound, then gentler leans
        # (a torque bound can make the large-lean start far from feasible).
        leans = [max_lean] if max_lean is not None else []
        leans += [lean for lean in (np.radians(0.4), np.radians(0.2))
                  if max_lean is None or lean < max_lean]
        guesses = []
        for lean in leans:
            a1, a2, T = static_guess(p, distance, lean, tf, k)
            if not fixed_tf:
                T = float(np.clip(T, tf_min, tf_max))
            guesses.append(np.array([a1 / deg, a2 / deg, T][:n]))
    else:
        a1, a2, T = initial_guess
        guesses = [np.array([a1 / deg, a2 / deg, T][:n])]
    elapsed = 0.0
    for guess in guesses:
        result, spent, status = _solve(prog, method, guess)
        elapsed += spent
        if result.is_success():
            break
    if not result.is_success():
        raise PlanningError(
            f"no static plan from theta = {theta_start:g} to "
            f"{theta_target:g} rad (distance {distance * p.r:g} m) with "
            f"max_lean = {_fmt_deg(max_lean)}, max_torque = {max_torque}, "
            f"tf {'= ' + str(tf) if fixed_tf else f'in [{tf_min}, {tf_max}]'}"
            f" s: {method} reports {result.get_solution_result()} "
            f"({status}); the request is likely infeasible")
    zs = result.GetSolution(z)
    a1, a2 = zs[0] * deg, zs[1] * deg
    T = tf if fixed_tf else zs[2]
    body = SechBodyTrajectory(a1, a2, t0 + T, t0=t0, k=k)
    plane = make_planar_plan(p, body, theta_start, 0.0, theta_target, 0.0,
                             friction)
    _check_terminal(plane, tolerance, method)
    info = SolveInfo(solver=method, iterations=function.evaluations,
                     solve_time=elapsed, status=status)
    return StaticPlan(a1=a1, a2=a2, tf=t0 + T, t0=t0, plane=plane, info=info)


def _fmt_deg(angle):
    return "None" if angle is None else f"{np.degrees(angle):g} deg"


def _check_terminal(plane, tolerance, method):
    errors = (abs(plane.terminal_position_error),
              abs(plane.terminal_velocity_error))
    if not max(errors) <= tolerance:
        raise PlanningError(
            f"{method} returned a plan whose terminal errors "
            f"({errors[0]:.3g} rad, {errors[1]:.3g} rad/s) exceed the "
            f"tolerance {tolerance:g}")


# ---------------------------------------------------------------------------
# The paper's reference: Nelder-Mead on Eq. 10 with an ODE solve.

def plan_static_move_nelder_mead(
        parameters, theta_start, theta_target, *, weights=(1e4, 1e4, 1e-3,
                                                          0.0),
        max_lean=None, max_torque=None, initial_guess=None,
        friction="coulomb", k=DEFAULT_K, t0=0.0, tf=None, rtol=1e-6,
        atol=1e-9, lean_weight=1e8, tolerance=1e-3, max_evaluations=4000):
    """The paper's procedure (Sec. IV, VII-A): scipy's Nelder-Mead on Eq. 10
    over (a1, a2, tf), theta obtained each evaluation by integrating Eq. 8
    with an adaptive Runge-Kutta 4(5) (scipy's RK45, like MATLAB's ode45).

    At ode45's default tolerances (rtol = 1e-3, atol = 1e-6) theta(tf) is
    off by ~0.016 rad for the paper's move and, worse, jumps as the step
    sequence changes with the parameters; Nelder-Mead then stalls (from the
    paper's start it stopped 1.96 rad short).  The defaults here are
    rtol = 1e-6, atol = 1e-9.

    A lean or torque limit, if given, is added as the penalty
    lean_weight * (excess)^2 (Nelder-Mead is unconstrained).  The default
    start is the paper's (0.35 deg, -0.35 deg, 15 s).
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize

    p = parameters
    w1, w2, w3, w4 = weights
    deg = np.pi / 180.0
    if initial_guess is None:
        sign = 1.0 if theta_target >= theta_start else -1.0
        initial_guess = (sign * 0.35 * deg, -sign * 0.35 * deg, 15.0)
    evaluations = [0]

    def terminal(a1, a2, T):
        body = SechBodyTrajectory(a1, a2, t0 + T, t0=t0, k=k)

        def rhs(t, y):
            phi, phidot, phiddot = body.evaluate(t)
            return [y[1], dynamics.ball_acceleration(p, phi, phidot,
                                                     phiddot)]
        sol = solve_ivp(rhs, (t0, t0 + T), [theta_start, 0.0],
                        method="RK45", rtol=rtol, atol=atol)
        return sol.y[0, -1], sol.y[1, -1], body

    def J(x):
        evaluations[0] += 1
        a1, a2 = x[0] * deg, x[1] * deg
        T = tf if tf is not None else x[2]
        if T <= 0.05:
            return 1e12 * (1 + abs(T))
        theta_f, thetadot_f, body = terminal(a1, a2, T)
        cost = (w1 * (theta_f - theta_target)**2 + w2 * thetadot_f**2
                + w3 * T**2 / 2 + w4 * T**3 / 3)
        if max_lean is not None:
            peak = np.max(np.abs(body.value(np.linspace(t0, t0 + T, 201))))
            cost += lean_weight * max(0.0, peak - max_lean)**2
        if max_torque is not None:
            ball = solve_ball_trajectory(p, body, theta_start, 0.0,
                                         num_segments=40)
            tau = planned_torque(p, body, ball,
                                 np.linspace(t0, t0 + T, 201), friction)
            cost += lean_weight * max(0.0, np.max(np.abs(tau))
                                      - max_torque)**2
        return cost

    x0 = [initial_guess[0] / deg, initial_guess[1] / deg]
    if tf is None:
        x0.append(initial_guess[2])
    start = time.perf_counter()
    result = minimize(J, x0, method="Nelder-Mead",
                      options=dict(xatol=1e-6, fatol=1e-10,
                                   maxfev=max_evaluations))
    elapsed = time.perf_counter() - start
    a1, a2 = result.x[0] * deg, result.x[1] * deg
    T = tf if tf is not None else result.x[2]
    body = SechBodyTrajectory(a1, a2, t0 + T, t0=t0, k=k)
    plane = make_planar_plan(p, body, theta_start, 0.0, theta_target, 0.0,
                             friction)
    _check_terminal(plane, tolerance, "nelder-mead")
    info = SolveInfo(solver="nelder-mead", iterations=evaluations[0],
                     solve_time=elapsed, status=str(result.message))
    return StaticPlan(a1=a1, a2=a2, tf=t0 + T, t0=t0, plane=plane, info=info)


# ---------------------------------------------------------------------------
# 3D and generalized planning (Sec. V).

@dataclasses.dataclass(frozen=True)
class PlaneState:
    """The state of one plane: ball angle theta (relative to the body) and
    body lean phi, with rates (rad, rad/s)."""
    theta: float = 0.0
    thetadot: float = 0.0
    phi: float = 0.0
    phidot: float = 0.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            _check_finite_value(field.name, getattr(self, field.name))

    def floor(self, r):
        """(position, velocity) of the ball centre on the floor (m, m/s)."""
        return r * (self.theta + self.phi), r * (self.thetadot + self.phidot)

    @classmethod
    def at_rest(cls, position, r):
        """Static at a floor position (m)."""
        return cls(theta=position / r)


@dataclasses.dataclass(frozen=True)
class Plan3D:
    """A move of the 3D robot: one PlanarPlan per plane, a shared tf."""
    x: PlanarPlan
    y: PlanarPlan
    t0: float
    tf: float
    info: SolveInfo
    decision: dict

    @property
    def planes(self):
        return {"x": self.x, "y": self.y}

    def plane_trajectories(self):
        """{plane: PlaneTrajectories} of both planes."""
        return {plane: plan.plane_trajectories(plane)[plane]
                for plane, plan in self.planes.items()}

    def floor_path(self, times):
        """Planned (x, y) of the ball centre at times, shape (2, n) (m)."""
        return np.vstack([self.x.floor_position(times),
                          self.y.floor_position(times)])

    def end_state(self, plane):
        """The planned PlaneState at tf."""
        plan = self.planes[plane]
        ball = plan.ball.value(self.tf).ravel()
        phi, phidot, _ = plan.body.evaluate(np.array(self.tf))
        return PlaneState(theta=float(ball[0]), thetadot=float(ball[1]),
                          phi=float(phi), phidot=float(phidot))

    @property
    def peak_lean(self):
        """max sqrt(phi_x^2 + phi_y^2) along the plan (rad)."""
        t = _dense_times(self.x.body)
        return float(np.max(np.hypot(self.x.body.value(t),
                                     self.y.body.value(t))))

    def to_dict(self):
        out = {key: (float(np.degrees(v)) if "_deg" in key else float(v))
               for key, v in self.decision.items()}
        out.update({
            "tf_s": float(self.tf - self.t0),
            "terminal_position_error_m": [
                float(self.x.parameters.r * self.x.terminal_position_error),
                float(self.y.parameters.r * self.y.terminal_position_error)],
            "terminal_velocity_error_m_per_s": [
                float(self.x.parameters.r * self.x.terminal_velocity_error),
                float(self.y.parameters.r * self.y.terminal_velocity_error)],
            "peak_lean_deg": float(np.degrees(self.peak_lean)),
            "peak_torque_Nm": [self.x.peak_torque, self.y.peak_torque],
            "solver": self.info.solver,
            "iterations": self.info.iterations,
            "solve_time_s": self.info.solve_time,
        })
        return out


def _plane_plan_from_floor(parameters, body, start, target_position,
                           target_velocity, friction, phi_f=0.0,
                           phidot_f=0.0):
    """A PlanarPlan whose goals are floor targets, expressed as the ball
    angle at tf: theta_target = x / r - phi_f with the planned end lean
    phi_f (Eq. 12 ends there exactly; Eq. 9 ends within 2.5e-4 a2 of 0)."""
    r = parameters.r
    return make_planar_plan(
        parameters, body, start.theta, start.thetadot,
        target_position / r - phi_f, target_velocity / r - phidot_f,
        friction)


def plan_static_move_3d(parameters=None, start=(0.0, 0.0), target=(1.0, 1.0),
                        *, approach="rotate", max_lean=np.radians(0.41),
                        max_torque=None, method="snopt", friction="coulomb",
                        k=DEFAULT_K, t0=0.0, tf_bounds=(0.5, 120.0)):
    """A static-to-static move of the 3D robot between floor points (m).

    approach="rotate": the paper's future-work remark: plan Eq. 9 in the
        vertical plane through start and target (min time under max_lean),
        then rotate the body-angle trajectory into the x and y planes,
        phi_x = cos(psi) phi, phi_y = sin(psi) phi.  The planes' dynamics
        are nonlinear in phi (sin phi), so the rotated plan misses each
        plane's target by O(phi^2) relatively (reported in the plan).
    approach="joint": Sec. V's special case: the five parameters
        (a_x1, a_x2, a_y1, a_y2, tf) solved together with exact terminal
        conditions in both planes, min time under the total lean
        sqrt(phi_x^2 + phi_y^2) <= max_lean.
    """
    p = BallbotParameters() if parameters is None else parameters
    for name, value in (("start", start), ("target", target)):
        if len(value) != 2:
            raise ValueError(f"{name} must be (x, y) in m, got {value!r}")
        for v in value:
            _check_finite_value(name, v)
    dx, dy = target[0] - start[0], target[1] - start[1]
    distance = float(np.hypot(dx, dy))
    if distance == 0.0:
        raise ValueError("target equals start: nothing to plan")
    starts = {"x": PlaneState.at_rest(start[0], p.r),
              "y": PlaneState.at_rest(start[1], p.r)}
    if approach == "joint":
        return plan_general_move(
            p, start=starts, target_position=target,
            target_velocity=(0.0, 0.0), objective="min_time",
            max_lean=max_lean, max_torque=max_torque, method=method,
            friction=friction, k=k, t0=t0, tf_bounds=tf_bounds,
            body="sech")
    if approach != "rotate":
        raise ValueError(f"unknown approach {approach!r}; expected 'rotate' "
                         f"or 'joint'")
    planar = plan_static_move(
        p, 0.0, distance / p.r, max_lean=max_lean, max_torque=max_torque,
        method=method, friction=friction, k=k, t0=t0, tf_bounds=tf_bounds)
    c, s = dx / distance, dy / distance
    planes = {}
    for plane, factor, goal in (("x", c, target[0]), ("y", s, target[1])):
        body = SechBodyTrajectory(factor * planar.a1, factor * planar.a2,
                                  planar.tf, t0=t0, k=k)
        planes[plane] = _plane_plan_from_floor(p, body, starts[plane], goal,
                                               0.0, friction)
    decision = {"a1_deg": planar.a1, "a2_deg": planar.a2,
                "direction_deg": np.arctan2(dy, dx)}
    return Plan3D(x=planes["x"], y=planes["y"], t0=t0, tf=planar.tf,
                  info=planar.info, decision=decision)


DEFAULT_EQ13_WEIGHTS = {"W1": 1e4, "W2": 1e4, "w3": 1.0, "W4": 1.0}

#: The default bound on the lean of the generalized and waypoint planners
#: (rad).  Without one, Eq. 13 with the floor position x = r (theta + phi)
#: is happy to "throw" the body: for the arc's first segment it chose a
#: 56 deg end lean reached in 1.2 s.
DEFAULT_GENERAL_MAX_LEAN = np.radians(1.0)


@dataclasses.dataclass(frozen=True)
class Waypoint:
    """A floor configuration: position (x, y) (m) and velocity (m/s)."""
    position: tuple
    velocity: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name in ("position", "velocity"):
            value = getattr(self, name)
            if len(value) != 2:
                raise ValueError(f"Waypoint {name} must be (x, y), got "
                                 f"{value!r}")
            for v in value:
                _check_finite_value(f"Waypoint {name}", v)
        object.__setattr__(self, "position",
                           tuple(float(v) for v in self.position))
        object.__setattr__(self, "velocity",
                           tuple(float(v) for v in self.velocity))

    @property
    def static(self):
        return self.velocity == (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class WaypointPlan:
    """Consecutive Plan3D segments; phi and phidot continuous at joins."""
    segments: tuple
    info: SolveInfo

    @property
    def t0(self):
        return self.segments[0].t0

    @property
    def tf(self):
        return self.segments[-1].tf

    def segment_at(self, t):
        for segment in self.segments:
            if t <= segment.tf:
                return segment
        return self.segments[-1]

    def floor_path(self, times):
        times = np.asarray(times, dtype=float)
        out = np.empty((2, times.size))
        for i, t in enumerate(times):
            out[:, i] = self.segment_at(t).floor_path(np.array([t]))[:, 0]
        return out

    def _concatenate(self, pieces):
        pp = copy.copy(pieces[0])
        for piece in pieces[1:]:
            pp.ConcatenateInTime(piece)
        return pp

    def body_trajectory(self, plane):
        """phi_p of one plane over all segments (PiecewisePolynomial)."""
        return self._concatenate([s.planes[plane].body_trajectory()
                                  for s in self.segments])

    def ball_trajectory(self, plane):
        """[theta_p, thetadot_p] of one plane over all segments."""
        return self._concatenate([s.planes[plane].ball
                                  for s in self.segments])

    def torque_trajectory(self, plane):
        return self._concatenate([s.planes[plane].torque_trajectory()
                                  for s in self.segments])

    def plane_trajectories(self):
        """{plane: PlaneTrajectories} of both planes over all segments."""
        return {plane: PlaneTrajectories(
            self.body_trajectory(plane), self.ball_trajectory(plane),
            self.torque_trajectory(plane)) for plane in PLANES}

    @property
    def peak_lean(self):
        return max(segment.peak_lean for segment in self.segments)

    @property
    def final_errors(self):
        """Floor position and velocity errors at the last waypoint (m,
        m/s), per plane."""
        last = self.segments[-1]
        r = last.x.parameters.r
        return ([r * last.x.terminal_position_error,
                 r * last.y.terminal_position_error],
                [r * last.x.terminal_velocity_error,
                 r * last.y.terminal_velocity_error])


def _validate_start(start):
    if start is None:
        return {"x": PlaneState(), "y": PlaneState()}
    if not isinstance(start, dict) or set(start) != {"x", "y"} or not all(
            isinstance(v, PlaneState) for v in start.values()):
        raise ValueError("start must be {'x': PlaneState, 'y': PlaneState}")
    return start


def plan_waypoints(parameters=None, waypoints=(), *, start=None,
                   objective="eq13", terminal="exact", weights=None,
                   max_lean=DEFAULT_GENERAL_MAX_LEAN, max_torque=None,
                   tf=None, tf_bounds=(0.5, 120.0), method="snopt",
                   initial_guess=None, friction="coulomb", k=DEFAULT_K,
                   t0=0.0, tolerance=1e-6, body="spline",
                   optimality=WAYPOINT_OPTIMALITY):
    """The generalized planner of Sec. V over a sequence of floor
    Waypoints, all segments in one MathematicalProgram.

    Each segment's body angle is Eq. 12 in both planes; its decision
    variables are a_x1, a_x2, phi_xf, phidot_xf, a_y1, a_y2, phi_yf,
    phidot_yf and its duration (nine), with phi_f = phidot_f = 0 (five)
    where the waypoint is static.  A segment starts from the previous one's
    planned end state, so phi and phidot are continuous at the joins, and
    all segments are optimized together (planning them one at a time, the
    first segment ends leaning back and falling, which the second cannot
    recover from within a lean bound).

    Args:
        start: {"x": PlaneState, "y": PlaneState} (default: at rest at 0).
        waypoints: Waypoints; a waypoint's position (m) and velocity (m/s)
            fix theta(tf) + phi(tf) and its rate at the end of its segment
            (the ball centre is x = r (theta + phi)).
        objective: "eq13": Eq. 13 summed over segments, J = terminal terms +
            int (w3 t + tau^T W4 tau) dt with tau of Eq. 14 and t measured
            from each segment's start; or "min_time": the total duration.
        terminal: "exact" (equality constraints; W1, W2 unused) or
            "penalty" (Eq. 13's W1, W2 terms).
        weights: dict with W1, W2, w3, W4 (DEFAULT_EQ13_WEIGHTS).
        max_lean: bound on sqrt(phi_x^2 + phi_y^2) (rad), default 1 deg; None
            for no bound.  Enforced at the parabola-refined local maxima of
            the lean on 803 points per segment.
        max_torque: bound on |tau| of Eq. 14 in each plane (N m).
        tf: fixes every segment's duration (s; one segment only).
        body: "spline" (Eq. 12) or "sech" (Eq. 9 alone; one static-to-static
            segment only: the paper's special case).
        optimality: SNOPT's major optimality tolerance (IPOPT: its tol is
            1e-10 regardless) of the final solve; the terminal equalities
            are met to 1e-12 whatever it is.
    Returns a WaypointPlan.
    """
    p = BallbotParameters() if parameters is None else parameters
    start = _validate_start(start)
    waypoints = list(waypoints)
    if not waypoints:
        raise ValueError("plan_waypoints needs at least one waypoint")
    for i, waypoint in enumerate(waypoints):
        if not isinstance(waypoint, Waypoint):
            raise ValueError(f"waypoint {i} must be a Waypoint, got "
                             f"{waypoint!r}")
    _check_positive("tf", tf)
    _check_positive("max_lean", max_lean)
    _check_positive("max_torque", max_torque)
    _check_positive("optimality", optimality, allow_none=False)
    dynamics.check_friction_model(friction)
    if objective not in ("eq13", "min_time"):
        raise ValueError(f"unknown objective {objective!r}; expected 'eq13' "
                         f"or 'min_time'")
    if terminal not in ("exact", "penalty"):
        raise ValueError(f"unknown terminal {terminal!r}; expected 'exact' "
                         f"or 'penalty'")
    if objective == "min_time" and tf is None and max_lean is None \
            and max_torque is None:
        raise ValueError("objective='min_time' needs max_lean or max_torque")
    if tf is not None and len(waypoints) != 1:
        raise ValueError("tf can be fixed for a single segment only")
    w = dict(DEFAULT_EQ13_WEIGHTS)
    if weights is not None:
        unknown = set(weights) - set(w)
        if unknown:
            raise ValueError(f"unknown weights {sorted(unknown)}; expected "
                             f"{sorted(w)}")
        w.update(weights)
    for key, value in w.items():
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"weight {key} must be finite and >= 0, got "
                             f"{value!r}")
    tf_min, tf_max = (float(b) for b in tf_bounds)
    if not (0 < tf_min < tf_max and np.isfinite(tf_max)):
        raise ValueError(f"tf_bounds must satisfy 0 < min < max, got "
                         f"{tf_bounds!r}")
    if method not in ("snopt", "ipopt"):
        raise ValueError(f"unknown method {method!r}; expected 'snopt' or "
                         f"'ipopt'")
    if body not in ("spline", "sech"):
        raise ValueError(f"unknown body {body!r}; expected 'spline' or "
                         f"'sech'")
    if body == "sech" and not (len(waypoints) == 1 and waypoints[0].static
                               and all(start[pl].phi == 0
                                       and start[pl].phidot == 0
                                       for pl in ("x", "y"))):
        raise ValueError("body='sech' (Eq. 9) needs one segment with a "
                         "static start and end")

    deg = np.pi / 180.0
    r = p.r
    spline = body == "spline"
    lean_grid = _lean_grid(k) if max_lean is not None else None
    fixed_tf = tf is not None
    needs_torque = objective == "eq13" or max_torque is not None
    layout = []  # per segment: (offset, per_plane, has_T)
    offset = 0
    for waypoint in waypoints:
        per_plane = 2 if waypoint.static else 4
        layout.append((offset, per_plane))
        offset += 2 * per_plane + (0 if fixed_tf else 1)
    n = offset
    # plane_columns[j][i]: the columns of z that plane j's motion up to the
    # end of segment i depends on (its own variables and the durations).
    plane_columns = ([], [])
    own = ([], [])
    for o, per_plane in layout:
        for j in range(2):
            own[j].extend(range(o + j * per_plane, o + (j + 1) * per_plane))
            if not fixed_tf:
                own[j].append(o + 2 * per_plane)
            plane_columns[j].append(np.array(own[j]))

    def unpack(Z, i):
        o, per_plane = layout[i]
        T = tf if fixed_tf else Z[:, o + 2 * per_plane:o + 2 * per_plane + 1]
        planes = []
        for j in range(2):
            zi = Z[:, o + j * per_plane:o + (j + 1) * per_plane]
            a1, a2 = zi[:, 0:1] * deg, zi[:, 1:2] * deg
            phif, phidotf = ((0.0, 0.0) if per_plane == 2 else
                             (zi[:, 2:3] * deg, zi[:, 3:4] * deg))
            planes.append((a1, a2, phif, phidotf))
        return planes, T

    def build(grid):
        """The program on a quadrature grid: (prog, z, function)."""
        model = _PlaneModel(p, grid, friction, 0.0, 0.0, k, spline=spline)

        def F(Z):
            m = Z.shape[0]
            states = [(start[pl].theta, start[pl].thetadot, start[pl].phi,
                       start[pl].phidot) for pl in ("x", "y")]
            terminal_rows, cost_rows, lean_rows, torque_rows = [], [], [], []
            for i, waypoint in enumerate(waypoints):
                planes, T = unpack(Z, i)
                # Both planes in one batch (plane x on top), each on the
                # rows of Z that differ from row 0 in the variables it
                # depends on (row 0 first): the other rows are exact
                # copies of row 0 for that plane (half of a complex-step
                # batch perturbs the other plane).
                active = []
                for j in range(2):
                    cols = plane_columns[j][i]
                    differs = np.any(Z[1:, cols] != Z[:1, cols], axis=1)
                    active.append(np.concatenate(
                        [[0], np.flatnonzero(differs) + 1]))
                pick = []
                for j in range(2):
                    planes_j, T_j = unpack(Z[active[j]], i)
                    pick.append(planes_j[j] + (T_j,))
                sizes = (active[0].size, active[1].size)
                a1, a2, phif, phidotf, Ts = (_stack_planes(
                    pick[0][q], pick[1][q], sizes) for q in range(5))
                both = tuple(_stack_rows(
                    _pick_rows(states[0][q], active[0]),
                    _pick_rows(states[1][q], active[1]),
                    sizes) for q in range(4))
                out = model.evaluate(a1, a2, Ts, phif, phidotf,
                                     torque=needs_torque, start=both)
                phis, new_states = [], []
                effort = 0.0
                for j in range(2):
                    half = slice(j * sizes[0], sizes[0] + j * sizes[1])

                    def spread(values, half=half, rows=active[j]):
                        """The active rows' values on all m rows."""
                        values = values[half]
                        full = np.empty((m,) + values.shape[1:],
                                        dtype=values.dtype)
                        full[...] = values[0]
                        full[rows] = values
                        return full
                    theta_f = spread(out["theta_f"])
                    thetadot_f = spread(out["thetadot_f"])
                    phif_j, phidotf_j = _as_row(planes[j][2]), _as_row(
                        planes[j][3])
                    terminal_rows += [
                        theta_f + phif_j - waypoint.position[j] / r,
                        thetadot_f + phidotf_j - waypoint.velocity[j] / r]
                    new_states.append((theta_f, thetadot_f, phif_j,
                                       phidotf_j))
                    if lean_grid is not None:
                        a1_j, a2_j, phif_c, phidotf_c = planes[j]
                        phis.append(model.angle(
                            a1_j, a2_j, T, phif_c, phidotf_c,
                            basis=lean_grid.basis, start=states[j]))
                    if needs_torque:
                        effort = effort + spread(out["effort"])
                        if max_torque is not None:
                            torque_rows.append(_peak_rows(
                                spread(out["tau"])**2, _PEAKS))
                states = new_states
                Tr = _as_row(T)
                if objective == "eq13":
                    cost_rows.append(w["w3"] * Tr**2 / 2 + w["W4"] * effort)
                else:
                    cost_rows.append(Tr + 0.0 * effort)
                if lean_grid is not None:
                    # lean^2 in deg^2; the batch only where the peaks are.
                    (x0, x_at), (y0, y_at) = phis
                    lean_rows.append(_sparse_peak_rows(
                        (x0**2 + y0**2) / deg**2,
                        lambda cols, x_at=x_at, y_at=y_at:
                        (x_at(cols)**2 + y_at(cols)**2) / deg**2, _PEAKS))
            cost = np.broadcast_to(sum(cost_rows), (m,))[:, None]
            rows = [np.stack(terminal_rows, axis=1), cost] + lean_rows \
                + torque_rows
            return np.concatenate(rows, axis=1)

        function = _SmoothFunction(F)
        prog = MathematicalProgram()
        z = prog.NewContinuousVariables(n, "z")
        S = len(waypoints)
        n_terminal = 4 * S
        terminal_view = function.view(slice(0, n_terminal))
        cost_view = function.view(slice(n_terminal, n_terminal + 1))
        if not (objective == "min_time" and fixed_tf):
            prog.AddCost(lambda zz: cost_view(zz)[0], z)
        # One constraint for all bounded rows (one callback per
        # evaluation): the terminal equalities (exact) and the lean and
        # torque bounds, in that order.
        rows, lower, upper = [], [], []
        if terminal == "exact":
            rows.append(np.arange(n_terminal))
            lower.append(np.zeros(n_terminal))
            upper.append(np.zeros(n_terminal))
        else:
            def terminal_cost(zz):
                e = terminal_view(zz)
                return (w["W1"] * (e[0::2] @ e[0::2])
                        + w["W2"] * (e[1::2] @ e[1::2]))
            prog.AddCost(terminal_cost, z)
        if not fixed_tf:
            for o, per_plane in layout:
                prog.AddBoundingBoxConstraint(tf_min, tf_max,
                                              z[o + 2 * per_plane])
        row = n_terminal + 1
        for limit, L in (((max_lean / deg)**2 if lean_grid is not None
                          else None, _PEAKS * S),
                         (float(max_torque)**2 if max_torque is not None
                          else None, 2 * _PEAKS * S)):
            if limit is not None:
                rows.append(np.arange(row, row + L))
                lower.append(np.zeros(L))
                upper.append(np.full(L, limit))
                row += L
        if rows:
            prog.AddConstraint(function.view(np.concatenate(rows)),
                               np.concatenate(lower), np.concatenate(upper),
                               z)
        return prog, z, function

    if initial_guess is None:
        guess = _waypoint_guess(p, start, waypoints, max_lean, tf, k)
        if not fixed_tf:
            for o, per_plane in layout:
                i = o + 2 * per_plane
                guess[i] = float(np.clip(guess[i], tf_min, tf_max))
    else:
        guess = np.asarray(initial_guess, dtype=float)
        if guess.shape != (n,):
            raise ValueError(f"initial_guess needs {n} entries, got "
                             f"{guess.size}")
    elapsed = 0.0
    coarse_evaluations = 0
    if initial_guess is None:
        # Stage 1 on a coarse grid (cheap evaluations, ~1e-6 accurate)
        # brings the guess close; stage 2 polishes on the planner grid.
        coarse, z_c, coarse_function = build(
            _quadrature_grid(int(np.ceil(2 * k)), 6))
        rough, elapsed, _ = _solve(coarse, method, guess, 1e-6,
                                   COARSE_OPTIMALITY)
        coarse_evaluations = coarse_function.evaluations
        if rough.is_success():
            guess = rough.GetSolution(z_c)
    prog, z, function = build(_planner_grid(k))
    result, spent, status = _solve(prog, method, guess,
                                   optimality=optimality)
    elapsed += spent
    if not result.is_success():
        raise PlanningError(
            f"no plan through the waypoints "
            f"{[(wp.position, wp.velocity) for wp in waypoints]} with "
            f"max_lean = {_fmt_deg(max_lean)}, max_torque = {max_torque}: "
            f"{method} reports {result.get_solution_result()} ({status})")
    info = SolveInfo(solver=method,
                     iterations=coarse_evaluations + function.evaluations,
                     solve_time=elapsed, status=status)
    zs = result.GetSolution(z)[None, :]
    segments = []
    state = dict(start)
    t = t0
    for i, waypoint in enumerate(waypoints):
        planes, T = unpack(zs, i)
        T = _scalar(T)
        plans, decision = {}, {}
        for j, plane in enumerate(("x", "y")):
            a1, a2, phif, phidotf = (_scalar(v) for v in planes[j])
            st = state[plane]
            if spline:
                trajectory = SplineSechBodyTrajectory(
                    a1, a2, t + T, t0=t, phi0=st.phi, phidot0=st.phidot,
                    phif=phif, phidotf=phidotf, k=k)
            else:
                trajectory = SechBodyTrajectory(a1, a2, t + T, t0=t, k=k)
            plans[plane] = _plane_plan_from_floor(
                p, trajectory, st, waypoint.position[j],
                waypoint.velocity[j], friction, phif, phidotf)
            decision.update({f"a_{plane}1_deg": a1, f"a_{plane}2_deg": a2,
                             f"phi_{plane}f_deg": phif,
                             f"phidot_{plane}f_deg_per_s": phidotf})
        segment = Plan3D(x=plans["x"], y=plans["y"], t0=t, tf=t + T,
                         info=info, decision=decision)
        segments.append(segment)
        state = {plane: segment.end_state(plane) for plane in ("x", "y")}
        t += T
    plan = WaypointPlan(segments=tuple(segments), info=info)
    if terminal == "exact":
        for segment in segments:
            for plane in ("x", "y"):
                _check_terminal(segment.planes[plane], tolerance, method)
    return plan


def plan_general_move(parameters=None, *, start=None, target_position,
                      target_velocity=(0.0, 0.0), **options):
    """The generalized planner of Sec. V for one move: both planes at once,
    the nine parameters a_x1, a_x2, phi_xf, phidot_xf, a_y1, a_y2, phi_yf,
    phidot_yf, tf (five with a static target), objective Eq. 13, from any
    start {"x": PlaneState, "y": PlaneState}.  Options as plan_waypoints.
    Returns a Plan3D."""
    plan = plan_waypoints(
        parameters, [Waypoint(position=tuple(target_position),
                              velocity=tuple(target_velocity))],
        start=start, **options)
    return plan.segments[0]


@functools.lru_cache(maxsize=8)
def _lean_grid(k):
    return _LeanGrid(k)


class _LeanGrid:
    """Dense points in s where a lean bound is enforced (through the
    parabola-refined local maxima, _peak_rows)."""

    def __init__(self, k):
        self.s = np.union1d(np.linspace(0.0, 1.0, 801), [0.25, 0.75])
        self.size = self.s.size
        self.basis = _ShapeBasis(self.s, k)


def _stack_planes(x, y, sizes):
    """Plane x's and plane y's columns (sizes[0] and sizes[1] rows, or
    scalars) as one column; two equal scalars stay a scalar."""
    x_column, y_column = isinstance(x, np.ndarray) and x.ndim == 2, \
        isinstance(y, np.ndarray) and y.ndim == 2
    if x_column and y_column:
        return np.concatenate([x, y])
    if not (x_column or y_column) and np.ndim(x) == 0 and x == y:
        return x
    return np.concatenate([np.broadcast_to(x, (sizes[0], 1)),
                           np.broadcast_to(y, (sizes[1], 1))])


def _stack_rows(x, y, sizes):
    """Plane x's and plane y's start values (scalars or rows of sizes[0]
    and sizes[1]) as one row."""
    out = np.empty(sizes[0] + sizes[1], dtype=np.result_type(x, y))
    out[:sizes[0]], out[sizes[0]:] = x, y
    return out


def _pick_rows(x, rows):
    """Rows ``rows`` of an (m,) row or (m, 1) column; scalars unchanged."""
    return x[rows] if isinstance(x, np.ndarray) and x.ndim > 0 else x


# The starting duration of a segment, as a fraction of the static move of
# its longest leg at 0.7 of the lean bound.  Eq. 13's optimum segments are
# shorter (they trade time against effort, and a moving waypoint need not
# stop).  Measured on 11 waypoint problems (the arc and 10 variants, 1-3
# segments): 0.7 took fewer SNOPT evaluations than 1.0 in 10 of them
# (e.g. the arc's first segment 85 against 145).  It reached a lower cost
# in 7, an equal one in 2 and a cost up to 0.7 % higher in 2.
_DURATION_GUESS = 0.7


def _waypoint_guess(p, start, waypoints, max_lean, tf, k):
    """Per segment: a symmetric sech pair from the small-angle relation,
    zero end leans, and a duration from the longest leg."""
    deg = np.pi / 180.0
    lean = max_lean if max_lean is not None else np.radians(1.0)
    position = [start[pl].floor(p.r)[0] for pl in ("x", "y")]
    guess = []
    for waypoint in waypoints:
        legs = [waypoint.position[j] - position[j] for j in range(2)]
        biggest = max(max(abs(d) for d in legs), 1e-3)
        T = tf if tf is not None else _DURATION_GUESS * static_guess(
            p, biggest / p.r, 0.7 * lean, None, k)[2]
        for d in legs:
            a1, a2, _ = static_guess(p, d / p.r if d != 0 else 1e-9, None,
                                     T, k)
            guess += [a1 / deg, a2 / deg] + (
                [] if waypoint.static else [0.0, 0.0])
        if tf is None:
            guess.append(T)
        position = list(waypoint.position)
    return np.array(guess)


def circular_arc_waypoints(radius=1.0, speed=0.1):
    """The paper's Fig. 11 example: (0, 0) -> (1, 1) m on a quarter circle
    about (radius, 0), through its midpoint at ``speed`` (m/s) along the
    tangent, from rest to rest.  Returns [middle, end] Waypoints."""
    angle = 3 * np.pi / 4
    middle = (radius + radius * np.cos(angle), radius * np.sin(angle))
    tangent = np.array([np.sin(angle), -np.cos(angle)])  # direction of travel
    return [Waypoint(position=middle, velocity=tuple(speed * tangent)),
            Waypoint(position=(radius, radius), velocity=(0.0, 0.0))]
