"""The static-to-static planners (paper Sec. IV): Eq. 9 in one plane
solved with Drake's MathematicalProgram, and its 3D form (rotated into
the planes, or both planes solved together)."""

import numpy as np

from pydrake.solvers import MathematicalProgram

from ballbot_drake.model import (
    BallbotParameters, PAPER_MAX_LEAN, PLANES, dynamics)
from ballbot_drake.planning.ball import planner_grid
from ballbot_drake.planning.body import DEFAULT_K, SechBodyTrajectory, \
    sech_basis
from ballbot_drake.planning.checks import (
    MAX_ANGLE, MAX_DURATION, MAX_TORQUE, PlanningError, check_choice,
    check_finite_value, check_lean, check_positive, check_terminal,
    check_tf_bounds, floor_move, format_deg)
from ballbot_drake.planning.nelder_mead import plan_static_move_nelder_mead
from ballbot_drake.planning.plans import (
    Plan3D, PlaneState, SolveInfo, StaticPlan, make_planar_plan,
    plane_plan_from_floor)
from ballbot_drake.planning.complex_step import SmoothFunction
from ballbot_drake.planning.toolkit import (
    METHODS, PEAKS, PlaneModel, peak_rows, penalty_cost, solve,
    static_guess)
from ballbot_drake.planning.waypoints import plan_general_move

OBJECTIVES = ("min_time", "penalty")

_DEG = np.pi / 180.0


def _check_static_request(theta_start, theta_target, tf, objective,
                          max_lean, max_torque, tf_bounds, weights,
                          friction, friction_velocity_scale):
    """plan_static_move's checks common to every method; returns
    (tf_min, tf_max)."""
    if theta_target is None:
        raise ValueError("theta_target is required")
    check_finite_value("theta_start", theta_start, MAX_ANGLE)
    check_finite_value("theta_target", theta_target, MAX_ANGLE)
    check_positive("tf", tf, limit=MAX_DURATION)
    check_lean("max_lean", max_lean)
    check_positive("max_torque", max_torque, limit=MAX_TORQUE)
    check_positive("friction_velocity_scale", friction_velocity_scale,
                   allow_none=False)
    dynamics.check_friction_model(friction)
    check_choice("objective", objective, OBJECTIVES)
    tf_bounds = check_tf_bounds(tf_bounds)
    if len(weights) != 4 or not all(np.isfinite(w) and w >= 0
                                    for w in weights):
        raise ValueError(f"weights must be four finite numbers >= 0, got "
                         f"{weights!r}")
    return tf_bounds


def _static_program(model, theta_target, tf, objective, max_lean,
                    max_torque, tf_bounds, weights, k):
    """The MathematicalProgram over z = [a1 (deg), a2 (deg)(, tf (s))]:
    (prog, z, the SmoothFunction of its terminal and torque rows)."""
    fixed_tf = tf is not None
    needs_torque = max_torque is not None

    def F(Z):
        a1, a2 = Z[:, 0:1] * _DEG, Z[:, 1:2] * _DEG
        T = tf if fixed_tf else Z[:, 2:3]
        out = model.evaluate(a1, a2, T, torque=needs_torque)
        rows = [(out["theta_f"] - theta_target)[:, None],
                out["thetadot_f"][:, None]]
        if needs_torque:
            rows.append(peak_rows(out["tau"]**2, PEAKS))
        return np.concatenate(rows, axis=1)

    function = SmoothFunction(F)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(2 if fixed_tf else 3, "z")
    terminal = function.view(slice(0, 2))
    if objective == "min_time" or fixed_tf:
        prog.AddConstraint(terminal, np.zeros(2), np.zeros(2), z)
    else:
        def cost(zz):
            e = terminal(zz)
            return penalty_cost(e[0], e[1], tf if fixed_tf else zz[2],
                                weights)
        prog.AddCost(cost, z)
    if not fixed_tf:
        prog.AddBoundingBoxConstraint(tf_bounds[0], tf_bounds[1], z[2])
        if objective == "min_time":
            prog.AddLinearCost([1.0], 0.0, [z[2]])
    if max_lean is not None:
        # phi = a1 g1 + a2 g2 peaks at s = 1/4 and 3/4 (shifted by ~1e-9
        # by the other bump's tail): dense there, coarse elsewhere.
        near = np.linspace(-0.004, 0.004, 17)
        s_dense = np.union1d(np.linspace(0, 1, 201),
                             np.concatenate([0.25 + near, 0.75 + near]))
        g, _, _ = sech_basis(s_dense, k)
        bound = np.full(len(s_dense), max_lean / _DEG)
        prog.AddLinearConstraint(g.T, -bound, bound, z[:2])
    if needs_torque:
        # |tau| <= max_torque as tau^2 at the largest local maxima of tau^2
        # over the quadrature nodes.
        prog.AddConstraint(function.view(slice(2, 2 + PEAKS)),
                           np.zeros(PEAKS),
                           np.full(PEAKS, float(max_torque)**2), z)
    return prog, z, function


def _static_guesses(p, distance, max_lean, tf, tf_bounds, k,
                    initial_guess):
    """The starts z0 to try in turn: the guess from the lean bound, then
    gentler leans (a torque bound can make the large-lean start far from
    feasible); or the caller's (a1, a2, tf)."""
    n = 2 if tf is not None else 3
    if initial_guess is not None:
        a1, a2, T = initial_guess
        return [np.array([a1 / _DEG, a2 / _DEG, T][:n])]
    leans = [max_lean] if max_lean is not None else []
    leans += [lean for lean in (np.radians(0.4), np.radians(0.2))
              if max_lean is None or lean < max_lean]
    guesses = []
    for lean in leans:
        a1, a2, T = static_guess(p, distance, lean, tf, k)
        if tf is None:
            T = float(np.clip(T, *tf_bounds))
        guesses.append(np.array([a1 / _DEG, a2 / _DEG, T][:n]))
    return guesses


def plan_static_move(parameters=None, theta_start=0.0, theta_target=None, *,
                     tf=None, objective="min_time", max_lean=None,
                     max_torque=None, tf_bounds=(0.5, 120.0),
                     weights=(1e4, 1e4, 1e-3, 0.0), method="snopt",
                     initial_guess=None, friction="coulomb", k=DEFAULT_K,
                     t0=0.0, terminal_tolerance=1e-3,
                     friction_velocity_scale=(
                         dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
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
      - ``objective="penalty"``: the paper's Eq. 10 (toolkit.penalty_cost)
        with ``weights = (w1, w2, w3, w4)`` and the optional limits as
        constraints.  Without a lean or torque limit the time terms push tf
        down and the lean up until the sech no longer fits the sin(phi)
        dynamics: the problem is only well posed with a limit (or, as in
        Eq. 13, a torque-effort weight).
      - ``method="nelder-mead"``: the paper's procedure (see
        plan_static_move_nelder_mead).

    Args:
        max_lean: rad, max_torque: N m, tf_bounds: (min, max) s.
        terminal_tolerance: the largest terminal errors (rad, rad/s) a
            solver result may have and still be returned (Nelder-Mead's are
            ~1e-4; the MathematicalProgram plans' are below 1e-9).
        friction, friction_velocity_scale: the friction model of Eq. 14
            (v_s in rad/s), used by the torque bound and stored in the plan
            for its feedforward torque.

    Returns a StaticPlan.  Raises ValueError for bad input and PlanningError
    for an infeasible request or a solver failure.
    """
    p = BallbotParameters() if parameters is None else parameters
    tf_bounds = _check_static_request(
        theta_start, theta_target, tf, objective, max_lean, max_torque,
        tf_bounds, weights, friction, friction_velocity_scale)
    if method == "nelder-mead":
        return plan_static_move_nelder_mead(
            p, theta_start, theta_target, weights=weights,
            max_lean=max_lean, max_torque=max_torque,
            initial_guess=initial_guess, friction=friction, k=k, t0=t0,
            tf=tf, terminal_tolerance=terminal_tolerance,
            friction_velocity_scale=friction_velocity_scale)
    check_choice("method", method, METHODS)
    if tf is None and objective == "min_time" and max_lean is None \
            and max_torque is None:
        raise ValueError(
            "objective='min_time' needs max_lean or max_torque: without a "
            "limit the shortest move has no bound")
    distance = theta_target - theta_start
    if distance == 0.0:
        raise ValueError("theta_target equals theta_start: nothing to plan")
    model = PlaneModel(p, planner_grid(k), friction, theta_start, 0.0, k,
                       velocity_scale=friction_velocity_scale)
    prog, z, function = _static_program(
        model, theta_target, tf, objective, max_lean, max_torque, tf_bounds,
        weights, k)
    elapsed = 0.0
    for guess in _static_guesses(p, distance, max_lean, tf, tf_bounds, k,
                                 initial_guess):
        result, spent, status = solve(prog, method, guess)
        elapsed += spent
        if result.is_success():
            break
    if not result.is_success():
        tf_text = (f"= {tf}" if tf is not None
                   else f"in [{tf_bounds[0]}, {tf_bounds[1]}]")
        raise PlanningError(
            f"no static plan from theta = {theta_start:g} to "
            f"{theta_target:g} rad (distance {distance * p.r:g} m) with "
            f"max_lean = {format_deg(max_lean)}, max_torque = {max_torque}, "
            f"tf {tf_text} s: {method} reports "
            f"{result.get_solution_result()} ({status}); the request is "
            f"likely infeasible")
    zs = result.GetSolution(z)
    a1, a2 = zs[0] * _DEG, zs[1] * _DEG
    T = tf if tf is not None else zs[2]
    body = SechBodyTrajectory(a1, a2, t0 + T, t0=t0, k=k)
    plane = make_planar_plan(p, body, theta_start, 0.0, theta_target, 0.0,
                             friction, friction_velocity_scale)
    check_terminal(plane, terminal_tolerance, method)
    info = SolveInfo(solver=method, iterations=function.evaluations,
                     solve_time=elapsed, status=status)
    return StaticPlan(a1=a1, a2=a2, tf=t0 + T, t0=t0, plane=plane, info=info)


def _corrected_plane(p, planar, factor, start, goal, friction, k, t0,
                     velocity_scale):
    """One plane of the rotated plan (phi = factor * the planar phi),
    corrected to its exact terminal conditions: a1, a2 re-solved at the
    same duration from the rotated values (the planes' sin(phi) makes the
    rotation exact only for small leans; the correction reduces the lean)."""
    a1, a2 = factor * planar.a1, factor * planar.a2
    if start.theta != goal / p.r:
        corrected = plan_static_move(
            p, start.theta, goal / p.r, tf=planar.tf - t0, method="snopt",
            initial_guess=(a1, a2, planar.tf - t0), friction=friction, k=k,
            t0=t0, terminal_tolerance=1e-6,
            friction_velocity_scale=velocity_scale)
        a1, a2 = corrected.a1, corrected.a2
    body = SechBodyTrajectory(a1, a2, planar.tf, t0=t0, k=k)
    return plane_plan_from_floor(p, body, start, goal, 0.0, friction,
                                 velocity_scale=velocity_scale)


def plan_static_move_3d(parameters=None, start=(0.0, 0.0), target=(1.0, 1.0),
                        *, approach="rotate", max_lean=PAPER_MAX_LEAN,
                        max_torque=None, method="snopt", friction="coulomb",
                        k=DEFAULT_K, t0=0.0, tf_bounds=(0.5, 120.0),
                        friction_velocity_scale=(
                            dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
    """A static-to-static move of the 3D robot between floor points (m).

    approach="rotate": the paper's future-work remark: plan Eq. 9 in the
        vertical plane through start and target (min time under max_lean),
        then rotate the body-angle trajectory into the x and y planes,
        phi_x = cos(psi) phi, phi_y = sin(psi) phi.  The planes' dynamics
        are nonlinear in phi (sin phi), so the rotated plan would miss
        each plane's target by O(phi^2) relatively: each plane's a1, a2
        are then re-solved at the same tf for its exact terminal
        conditions (errors below 1e-6 rad, checked); if that leans more
        than max_lean (relative 1e-5), the joint solve below.  The planar
        (a1, a2) are in the plan's decision.
    approach="joint": Sec. V's special case: the five parameters
        (a_x1, a_x2, a_y1, a_y2, tf) solved together with exact terminal
        conditions in both planes, min time under the total lean
        sqrt(phi_x^2 + phi_y^2) <= max_lean.
    target = start: station keeping, a constant plan (upright at rest at
    the start, Eq. 9 with a1 = a2 = 0) of the shortest duration
    tf_bounds[0].
    """
    p = BallbotParameters() if parameters is None else parameters
    dx, dy, distance = floor_move(start, target, allow_hold=True)
    starts = {plane: PlaneState.at_rest(position, p.r)
              for plane, position in zip(PLANES, start)}
    if distance == 0.0:  # station keeping: upright at rest at the start
        body = SechBodyTrajectory(0.0, 0.0, t0 + tf_bounds[0], t0=t0, k=k)
        return Plan3D(**{plane: make_planar_plan(
            p, body, s.theta, 0.0, s.theta, 0.0, friction,
            friction_velocity_scale) for plane, s in starts.items()},
            t0=t0, tf=body.tf, info=SolveInfo("none", 0, 0.0, "hold"),
            decision={"a1_deg": 0.0, "a2_deg": 0.0, "direction_deg": 0.0})
    if approach == "joint":
        return plan_general_move(
            p, start=starts, target_position=target,
            target_velocity=(0.0, 0.0), objective="min_time",
            max_lean=max_lean, max_torque=max_torque, method=method,
            friction=friction, k=k, t0=t0, tf_bounds=tf_bounds,
            body="sech", friction_velocity_scale=friction_velocity_scale)
    check_choice("approach", approach, ("rotate", "joint"))
    planar = plan_static_move(
        p, 0.0, distance / p.r, max_lean=max_lean, max_torque=max_torque,
        method=method, friction=friction, k=k, t0=t0, tf_bounds=tf_bounds,
        friction_velocity_scale=friction_velocity_scale)
    planes = {}
    for plane, factor, goal in zip(PLANES, (dx / distance, dy / distance),
                                   target):
        planes[plane] = _corrected_plane(
            p, planar, factor, starts[plane], goal, friction, k, t0,
            friction_velocity_scale)
    plan = Plan3D(**planes, t0=t0, tf=planar.tf, info=planar.info,
                  decision={})
    if max_lean is not None and plan.peak_lean > max_lean * (1 + 1e-5):
        # The correction leans further than allowed: solve both planes
        # together under the total lean bound.
        return plan_static_move_3d(
            p, start, target, approach="joint", max_lean=max_lean,
            max_torque=max_torque, method=method, friction=friction, k=k,
            t0=t0, tf_bounds=tf_bounds,
            friction_velocity_scale=friction_velocity_scale)
    decision = {"a1_rad": planar.a1, "a2_rad": planar.a2,
                "direction_rad": np.arctan2(dy, dx)}
    return Plan3D(**planes, t0=t0, tf=planar.tf, info=planar.info,
                  decision=decision)
