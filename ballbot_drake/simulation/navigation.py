"""Navigation among walls in closed loop: a map's corridor plan played by
the paper's controllers on the 3D robot (both planes, Coulomb friction),
and the executed path's distance from the walls."""

import numpy as np

from ballbot_drake.simulation.generated import build_loop
from ballbot_drake.simulation.scenarios import GOAL_TOLERANCE
from ballbot_drake.simulation.simulator import simulate


def executed_path(result):
    """The executed ball-centre path (n, 2) m of a SimulationResult with
    both planes (the planes are logged at the same times)."""
    x, _ = result.floor_position("x")
    y, _ = result.floor_position("y")
    return np.stack([x, y], axis=1)


def run_navigation(navigation_plan, *, settle_time=8.0, plant="planar",
                   log_period=0.0):
    """Plays a planning NavigationPlan in closed loop (pid cascade,
    Coulomb friction; logged every log_period s, 0: every step).
    Returns (metrics, result): the simulation's metrics plus
    min_wall_clearance_m of the executed path (m, its minimum distance
    to a wall), planned_min_wall_clearance_m,
    reached_goal (within GOAL_TOLERANCE, not fallen), goal_error_m,
    move_time_s (the plan's duration), planning_time_s and the route."""
    plan = navigation_plan
    free_map = plan.free_map
    result = simulate(build_loop(plan, plant=plant, log_period_s=log_period),
                      settle_time=settle_time,
                      initial_states=_at_rest(plan, plan.route.waypoints[0]))
    path = executed_path(result)
    goal = plan.route.waypoints[-1]
    error = float(np.hypot(*(path[-1] - goal)))
    metrics = dict(result.metrics)
    metrics.update(plan.to_dict())
    metrics.update({
        "start_m": plan.route.waypoints[0].tolist(),
        "goal_m": goal.tolist(),
        "min_wall_clearance_m": float(np.min(
            free_map.wall_clearance(path))),
        "goal_error_m": error,
        "goal_tolerance_m": GOAL_TOLERANCE,
        "reached_goal": bool(error <= GOAL_TOLERANCE
                             and not metrics["fell"]),
        "max_path_deviation_m": _deviation(plan, result, path),
    })
    return metrics, result


def _at_rest(plan, start):
    """The plants' initial states: upright at rest at start (x, y) m."""
    r = plan.plan.parameters.r if hasattr(plan, "plan") else \
        plan.parameters.r
    return {plane: [start[i] / r, 0.0, 0.0, 0.0]
            for i, plane in enumerate(("x", "y"))}


def _deviation(plan, result, path):
    """max |executed - planned| ball centre over the run (m)."""
    times = np.clip(result.times["x"], plan.t0, plan.tf)
    planned = plan.floor_path(times).T
    return float(np.max(np.linalg.norm(path - planned, axis=1)))


def run_arc_corridor(arc_plan, *, radius=1.0, centre=(1.0, 0.0),
                     settle_time=8.0):
    """Plays the corridor arc (planning.plan_arc_corridor's plan) in
    closed loop.  Returns (metrics, result) with the planned and executed
    maximum distance from the circle (m), the final error from (1, 1) m
    and the move time."""
    result = simulate(build_loop(arc_plan), settle_time=settle_time,
                      initial_states=_at_rest(arc_plan, arc_plan.floor_path(
                          [0.0])[:, 0]))
    path = executed_path(result)
    c = np.asarray(centre, dtype=float)
    planned = arc_plan.floor_path(arc_plan.dense_times()).T
    goal = c + radius * np.array([0.0, 1.0])
    metrics = dict(result.metrics)
    metrics.update({
        "move_time_s": arc_plan.tf,
        "planned_max_circle_deviation_m": float(np.max(np.abs(
            np.linalg.norm(planned - c, axis=1) - radius))),
        "executed_max_circle_deviation_m": float(np.max(np.abs(
            np.linalg.norm(path - c, axis=1) - radius))),
        "final_error_m": float(np.hypot(*(path[-1] - goal))),
        "max_path_deviation_m": _deviation(arc_plan, result, path),
        "planning_time_s": arc_plan.solve_time_s,
    })
    return metrics, result
