"""The corridor planner's convex stage: the minimum-time move through a
corridor for the upright linearization of Eq. 8, the warm start of the
exact program (planning.corridor).

Near upright Eq. 8 is linear, thetaddot = gain phi + coupling phiddot
(its derivatives at upright, the plant's upright linearization), and
differentially flat: the flat output Y = r (theta - coupling phi) (m) has
Y'' = r gain phi, so the lean, its rate and its acceleration are Y'',
Y''' and Y'''' over r gain, and the ball centre r (theta + phi) =
Y + (1 + coupling) Y'' / gain is linear in Y.  Y is a quintic B-spline
on the corridor program's knots (corridor._Layout: phase j of duration
T_j in n_j equal segments), so phi'' is linear between knots exactly as
there.  With the durations fixed every condition is convex in the
control points: the rest-to-rest ends and via points linear equalities,
the region rows and the lean-acceleration box linear inequalities, the
lean and lean-rate magnitudes second-order cones at the corridor
program's sample points.  A bisection on a common scale of the
durations (each in proportion to its leg's length) finds the shortest
feasible one (Clarabel); its phi'' knots and durations start the exact
program.

Only the faces of a region the path comes near are constrained (a map's
polygon may have a thousand): a face joins once a solution comes within
NEAR of it, and a solution outside a face is solved again with it.
"""

import numpy as np
from scipy.interpolate import BSpline

from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from ballbot_drake.model import dynamics
from ballbot_drake.planning.checks import PlanningError

DEG = np.pi / 180.0

#: A face of a region is constrained once the path comes this close (m).
NEAR = 0.02

#: Relative precision of the bisection on the duration scale.
PRECISION = 0.01


def linear_ball_acceleration(p):
    """(gain, coupling) of thetaddot = gain phi + coupling phiddot, Eq. 8
    linearized at upright (1/s^2, 1): dynamics.ball_acceleration's
    derivatives there, by the complex step (the plant's Linearize gives
    the same, tests/test_navigation.py)."""
    step = 1e-30
    return tuple(float(dynamics.ball_acceleration(
        p, *(1j * step * np.eye(3)[i])).imag / step) for i in (0, 2))


class FlatMaps:
    """One plane's flat output Y (m) as a quintic B-spline on the knots
    ``breaks`` (K + 1, s): matrices (points, K + 5) from its control
    points to the lean (rad) and its rate (rad/s) at the ``samples``
    fractions of every segment, the ball centre (m) there and at the
    knots, phi'' (rad/s^2) at the knots, and [Y, Y', Y'', Y'''] at the
    start and at the end."""

    def __init__(self, p, gains, breaks, samples):
        gain, coupling = gains
        h = np.diff(breaks)
        times = (breaks[:-1, None] + samples * h[:, None]).ravel()
        knots = np.concatenate([[breaks[0]] * 5, breaks, [breaks[-1]] * 5])
        spline = BSpline(knots, np.eye(breaks.size + 4), 5)
        scale, offset = 1.0 / (p.r * gain), (1.0 + coupling) / gain
        self.lean = scale * spline(times, 2)
        self.rate = scale * spline(times, 3)
        self.position = spline(times) + offset * spline(times, 2)
        self.knot_position = spline(breaks) + offset * spline(breaks, 2)
        self.knot_accel = scale * spline(breaks, 4)
        self.ends = np.vstack([spline(breaks[[i]], d) for i in (0, -1)
                               for d in range(4)])


def _phase_points(layout, maps, j):
    """Phase j's ball-centre rows: its segments' samples and its end knot."""
    S = maps.position.shape[0] // layout.K
    rows = np.flatnonzero(np.repeat(layout.segment_phase == j, S))
    return np.vstack([maps.position[rows],
                      maps.knot_position[layout.phase_end[j]][None]])


def _normalized(M, values):
    norm = np.linalg.norm(M, axis=1)
    return M / norm[:, None], values / norm


def _solve_fixed(maps, layout, regions, faces, start, goal, via, limits,
                 budget):
    """The convex program at fixed durations: the control points (2, K + 5)
    of both planes (m), or None if Clarabel finds none."""
    prog = MathematicalProgram()
    n = maps.lean.shape[1]
    Y = prog.NewContinuousVariables(2, n, "Y")
    for q in range(2):
        rows = [maps.ends] + [maps.knot_position[[layout.phase_end[j]]]
                              for j, _ in via]
        values = [[start[q], 0, 0, 0, goal[q], 0, 0, 0]] + [
            [point[q]] for _, point in via]
        prog.AddLinearEqualityConstraint(*_normalized(
            np.vstack(rows), np.concatenate(values)), Y[q])
        M, bound = _normalized(maps.knot_accel, np.full(
            layout.K + 1, limits.max_lean_accel))
        prog.AddLinearConstraint(M, -bound, bound, Y[q])
    y = Y.ravel()
    for j, region in enumerate(regions):
        if faces[j].size:
            G = _phase_points(layout, maps, j)
            A, b = region.A[faces[j]], region.b[faces[j]]
            M = np.hstack([np.kron(A[:, [0]], G), np.kron(A[:, [1]], G)])
            M, upper = _normalized(M, np.repeat(b, G.shape[0]))
            prog.AddLinearConstraint(M, np.full(M.shape[0], -np.inf), upper,
                                     y)
    zeros = np.zeros(n)
    for matrix, bound in ((maps.lean, limits.max_lean),
                          (maps.rate, limits.max_lean_rate)):
        for row in matrix / bound:
            prog.AddLorentzConeConstraint(
                np.array([np.zeros(2 * n), np.concatenate([row, zeros]),
                          np.concatenate([zeros, row])]),
                np.array([1.0, 0.0, 0.0]), y)
    solver = ClarabelSolver()
    options = SolverOptions()
    options.SetOption(solver.solver_id(), "time_limit",
                      float(budget.remaining()))
    if budget.max_iterations is not None:
        options.SetOption(solver.solver_id(), "max_iter",
                          int(budget.max_iterations))
    result = solver.Solve(prog, None, options)
    budget.check("its convex stage")
    return result.GetSolution(Y) if result.is_success() else None


def _feasible(p, gains, layout, regions, faces, durations, start, goal,
              via, limits, samples, budget):
    """Solves at the phase durations (s), adding the faces the solution
    comes near (``faces`` grows) until it is inside all of them; returns
    the phi'' knot values of both planes (deg/s^2) or None."""
    h = durations[layout.segment_phase] / layout.counts[layout.segment_phase]
    maps = FlatMaps(p, gains, np.concatenate([[0.0], np.cumsum(h)]),
                    samples)
    while True:
        Y = _solve_fixed(maps, layout, regions, faces, start, goal, via,
                         limits, budget)
        if Y is None:
            return None
        outside = False
        for j, region in enumerate(regions):
            depth = region.b - (_phase_points(layout, maps, j) @ Y.T) \
                @ region.A.T
            near = np.setdiff1d(np.flatnonzero(depth.min(axis=0) < NEAR),
                                faces[j])
            faces[j] = np.union1d(faces[j], near)
            outside = outside or bool(near.size and depth[:, near].min() < 0)
        if not outside:
            return (maps.knot_accel @ Y.T).T.ravel() / DEG


def _triangle_profile(u):
    """The time (fraction of the move) at which a rest-to-rest move at
    constant acceleration, then deceleration, has covered the fraction u
    of its length."""
    u = np.clip(u, 0.0, 1.0)
    return np.where(u <= 0.5, np.sqrt(u / 2), 1.0 - np.sqrt((1.0 - u) / 2))


def flat_plan(p, layout, regions, waypoints, via, limits, samples, budget,
              tf_bounds):
    """The convex stage: the shortest common scale of the phase durations
    (in proportion to the times a rest-to-rest move at constant
    acceleration spends on the legs; at least tf_bounds[0] / M) for
    which the linearized program is feasible, to PRECISION.  Returns (the
    decision vector of corridor._Layout: phi'' knot values deg/s^2 and
    durations s; the constrained faces of each region).  Raises
    PlanningError if no scale up to tf_bounds[1] is feasible or the
    budget is spent."""
    start, goal = waypoints[0], waypoints[-1]
    gains = linear_ball_acceleration(p)
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    share = np.diff(_triangle_profile(np.cumsum(np.concatenate(
        [[0.0], lengths])) / max(lengths.sum(), 1e-12)))
    faces = [np.flatnonzero(np.min(r.b - waypoints[j:j + 2] @ r.A.T,
                                   axis=0) < NEAR)
             for j, r in enumerate(regions)]

    def attempt(scale):
        durations = np.maximum(scale * share, tf_bounds[0] / layout.M)
        knots = _feasible(p, gains, layout, regions, faces, durations,
                          start, goal, via, limits, samples, budget)
        return None if knots is None else np.concatenate([knots, durations])

    # A rest-to-rest straight move of length L under the lean bound takes
    # about 2 sqrt(L / (r gain max_lean)).
    low, high = 0.0, 2.0 * np.sqrt(max(lengths.sum(), 1e-6) / (
        p.r * abs(gains[0]) * limits.max_lean))
    best = attempt(high)
    while best is None:
        if high > tf_bounds[1]:
            raise PlanningError(
                f"no move through the corridor of {layout.M} regions "
                f"within {tf_bounds[1]:g} s for the upright linearization")
        low, high = high, 2.0 * high
        best = attempt(high)
    while high - low > PRECISION * high:
        middle = 0.5 * (low + high)
        found = attempt(middle)
        if found is None:
            low = middle
        else:
            best, high = found, middle
    return best, faces
