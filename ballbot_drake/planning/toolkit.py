"""The shared program toolkit of the MathematicalProgram planners
(static, waypoints, freeform, corridor): the batched shape basis and plane
model (terminal state, lean and torque at the quadrature nodes as
closed-form functions of the trajectory parameters), smooth stand-ins for
peaks, the one solve every planner calls (solver set-up, silencing, time
and iteration budget, fallback), the paper's Eq. 10 cost and the
small-angle initial guess.  The complex-step Jacobians are in
planning.complex_step.
"""

import contextlib
import functools
import logging
import numbers
import os
import sys
import threading
import time

import numpy as np

from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

from ballbot_drake.model import dynamics
from ballbot_drake.planning.ball import (
    as_column, as_row, ball_acceleration_on_shape, planner_grid,
    terminal_ball_state, torque_on_grid)
from ballbot_drake.planning.body import (
    DEFAULT_K, sech_basis, spline_sech_basis)
from ballbot_drake.planning.checks import (
    MAX_DURATION, PlanningError, check_positive)

METHODS = ("snopt", "ipopt", "nelder-mead")

#: How many local maxima of lean^2 or tau^2 are constrained.
PEAKS = 8

#: The solvers' default feasibility tolerance (SNOPT's major and minor
#: feasibility, IPOPT's constr_viol_tol): the terminal equalities are met
#: to it.
FEASIBILITY_TOLERANCE = 1e-12


class ShapeBasis:
    """Eq. 9 / Eq. 12 on fixed points s as matrix products: both are
    linear in c = [a1, a2, phi0, T phidot0, phif, T phidotf], so
    phi^(d) = c @ B_d with B_d precomputed (parameters scalars or (m, 1)
    columns, possibly complex).  Eq. 9's B_d is body.sech_basis, Eq. 12's
    body.spline_sech_basis."""

    def __init__(self, s, k):
        self.s = s
        g = sech_basis(s, k)
        self.sech_basis = [np.asarray(g[d]) for d in range(3)]
        self.spline_basis = spline_sech_basis(s, k)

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
        """Eq. 9: (phi, dphi/ds, d2phi/ds2) on the points."""
        c, batched = self._coefficients([a1, a2])
        return self._apply(c, batched, self.sech_basis)

    def spline(self, a1, a2, T, phi0, phidot0, phif, phidotf):
        """Eq. 12 (body.spline_sech_shape) on the points."""
        c, batched = self._coefficients(
            [a1, a2, phi0, times(phidot0, T), phif, times(phidotf, T)])
        return self._apply(c, batched, self.spline_basis)

    def angle(self, spline, a1, a2, T=None, phi0=None, phidot0=None,
              phif=None, phidotf=None):
        """phi alone, lazily: (its first row on every point, a function of
        point indices giving the whole batch (m, len(indices)) there);
        parameters as sech / spline, batched (m, 1)."""
        if spline:
            c, _ = self._coefficients(
                [a1, a2, phi0, times(phidot0, T), phif,
                 times(phidotf, T)])
            B = self.spline_basis[0]
        else:
            c, _ = self._coefficients([a1, a2])
            B = self.sech_basis[0]
        return c[0].real @ B, lambda columns: c @ B[:, columns]


@functools.lru_cache(maxsize=32)
def shape_basis(grid, k):
    """The ShapeBasis on a QuadratureGrid's nodes (shared)."""
    return ShapeBasis(grid.s, k)


class LeanGrid:
    """Dense points in s where a lean bound is enforced (through the
    parabola-refined local maxima, peak_rows)."""

    def __init__(self, k):
        self.s = np.union1d(np.linspace(0.0, 1.0, 801), [0.25, 0.75])
        self.size = self.s.size
        self.basis = ShapeBasis(self.s, k)


@functools.lru_cache(maxsize=8)
def lean_grid(k):
    """The shared LeanGrid for sech width parameter k."""
    return LeanGrid(k)


def times(a, b):
    """a * b for scalars or (m, 1) columns (the product stays a column)."""
    return np.asarray(a) * np.asarray(b)


def first_real(x):
    """The real part of x's first entry, as a float."""
    return float(np.real(np.asarray(x).ravel()[0]))


class PlaneModel:
    """One plane's motion as a function of its body-trajectory parameters
    (Eq. 9, or Eq. 12 with ``spline``) on a QuadratureGrid: the Eq. 11
    terminal state and, on request, the Eq. 14 torque at the nodes and its
    effort int tau^2 dt."""

    def __init__(self, parameters, grid, friction, theta0, thetadot0,
                 k=DEFAULT_K, phi0=0.0, phidot0=0.0, spline=False,
                 velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
        self.p = parameters
        self.grid = grid
        self.friction = friction
        self.velocity_scale = velocity_scale
        self.theta0, self.thetadot0 = theta0, thetadot0
        self.phi0, self.phidot0 = phi0, phidot0
        self.k = k
        self.spline = spline
        self.basis = shape_basis(grid, k)

    def _start_lean(self, start):
        """(phi0, phidot0): the model's own, or ``start``'s as columns."""
        if start is None:
            return self.phi0, self.phidot0
        return as_column(start[2]), as_column(start[3])

    def angle(self, a1, a2, T, phif=0.0, phidotf=0.0, basis=None,
              start=None):
        """phi alone on ``basis``'s points, lazily (ShapeBasis.angle)."""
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
        phidot, phiddot, trig, f = ball_acceleration_on_shape(
            self.p, phi, dphi, ddphi, T)
        theta_f, thetadot_f = terminal_ball_state(grid, f, T, theta0,
                                                  thetadot0)
        out = {"phi": phi, "thetadot_f": thetadot_f, "theta_f": theta_f}
        if torque:
            tau = torque_on_grid(self.p, grid, phi, phidot, phiddot, trig, f,
                                 T, thetadot0, self.friction,
                                 self.velocity_scale)
            out["tau"] = tau
            out["effort"] = as_row(T) * grid.integral(tau**2)
        return out


#: Points per stretch (one of a segment's equal parts) on which a row's
#: peak is sought.
PEAK_POINTS = 16


def stretch_grid(stretches):
    """The fractions of a segment on which the peaks of its ``stretches``
    equal stretches are sought (PEAK_POINTS + 1 points each, the ends
    shared), and each stretch's indices into them (stretches,
    PEAK_POINTS + 1)."""
    dense = np.linspace(0.0, 1.0, stretches * PEAK_POINTS + 1)
    return dense, (PEAK_POINTS * np.arange(stretches)[:, None]
                   + np.arange(PEAK_POINTS + 1))


def peak_fractions(values, stretch, stretches):
    """The fractions of their segments at which rows with ``values``
    (..., PEAK_POINTS + 1) on their stretch (index ``stretch`` of the
    ``stretches`` of stretch_grid) are largest."""
    return (PEAK_POINTS * stretch + np.argmax(values, axis=-1)) / (
        PEAK_POINTS * stretches)


def peak_rows(values, count):
    """Smooth stand-ins for max over a dense grid: the parabola-refined
    values at the ``count`` largest local maxima of each row of ``values``
    (m, L) (end points count as maxima), chosen from the real part of the
    first row, so that complex-step perturbations of one batch share them.
    Returns (m, count)."""
    return sparse_peak_rows(values[0].real, lambda columns:
                            values[:, columns], count)


def _largest_maxima(real, count):
    """Indices of the ``count`` largest local maxima of ``real`` (end
    points included; repeated when there are fewer)."""
    L = real.size
    interior = np.flatnonzero((real[1:-1] >= real[:-2])
                              & (real[1:-1] > real[2:])) + 1
    candidates = np.concatenate([[0, L - 1], interior])
    order = candidates[np.argsort(-real[candidates], kind="stable")]
    chosen = order[:count]
    if chosen.size < count:
        chosen = np.concatenate([chosen, np.full(count - chosen.size,
                                                 chosen[0])])
    return chosen


def sparse_peak_rows(first_row, values_at, count):
    """peak_rows without the whole batch: ``first_row`` (L,) is the real
    first row, ``values_at(columns)`` returns the batch (m, len(columns))
    on the columns the refinement needs (the chosen maxima and their
    neighbours), so a batch is evaluated on a few columns, not all L."""
    L = first_row.size
    chosen = _largest_maxima(first_row, count)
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


#: The default wall-time budget (s) of a plan's solves (the corridor
#: planner's, and of a solve whose planner sets none).
DEFAULT_SOLVE_TIME_S = 600.0


class SolveBudget:
    """A planner's time (s, wall clock from creation; its parameter
    ``name``) and solver iteration budget (``max_iterations``, an integer
    >= 1 or None), both checked (ValueError); ``check(detail)`` raises
    PlanningError naming ``what`` and the budget once the time is spent."""

    def __init__(self, seconds, max_iterations=None, name="max_solve_time_s",
                 what="the plan"):
        check_positive(name, seconds, allow_none=False, limit=MAX_DURATION)
        if max_iterations is not None and (
                isinstance(max_iterations, bool) or not isinstance(
                    max_iterations, numbers.Integral) or max_iterations < 1):
            raise ValueError(f"max_iterations must be an integer >= 1 or "
                             f"None, got {max_iterations!r}")
        self.seconds, self.max_iterations = float(seconds), max_iterations
        self.name, self.what = name, what
        self._start = time.perf_counter()

    def spent(self):
        return time.perf_counter() - self._start

    def remaining(self):
        """Seconds left (at least 1 ms: the solvers refuse 0)."""
        return max(1e-3, self.seconds - self.spent())

    def is_spent(self):
        return self.spent() >= self.seconds

    def check(self, detail, cause=None):
        if self.is_spent():
            raise PlanningError(
                f"{self.what} ({detail}) exceeded its time budget "
                f"{self.name} = {self.seconds:g} s (spent "
                f"{self.spent():.3g} s); raise {self.name} or simplify the "
                f"request") from cause


def _solver_with_options(method, feasibility_tolerance,
                         optimality_tolerance, ipopt_tolerance, budget,
                         qp_iterations=None, derivative_linesearch=False,
                         major_iterations=None):
    """The solver and its options, bounded by ``budget``'s remaining time
    and its iteration limit (None: the solver's default); SNOPT's major
    iterations at most ``major_iterations`` too, its minor iterations per
    QP subproblem at most ``qp_iterations`` (None: its default, 500), its
    line search the derivative one where ``derivative_linesearch``."""
    time_limit, max_iterations = budget.remaining(), budget.max_iterations
    if method == "snopt":
        max_iterations = min(filter(None, (max_iterations,
                                           major_iterations)), default=None)
        solver = SnoptSolver()
        options = SolverOptions()
        sid = solver.solver_id()
        options.SetOption(sid, "Major feasibility tolerance",
                          feasibility_tolerance)
        options.SetOption(sid, "Major optimality tolerance",
                          optimality_tolerance)
        options.SetOption(sid, "Minor feasibility tolerance",
                          feasibility_tolerance)
        # SNOPT's derivative line search stalls (info 41) once the
        # terminal residual is at round-off; the non-derivative one does not.
        options.SetOption(sid, "Derivative linesearch" if derivative_linesearch
                          else "Nonderivative linesearch", 0)
        # No gradient check at the start (it costs an evaluation; the
        # complex-step Jacobians are tested against central differences).
        options.SetOption(sid, "Verify level", -1)
        options.SetOption(sid, "Time limit", float(time_limit))
        # The minor (QP) iterations are bounded by the time limit only: on
        # a long corridor SNOPT's default stops a converging solve (info 31).
        options.SetOption(sid, "Iterations limit", 2**31 - 1)
        if qp_iterations is not None:
            options.SetOption(sid, "Minor iterations limit",
                              int(qp_iterations))
        if max_iterations is not None:
            options.SetOption(sid, "Major iterations limit",
                              int(max_iterations))
    elif method == "ipopt":
        solver = IpoptSolver()
        options = SolverOptions()
        sid = solver.solver_id()
        options.SetOption(sid, "tol", ipopt_tolerance)
        options.SetOption(sid, "constr_viol_tol", feasibility_tolerance)
        options.SetOption(sid, "print_level", 0)
        options.SetOption(sid, "sb", "yes")  # no banner
        options.SetOption(sid, "max_cpu_time", float(time_limit))
        options.SetOption(sid, "max_wall_time", float(time_limit))
        if max_iterations is not None:
            options.SetOption(sid, "max_iter", int(max_iterations))
    else:
        raise ValueError(f"unknown method {method!r}; expected one of "
                         f"{METHODS}")
    if not solver.available():
        raise PlanningError(f"solver {method} is not available")
    return solver, options


class _DrakeLogCollector(logging.Filter):
    """Folds the "drake" logger's records, while this thread solves, into
    the solve's messages instead of the log (other threads' pass)."""

    local = threading.local()

    def filter(self, record):
        messages = getattr(self.local, "messages", None)
        if messages is None:
            return True
        messages.append(record.getMessage())
        return False


_LOG = _DrakeLogCollector()
logging.getLogger("drake").addFilter(_LOG)

# File descriptor 1 goes to /dev/null while any thread solves (SNOPT and
# IPOPT print there, e.g. "XXX Singular basis"); counted under a lock, so
# concurrent solves neither race nor restore it early.
_STDOUT_LOCK = threading.Lock()
_stdout = {"solves": 0, "saved": None}

# Drake does not document IpoptSolver (and its linear solver) as
# thread-safe; SnoptSolver is: one IPOPT solve at a time.
_IPOPT_LOCK = threading.Lock()


@contextlib.contextmanager
def quiet(messages):
    """Silences a solve on this thread (thread-safe): fd 1 to /dev/null
    while any thread is inside, and the "drake" logger's records of this
    thread appended to ``messages`` instead of logged."""
    with _STDOUT_LOCK:
        if _stdout["solves"] == 0:
            sys.stdout.flush()
            _stdout["saved"] = os.dup(1)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.close(devnull)
        _stdout["solves"] += 1
    outer = getattr(_LOG.local, "messages", None)
    _LOG.local.messages = messages
    try:
        yield
    finally:
        _LOG.local.messages = outer
        with _STDOUT_LOCK:
            _stdout["solves"] -= 1
            if _stdout["solves"] == 0:
                sys.stdout.flush()
                os.dup2(_stdout["saved"], 1)
                os.close(_stdout["saved"])


def _run(solver, method, prog, guess, options, budget):
    """solver.Solve, quiet; a KeyboardInterrupt (which Drake's SNOPT wraps
    in a RuntimeError) comes out as KeyboardInterrupt, an evaluation
    stopped by the budget as the budget's PlanningError."""
    messages = []
    try:
        with quiet(messages), (_IPOPT_LOCK if method == "ipopt"
                                else contextlib.nullcontext()):
            return solver.Solve(prog, guess, options), messages
    except RuntimeError as e:
        if "KeyboardInterrupt" in str(e):
            raise KeyboardInterrupt from e
        budget.check(f"stopped during the {method} solve", e)
        raise


def solve(prog, method, guess, feasibility_tolerance=FEASIBILITY_TOLERANCE,
          optimality_tolerance=1e-6, budget=None, *, ipopt_tolerance=1e-10,
          ipopt_after="stall", qp_iterations=None,
          derivative_linesearch=False, major_iterations=None):
    """Solves ``prog`` from ``guess`` with "snopt" or "ipopt", silenced
    (thread-safe) and within ``budget`` (a SolveBudget; default
    DEFAULT_SOLVE_TIME_S, the solvers' iteration limits): its time is the
    solver's time limit, and a solve that ends once it is spent raises
    PlanningError naming it.  Returns (result, wall time s, status text).
    IPOPT finishes from where SNOPT stopped when SNOPT stalls (info 41;
    ``ipopt_after="failure"``: whenever SNOPT fails short of its iteration
    limit, info 32, whose last iterate is returned); the status says
    so.  SNOPT's options: ``major_iterations``, its major iterations at
    most (and the budget's limit); ``qp_iterations``, its minor iterations
    per QP subproblem at most (None: its default);
    ``derivative_linesearch``, its line search uses the gradients (every
    evaluation computes them) rather than values only."""
    budget = budget or SolveBudget(DEFAULT_SOLVE_TIME_S,
                                   name="DEFAULT_SOLVE_TIME_S",
                                   what="the solve")
    solver, options = _solver_with_options(
        method, feasibility_tolerance, optimality_tolerance, ipopt_tolerance,
        budget, qp_iterations, derivative_linesearch, major_iterations)
    start = time.perf_counter()
    result, messages = _run(solver, method, prog, guess, options, budget)
    details = result.get_solver_details()
    status = (f"info {details.info}" if method == "snopt"
              else details.ConvertStatusToString())
    if messages and not result.is_success():
        status += "; " + " ".join(m.split("  Hint:")[0] for m in messages)
    if not result.is_success():
        budget.check(f"{method}: {status}")
    if method == "snopt" and not result.is_success() and (
            details.info == 41 or (ipopt_after == "failure"
                                   and details.info != 32)):
        # "Current point cannot be improved": SNOPT's line search stalls
        # near round-off or where the lean-peak rows switch; IPOPT, started
        # where SNOPT stopped, finishes the solve (the plan says so).
        retry, _, retry_status = solve(
            prog, "ipopt", result.GetSolution(), feasibility_tolerance,
            optimality_tolerance, budget, ipopt_tolerance=ipopt_tolerance)
        status = f"{status}; then ipopt: {retry_status}"
        result = retry
    return result, time.perf_counter() - start, status


def bound_violations(peaks, limits):
    """How far the dense peaks (lean rad, rate rad/s, torque N m) exceed
    ``limits`` (max_lean, max_lean_rate, max_torque; None: unbounded)."""
    lean, rate, torque = peaks
    return {
        "lean_deg": float(np.degrees(max(0.0, lean - limits.max_lean))),
        "lean_rate_deg_per_s": float(np.degrees(max(
            0.0, rate - limits.max_lean_rate)))
        if limits.max_lean_rate else 0.0,
        "torque_Nm": float(max(0.0, torque - limits.max_torque))
        if limits.max_torque else 0.0,
    }


def tightened_bounds(bounds, peaks, limits):
    """The program's bounds (lean, rate, torque) tightened where the dense
    peaks exceed ``limits`` by more than 1e-6 relative (None if none
    does)."""
    bounds = list(bounds)
    exceeded = False
    for i, (peak, limit) in enumerate(zip(peaks, (
            limits.max_lean, limits.max_lean_rate, limits.max_torque))):
        if limit is not None and peak > limit * (1 + 1e-6):
            bounds[i] = bounds[i] * limit / peak * (1 - 1e-6)
            exceeded = True
    return bounds if exceeded else None


def penalty_cost(position_error, velocity_error, T, weights):
    """Eq. 10, the paper's cost of a move of duration T:

        J = w1 (theta(tf) - target)^2 + w2 thetadot(tf)^2
            + int_0^tf (w3 t + w4 t^2) dt,

    weights = (w1, w2, w3, w4); floats or AutoDiffXd."""
    w1, w2, w3, w4 = weights
    return (w1 * position_error**2 + w2 * velocity_error**2
            + w3 * T**2 / 2 + w4 * T**3 / 3)


def static_guess(parameters, distance, max_lean=None, tf=None, k=DEFAULT_K):
    """An initial (a1, a2, tf) from the small-angle relation
    theta(tf) ~ kappa a T^2 of Eq. 9 with a2 = -a1 (rad, rad, s)."""
    p = parameters
    grid = planner_grid(k)
    model = PlaneModel(p, grid, "none", 0.0, 0.0, k)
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
