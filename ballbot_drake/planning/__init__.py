"""The planning layer (paper Sec. IV-V): body-angle trajectories, the ball
trajectory they force, and the planners that choose them."""

from ballbot_drake.planning.body import (
    SechBodyTrajectory, SplineSechBodyTrajectory)
from ballbot_drake.planning.core import (
    Plan3D, PlanarPlan, PlaneState, PlaneTrajectories, PlanningError,
    StaticPlan, Waypoint, WaypointPlan, circular_arc_waypoints,
    plan_general_move, plan_static_move, plan_static_move_3d,
    plan_static_move_nelder_mead, plan_waypoints, planned_torque,
    solve_ball_trajectory)
from ballbot_drake.planning.freeform import (
    FreeformBodyTrajectory, FreeformPlan, plan_freeform_move,
    plan_freeform_move_3d)
from ballbot_drake.planning.primitives import (
    ComposedPath, Primitive, PrimitiveLibrary, compose,
    composed_plane_trajectories, generate_library)

__all__ = [
    "SechBodyTrajectory", "SplineSechBodyTrajectory", "Plan3D",
    "PlanarPlan", "PlaneState", "PlaneTrajectories", "PlanningError",
    "StaticPlan", "Waypoint", "WaypointPlan", "circular_arc_waypoints",
    "plan_general_move", "plan_static_move", "plan_static_move_3d",
    "plan_static_move_nelder_mead", "plan_waypoints", "planned_torque",
    "solve_ball_trajectory", "FreeformBodyTrajectory", "FreeformPlan",
    "plan_freeform_move", "plan_freeform_move_3d", "ComposedPath",
    "Primitive", "PrimitiveLibrary", "compose",
    "composed_plane_trajectories", "generate_library",
]
