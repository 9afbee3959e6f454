"""Faster motion beyond the sech class (the paper's Sec. VIII future work):
free-form body-angle profiles planned for minimum time.

The body angle is planned in the "shape-accelerated" form: its
acceleration phi'' is the decision (piecewise linear in time on N uniform
segments, so phi is an exact piecewise cubic), and Eq. 8 gives the ball's.
The ball's terminal state is the same quadrature (Eq. 11) as the sech
planners use, so the terminal conditions are exact equalities; the lean,
lean-rate and torque (Eq. 14, with friction) bounds are enforced at
parabola-refined local maxima on a dense grid and checked afterwards on a
denser one.
"""

import dataclasses

import numpy as np

from pydrake.solvers import MathematicalProgram

from ballbot_drake.model import (
    BallbotParameters, PAPER_MAX_LEAN, dynamics)
from ballbot_drake.planning.ball import (
    ball_acceleration_on_shape, planned_torque, quadrature_grid,
    terminal_ball_state, torque_on_grid)
from ballbot_drake.planning.body import FreeformBodyTrajectory, freeform_shape
from ballbot_drake.planning.checks import (
    MAX_ANGLE, PlanningError, check_finite_value, check_limits,
    check_positive, check_terminal,
    check_tf_bounds, format_deg)
from ballbot_drake.planning.plans import (
    PlanarPlan, PlaneResult, PlaneState, SolveInfo, make_planar_plan)
from ballbot_drake.planning.static import plan_static_move
from ballbot_drake.planning.complex_step import SmoothFunction
from ballbot_drake.planning.toolkit import (
    PEAKS, SolveBudget, bound_violations, peak_rows, solve,
    tightened_bounds)

_DEG = np.pi / 180.0


@dataclasses.dataclass(frozen=True)
class FreeformPlan(PlaneResult):
    """A free-form move in one plane: its PlanarPlan, the limits asked for
    and the worst violations on a dense grid after solving."""
    plane: PlanarPlan
    tf: float
    t0: float
    info: SolveInfo
    limits: dict
    worst_violation: dict

    def to_dict(self):
        return {
            "profile": "free",
            "tf_s": float(self.tf - self.t0),
            "terminal_position_error_rad": self.terminal_position_error,
            "terminal_velocity_error_rad_per_s":
                self.terminal_velocity_error,
            "peak_lean_deg": float(np.degrees(self.peak_lean)),
            "peak_torque_Nm": self.peak_torque,
            "worst_violation": self.worst_violation,
            "solver": self.info.solver,
            "iterations": self.info.iterations,
            "solve_time_s": self.info.solve_time,
        }


@dataclasses.dataclass(frozen=True)
class FreeformLimits:
    """The bounds of a free-form move: |phi| <= max_lean (rad), |phidot|
    <= max_lean_rate (rad/s), |phi''| <= max_lean_accel (rad/s^2), |tau|
    <= max_torque (N m, optional)."""
    max_lean: float = PAPER_MAX_LEAN
    max_lean_rate: float = np.radians(2.0)
    max_lean_accel: float = np.radians(5.0)
    max_torque: float = None

    def check(self):
        check_limits(self)

    def as_dict(self):
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class _Goal:
    """Where a free-form move ends: ball angle and rate, lean and rate."""
    theta: float
    thetadot: float
    phi: float
    phidot: float


class _FreeformRows:
    """F(Z) of the free-form program, Z = [phi'' knots (deg/s^2), tf]:
    4 terminal residuals, the lean (deg) and lean rate (deg/s) at the lean
    points, and, with a torque bound, tau^2 at its PEAKS largest maxima."""

    def __init__(self, p, start, goal, N, friction, velocity_scale,
                 with_torque):
        self.p, self.start, self.goal, self.N = p, start, goal, N
        self.friction, self.velocity_scale = friction, velocity_scale
        self.with_torque = with_torque
        self.grid = quadrature_grid(N * 4, 8)
        # Lean and rate rows: 4 points per segment (the post-solve dense
        # check tightens the bounds if the cubic pieces bulge between
        # them).
        self.lean_s = np.linspace(0.0, 1.0, 4 * N + 1)

    def profile(self, U, T, s):
        """phi, phi', phi'' (s-derivatives) at s for rows U (rad/s^2)."""
        return freeform_shape(U, T, s, self.start.phi, self.start.phidot)

    def __call__(self, Z):
        N, p, grid, start, goal = (self.N, self.p, self.grid, self.start,
                                   self.goal)
        U = Z[:, :N + 1] * _DEG
        T = Z[:, N + 1:N + 2]
        phi, dphi, ddphi = self.profile(U, T, grid.s)
        phidot, phiddot, trig, f = ball_acceleration_on_shape(
            p, phi, dphi, ddphi, T)
        theta_f, thetadot_f = terminal_ball_state(
            grid, f, T, start.theta, start.thetadot)
        end_phi, end_dphi, _ = self.profile(U, T, np.array([1.0]))
        rows = [(theta_f - goal.theta)[:, None],
                (thetadot_f - goal.thetadot)[:, None],
                end_phi - goal.phi, end_dphi / T - goal.phidot]
        lean_phi, lean_dphi, _ = self.profile(U, T, self.lean_s)
        rows.append(lean_phi / _DEG)
        rows.append(lean_dphi / T / _DEG)
        if self.with_torque:
            tau = torque_on_grid(p, grid, phi, phidot, phiddot, trig, f, T,
                                 start.thetadot, self.friction,
                                 self.velocity_scale)
            rows.append(peak_rows(tau**2, PEAKS))
        return np.concatenate(rows, axis=1)


def _freeform_program(rows, bounds, max_lean_accel, tf_bounds, budget=None):
    """The min-time program under bounds = [lean, rate, torque]:
    (prog, z, function); its evaluations stop once ``budget`` is spent."""
    N = rows.N
    L = rows.lean_s.size
    lean_bound, rate_bound, torque_bound = bounds
    function = SmoothFunction(rows, budget)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(N + 2, "z")
    prog.AddLinearCost([1.0], 0.0, [z[N + 1]])
    prog.AddBoundingBoxConstraint(tf_bounds[0], tf_bounds[1], z[N + 1])
    # phi'' is piecewise linear: bounded at the knots, bounded everywhere.
    prog.AddBoundingBoxConstraint(-max_lean_accel / _DEG,
                                  max_lean_accel / _DEG, z[:N + 1])
    prog.AddConstraint(function.view(slice(0, 4)), np.zeros(4),
                       np.zeros(4), z)
    row = 4
    for bound in (lean_bound, rate_bound):
        prog.AddConstraint(function.view(slice(row, row + L)),
                           np.full(L, -bound / _DEG),
                           np.full(L, bound / _DEG), z)
        row += L
    if rows.with_torque:
        prog.AddConstraint(function.view(slice(row, row + PEAKS)),
                           np.zeros(PEAKS), np.full(PEAKS, torque_bound**2),
                           z)
    return prog, z, function


def _dense_peaks(body, parameters, ball, friction, velocity_scale):
    """max |phi|, |phidot| and |tau| (Eq. 14) on 20001 points."""
    t = np.linspace(body.t0, body.tf, 20001)
    phi, phidot, _ = body.evaluate(t)
    tau = planned_torque(parameters, body, ball, t, friction, velocity_scale)
    return (float(np.max(np.abs(phi))), float(np.max(np.abs(phidot))),
            float(np.max(np.abs(tau))))


def _solve_once(rows, bounds, limits, tf_bounds, method, other, guess,
                feasibility_tolerance, budget):
    """One solve under ``bounds``, then with the ``other`` solver from the
    same start if it fails (and the budget is not spent).  Returns
    (result, seconds, status, evaluations, z, the method that solved, the
    other left)."""
    prog, z, function = _freeform_program(
        rows, bounds, limits.max_lean_accel, tf_bounds, budget)
    result, elapsed, status = solve(prog, method, guess,
                                    feasibility_tolerance, budget=budget)
    evaluations = function.evaluations
    if not result.is_success() and other is not None:
        first = status
        method, other = other, None
        prog, z, function = _freeform_program(
            rows, bounds, limits.max_lean_accel, tf_bounds, budget)
        result, spent, status = solve(prog, method, guess,
                                      feasibility_tolerance, budget=budget)
        elapsed += spent
        evaluations += function.evaluations
        status = f"{first}; then {method}: {status}"
    return result, elapsed, status, evaluations, z, method, other


def _check_freeform_request(theta_start, theta_target, thetadot_target,
                            phif, phidotf, limits, friction,
                            friction_velocity_scale, num_segments):
    if theta_target is None:
        raise ValueError("theta_target is required")
    for name, value in (("theta_start", theta_start),
                        ("theta_target", theta_target),
                        ("thetadot_target", thetadot_target),
                        ("phif", phif), ("phidotf", phidotf)):
        check_finite_value(name, value, MAX_ANGLE)
    limits.check()
    check_positive("friction_velocity_scale", friction_velocity_scale,
                   allow_none=False)
    dynamics.check_friction_model(friction)
    if num_segments < 4:
        raise ValueError(f"num_segments must be >= 4, got {num_segments}")


def plan_freeform_move(parameters=None, theta_start=0.0, theta_target=None,
                       *, start=None, thetadot_target=0.0, phif=0.0,
                       phidotf=0.0, max_lean=PAPER_MAX_LEAN,
                       max_lean_rate=np.radians(2.0),
                       max_lean_accel=np.radians(5.0), max_torque=None,
                       num_segments=24, tf_bounds=(0.5, 120.0),
                       method="ipopt", friction="coulomb", t0=0.0,
                       terminal_tolerance=1e-6, warm_start=True,
                       feasibility_tolerance=1e-9,
                       friction_velocity_scale=(
                           dynamics.DEFAULT_FRICTION_VELOCITY_SCALE),
                       max_solve_time_s=30.0, max_iterations=None):
    """The shortest move of one plane from ``start`` (a PlaneState;
    default at rest at theta_start) to the ball angle ``theta_target``
    (rad) and rate ``thetadot_target``, ending with lean ``phif`` and rate
    ``phidotf``, with the FreeformLimits |phi| <= max_lean (rad), |phidot|
    <= max_lean_rate (rad/s), |phi''| <= max_lean_accel (rad/s^2) and
    |tau| <= max_torque (N m, Eq. 14 with friction, optional).  Decision
    variables: the N + 1 knot accelerations of phi and the duration, in a
    MathematicalProgram; warm-started from the sech plan under the same
    lean bound.  IPOPT is the default here (SNOPT, selectable, often
    declares this problem infeasible from the sech warm start); the other
    solver is tried when the first fails.

    terminal_tolerance: the largest terminal errors (rad, rad/s) of the
    replayed plan that is returned; feasibility_tolerance: the solver's.
    max_solve_time_s: the time budget (s, wall clock) of all the solves
    (IPOPT's max_cpu_time and max_wall_time, SNOPT's "Time limit");
    max_iterations: the solver's iteration limit (IPOPT max_iter, SNOPT
    major iterations; None: their defaults).
    Returns a FreeformPlan; raises ValueError for bad input and
    PlanningError when no plan is found (or the budget is spent)."""
    p = BallbotParameters() if parameters is None else parameters
    limits = FreeformLimits(max_lean, max_lean_rate, max_lean_accel,
                            max_torque)
    _check_freeform_request(theta_start, theta_target, thetadot_target,
                            phif, phidotf, limits, friction,
                            friction_velocity_scale, num_segments)
    budget = SolveBudget(max_solve_time_s, max_iterations,
                         what="the free-form plan")
    start = start or PlaneState(theta=float(theta_start))
    N = int(num_segments)
    tf_min, tf_max = check_tf_bounds(tf_bounds)
    rows = _FreeformRows(p, start, _Goal(theta_target, thetadot_target,
                                         phif, phidotf), N, friction,
                         friction_velocity_scale, max_torque is not None)
    guess = _initial_guess(p, start, theta_target, max_lean, N, tf_bounds,
                           warm_start, friction)
    bounds = [max_lean, max_lean_rate, max_torque]
    total_time, total_evaluations = 0.0, 0
    other = {"ipopt": "snopt", "snopt": "ipopt"}.get(method)
    for _ in range(4):
        result, elapsed, status, evaluations, z, method, other = \
            _solve_once(rows, bounds, limits, (tf_min, tf_max), method,
                        other, guess, feasibility_tolerance, budget)
        total_time += elapsed
        total_evaluations += evaluations
        if not result.is_success():
            raise PlanningError(
                f"no free-form plan from theta = {start.theta:g} to "
                f"{theta_target:g} rad with max_lean = "
                f"{format_deg(max_lean)}, max_lean_rate = {max_lean_rate}, "
                f"max_torque = {max_torque}, tf in [{tf_min}, {tf_max}] s: "
                f"{method} reports {result.get_solution_result()} "
                f"({status})")
        zs = result.GetSolution(z)
        body = FreeformBodyTrajectory(zs[:N + 1] * _DEG, t0 + zs[N + 1],
                                      t0=t0, phi0=start.phi,
                                      phidot0=start.phidot)
        plane = make_planar_plan(p, body, start.theta, start.thetadot,
                                 theta_target, thetadot_target, friction,
                                 friction_velocity_scale)
        peaks = _dense_peaks(body, p, plane.ball, friction,
                             friction_velocity_scale)
        violation = bound_violations(peaks, limits)
        bounds = tightened_bounds(bounds, peaks, limits)
        if bounds is None:
            break
        budget.check("tightening its bounds")
        guess = zs
    check_terminal(plane, terminal_tolerance, method)
    info = SolveInfo(solver=method, iterations=total_evaluations,
                     solve_time=total_time, status=status)
    return FreeformPlan(plane=plane, tf=body.tf, t0=t0, info=info,
                        limits=limits.as_dict(), worst_violation=violation)


def _initial_guess(p, start, theta_target, max_lean, N, tf_bounds,
                   warm_start, friction):
    """Knot accelerations (deg/s^2) and duration from the sech plan under
    the same lean bound (for a static start), else a symmetric bang."""
    if warm_start and start.phi == 0 and start.phidot == 0 \
            and start.thetadot == 0:
        try:
            sech = plan_static_move(p, start.theta, theta_target,
                                    max_lean=max_lean, friction=friction,
                                    tf_bounds=tf_bounds)
            T = sech.tf - sech.t0
            t = sech.t0 + T * np.linspace(0.0, 1.0, N + 1)
            accelerations = sech.body.derivative(t, 2)
            return np.concatenate([accelerations / _DEG, [T]])
        except (PlanningError, ValueError):
            pass
    T = float(np.clip(10.0, *tf_bounds))
    return np.concatenate([np.zeros(N + 1), [T]])

