"""Faster motion beyond the sech class (the paper's Sec. VIII future work):
free-form body-angle profiles planned for minimum time.

The body angle is planned in the "shape-accelerated" form: its
acceleration phi'' is the decision (piecewise linear in time on N uniform
segments, so phi is an exact piecewise cubic), and Eq. 8 gives the ball's.
The ball's terminal state is the same quadrature as the sech planners use,
so the terminal conditions are exact equalities; the lean, lean-rate and
torque (Eq. 14, with friction) bounds are enforced at parabola-refined
local maxima on a dense grid and checked afterwards on a denser one.
"""

import dataclasses

import numpy as np

from pydrake.solvers import MathematicalProgram

from ballbot_drake.model import dynamics, scalar

from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning.core import (
    PlanarPlan, PlaneResult, PlaneState, PlanningError, QuadratureGrid,
    SolveInfo,
    _SmoothFunction, _as_column, _as_row, _check_positive, _fmt_deg,
    _peak_rows, _solve, make_planar_plan, plan_static_move)
from ballbot_drake.planning.body import (
    _BodyTrajectory, piecewise_polynomial_from_coefficients)


def _piecewise_linear_integrals(u, s, N):
    """For u (.., N+1) knot values of a piecewise-linear function on
    [0, 1] with N uniform segments, returns (f(s), F1(s), F2(s)) with F1 =
    int_0^s f and F2 = int_0^s F1, evaluated at the points s (shape (L,)),
    for each leading row of u (shape (..., L))."""
    h = 1.0 / N
    i = np.minimum((np.asarray(s) / h).astype(int), N - 1)
    local = np.asarray(s) - i * h
    u0, u1 = u[..., :-1], u[..., 1:]
    slope = (u1 - u0) / h
    # Per-segment end values of the integrals.
    seg_f1 = (u0 + u1) / 2 * h
    seg_f2_local = u0 * h**2 / 2 + slope * h**3 / 6
    F1_start = np.concatenate([np.zeros(u.shape[:-1] + (1,)),
                               np.cumsum(seg_f1, axis=-1)], axis=-1)[..., :-1]
    F2_start = np.zeros_like(F1_start)
    acc = np.zeros(u.shape[:-1])
    for k in range(1, N):
        acc = acc + F1_start[..., k - 1] * h + seg_f2_local[..., k - 1]
        F2_start[..., k] = acc
    a0, sl = u0[..., i], slope[..., i]
    f = a0 + sl * local
    F1 = F1_start[..., i] + a0 * local + sl * local**2 / 2
    F2 = (F2_start[..., i] + F1_start[..., i] * local + a0 * local**2 / 2
          + sl * local**3 / 6)
    return f, F1, F2


class FreeformBodyTrajectory(_BodyTrajectory):
    """phi(t) on [t0, tf] with phi'' piecewise linear through the knot
    accelerations ``accelerations`` (rad/s^2, N + 1 values at uniform
    knots), phi(t0) = phi0 and phidot(t0) = phidot0: an exact piecewise
    cubic.  Same interface as the sech trajectories (evaluate, shape,
    value, derivative, to_piecewise_polynomial)."""

    def __init__(self, accelerations, tf, t0=0.0, phi0=0.0, phidot0=0.0):
        self.accelerations = np.asarray(accelerations, dtype=float)
        if self.accelerations.ndim != 1 or self.accelerations.size < 2:
            raise ValueError("accelerations must be N + 1 >= 2 knot values")
        for name, value in (("tf", tf), ("t0", t0), ("phi0", phi0),
                            ("phidot0", phidot0)):
            if not np.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if not np.all(np.isfinite(self.accelerations)):
            raise ValueError("accelerations must be finite")
        if not tf > t0:
            raise ValueError(f"the move needs tf > t0, got t0 = {t0!r}, "
                             f"tf = {tf!r}")
        self.t0, self.tf = float(t0), float(tf)
        self.phi0, self.phidot0 = float(phi0), float(phidot0)

    @property
    def num_segments(self):
        return self.accelerations.size - 1

    def _shape(self, s):
        T = self.duration
        s = np.clip(np.real(np.asarray(s, dtype=float)), 0.0, 1.0)
        f, F1, F2 = _piecewise_linear_integrals(
            T**2 * self.accelerations, s, self.num_segments)
        return (self.phi0 + self.phidot0 * T * s + F2,
                self.phidot0 * T + F1, f)

    def to_piecewise_polynomial(self, num_segments=None):
        """The exact piecewise cubic as a Drake PiecewisePolynomial."""
        N = self.num_segments
        T = self.duration
        h = T / N
        breaks = self.t0 + h * np.arange(N + 1)
        phi, phidot, _ = self.evaluate(breaks[:-1])
        a = self.accelerations
        slope = (a[1:] - a[:-1]) / h
        coefficients = np.stack([phi, phidot, a[:-1] / 2, slope / 6],
                                axis=-1)[None]
        return piecewise_polynomial_from_coefficients(breaks, coefficients)


@dataclasses.dataclass(frozen=True)
class FreeformPlan(PlaneResult):
    """A free-form move in one plane: its PlanarPlan, the limits asked for
    and the worst violations measured on a dense grid after solving."""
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


def _dense_peaks(plan_body, parameters, ball, friction):
    t = np.linspace(plan_body.t0, plan_body.tf, 20001)
    phi, phidot, _ = plan_body.evaluate(t)
    from ballbot_drake.planning.core import planned_torque
    tau = planned_torque(parameters, plan_body, ball, t, friction)
    return (float(np.max(np.abs(phi))), float(np.max(np.abs(phidot))),
            float(np.max(np.abs(tau))))


def plan_freeform_move(parameters=None, theta_start=0.0, theta_target=None,
                       *, start=None, thetadot_target=0.0, phif=0.0,
                       phidotf=0.0, max_lean=np.radians(0.41),
                       max_lean_rate=np.radians(2.0),
                       max_lean_accel=np.radians(5.0), max_torque=None,
                       num_segments=24, tf_bounds=(0.5, 120.0),
                       method="ipopt", friction="coulomb", t0=0.0,
                       tolerance=1e-6, warm_start=True,
                       feasibility_tolerance=1e-9):
    """The shortest move of one plane from ``start`` (a PlaneState;
    default at rest at theta_start) to the ball angle ``theta_target``
    (rad) and rate ``thetadot_target``, ending with lean ``phif`` and rate
    ``phidotf``, with |phi| <= max_lean (rad), |phidot| <= max_lean_rate
    (rad/s, optional) and |tau| <= max_torque (N m, Eq. 14 with friction,
    optional).  Decision variables: the N + 1 knot accelerations of phi
    and the duration, in a MathematicalProgram; warm-started from the sech
    plan under the same lean bound.  IPOPT is the default here (SNOPT,
    selectable, often declares this problem infeasible from the sech warm
    start).  Returns a FreeformPlan; raises
    ValueError for bad input and PlanningError when no plan is found."""
    p = BallbotParameters() if parameters is None else parameters
    if theta_target is None:
        raise ValueError("theta_target is required")
    for name, value in (("theta_start", theta_start),
                        ("theta_target", theta_target),
                        ("thetadot_target", thetadot_target),
                        ("phif", phif), ("phidotf", phidotf)):
        if not np.isfinite(float(value)):
            raise ValueError(f"{name} must be finite, got {value!r}")
    _check_positive("max_lean", max_lean, allow_none=False)
    _check_positive("max_lean_rate", max_lean_rate, allow_none=False)
    _check_positive("max_lean_accel", max_lean_accel, allow_none=False)
    _check_positive("max_torque", max_torque)
    dynamics.check_friction_model(friction)
    if num_segments < 4:
        raise ValueError(f"num_segments must be >= 4, got {num_segments}")
    start = start or PlaneState(theta=float(theta_start))
    N = int(num_segments)
    deg = np.pi / 180.0
    grid = QuadratureGrid(N * 4, 8)
    # Lean and rate rows: 4 points per segment (the post-solve dense check
    # tightens the bounds if the cubic pieces bulge between them).
    lean_s = np.linspace(0.0, 1.0, 4 * N + 1)
    L = lean_s.size
    tf_min, tf_max = (float(b) for b in tf_bounds)

    def profile(U, T, s):
        """phi, phi', phi'' (s-derivatives) at s for rows U (rad/s^2)."""
        f, F1, F2 = _piecewise_linear_integrals(T**2 * U, s, N)
        return (start.phi + start.phidot * T * s + F2,
                start.phidot * T + F1, f)

    def F(Z):
        U = Z[:, :N + 1] * deg
        T = Z[:, N + 1:N + 2]
        phi, dphi, ddphi = profile(U, T, grid.s)
        phidot, phiddot = dphi / T, ddphi / T**2
        trig = (scalar.sin(phi), scalar.cos(phi))
        f = dynamics.ball_acceleration(p, phi, phidot, phiddot, trig)
        Tr = _as_row(T)
        thetadot_f = start.thetadot + Tr * grid.integral(f)
        theta_f = (start.theta + start.thetadot * Tr
                   + Tr**2 * grid.integral((1.0 - grid.s) * f))
        end_phi, end_dphi, _ = profile(U, T, np.array([1.0]))
        rows = [(theta_f - theta_target)[:, None],
                (thetadot_f - thetadot_target)[:, None],
                end_phi - phif, end_dphi / T - phidotf]
        lean_phi, lean_dphi, _ = profile(U, T, lean_s)
        rows.append(lean_phi / deg)
        rows.append(lean_dphi / T / deg)
        if max_torque is not None:
            thetadot = _as_column(start.thetadot) + T * grid.cumulative(f)
            tau = dynamics.feedforward_torque(p, phi, phidot, phiddot,
                                              thetadot, f, friction,
                                              trig=trig)
            rows.append(_peak_rows(tau**2, 8))
        return np.concatenate(rows, axis=1)

    solver = [method]

    def solve(lean_bound, rate_bound, torque_bound, guess):
        solver[0] = method
        function = _SmoothFunction(F)
        prog = MathematicalProgram()
        z = prog.NewContinuousVariables(N + 2, "z")
        prog.AddLinearCost([1.0], 0.0, [z[N + 1]])
        prog.AddBoundingBoxConstraint(tf_min, tf_max, z[N + 1])
        # phi'' is piecewise linear: bounded at the knots, bounded
        # everywhere.
        prog.AddBoundingBoxConstraint(-max_lean_accel / deg,
                                      max_lean_accel / deg, z[:N + 1])
        prog.AddConstraint(function.view(slice(0, 4)), np.zeros(4),
                           np.zeros(4), z)
        row = 4
        prog.AddConstraint(function.view(slice(row, row + L)),
                           np.full(L, -lean_bound / deg),
                           np.full(L, lean_bound / deg), z)
        row += L
        prog.AddConstraint(function.view(slice(row, row + L)),
                           np.full(L, -rate_bound / deg),
                           np.full(L, rate_bound / deg), z)
        row += L
        if max_torque is not None:
            prog.AddConstraint(function.view(slice(row, row + 8)),
                               np.zeros(8), np.full(8, torque_bound**2), z)
        result, elapsed, status = _solve(prog, solver[0], guess,
                                         feasibility_tolerance)
        return result, elapsed, status, function.evaluations, z

    guess = _initial_guess(p, start, theta_target, max_lean, N, tf_bounds,
                           warm_start, friction)
    bounds = [max_lean, max_lean_rate, max_torque]
    total_time, total_evaluations = 0.0, 0
    other = {"ipopt": "snopt", "snopt": "ipopt"}[method] \
        if method in ("ipopt", "snopt") else None
    for _ in range(4):
        result, elapsed, status, evaluations, z = solve(*bounds, guess)
        total_time += elapsed
        total_evaluations += evaluations
        if not result.is_success() and other is not None:
            # The other solver from the same start (reported in status).
            first = status
            method, other = other, None
            result, elapsed, status, evaluations, z = solve(*bounds, guess)
            total_time += elapsed
            total_evaluations += evaluations
            status = f"{first}; then {method}: {status}"
        if not result.is_success():
            raise PlanningError(
                f"no free-form plan from theta = {start.theta:g} to "
                f"{theta_target:g} rad with max_lean = {_fmt_deg(max_lean)}"
                f", max_lean_rate = {max_lean_rate}, max_torque = "
                f"{max_torque}, tf in [{tf_min}, {tf_max}] s: {method} "
                f"reports {result.get_solution_result()} ({status})")
        zs = result.GetSolution(z)
        body = FreeformBodyTrajectory(zs[:N + 1] * deg, t0 + zs[N + 1],
                                      t0=t0, phi0=start.phi,
                                      phidot0=start.phidot)
        plane = make_planar_plan(p, body, start.theta, start.thetadot,
                                 theta_target, thetadot_target, friction)
        lean, rate, torque = _dense_peaks(body, p, plane.ball, friction)
        violation = {
            "lean_deg": float(np.degrees(max(0.0, lean - max_lean))),
            "lean_rate_deg_per_s": float(np.degrees(max(
                0.0, rate - max_lean_rate))) if max_lean_rate else 0.0,
            "torque_Nm": float(max(0.0, torque - max_torque))
            if max_torque else 0.0,
        }
        # Tighten any bound that the dense check shows exceeded by more
        # than 1e-6 relative, and solve again from this plan.
        exceeded = False
        for i, (peak, limit) in enumerate(((lean, max_lean),
                                           (rate, max_lean_rate),
                                           (torque, max_torque))):
            if limit is not None and peak > limit * (1 + 1e-6):
                bounds[i] = bounds[i] * limit / peak * (1 - 1e-6)
                exceeded = True
        if not exceeded:
            break
        guess = zs
    errors = (abs(plane.terminal_position_error),
              abs(plane.terminal_velocity_error))
    if max(errors) > tolerance:
        raise PlanningError(
            f"{method} returned a free-form plan whose terminal errors "
            f"({errors[0]:.3g} rad, {errors[1]:.3g} rad/s) exceed the "
            f"tolerance {tolerance:g}")
    info = SolveInfo(solver=method, iterations=total_evaluations,
                     solve_time=total_time, status=status)
    limits = {"max_lean": max_lean, "max_lean_rate": max_lean_rate,
              "max_lean_accel": max_lean_accel, "max_torque": max_torque}
    return FreeformPlan(plane=plane, tf=body.tf, t0=t0, info=info,
                        limits=limits, worst_violation=violation)


def _initial_guess(p, start, theta_target, max_lean, N, tf_bounds,
                   warm_start, friction):
    """Knot accelerations (deg/s^2) and duration from the sech plan under
    the same lean bound (for a static start), else a symmetric bang."""
    deg = np.pi / 180.0
    if warm_start and start.phi == 0 and start.phidot == 0 \
            and start.thetadot == 0:
        try:
            sech = plan_static_move(p, start.theta, theta_target,
                                    max_lean=max_lean, friction=friction,
                                    tf_bounds=tf_bounds)
            T = sech.tf - sech.t0
            t = sech.t0 + T * np.linspace(0.0, 1.0, N + 1)
            accelerations = sech.body.derivative(t, 2)
            return np.concatenate([accelerations / deg, [T]])
        except (PlanningError, ValueError):
            pass
    T = float(np.clip(10.0, *tf_bounds))
    return np.concatenate([np.zeros(N + 1), [T]])


def plan_freeform_move_3d(parameters=None, start=(0.0, 0.0),
                          target=(1.0, 1.0), **options):
    """A static-to-static free-form move of the 3D robot: planned in the
    vertical plane through start and target and rotated into the x and y
    planes (phi_x = cos(psi) phi, phi_y = sin(psi) phi; exact for small
    angles, each plane's miss is reported).  Options as
    plan_freeform_move.  Returns a Plan3D."""
    from ballbot_drake.planning.core import Plan3D, _plane_plan_from_floor
    p = BallbotParameters() if parameters is None else parameters
    for name, value in (("start", start), ("target", target)):
        if len(value) != 2 or not all(np.isfinite(v) for v in value):
            raise ValueError(f"{name} must be (x, y) in m, got {value!r}")
    dx, dy = target[0] - start[0], target[1] - start[1]
    distance = float(np.hypot(dx, dy))
    if distance == 0.0:
        raise ValueError("target equals start: nothing to plan")
    planar = plan_freeform_move(p, 0.0, distance / p.r, **options)
    c, s = dx / distance, dy / distance
    body = planar.body
    planes = {}
    for plane, factor, origin, goal in (("x", c, start[0], target[0]),
                                        ("y", s, start[1], target[1])):
        rotated = FreeformBodyTrajectory(factor * body.accelerations,
                                         body.tf, t0=body.t0)
        planes[plane] = _plane_plan_from_floor(
            p, rotated, PlaneState.at_rest(origin, p.r), goal, 0.0,
            planar.plane.friction)
    return Plan3D(x=planes["x"], y=planes["y"], t0=body.t0, tf=body.tf,
                  info=planar.info, decision={
                      "direction_deg": float(np.arctan2(dy, dx))})
