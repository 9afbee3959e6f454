"""Minimum-time motion inside a corridor of convex regions: both planes of
the 3D robot with one shared time, from rest to rest, the ball centre
inside the route's regions at every time.

The body angles follow the free-form parametrization of
ballbot_drake.planning.freeform, with non-uniform knots: the route's M
regions are M phases, phase j of duration T_j split into n_j equal
segments, and on each segment phi_x'' and phi_y'' are linear between knot
values (decisions), so phi is an exact piecewise cubic from phi(0) =
phidot(0) = 0.  The ball of each plane is Eq. 8 integrated by
Gauss-Legendre quadrature aligned with the knots (exact to round-off on
every segment), so the terminal conditions phi = phidot = thetadot = 0,
r theta = goal are equalities.  Constraints: |phi''| <= max_lean_accel at
the knots (hence everywhere); the lean and lean-rate magnitudes
sqrt(phi_x^2 + phi_y^2) and sqrt(phidot_x^2 + phidot_y^2) and, for each
face of region j the path comes near (planning.flat.NEAR), the ball
centre r (theta + phi) of phase j against that face, each as its largest
value on each half of each segment (a stretch between SAMPLES): the
stretch's peak, found for the real part of an evaluation (of PEAK_POINTS + 1
points, refined by Newton steps) and held fixed across its complex-step
batch, so that by the envelope theorem the batch gives the peak's
derivative; optionally |tau| (Eq. 14, per plane) at TORQUE_POINTS.  Of
these inequality rows only those near their bounds at the start (SLACK,
FACE_NEAR) join a solve.  The program starts from the convex stage's plan
(planning.flat: the same knots on the upright linearization), slowed
uniformly until its torque holds where a torque bound is set (the convex
stage has none).  SNOPT solves it to a loose feasibility (FEASIBILITY),
each QP subproblem to its end, in at most POLISH_MAJORS major iterations
(past them it gains little: the peak rows switch between maxima on the
lean bound's flat arcs); the solution, or its last iterate, is then
settled: the same rows without the cost solved from it to EXACT (a
feasible point next to it), or where that fails or lengthens the move by
more than OPTIMALITY the program solved again to EXACT, so the terminal
conditions and every row hold to SNOPT's tolerance EXACT whatever the
loose solve reached; the terminal conditions are then checked to
TERMINAL.  After
solving, every bound and every face is checked on a dense grid; a bound
exceeded there (a peak the rows missed: two maxima on a stretch, a row
left out) is tightened (a face crossed joins the program) and the problem
solved again from the plan, all within one time and iteration budget.

The lean profiles are body.FreeformBodyTrajectory's (body.lean_on_segments),
the quadrature ball.ball_at_knots and ball.ball_at, the Jacobians
complex_step.SmoothFunction's and the solve toolkit.solve.
"""

import dataclasses
import time

import numpy as np

from pydrake.solvers import MathematicalProgram, SnoptSolver
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import BallbotParameters, PLANES, dynamics
from ballbot_drake.planning.ball import (
    ball_at, ball_at_knots, ball_on_segments, planned_torque,
    quintic_ball_trajectory)
from ballbot_drake.planning.body import (
    FreeformBodyTrajectory, knot_states, lean_at, lean_on_segments)
from ballbot_drake.planning.checks import PlanningError
from ballbot_drake.planning.complex_step import (
    SmoothFunction, feedforward_torque, sin_cos)
from ballbot_drake.planning.flat import (
    NEAR, CorridorLayout, flat_plan, shortest)
from ballbot_drake.planning.freeform import FreeformLimits
from ballbot_drake.planning.plans import PlaneTrajectories
from ballbot_drake.planning.toolkit import (
    DEFAULT_SOLVE_TIME_S, SolveBudget, bound_violations, peak_fractions,
    solve, stretch_grid, tightened_bounds)

DEG = np.pi / 180.0
#: The stretches of each segment (their starts, as fractions), each with
#: its own peak rows; the convex stage's first rows are at these
#: fractions.
SAMPLES = np.arange(2) / 2  # equal stretches: toolkit.stretch_grid's
#: The fractions of each segment at which the ball's quintic interpolant
#: matches theta, thetadot and thetaddot, and the torque rows are.
BALL_POINTS = TORQUE_POINTS = np.array([0.0, 0.25, 0.5, 0.75])
#: The Newton steps refining a row's peak (sought on toolkit.PEAK_POINTS
#: points of its stretch).
NEWTON_STEPS = 2

#: A lean, rate or torque row joins a solve where its magnitude at the
#: start exceeds this fraction of its bound, a region row where the ball
#: centre at the start is within FACE_NEAR (m) of its face.
SLACK = 0.7
FACE_NEAR = 0.1

#: The default iteration limit of each solve (SNOPT major, IPOPT).
MAX_ITERATIONS = 3000

#: The polish's optimality tolerance (its terminal equalities and bounds
#: are met to EXACT whatever it is).
OPTIMALITY = 1e-4

#: The polish's feasibility tolerance (SNOPT's, relative to the size of the
#: solution) and its major iterations at most; its solution, or where
#: SNOPT stops at that limit its last iterate, is then settled to EXACT:
#: the feasibility problem (the same rows, no cost) solved from it, or
#: where that fails or lengthens the move by more than OPTIMALITY the
#: polish solved again to EXACT.
FEASIBILITY = 1e-6
POLISH_MAJORS = 15
EXACT = 1e-10
#: A solved plan whose terminal conditions or via points are further than
#: this (m, rad, rad/s) from exact is refused (PlanningError).
TERMINAL = 1e-8
#: SNOPT's minor iterations per QP subproblem of the polish: unbounded
#: (the time budget bounds them), since a QP cut at its default 500 can
#: send a long corridor's iterate far from the convex stage's plan.
QP_ITERATIONS = 2**31 - 1


@dataclasses.dataclass(frozen=True)
class CorridorLimits(FreeformLimits):
    """Bounds of a corridor plan (FreeformLimits, checked the same way):
    the lean and lean-rate magnitudes sqrt(phi_x^2 + phi_y^2) (rad, rad/s),
    |phi''| per plane (rad/s^2), optional |tau| per plane (N m, Eq. 14)."""
    max_lean: float = np.radians(1.0)


class _Rows:
    """The inequality rows of the corridor program, in its order: per
    region its faces' rows (face-major, then segment and stretch), then
    the lean, the lean-rate and each plane's torque rows (segment and
    stretch).  A lean, rate or region row is the largest value of its
    function on its stretch, the part of its segment from the sample
    SAMPLES[stretch] to the next; a torque row its value at the fraction
    TORQUE_POINTS[stretch] of its segment."""

    def __init__(self, layout, regions, faces, margins):
        K, S = layout.K, SAMPLES.size
        cells, normal, offset = [], [], []
        for j, region in enumerate(regions):
            phase = np.flatnonzero(np.repeat(layout.segment_phase == j, S))
            for f in faces[j]:
                cells.append(phase)
                normal.append(np.tile(region.A[f], (phase.size, 1)))
                offset.append(np.full(phase.size, region.b[f] - margins[j]))
        self.regions = sum(c.size for c in cells)
        B = TORQUE_POINTS.size
        cells = np.concatenate(cells + [np.arange(K * S)] * 2).astype(int)
        self.segment = np.r_[cells // S, np.tile(np.arange(K * B) // B, 2)]
        self.stretch = np.r_[cells % S, np.tile(np.arange(K * B) % B, 2)]
        self.normal = np.vstack(normal + [np.zeros((0, 2))])
        self.offset = np.concatenate(offset + [np.zeros(0)])
        self.size = self.segment.size
        self._edges = self.regions + np.cumsum([0, K * S, K * S, K * B,
                                                K * B])

    def kinds(self, wanted):
        """Of the rows ``wanted`` (sorted indices): the slices of the
        region, lean, rate, torque-x and torque-y rows."""
        cut = np.searchsorted(wanted, np.r_[0, self._edges])
        return [slice(cut[i], cut[i + 1]) for i in range(5)]


def _refined(slopes, segment, stretch, fraction, h):
    """Newton steps on the fractions (P,) of the segments (P,) towards
    the maximum, within their stretches, of the rows whose first and
    second time derivatives slopes(segment, fraction) gives; a step is
    taken only where a row is concave."""
    low = stretch / SAMPLES.size
    for _ in range(NEWTON_STEPS):
        first, second = slopes(segment, fraction)
        step = np.where(second < 0, -first / np.where(second < 0, second,
                                                       -1.0), 0.0)
        fraction = np.clip(fraction + step / h[segment], low,
                           low + 1.0 / SAMPLES.size)
    return fraction


def _row_fractions(p, rows, wanted, a, h, knots, states):
    """The fractions of their segments at which the inequality rows
    ``wanted`` of a solution are evaluated (the peaks of the region, lean
    and rate rows on their stretches, the samples for torque), from its
    phi'' knots a (2, K + 1), its segment widths h (2, K) and its
    ball_at_knots and knot_states."""
    K = h.shape[1]
    dense, windows = stretch_grid(SAMPLES.size)
    lean = lean_on_segments(a, h, dense)
    jerk = np.diff(a, axis=1) / h
    segment, stretch = rows.segment[wanted], rows.stretch[wanted]
    region, lean_rows, rate_rows, *torque = rows.kinds(wanted)
    fraction = np.r_[SAMPLES, TORQUE_POINTS][stretch + np.where(
        np.arange(segment.size) >= torque[0].start, SAMPLES.size, 0)]
    for d, block in ((0, lean_rows), (1, rate_rows)):
        k, i = segment[block], stretch[block]
        values = np.sum(lean[d]**2, axis=0)[k[:, None], windows[i]]
        fraction[block] = peak_fractions(values, i, SAMPLES.size)
    k, i = segment[region], stretch[region]
    normal = rows.normal[wanted[region]].T
    if k.size:
        ball = ball_at(knots, h, np.repeat(np.arange(K), dense.size),
                       np.tile(dense, K))[0].reshape(2, K, -1)
        index = (k[:, None], windows[i])
        values = p.r * np.einsum("qp,qpd->pd", normal,
                                 ball[:, index[0], index[1]]
                                 + lean[0][:, index[0], index[1]])
        fraction[region] = peak_fractions(values, i, SAMPLES.size)
    # The rows refined (region, lean and rate: the ones before torque's).
    refined = slice(0, torque[0].start)
    faces = region.stop

    def slopes(segment, fraction):
        phi, dphi, ddphi = lean_at(a, h[0], segment, fraction * h[0, segment],
                                   knots=states)
        lean = (2 * np.sum(phi * dphi, axis=0),
                2 * np.sum(dphi**2 + phi * ddphi, axis=0))
        rate = (2 * np.sum(dphi * ddphi, axis=0),
                2 * np.sum(ddphi**2 + dphi * jerk[:, segment], axis=0))
        out = [np.where(np.arange(segment.size) < lean_rows.stop, *pair)
               for pair in zip(lean, rate)]
        if faces:
            mine = slice(0, faces)
            thetadot = ball_at(knots, h, segment[mine], fraction[mine])[1]
            f = dynamics.ball_acceleration(p, phi[:, mine], dphi[:, mine],
                                           ddphi[:, mine])
            out = [np.r_[p.r * np.sum(normal * face, axis=0), rest[faces:]]
                   for face, rest in ((thetadot + dphi[:, mine], out[0]),
                                      (f + ddphi[:, mine], out[1]))]
        return out

    fraction[refined] = _refined(slopes, segment[refined], stretch[refined],
                                 fraction[refined], h[0])
    return fraction


def _constraint_function(p, layout, rows, start, goal, via, with_torque,
                         friction, wanted=None):
    """F(Z) -> rows [terminal (8), via (2 per point), then the inequality
    rows ``wanted`` of ``rows`` (default all): region (m), lean^2, rate^2
    (deg units), torque^2].  Z is a complex-step batch (its rows share
    their real part): the rows are evaluated at the points
    _row_fractions chooses for its real part (their peaks between
    samples), fixed across the batch, so that by the envelope theorem its
    imaginary parts are the peaks' derivatives."""
    r, K, M = p.r, layout.K, layout.M
    wanted = np.arange(rows.size) if wanted is None else np.asarray(wanted)
    segment = rows.segment[wanted]
    region, lean_rows, rate_rows, *torque_rows = rows.kinds(wanted)
    index = np.arange(segment.size)
    normal = rows.normal[wanted[region]]
    offset = rows.offset[wanted[region]]
    ends = [layout.phase_end[j] for j, _ in via]
    points = np.array([v for _, v in via]).reshape(-1, 2)
    durations = np.arange(2 * K + 2, 2 * K + 2 + M)
    columns = [np.r_[np.arange(K + 1), durations],
               np.r_[np.arange(K + 1, 2 * K + 2), durations]]

    def planes(Z):
        """Each plane's values on the rows of Z that perturb its variables,
        spread over the batch (row 0's for the others): [terminal (4),
        via positions, lean (deg), rate (deg/s), the ball centre at the
        region rows' points, its torque at its torque rows' points]; both
        planes evaluated together (axis 1), at the rows' points for the
        real part (_row_fractions)."""
        batches = [np.union1d([0], np.flatnonzero(
            np.any(Z[:, columns[q]].imag != 0, axis=1))) for q in range(2)]
        size = max(b.size for b in batches)
        # Padded with row 0 (unperturbed: its values again).
        batches = [np.pad(b, (0, size - b.size)) for b in batches]
        unpacked = [layout.unpack(Z[b]) for b in batches]
        a = np.stack([unpacked[q][q] for q in range(2)], axis=1)
        h = np.stack([unpacked[q][3] for q in range(2)], axis=1)
        knots = ball_at_knots(p, a, h, start[:, None] / r)
        theta, thetadot = knots[:2]
        phi_k, dphi_k = knot_states(a, h)
        fraction = _row_fractions(
            p, rows, wanted, a[0].real, h[0].real,
            [k[0].real for k in knots], (phi_k[0].real, dphi_k[0].real))
        phi, dphi, ddphi = lean_at(a, h, segment, fraction * h[..., segment],
                                   knots=(phi_k, dphi_k))
        at = index[region]
        theta_p = ball_at(knots, h, segment[at], fraction[at])[0]
        parts = [phi_k[..., -1:], dphi_k[..., -1:],
                 r * theta[..., -1:] - goal[:, None], thetadot[..., -1:],
                 r * (theta + phi_k)[..., ends] - points.T, phi / DEG,
                 dphi / DEG, r * (theta_p + phi[..., at])]
        out = []
        for q in range(2):
            values = [part[:, q] for part in parts]
            if with_torque:
                t = index[torque_rows[q]]
                lean = phi[:, q, t], dphi[:, q, t], ddphi[:, q, t]
                trig = sin_cos(lean[0])
                f = dynamics.ball_acceleration(p, *lean, trig)
                values.append(feedforward_torque(
                    p, *lean, ball_at([k[:, q] for k in knots], h[:, q],
                                      segment[t], fraction[t])[1], f,
                    friction, dynamics.DEFAULT_FRICTION_VELOCITY_SCALE, trig))
            values = np.concatenate(values, axis=1)
            out.append(np.repeat(values[:1], Z.shape[0], axis=0))
            out[q][batches[q]] = values
        return out

    sizes = np.cumsum([1, 1, 1, 1, len(via), segment.size, segment.size,
                       normal.shape[0]])

    def F(Z):
        if np.any(Z.real != Z[:1].real):
            raise ValueError("the corridor rows take a complex-step batch")
        x, y = (np.split(v, sizes, axis=1) for v in planes(Z))
        out = [*x[:4], *y[:4],
               np.stack([x[4], y[4]], axis=2).reshape(Z.shape[0], -1),
               x[7] * normal[:, 0] + y[7] * normal[:, 1] - offset,
               (x[5]**2 + y[5]**2)[:, lean_rows],
               (x[6]**2 + y[6]**2)[:, rate_rows]]
        if with_torque:
            out += [x[8]**2, y[8]**2]
        return np.concatenate(out, axis=1)

    return F


def _program(p, layout, regions, faces, margins, bounds, start, goal, via,
             limits, friction, tf_bounds, budget, guess, cost=True):
    """The MathematicalProgram of one solve from ``guess`` (region j's
    rows: its faces faces[j]; of all inequality rows those near their
    bounds at ``guess``, SLACK and FACE_NEAR); returns (prog, z); its
    evaluations stop once ``budget`` is spent.  Its cost is the move time,
    or with ``cost`` False none (a feasibility problem)."""
    with_torque = limits.max_torque is not None
    rows = _Rows(layout, regions, faces, margins)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(layout.size, "z")
    K, M = layout.K, layout.M
    if cost:
        prog.AddLinearCost(np.ones(M), 0.0, z[2 * K + 2:])
    prog.AddBoundingBoxConstraint(tf_bounds[0] / M, tf_bounds[1],
                                  z[2 * K + 2:])
    accel = limits.max_lean_accel / DEG
    prog.AddBoundingBoxConstraint(-accel, accel, z[:2 * K + 2])
    # (rows, upper, how far below upper a row at ``guess`` joins): lean^2
    # and rate^2 rows in deg^2, each plane's torque^2 in (N m)^2.
    squares = [(bounds[0] / DEG)**2, (bounds[1] / DEG)**2]
    squares += [bounds[2]**2] * 2 if with_torque else []
    blocks = [(rows.regions, 0.0, FACE_NEAR)] + [
        (K * n, v, (1 - SLACK**2) * v) for n, v in zip(
            [SAMPLES.size] * 2 + [TORQUE_POINTS.size] * 2, squares)]
    upper, reach = (np.concatenate([np.full(block[0], block[i])
                                    for block in blocks]) for i in (1, 2))
    F = _constraint_function(p, layout, rows, start, goal, via, with_torque,
                             friction)
    equalities = 8 + 2 * len(via)
    values = F(guess[None].astype(complex))[0].real
    wanted = np.flatnonzero(values[equalities:] >= upper - reach)
    function = SmoothFunction(_constraint_function(
        p, layout, rows, start, goal, via, with_torque, friction, wanted),
        budget)
    lower = np.r_[np.zeros(equalities), np.full(wanted.size, -np.inf)]
    # One constraint for all rows: one evaluation per iterate.
    binding = prog.AddConstraint(function.view(slice(None)), lower,
                                 np.r_[np.zeros(equalities), upper[wanted]],
                                 z)
    # A row of segment k depends on both planes' knots up to k + 1 and the
    # durations up to its phase (the terminal rows on everything, a via
    # point's on its phase's end).
    last = np.r_[np.full(8, K - 1), [layout.phase_end[j] - 1 for j, _ in via
                                     for _ in range(2)],
                 rows.segment[wanted]].astype(int)
    knot = np.arange(K + 1)
    pattern = np.hstack([knot <= last[:, None] + 1, knot <= last[:, None] + 1,
                         np.arange(M) <= layout.segment_phase[last][:, None]])
    # Checked on the start's Jacobian (cached: the solve's first evaluation).
    outside = np.argwhere(~pattern & (function.value_and_jacobian(guess)[1]
                                      != 0))
    if outside.size:
        raise RuntimeError(f"corridor row {outside[0, 0]} depends on "
                           f"variable {outside[0, 1]} outside its pattern")
    binding.evaluator().SetGradientSparsityPattern(
        list(zip(*(index.tolist() for index in np.nonzero(pattern)))))
    return prog, z


@dataclasses.dataclass(frozen=True)
class CorridorPlan:
    """A corridor plan: per plane the body trajectory
    (FreeformBodyTrajectory)
    and the ball [theta_p; thetadot_p] (2x1 PiecewisePolynomial), the
    regions of the phases and the phase end times (s), the limits and
    the dense-grid results: worst_violation (lean deg, rate deg/s,
    torque N m, region m) and min_region_depth_m (how far inside its
    region the ball centre stays, >= 0)."""
    bodies: dict
    balls: dict
    regions: tuple
    phase_breaks: np.ndarray
    parameters: BallbotParameters
    friction: str
    limits: CorridorLimits
    worst_violation: dict
    min_region_depth_m: float
    peaks: dict
    solve_time_s: float
    status: str

    @property
    def t0(self):
        return 0.0

    @property
    def tf(self):
        return float(self.phase_breaks[-1])

    def floor_path(self, times):
        """The ball centre r (theta + phi) at times, (2, n) m."""
        times = np.asarray(times, dtype=float)
        return np.stack([self.parameters.r * (
            self.balls[plane].vector_values(times)[0]
            + self.bodies[plane].evaluate(times)[0]) for plane in PLANES])

    def torque(self, plane, times):
        """Eq. 14 along the plan (N m)."""
        return planned_torque(self.parameters, self.bodies[plane],
                              self.balls[plane], times, self.friction)

    def plane_trajectories(self):
        """{"x": PlaneTrajectories, "y": ...} for the closed loop."""
        out = {}
        for plane in PLANES:
            times = np.linspace(0.0, self.tf, 40 * len(self.regions) + 201)
            tau = self.torque(plane, times)
            out[plane] = PlaneTrajectories(
                self.bodies[plane].to_piecewise_polynomial(),
                self.balls[plane],
                PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                    times, tau[None], np.zeros(1), np.zeros(1)))
        return out

    def dense_times(self, num=20001):
        return np.linspace(0.0, self.tf, num)

    def to_dict(self):
        return {"move_time_s": self.tf,
                "phases": len(self.regions),
                "min_region_depth_m": self.min_region_depth_m,
                "peak_lean_deg": self.peaks["lean_deg"],
                "peak_lean_rate_deg_per_s": self.peaks["rate_deg_per_s"],
                "peak_torque_Nm": self.peaks["torque_Nm"],
                "worst_violation": self.worst_violation,
                "solve_time_s": self.solve_time_s,
                "solver": self.status}


def _terminal_residual(p, layout, regions, start, goal, via, friction,
                       z):
    """The largest |row| of z's terminal conditions (phi, phidot, thetadot
    zero, r theta at the goal) and via points (m, rad, rad/s)."""
    rows = _Rows(layout, regions, [np.zeros(0, int)] * layout.M,
                 np.zeros(layout.M))
    F = _constraint_function(p, layout, rows, start, goal, via, False,
                             friction, np.zeros(0, int))
    return float(np.max(np.abs(F(np.asarray(z, complex)[None])[0].real)))


def _build_plan(p, layout, z, start):
    """Trajectories of a solution z: the exact cubic bodies and the balls
    as quintic Hermite interpolants of theta, thetadot, thetaddot at the
    sample points (exact there, from the aligned quadrature)."""
    ax, ay, T, h = layout.unpack(z[None])
    breaks = np.concatenate([[0.0], np.cumsum(h[0])])
    bodies, balls = {}, {}
    for plane, a, x0 in (("x", ax, start[0]), ("y", ay, start[1])):
        theta, thetadot, theta_s, thetadot_s = ball_on_segments(
            p, a, h, x0 / p.r, BALL_POINTS)
        phi, dphi, ddphi = lean_on_segments(a, h, BALL_POINTS)
        f = dynamics.ball_acceleration(p, phi, dphi, ddphi)
        bodies[plane] = FreeformBodyTrajectory(a[0], breaks[-1],
                                               breaks=breaks)
        fk = dynamics.ball_acceleration(
            p, *bodies[plane].evaluate(breaks[-1:]))
        times = (breaks[:-1, None] + BALL_POINTS * h[0][:, None]).ravel()
        times = np.concatenate([times, [breaks[-1]]])
        balls[plane] = quintic_ball_trajectory(
            times, np.append(theta_s[0].ravel(), theta[0, -1]),
            np.append(thetadot_s[0].ravel(), thetadot[0, -1]),
            np.append(f[0].ravel(), fk))[0]
    return bodies, balls, np.cumsum(T[0])


def _dense_check(plan, layout):
    """Peaks and region depths on a dense grid; returns (peaks (lean rad,
    rate rad/s, torque N m), per phase the depth of its points inside each
    face of its region (m, < 0 outside))."""
    t = plan.dense_times()
    phi = [plan.bodies[q].evaluate(t) for q in PLANES]
    lean = float(np.max(np.hypot(phi[0][0], phi[1][0])))
    rate = float(np.max(np.hypot(phi[0][1], phi[1][1])))
    torque = max(float(np.max(np.abs(plan.torque(q, t)))) for q in PLANES)
    path = plan.floor_path(t).T
    phase = np.clip(np.searchsorted(plan.phase_breaks, t, side="left"), 0,
                    layout.M - 1)
    return (lean, rate, torque), [_face_depths(region, path[phase == j])
                                  for j, region in enumerate(plan.regions)]


def _face_depths(region, points):
    """min over ``points`` (n, 2) of each face's b - A p (m): exact for
    every face the points' bounding box comes within NEAR of, or that
    could hold the least depth; for the others the depth of the box (a
    lower bound, at least NEAR)."""
    low, high = points.min(axis=0), points.max(axis=0)
    box = np.array([low, [low[0], high[1]], [high[0], low[1]], high])
    depth = np.min(region.b - box @ region.A.T, axis=0)
    done = np.zeros(depth.size, dtype=bool)
    done[np.argmin(depth)] = True
    for limit in (NEAR, None):
        if limit is None:
            limit = depth[done].min()
        done |= depth < limit
        faces = np.flatnonzero(done)
        depth[faces] = np.min(region.b[faces] - points @ region.A[faces].T,
                              axis=0, initial=np.inf)
    return depth


def plan_corridor_move(parameters=None, regions=(), waypoints=(), *,
                       limits=None, via=(), friction="coulomb",
                       segments_per_metre=4.0, min_segments=4,
                       tf_bounds=(0.1, 300.0), method="snopt",
                       max_solve_time_s=DEFAULT_SOLVE_TIME_S,
                       max_iterations=MAX_ITERATIONS, progress=None):
    """The minimum-time rest-to-rest move through ``regions`` (objects
    with A, b, depth(); e.g. the maps.Region of a route), phase j inside
    regions[j], from waypoints[0] to waypoints[-1] ((M + 1, 2) m; the
    inner ones, where the route changes region, set each phase's segment
    count and the convex stage's first faces and duration shares).
    ``via``: (phase j, (x, y)) pairs, the ball centre at the end of phase
    j.  Phase j has
    ceil(segments_per_metre * its leg's length) segments, at least
    min_segments and at most 16.  ``max_solve_time_s`` (s, wall clock) and
    ``max_iterations`` (SNOPT's major, IPOPT's, Clarabel's) bound all
    its solves (the convex stage's feasibility solves stop at
    flat.ITERATIONS at most, the polish's loose solve at POLISH_MAJORS);
    ``progress`` is called with a line of text as each stage ends.
    Returns a CorridorPlan; raises ValueError for bad input and
    PlanningError if no plan satisfies every bound on the dense grid or
    the budget is spent."""
    p = BallbotParameters() if parameters is None else parameters
    limits = limits or CorridorLimits()
    limits.check()
    budget = SolveBudget(max_solve_time_s, max_iterations,
                         what="the corridor plan")
    dynamics.check_friction_model(friction)
    waypoints = np.asarray(waypoints, dtype=float)
    M = len(regions)
    if M == 0 or waypoints.shape != (M + 1, 2) or not np.all(
            np.isfinite(waypoints)):
        raise ValueError(f"need M >= 1 regions and (M + 1, 2) finite "
                         f"waypoints, got {M} regions and waypoints of "
                         f"shape {waypoints.shape}")
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    counts = np.clip(np.ceil(segments_per_metre * lengths),
                     max(1, int(min_segments)), 16)
    layout = CorridorLayout(counts.astype(int))
    via = [(int(j), np.asarray(v, dtype=float)) for j, v in via]
    began = time.perf_counter()
    plan, peaks, excess, depth = _tightening_solves(
        p, layout, regions, waypoints, via, limits, friction, tf_bounds,
        method, budget, progress or (lambda text: None))
    return dataclasses.replace(
        plan, worst_violation=dict(bound_violations(peaks, limits),
                                   region_m=float(np.max(excess))),
        min_region_depth_m=depth, peaks=_peak_dict(peaks),
        solve_time_s=time.perf_counter() - began)


def _torque_stretched(p, layout, regions, faces, start, goal, via,
                      max_torque, friction, z):
    """The convex stage's plan z (which has no torque rows) slowed
    uniformly until its torque at the torque rows is within max_torque
    (flat.shortest from 1, doubling up to 32; z itself where it is, or
    where 32 times slower is not enough): its durations times a factor,
    its phi'' knots over the factor's fourth power (the flat output's path
    at the time t / factor, so the same rest-to-rest ends)."""
    rows = _Rows(layout, regions, faces, np.zeros(layout.M))
    torque = np.arange(rows.kinds(np.arange(rows.size))[3].start, rows.size)
    F = _constraint_function(p, layout, rows, start, goal, via, True,
                             friction, torque)
    knots = 2 * layout.K + 2

    def slowed(factor):
        y = np.r_[z[:knots] / factor**4, z[knots:] * factor]
        values = F(y[None].astype(complex))[0, 8 + 2 * len(via):].real
        return y if values.max() <= max_torque**2 else None

    found = shortest(slowed, 1.0, 1.0, 16.0)
    return z if found is None else found


def _peak_dict(peaks):
    lean, rate, torque = peaks
    return {"lean_deg": float(np.degrees(lean)),
            "rate_deg_per_s": float(np.degrees(rate)),
            "torque_Nm": float(torque)}


def _polish(args, guess, method):
    """One polish from ``guess`` (``args``: _program's up to its guess,
    the budget last): the loose solve, then its settling or a solve again
    (the module's docstring); returns (result, the program's variables,
    status)."""
    layout, budget = args[1], args[-1]

    def run(program, start, tolerance, **options):
        return solve(program, method, start, tolerance, OPTIMALITY, budget,
                     qp_iterations=QP_ITERATIONS, **options)

    prog, z = _program(*args, guess)
    result, _, status = run(prog, guess, FEASIBILITY, ipopt_tolerance=1e-8,
                            ipopt_after="failure",
                            derivative_linesearch=True,
                            major_iterations=POLISH_MAJORS)
    cap = min(filter(None, (POLISH_MAJORS, budget.max_iterations)))
    capped = (not result.is_success()
              and result.get_solver_id() == SnoptSolver.id()
              and result.get_solver_details().info == 32)
    status = f"{method}: " + (
        f"stopped at its cap of {cap} major iterations (info 32)"
        if capped else status)
    if result.is_success() or capped:
        # Settled: a feasible point next to the loose one (the rows
        # without the cost, solved from it to EXACT); solved again
        # where that fails or lengthens the move by more than
        # OPTIMALITY.
        loose = result.GetSolution(z)
        settle, z = _program(*args, loose, cost=False)
        result, _, settled = run(settle, loose, EXACT)
        status += f"; settled: {settled}"
        move = [layout.unpack(x[None])[2].sum() for x in (
            result.GetSolution(z), loose)]
        if not result.is_success() or move[0] > (1 + OPTIMALITY) * move[1]:
            prog, z = _program(*args, loose)
            result, _, again = run(prog, loose, EXACT, ipopt_tolerance=1e-8,
                                   ipopt_after="failure")
            status += f"; solved again: {again}"
    return result, z, status


def _tightening_solves(p, layout, regions, waypoints, via, limits,
                       friction, tf_bounds, method, budget, progress):
    """Solves, checks on the dense grid and tightens (the bounds, the
    regions' margins) until every bound holds there, at most five times;
    returns (plan, dense peaks, region excess, min depth)."""
    start, goal = waypoints[0], waypoints[-1]
    guess, faces = flat_plan(p, layout, regions, waypoints, via, limits,
                             SAMPLES, budget, tf_bounds)
    progress(f"convex stage: {guess[2 * layout.K + 2:].sum():.2f} s move, "
             f"{budget.spent():.2f} s")
    bounds = [limits.max_lean, limits.max_lean_rate, limits.max_torque]
    margins = np.zeros(layout.M)
    if limits.max_torque is not None:
        guess = _torque_stretched(p, layout, regions, faces, start, goal, via,
                                  limits.max_torque, friction, guess)
    for _ in range(5):
        args = (p, layout, regions, faces, margins, bounds, start, goal,
                via, limits, friction, tf_bounds, budget)
        result, z, status = _polish(args, guess, method)
        if not result.is_success():
            raise PlanningError(
                f"no corridor plan through {layout.M} regions from "
                f"({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, "
                f"{goal[1]:g}) m with max_lean = "
                f"{np.degrees(limits.max_lean):.3g} deg: {status}")
        guess = result.GetSolution(z)
        residual = _terminal_residual(p, layout, regions, start, goal, via,
                                      friction, guess)
        if residual > TERMINAL:
            raise PlanningError(
                f"the corridor plan's solve ({status}) ends {residual:.3g} "
                f"(m, rad, rad/s) from its rest-to-rest terminal conditions "
                f"and via points, more than {TERMINAL:g}")
        bodies, balls, ends = _build_plan(p, layout, guess, start)
        plan = CorridorPlan(
            bodies=bodies, balls=balls, regions=tuple(regions),
            phase_breaks=ends, parameters=p, friction=friction,
            limits=limits, worst_violation={}, min_region_depth_m=0.0,
            peaks={}, solve_time_s=0.0, status=status)
        peaks, depths = _dense_check(plan, layout)
        progress(f"polish: {plan.tf:.2f} s move, {budget.spent():.2f} s")
        excess = np.array([max(0.0, -float(d.min())) for d in depths])
        tighter = tightened_bounds(bounds, peaks, limits)
        if tighter is None and not np.any(excess > 1e-9):
            return plan, peaks, excess, min(float(d.min()) for d in depths)
        bounds = tighter or bounds
        for j, d in enumerate(depths):
            near = np.setdiff1d(np.flatnonzero(d < NEAR), faces[j])
            if excess[j] > 1e-9 and not np.any(d[near] < 0.0):
                margins[j] += 1.5 * excess[j] + 1e-9
            faces[j] = np.union1d(faces[j], near)
        budget.check("tightening its bounds")
    raise PlanningError(
        f"the corridor plan still exceeds a bound on the dense grid "
        f"after tightening: peaks {_peak_dict(peaks)}, region excess "
        f"{excess.max():.3g} m")


def plan_arc_corridor(*, radius=1.0, half_width=0.01, pieces=8,
                      segments_per_piece=4, limits=None, friction="coulomb",
                      parameters=None):
    """The paper's circular arc (0, 0) -> (1, 1) m about (1, 0) as path
    following: the ball centre within ``half_width`` of the circle at
    every time (maps.annular_corridor's pieces, in order) and through
    the paper's middle point (1 - r/sqrt(2), r/sqrt(2)) at the end of the
    middle piece; minimum time, rest to rest.  Returns the CorridorPlan."""
    from ballbot_drake.planning.maps import annular_corridor
    if pieces % 2:
        raise ValueError(f"pieces must be even (the middle point ends a "
                         f"piece), got {pieces}")
    regions, waypoints = annular_corridor(
        (radius, 0.0), radius, half_width, np.pi, np.pi / 2, pieces)
    middle = waypoints[pieces // 2]
    return plan_corridor_move(parameters, regions, waypoints,
                              limits=limits, friction=friction,
                              via=[(pieces // 2 - 1, middle)],
                              min_segments=segments_per_piece)
