"""The free-form move of the 3D robot: the planar free-form plan in the
vertical plane through start and target, rotated into the x and y planes
and corrected in each plane to its exact terminal state."""

import inspect

import numpy as np

from ballbot_drake.model import BallbotParameters, PLANES
from ballbot_drake.planning.ball import solve_ball_trajectory
from ballbot_drake.planning.checks import (
    PlanningError, check_terminal, floor_move)
from ballbot_drake.planning.body import (
    FreeformBodyTrajectory, freeform_shape)
from ballbot_drake.planning.freeform import plan_freeform_move
from ballbot_drake.planning.plans import (
    Plan3D, PlaneState, plane_plan_from_floor)


def _end_lean_map(N, T):
    """The 2 x (N + 1) linear map from knot accelerations to (phi(T),
    phidot(T)) of a profile starting upright at rest."""
    columns = [np.concatenate(freeform_shape(np.eye(N + 1)[j], T,
                                             np.array([1.0]), 0.0, 0.0)[:2])
               for j in range(N + 1)]
    return np.array(columns).T


def _correction_modes(accelerations, T):
    """Two knot-acceleration directions that keep the lean's end state
    (upright, at rest): the null space of the end map within the span of
    the profile and three sines."""
    N = accelerations.size - 1
    s = np.linspace(0.0, 1.0, N + 1)
    modes = np.column_stack([accelerations] + [np.sin(k * np.pi * s)
                                               for k in (1, 2, 3)])
    _, _, vt = np.linalg.svd(_end_lean_map(N, T) @ modes)
    return modes @ vt[2:].T


def _corrected_rotation(p, accelerations, t0, tf, theta0, goal,
                        tolerance):
    """The rotated plane profile ``accelerations`` corrected (Newton, two
    modes, same duration, same end lean) so that the ball ends at rest at
    ``goal`` (rad) to ``tolerance``; raises PlanningError naming the miss
    otherwise.  Returns the FreeformBodyTrajectory."""
    modes = _correction_modes(accelerations, tf - t0)
    scale = max(np.max(np.abs(accelerations)), 1e-12)

    def residual(c):
        body = FreeformBodyTrajectory(accelerations + scale * modes @ c,
                                      tf, t0=t0)
        end = solve_ball_trajectory(p, body, theta0, 0.0).value(tf).ravel()
        return np.array([end[0] - goal, end[1]]), body

    c = np.zeros(2)
    error, body = residual(c)
    for _ in range(8):
        if np.max(np.abs(error)) <= tolerance * 1e-3:
            break
        step = 1e-7
        J = np.column_stack([(residual(c + step * e)[0] - error) / step
                             for e in np.eye(2)])
        c = c - np.linalg.lstsq(J, error, rcond=None)[0]
        error, body = residual(c)
    if not np.max(np.abs(error)) <= tolerance:
        raise PlanningError(
            f"the rotated free-form plan misses its plane's terminal state "
            f"by ({error[0]:.3g} rad, {error[1]:.3g} rad/s) after "
            f"correction, above the tolerance {tolerance:g}")
    return body


def plan_freeform_move_3d(parameters=None, start=(0.0, 0.0),
                          target=(1.0, 1.0), **options):
    """A static-to-static free-form move of the 3D robot: planned in the
    vertical plane through start and target and rotated into the x and y
    planes (phi_x = cos(psi) phi, phi_y = sin(psi) phi; exact only for
    small angles), then each plane's profile corrected at the same
    duration to its exact terminal state (Newton in two shape modes that
    keep the end lean); each plane's replayed terminal error is checked
    against ``terminal_tolerance`` (default 1e-6 rad, rad/s), a miss is a
    PlanningError.  The correction can lean the body slightly past
    ``max_lean`` at large leans: then the planar move is planned again
    under a limit tightened by the excess (at most three times), so the
    plan's tilt sqrt(phi_x^2 + phi_y^2) holds the limit.  Options as
    plan_freeform_move.  Returns a Plan3D."""
    p = BallbotParameters() if parameters is None else parameters
    dx, dy, distance = floor_move(start, target)
    max_lean = options.pop("max_lean", inspect.signature(
        plan_freeform_move).parameters["max_lean"].default)
    limit = max_lean
    for _ in range(4):
        plan = _rotated_plan(p, start, target, dx, dy, distance,
                             dict(options, max_lean=limit))
        if plan.peak_lean <= max_lean * (1 + 1e-9):
            return plan
        limit *= max_lean / plan.peak_lean
    raise PlanningError(
        f"the rotated free-form plan leans {np.degrees(plan.peak_lean):.4f}"
        f" deg, past max_lean = {np.degrees(max_lean):.4f} deg")


def _rotated_plan(p, start, target, dx, dy, distance, options):
    """The planar free-form plan rotated into both planes and corrected."""
    planar = plan_freeform_move(p, 0.0, distance / p.r, **options)
    tolerance = options.get("terminal_tolerance", 1e-6)
    body = planar.body
    planes = {}
    for plane, factor, origin, goal in zip(
            PLANES, (dx / distance, dy / distance), start, target):
        rotated = FreeformBodyTrajectory(factor * body.accelerations,
                                         body.tf, t0=body.t0)
        if origin != goal:
            rotated = _corrected_rotation(
                p, rotated.accelerations, body.t0, body.tf, origin / p.r,
                goal / p.r, tolerance)
        planes[plane] = plane_plan_from_floor(
            p, rotated, PlaneState.at_rest(origin, p.r), goal, 0.0,
            planar.plane.friction,
            velocity_scale=planar.plane.velocity_scale)
        check_terminal(planes[plane], tolerance, "plan_freeform_move_3d")
    return Plan3D(**planes, t0=body.t0, tf=body.tf, info=planar.info,
                  decision={"direction_rad": float(np.arctan2(dy, dx))})
