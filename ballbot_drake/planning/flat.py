"""The corridor planner's convex stage: the minimum-time move through a
corridor for the upright linearization of Eq. 8, the warm start of the
exact program (planning.corridor).

Near upright Eq. 8 is linear, thetaddot = gain phi + coupling phiddot
(its derivatives at upright, the plant's upright linearization), and
differentially flat: the flat output Y = r (theta - coupling phi) (m) has
Y'' = r gain phi, so the lean, its rate and its acceleration are Y'',
Y''' and Y'''' over r gain, and the ball centre r (theta + phi) =
Y + (1 + coupling) Y'' / gain is linear in Y.  Y is a quintic B-spline
on the corridor program's knots (CorridorLayout: phase j of duration
T_j in n_j equal segments), so phi'' is linear between knots exactly as
there.  With the durations fixed every condition is convex in the
control points: the rest-to-rest ends and via points linear equalities,
the region rows and the lean-acceleration box linear inequalities, the
lean and lean-rate magnitudes second-order cones at the corridor
program's sample points (Clarabel).  Secant steps on a common scale of
the durations (in the shares a rest-to-rest move at constant
acceleration spends on the legs), each solving for the least factor of
the bounds feasible there, find the shortest feasible one, and
sequential convex steps redistribute them (each row's first-order change
in each duration joins the program, the total time its cost).  The rows
then move to the peaks of that plan (on each quarter of each segment,
where the lean, the rate and each constrained face's row are largest, as
the exact program's rows are), the durations stretch until the program
there is feasible and the sequential steps run again, to a finer gain;
the result's phi'' knots and durations start the exact program.

Only the faces of a region the path comes near are constrained (a map's
polygon may have a thousand): a face joins once a solution comes within
NEAR of it, and a solution outside a face is solved again with it.
"""

import numpy as np

from pydrake.math import BsplineBasis
from pydrake.solvers import (
    ClarabelSolver, LinearConstraint, LinearEqualityConstraint,
    MathematicalProgram, SolverOptions)
from pydrake.trajectories import BsplineTrajectory

from ballbot_drake.model import dynamics
from ballbot_drake.planning.checks import PlanningError
from ballbot_drake.planning.toolkit import peak_fractions, stretch_grid

DEG = np.pi / 180.0

#: A face of a region is constrained once the path comes this close (m).
NEAR = 0.02

#: Clarabel's iterations in a feasibility solve (fixed durations, or
#: with duration steps): one not solved by then counts as infeasible (near
#: the feasible set's boundary Clarabel can iterate long to prove
#: infeasibility).  The least-factor solve (Rows.solve's ``least``),
#: feasible wherever the regions admit a path, is not cut.
ITERATIONS = 100

#: Relative precision of the search on the duration scale.
PRECISION = 0.01

#: The most sequential convex steps on the phase durations, and the
#: least relative gain a step must promise (at the samples, at the peaks).
STEPS = 30
GAIN = 1e-2
PEAK_GAIN = 3e-4

#: Rounds of the convex stage's rows moved to the peaks of its plan at
#: most (they end once the plan needs a stretch of at most PEAK_STRETCH to
#: hold the lean and rate bounds at its own peaks), and the stretches of a
#: segment each with its own peak rows (on toolkit.PEAK_POINTS points
#: each).
PEAK_ROUNDS = 4
PEAK_STRETCH = 1e-3
STRETCHES = 4
#: The peak rows of the lean and the rate above this fraction of their
#: bounds join the convex stage's later steps.
PEAK_SLACK = 0.5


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
    points to the lean (rad), its rate (rad/s) and the ball centre (m) at
    its ``points`` (three (segment, fraction) pairs of arrays, one for
    each; ``segment``: each ball-centre row's segment), the ball centre
    and phi'' (rad/s^2) at the knots, and [Y, Y', Y'', Y'''] at the start
    and at the end."""

    def __init__(self, p, gains, breaks, points):
        gain, coupling = gains
        h = np.diff(breaks)
        times = [breaks[k] + f * h[k] for k, f in points]
        knots = np.concatenate([[breaks[0]] * 5, breaks, [breaks[-1]] * 5])
        # Drake's B-spline of the identity's columns as control points:
        # its value (or derivative) at t is every basis function's there.
        basis = BsplineTrajectory(BsplineBasis(6, knots), list(
            np.eye(breaks.size + 4)[:, :, None]))
        derivatives = [basis] + [basis.MakeDerivative(d) for d in (1, 2, 3, 4)]

        def spline(t, d=0):
            return derivatives[d].vector_values(np.asarray(t, float)).T

        scale, offset = 1.0 / (p.r * gain), (1.0 + coupling) / gain
        self.lean = scale * spline(times[0], 2)
        self.rate = scale * spline(times[1], 3)
        self.position = spline(times[2]) + offset * spline(times[2], 2)
        self.segment = points[2][0]
        self.knot_position = spline(breaks) + offset * spline(breaks, 2)
        self.knot_accel = scale * spline(breaks, 4)
        self.ends = np.vstack([spline(breaks[[i]], d) for i in (0, -1)
                               for d in range(4)])


def _every(K, fractions):
    """FlatMaps' points: the fractions of every one of K segments."""
    return ((np.repeat(np.arange(K), len(fractions)),
             np.tile(fractions, K)),) * 3


class CorridorLayout:
    """The corridor program's knots: phase j of duration T_j in counts[j]
    equal segments; its decision vector z = [a_x (K + 1), a_y (K + 1),
    T (M)] (phi'' knot values in deg/s^2, phase durations in s)."""

    def __init__(self, counts):
        self.counts = np.asarray(counts, dtype=int)
        self.M = self.counts.size
        self.K = int(self.counts.sum())
        self.segment_phase = np.repeat(np.arange(self.M), self.counts)
        self.phase_end = np.cumsum(self.counts)  # knot index of each end
        self.size = 2 * (self.K + 1) + self.M

    def unpack(self, Z):
        K = self.K
        T = Z[:, 2 * K + 2:]
        h = T[:, self.segment_phase] / self.counts[self.segment_phase]
        return Z[:, :K + 1] * DEG, Z[:, K + 1:2 * K + 2] * DEG, T, h


def _phase_points(layout, maps, j):
    """Phase j's ball-centre rows: its segments' points and its end knot."""
    rows = np.flatnonzero(layout.segment_phase[maps.segment] == j)
    return np.vstack([maps.position[rows],
                      maps.knot_position[layout.phase_end[j]][None]])


class Rows:
    """The convex program at fixed durations over y = [Y_x, Y_y] (the
    control points of both planes, m): E y = e (rest-to-rest ends, via
    points), G y <= g (lean acceleration, the constrained faces) and
    ||C_i y|| <= 1 (lean and lean rate over their bounds)."""

    def __init__(self, maps, layout, regions, faces, start, goal, via,
                 limits):
        n = maps.lean.shape[1]
        planes = (lambda B: np.hstack([B, 0 * B]),
                  lambda B: np.hstack([0 * B, B]))
        ends = np.vstack([maps.ends] + [
            maps.knot_position[[layout.phase_end[j]]] for j, _ in via])
        self.E = np.vstack([plane(ends) for plane in planes])
        self.e = np.concatenate([
            np.concatenate([[start[q], 0, 0, 0, goal[q], 0, 0, 0]]
                           + [[point[q]] for _, point in via])
            for q in range(2)])
        G = [plane(sign * maps.knot_accel) for plane in planes
             for sign in (1, -1)]
        g = [np.full(4 * (layout.K + 1), limits.max_lean_accel)]
        for j, region in enumerate(regions):
            P = _phase_points(layout, maps, j)
            A, b = region.A[faces[j]], region.b[faces[j]]
            G.append(np.hstack([np.kron(A[:, [0]], P),
                                np.kron(A[:, [1]], P)]))
            g.append(np.repeat(b, P.shape[0]))
        self.G, self.g = np.vstack(G), np.concatenate(g)
        self.bounded = np.arange(self.g.size) < 4 * (layout.K + 1)
        C = [np.stack([plane(matrix / bound) for plane in planes], axis=1)
             for matrix, bound in ((maps.lean, limits.max_lean),
                                   (maps.rate, limits.max_lean_rate))]
        self.C = np.concatenate(C).reshape(-1, 2, 2 * n)

    def solve(self, budget, slopes=None, trust=None, least=False):
        """The control points (2, n) of a feasible point, or None.  With
        ``slopes`` (the Rows' derivatives E, G, C times the current
        solution per phase duration, dE (rows, M) ...) and ``trust`` (M,)
        also the duration changes delta (|delta| <= trust) that shorten
        the move most to first order; returns (y, delta).  With ``least``
        the smallest common factor rho of the lean, rate and
        lean-acceleration bounds for which the program is feasible (the
        regions and the equalities as they are); returns (y, rho)."""
        prog = MathematicalProgram()
        y = prog.NewContinuousVariables(self.E.shape[1], "y")
        x = y
        E, G, C, g = self.E, self.G, self.C, self.g
        if slopes is not None or least:
            extra = prog.NewContinuousVariables(
                1 if least else trust.size, "rho" if least else "delta")
            x = np.concatenate([y, extra])
            prog.AddLinearCost(np.ones(extra.size), 0.0, extra)
        if slopes is not None:
            prog.AddBoundingBoxConstraint(-trust, trust, extra)
            E = np.hstack([E, slopes[0]])
            G = np.hstack([G, slopes[1]])
            C = np.concatenate([C, slopes[2]], axis=2)
        lead, offset = np.zeros(x.size), np.array([1.0, 0.0, 0.0])
        if least:
            E = np.hstack([E, np.zeros((E.shape[0], 1))])
            G = np.hstack([G, -np.where(self.bounded, g, 0.0)[:, None]])
            g = np.where(self.bounded, 0.0, g)
            C = np.concatenate([C, np.zeros(C.shape[:2] + (1,))], axis=2)
            lead[-1], offset = 1.0, np.zeros(3)
        # Dense constraint objects: pydrake's AddLinear*Constraint would try
        # its sparse-matrix overload first, importing scipy.sparse.
        norm = np.linalg.norm(self.E, axis=1)
        prog.AddConstraint(LinearEqualityConstraint(
            E / norm[:, None], self.e / norm), x)
        norm = np.linalg.norm(self.G, axis=1) + 1e-300
        prog.AddConstraint(LinearConstraint(
            G / norm[:, None], np.full(G.shape[0], -np.inf), g / norm), x)
        # Each cone on the columns it touches (the B-spline's support and
        # the durations): the program Clarabel gets is the same, the
        # variables passed to Drake are fewer.
        touched = np.any(C != 0, axis=1) | (lead != 0)
        for cone, columns in zip(C, touched):
            columns = np.flatnonzero(columns)
            prog.AddLorentzConeConstraint(
                np.vstack([lead[columns], cone[:, columns]]), offset,
                x[columns])
        solver = ClarabelSolver()
        options = SolverOptions()
        options.SetOption(solver.solver_id(), "time_limit",
                          float(budget.remaining()))
        cap = None if least else ITERATIONS
        limit = min(filter(None, (cap, budget.max_iterations)), default=None)
        if limit is not None:
            options.SetOption(solver.solver_id(), "max_iter", int(limit))
        result = solver.Solve(prog, None, options)
        budget.check("its convex stage")
        if not result.is_success():
            return None
        Y = result.GetSolution(y).reshape(2, -1)
        if slopes is None and not least:
            return Y
        return Y, result.GetSolution(extra) if slopes is not None else \
            float(result.GetSolution(extra)[0])


def _feasible(p, gains, layout, regions, faces, durations, start, goal,
              via, limits, points, budget, least=False):
    """Solves at the phase durations (s), adding the faces the solution
    comes near (``faces`` grows) until it is inside all of them; returns
    (control points, FlatMaps) or None; with ``least`` (Rows.solve's)
    (control points, FlatMaps, rho)."""
    maps = _maps(p, gains, layout, durations, points)
    while True:
        found = Rows(maps, layout, regions, faces, start, goal, via,
                     limits).solve(budget, least=least)
        if found is None:
            return None
        Y = found[0] if least else found
        outside = False
        for j, region in enumerate(regions):
            depth = region.b - (_phase_points(layout, maps, j) @ Y.T) \
                @ region.A.T
            near = np.setdiff1d(np.flatnonzero(depth.min(axis=0) < NEAR),
                                faces[j])
            faces[j] = np.union1d(faces[j], near)
            outside = outside or bool(near.size and depth[:, near].min() < 0)
        if not outside:
            return (Y, maps, found[1]) if least else (Y, maps)


def _triangle_profile(u):
    """The time (fraction of the move) at which a rest-to-rest move at
    constant acceleration, then deceleration, has covered the fraction u
    of its length."""
    u = np.clip(u, 0.0, 1.0)
    return np.where(u <= 0.5, np.sqrt(u / 2), 1.0 - np.sqrt((1.0 - u) / 2))


def shortest(attempt, low, high, limit):
    """attempt(scale) (None where infeasible) at the smallest feasible scale
    above ``low`` to PRECISION, ``high`` doubled until feasible (None past
    ``limit``)."""
    best = attempt(high)
    while best is None:
        if high > limit:
            return None
        low, high = high, 2.0 * high
        best = attempt(high)
    while high - low > PRECISION * high:
        middle = 0.5 * (low + high)
        found = attempt(middle)
        if found is None:
            low = middle
        else:
            best, high = found, middle
    return best


def _least_scale(least, scale, limit):
    """The smallest common scale (to PRECISION) of the phase durations at
    which the bounds hold, from least(scale) = (durations, control points,
    rho) (rho: the least factor of the bounds feasible there) or None (no
    plan inside the regions there: the scale doubles): secant steps on
    log rho against log scale (rho falls as scale^-2 where the lean bound
    holds the move, faster where its rate or acceleration does), at most
    STEPS.  Returns (durations, control points) at rho <= 1, or None (no
    such scale up to ``limit``); PlanningError if STEPS steps end below
    ``limit`` with no scale at rho <= 1."""
    best, seen, rho = None, [], None
    for _ in range(STEPS):
        if scale > limit:
            return best
        found = least(scale)
        if found is None:
            scale *= 2.0
            continue
        rho = max(found[2], 1e-12)
        if rho <= 1.0:
            best = found[:2]
            if rho >= 1.0 - 2.0 * PRECISION:
                return best
        seen.append((np.log(scale), np.log(rho)))
        power = 2.0
        if len(seen) > 1 and seen[-1][0] != seen[-2][0]:
            power = np.clip((seen[-2][1] - seen[-1][1])
                            / (seen[-1][0] - seen[-2][0]), 2.0, 4.0)
        scale *= max(0.5, rho**(1.0 / power)) * (1.0 + 0.5 * PRECISION)
    if best is None:
        raise PlanningError(
            f"the convex stage's search on the duration scale found no "
            f"scale within the bounds in {STEPS} steps (the last at "
            f"{scale:g}, its least bound factor {rho})")
    return best


def _maps(p, gains, layout, durations, points):
    h = durations[layout.segment_phase] / layout.counts[layout.segment_phase]
    return FlatMaps(p, gains, np.concatenate([[0.0], np.cumsum(h)]), points)


def _peak_points(p, gains, layout, regions, faces, limits, durations, Y):
    """FlatMaps' points at the peaks of the plan (durations, Y): on each
    of the STRETCHES equal stretches of each segment, where the lean and
    the rate magnitudes and each constrained face's row are largest (of
    PEAK_POINTS; the lean and rate peaks above PEAK_SLACK of their bounds
    only); the region rows' points, shared by their phase's faces, also at
    the stretches' starts."""
    S, K = STRETCHES, layout.K
    dense, window = stretch_grid(S)
    maps = _maps(p, gains, layout, durations, _every(K, dense))

    def peaks(values):            # (..., K, dense) -> fractions (..., K, S)
        return peak_fractions(values[..., window], np.arange(S), S)

    segments = np.repeat(np.arange(K), S)
    points = []
    for matrix, bound in ((maps.lean, limits.max_lean),
                          (maps.rate, limits.max_lean_rate)):
        values = np.sum((matrix @ Y.T)**2, axis=1).reshape(K, -1)
        near = values[:, window].max(axis=-1).ravel() > (PEAK_SLACK
                                                         * bound)**2
        points.append((segments[near], peaks(values).ravel()[near]))
    position = (maps.position @ Y.T).reshape(K, -1, 2)
    pairs = []
    for j, region in enumerate(regions):
        phase = np.flatnonzero(layout.segment_phase == j)
        found = np.concatenate([peaks(np.einsum(
            "kdq,fq->fkd", position[phase], region.A[faces[j]])),
            np.broadcast_to(np.arange(S) / S, (1, phase.size, S))])
        pairs.append(np.unique(np.stack(np.broadcast_arrays(
            phase[:, None], found), axis=-1).reshape(-1, 2), axis=0))
    pairs = np.vstack(pairs)
    points.append((pairs[:, 0].astype(int), pairs[:, 1]))
    return points


def _redistributed(p, gains, layout, regions, faces, start, goal, via,
                   limits, points, budget, durations, Y, tf_bounds, gain):
    """Sequential convex steps on the phase durations from a feasible
    (durations, Y): the first-order change of every row in each duration
    (finite differences of the Rows at the solution) joins the program,
    the total time its cost, each change within a trust region; a step is
    kept if the program at its durations is feasible (the region then a
    fifth of each duration), else the region halves (the program at the
    same durations reused).  Returns the last feasible (durations, Y)."""
    args = (layout, regions, faces, start, goal, via, limits)
    trust = 0.1 * durations
    rows = None
    for _ in range(STEPS):
        if rows is None:
            rows = Rows(_maps(p, gains, layout, durations, points), *args)
            y = Y.ravel()
            slopes = [[], [], []]
            for j in range(layout.M):
                step = 1e-6 * durations[j]
                moved = Rows(_maps(p, gains, layout, durations + step
                                   * np.eye(layout.M)[j], points), *args)
                for k, name in enumerate("EGC"):
                    slopes[k].append((getattr(moved, name)
                                      - getattr(rows, name)) @ y / step)
            slopes = [np.stack(s, axis=-1) for s in slopes]
        trust = np.minimum(trust, durations - tf_bounds[0] / layout.M)
        found = rows.solve(budget, slopes, trust)
        if found is None or found[1].sum() > -gain * durations.sum():
            break
        # At the boundary of the feasible set a first-order step leaves it
        # by its second-order error: a uniform stretch of a quarter of the
        # predicted gain brings it back.
        candidate = (durations + found[1]) * (
            1.0 - 0.25 * found[1].sum() / (durations + found[1]).sum())
        constrained = sum(f.size for f in faces)
        solution = _feasible(p, gains, layout, regions, faces, candidate,
                             start, goal, via, limits, points, budget)
        if solution is None:
            trust = 0.5 * trust
            if sum(f.size for f in faces) != constrained:
                rows = None
        else:
            durations, Y = candidate, solution[0]
            trust = 0.2 * durations
            rows = None
    return durations, Y


def flat_plan(p, layout, regions, waypoints, via, limits, samples, budget,
              tf_bounds):
    """The convex stage: the shortest common scale (to PRECISION) of the
    phase durations in the shares of a rest-to-rest move at constant
    acceleration (_least_scale), then sequential convex steps
    redistributing them (_redistributed).  Returns (the decision vector
    of CorridorLayout: phi'' knot values deg/s^2 and durations s; the
    constrained faces of each region).  Raises PlanningError if no scale
    up to tf_bounds[1] is feasible or the budget is spent."""
    start, goal = waypoints[0], waypoints[-1]
    gains = linear_ball_acceleration(p)
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    share = np.diff(_triangle_profile(np.cumsum(np.concatenate(
        [[0.0], lengths])) / max(lengths.sum(), 1e-12)))
    faces = [np.flatnonzero(np.min(r.b - waypoints[j:j + 2] @ r.A.T,
                                   axis=0) < NEAR)
             for j, r in enumerate(regions)]

    every = _every(layout.K, samples)

    def least(scale):
        durations = np.maximum(scale * share, tf_bounds[0] / layout.M)
        found = _feasible(p, gains, layout, regions, faces, durations,
                          start, goal, via, limits, every, budget, True)
        return None if found is None else (durations, found[0], found[2])

    # A rest-to-rest straight move of length L under the lean bound takes
    # about 2 sqrt(L / (r gain max_lean)).
    best = _least_scale(least, 2.0 * np.sqrt(max(
        lengths.sum(), 1e-6) / (p.r * abs(gains[0]) * limits.max_lean)),
        tf_bounds[1])
    if best is None:
        raise PlanningError(
            f"no move through the corridor of {layout.M} regions within "
            f"{tf_bounds[1]:g} s for the upright linearization")
    args = (p, gains, layout, regions, faces, start, goal, via, limits)
    durations, Y = _redistributed(*args, every, budget, *best, tf_bounds,
                                  GAIN)
    for _ in range(PEAK_ROUNDS):
        points = _peak_points(p, gains, layout, regions, faces, limits,
                              durations, Y)
        # Stretched uniformly by s, the plan's lean falls as 1 / s^2 and its
        # rate as 1 / s^3 at the same fractions of the segments: the first
        # stretch tried brings both within their bounds at the peaks.
        maps = _maps(p, gains, layout, durations, points)
        least = max([1.0] + [
            (np.linalg.norm(matrix @ Y.T, axis=1).max() / bound)**(1 / power)
            for matrix, bound, power in (
                (maps.lean, limits.max_lean, 2),
                (maps.rate, limits.max_lean_rate, 3)) if matrix.size])
        if least <= 1.0 + PEAK_STRETCH:
            break
        for stretch in least * (1.0 + np.array([0.0, 1e-3, 4e-3, 1.6e-2,
                                                 6.4e-2])):
            found = _feasible(*args[:5], stretch * durations, *args[5:],
                              points, budget)
            if found is not None:
                durations, Y = _redistributed(
                    *args, points, budget, stretch * durations, found[0],
                    tf_bounds, PEAK_GAIN)
                break
        else:
            break  # no stretch tried is feasible: the plan stays as it is
    maps = _maps(p, gains, layout, durations, every)
    return np.concatenate([(maps.knot_accel @ Y.T).T.ravel() / DEG,
                           durations]), faces
