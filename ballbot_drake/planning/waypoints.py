"""The generalized planner of Sec. V: both planes at once, Eq. 12 body
trajectories, through a sequence of floor waypoints in one
MathematicalProgram (plan_waypoints), a single move from any start
(plan_general_move), and the paper's Fig. 11 circular-arc example."""

import dataclasses

import numpy as np

from pydrake.solvers import MathematicalProgram

from ballbot_drake.model import BallbotParameters, PLANES, dynamics
from ballbot_drake.planning.ball import planner_grid, quadrature_grid
from ballbot_drake.planning.body import (
    DEFAULT_K, SechBodyTrajectory, SplineSechBodyTrajectory)
from ballbot_drake.planning.checks import (
    PlanningError, check_choice, check_positive, check_terminal,
    check_tf_bounds, format_deg)
from ballbot_drake.planning.plans import (
    Plan3D, PlaneState, SolveInfo, Waypoint, WaypointPlan,
    plane_plan_from_floor)
from ballbot_drake.planning.complex_step import SmoothFunction
from ballbot_drake.planning.toolkit import (
    PEAKS, first_real, solve, static_guess)
from ballbot_drake.planning.waypoint_rows import Layout, WaypointRows

DEFAULT_EQ13_WEIGHTS = {"W1": 1e4, "W2": 1e4, "w3": 1.0, "W4": 1.0}

#: The default bound on the lean of the generalized and waypoint planners
#: (rad).  Without one, Eq. 13 with the floor position x = r (theta + phi)
#: is happy to "throw" the body: for the arc's first segment it chose a
#: 56 deg end lean reached in 1.2 s.
DEFAULT_GENERAL_MAX_LEAN = np.radians(1.0)

#: Optimality tolerance of the coarse first stage of plan_waypoints.
COARSE_OPTIMALITY = 1e-3

#: Feasibility tolerance of the coarse first stage of plan_waypoints.
COARSE_FEASIBILITY = 1e-6

#: Optimality tolerance of plan_waypoints' final solve (the terminal
#: equalities are exact whatever it is; docs/planning.md says what it
#: trades).
WAYPOINT_OPTIMALITY = 1e-3

#: The starting duration of a segment, as a fraction of the static move of
#: its longest leg at 0.7 of the lean bound: Eq. 13's optimum segments are
#: shorter (they trade time against effort, and a moving waypoint need not
#: stop; docs/planning.md).
DURATION_GUESS = 0.7

_DEG = np.pi / 180.0


@dataclasses.dataclass(frozen=True)
class WaypointSettings:
    """plan_waypoints' options, checked (see plan_waypoints for each)."""
    objective: str = "eq13"
    terminal: str = "exact"
    weights: tuple = tuple(DEFAULT_EQ13_WEIGHTS.items())
    max_lean: float = DEFAULT_GENERAL_MAX_LEAN
    max_torque: float = None
    tf: float = None
    tf_bounds: tuple = (0.5, 120.0)
    method: str = "snopt"
    friction: str = "coulomb"
    friction_velocity_scale: float = dynamics.DEFAULT_FRICTION_VELOCITY_SCALE
    k: float = DEFAULT_K
    body: str = "spline"
    optimality_tolerance: float = WAYPOINT_OPTIMALITY
    terminal_tolerance: float = 1e-6

    @property
    def w(self):
        return dict(self.weights)

    @property
    def needs_torque(self):
        return self.objective == "eq13" or self.max_torque is not None


def _check_weights(weights):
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
    return tuple(w.items())


def _check_settings(settings, start, waypoints):
    """Raises ValueError for a bad request; returns the settings with the
    weights completed and the tf bounds as floats."""
    s = settings
    check_positive("tf", s.tf)
    check_positive("max_lean", s.max_lean)
    check_positive("max_torque", s.max_torque)
    check_positive("optimality_tolerance", s.optimality_tolerance,
                   allow_none=False)
    check_positive("friction_velocity_scale", s.friction_velocity_scale,
                   allow_none=False)
    dynamics.check_friction_model(s.friction)
    check_choice("objective", s.objective, ("eq13", "min_time"))
    check_choice("terminal", s.terminal, ("exact", "penalty"))
    if s.objective == "min_time" and s.tf is None and s.max_lean is None \
            and s.max_torque is None:
        raise ValueError("objective='min_time' needs max_lean or max_torque")
    if s.tf is not None and len(waypoints) != 1:
        raise ValueError("tf can be fixed for a single segment only")
    weights = _check_weights(None if s.weights is None else dict(s.weights))
    tf_bounds = check_tf_bounds(s.tf_bounds)
    check_choice("method", s.method, ("snopt", "ipopt"))
    check_choice("body", s.body, ("spline", "sech"))
    if s.body == "sech" and not (
            len(waypoints) == 1 and waypoints[0].static
            and all(start[pl].phi == 0 and start[pl].phidot == 0
                    for pl in PLANES)):
        raise ValueError("body='sech' (Eq. 9) needs one segment with a "
                         "static start and end")
    return dataclasses.replace(s, weights=weights, tf_bounds=tf_bounds)


def _check_start_and_waypoints(start, waypoints):
    if start is None:
        start = {plane: PlaneState() for plane in PLANES}
    if not isinstance(start, dict) or set(start) != set(PLANES) or not all(
            isinstance(v, PlaneState) for v in start.values()):
        raise ValueError(f"start must be {{plane: PlaneState}} for the "
                         f"planes {PLANES}")
    waypoints = list(waypoints)
    if not waypoints:
        raise ValueError("plan_waypoints needs at least one waypoint")
    for i, waypoint in enumerate(waypoints):
        if not isinstance(waypoint, Waypoint):
            raise ValueError(f"waypoint {i} must be a Waypoint, got "
                             f"{waypoint!r}")
    return start, waypoints


def _add_bounded_rows(prog, z, function, settings, layout, n_terminal,
                      segments):
    """One constraint for all bounded rows (one callback per evaluation):
    the terminal equalities (exact) and the lean and torque bounds, in that
    order."""
    s = settings
    rows, lower, upper = [], [], []
    if s.terminal == "exact":
        rows.append(np.arange(n_terminal))
        lower.append(np.zeros(n_terminal))
        upper.append(np.zeros(n_terminal))
    row = n_terminal + 1
    for limit, L in (((s.max_lean / _DEG)**2 if s.max_lean is not None
                      else None, PEAKS * segments),
                     (float(s.max_torque)**2 if s.max_torque is not None
                      else None, 2 * PEAKS * segments)):
        if limit is not None:
            rows.append(np.arange(row, row + L))
            lower.append(np.zeros(L))
            upper.append(np.full(L, limit))
            row += L
    if rows:
        prog.AddConstraint(function.view(np.concatenate(rows)),
                           np.concatenate(lower), np.concatenate(upper), z)


def _waypoint_program(p, grid, settings, layout, start, waypoints):
    """The program on a quadrature grid: (prog, z, function)."""
    s = settings
    function = SmoothFunction(WaypointRows(p, grid, s, layout, start,
                                            waypoints))
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(layout.n, "z")
    n_terminal = 4 * len(waypoints)
    terminal_view = function.view(slice(0, n_terminal))
    cost_view = function.view(slice(n_terminal, n_terminal + 1))
    if not (s.objective == "min_time" and layout.fixed_tf):
        prog.AddCost(lambda zz: cost_view(zz)[0], z)
    if s.terminal == "penalty":
        w = s.w

        def terminal_cost(zz):
            e = terminal_view(zz)
            return (w["W1"] * (e[0::2] @ e[0::2])
                    + w["W2"] * (e[1::2] @ e[1::2]))
        prog.AddCost(terminal_cost, z)
    if not layout.fixed_tf:
        for column in layout.duration_columns():
            prog.AddBoundingBoxConstraint(s.tf_bounds[0], s.tf_bounds[1],
                                          z[column])
    _add_bounded_rows(prog, z, function, s, layout, n_terminal,
                      len(waypoints))
    return prog, z, function


def waypoint_guess(p, start, waypoints, max_lean, tf, k):
    """Per segment: a symmetric sech pair from the small-angle relation,
    zero end leans, and a duration from the longest leg (DURATION_GUESS)."""
    lean = max_lean if max_lean is not None else np.radians(1.0)
    position = [start[pl].floor(p.r)[0] for pl in PLANES]
    guess = []
    for waypoint in waypoints:
        legs = [waypoint.position[j] - position[j] for j in range(2)]
        biggest = max(max(abs(d) for d in legs), 1e-3)
        T = tf if tf is not None else DURATION_GUESS * static_guess(
            p, biggest / p.r, 0.7 * lean, None, k)[2]
        for d in legs:
            a1, a2, _ = static_guess(p, d / p.r if d != 0 else 1e-9, None,
                                     T, k)
            guess += [a1 / _DEG, a2 / _DEG] + (
                [] if waypoint.static else [0.0, 0.0])
        if tf is None:
            guess.append(T)
        position = list(waypoint.position)
    return np.array(guess)


def _start_point(p, settings, layout, start, waypoints, initial_guess):
    """The solver's start: the caller's z0, or waypoint_guess brought
    close by a solve on a coarse grid (cheap evaluations, ~1e-6
    accurate).  Returns (z0, seconds, coarse evaluations)."""
    s = settings
    if initial_guess is not None:
        guess = np.asarray(initial_guess, dtype=float)
        if guess.shape != (layout.n,):
            raise ValueError(f"initial_guess needs {layout.n} entries, got "
                             f"{guess.size}")
        return guess, 0.0, 0
    guess = waypoint_guess(p, start, waypoints, s.max_lean, s.tf, s.k)
    if not layout.fixed_tf:
        for i in layout.duration_columns():
            guess[i] = float(np.clip(guess[i], *s.tf_bounds))
    coarse, z_c, coarse_function = _waypoint_program(
        p, quadrature_grid(int(np.ceil(2 * s.k)), 6), s, layout, start,
        waypoints)
    rough, elapsed, _ = solve(coarse, s.method, guess, COARSE_FEASIBILITY,
                              COARSE_OPTIMALITY)
    if rough.is_success():
        guess = rough.GetSolution(z_c)
    return guess, elapsed, coarse_function.evaluations


def _segment_plans(p, settings, layout, start, waypoints, zs, info, t0):
    """The solved z as Plan3D segments, each replayed from the previous
    one's planned end state."""
    s = settings
    segments = []
    state = dict(start)
    t = t0
    for i, waypoint in enumerate(waypoints):
        planes, T = layout.unpack(zs[None, :], i)
        T = first_real(T)
        plans, decision = {}, {}
        for j, plane in enumerate(PLANES):
            a1, a2, phif, phidotf = (first_real(v) for v in planes[j])
            st = state[plane]
            if s.body == "spline":
                trajectory = SplineSechBodyTrajectory(
                    a1, a2, t + T, t0=t, phi0=st.phi, phidot0=st.phidot,
                    phif=phif, phidotf=phidotf, k=s.k)
            else:
                trajectory = SechBodyTrajectory(a1, a2, t + T, t0=t, k=s.k)
            plans[plane] = plane_plan_from_floor(
                p, trajectory, st, waypoint.position[j],
                waypoint.velocity[j], s.friction, phif, phidotf,
                s.friction_velocity_scale)
            decision.update({f"a_{plane}1_rad": a1, f"a_{plane}2_rad": a2,
                             f"phi_{plane}f_rad": phif,
                             f"phidot_{plane}f_rad_per_s": phidotf})
        segment = Plan3D(**plans, t0=t, tf=t + T, info=info,
                         decision=decision)
        segments.append(segment)
        state = {plane: segment.end_state(plane) for plane in PLANES}
        t += T
    return segments


def plan_waypoints(parameters=None, waypoints=(), *, start=None,
                   objective="eq13", terminal="exact", weights=None,
                   max_lean=DEFAULT_GENERAL_MAX_LEAN, max_torque=None,
                   tf=None, tf_bounds=(0.5, 120.0), method="snopt",
                   initial_guess=None, friction="coulomb", k=DEFAULT_K,
                   t0=0.0, terminal_tolerance=1e-6, body="spline",
                   optimality_tolerance=WAYPOINT_OPTIMALITY,
                   friction_velocity_scale=(
                       dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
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
            int (w3 t + tau^T W4 tau) dt with tau of Eq. 14 and t counted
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
        terminal_tolerance: the largest terminal errors (rad, rad/s) of an
            exact-terminal plan, replayed, that is returned.
        optimality_tolerance: SNOPT's major optimality tolerance (IPOPT: its
            tol is 1e-10 regardless) of the final solve; the terminal
            equalities are met to 1e-12 whatever it is.
        friction, friction_velocity_scale: Eq. 14's friction model (v_s in
            rad/s), for the torque terms and the plans' feedforward.
    Returns a WaypointPlan.
    """
    p = BallbotParameters() if parameters is None else parameters
    start, waypoints = _check_start_and_waypoints(start, waypoints)
    settings = _check_settings(WaypointSettings(
        objective=objective, terminal=terminal, weights=weights,
        max_lean=max_lean, max_torque=max_torque, tf=tf,
        tf_bounds=tf_bounds, method=method, friction=friction,
        friction_velocity_scale=friction_velocity_scale, k=k, body=body,
        optimality_tolerance=optimality_tolerance,
        terminal_tolerance=terminal_tolerance), start, waypoints)
    layout = Layout(waypoints, tf)
    guess, elapsed, coarse_evaluations = _start_point(
        p, settings, layout, start, waypoints, initial_guess)
    prog, z, function = _waypoint_program(p, planner_grid(k), settings,
                                          layout, start, waypoints)
    result, spent, status = solve(prog, method, guess,
                                  optimality_tolerance=optimality_tolerance)
    elapsed += spent
    if not result.is_success():
        raise PlanningError(
            f"no plan through the waypoints "
            f"{[(wp.position, wp.velocity) for wp in waypoints]} with "
            f"max_lean = {format_deg(max_lean)}, max_torque = {max_torque}: "
            f"{method} reports {result.get_solution_result()} ({status})")
    info = SolveInfo(solver=method,
                     iterations=coarse_evaluations + function.evaluations,
                     solve_time=elapsed, status=status)
    segments = _segment_plans(p, settings, layout, start, waypoints,
                              result.GetSolution(z), info, t0)
    if terminal == "exact":
        for segment in segments:
            for plane in PLANES:
                check_terminal(segment.planes[plane], terminal_tolerance,
                               method)
    return WaypointPlan(segments=tuple(segments), info=info)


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


def circular_arc_waypoints(radius=1.0, speed=0.1):
    """The paper's Fig. 11 example: (0, 0) -> (1, 1) m on a quarter circle
    about (radius, 0), through its midpoint at ``speed`` (m/s) along the
    tangent, from rest to rest.  Returns [middle, end] Waypoints."""
    angle = 3 * np.pi / 4
    middle = (radius + radius * np.cos(angle), radius * np.sin(angle))
    tangent = np.array([np.sin(angle), -np.cos(angle)])  # direction of travel
    return [Waypoint(position=middle, velocity=tuple(speed * tangent)),
            Waypoint(position=(radius, radius), velocity=(0.0, 0.0))]
