"""The planning layer (paper Sec. IV-V): body-angle trajectories, the ball
trajectory they force, and the planners that choose them.

Modules, in dependency order: checks (input checks, PlanningError), body
(Eq. 9, Eq. 12, the free-form piecewise cubic), complex_step (the
programs' Jacobians), ball (Eq. 8 / Eq. 11 by quadrature, Eq. 14 along a
plan), plans (the plan types), toolkit (the programs' shared parts, the
one solve, Eq. 10), nelder_mead (the paper's reference procedure),
waypoints (Sec. V, Eq. 13), static (Sec. IV, and 3D), freeform (beyond
the sech class) and freeform_3d, primitives (a library of free-form
moves, composed), maps, flat (the corridor plan's convex stage),
corridor and route (navigation on a map).
"""

from ballbot_drake.planning.ball import (
    QuadratureGrid, planned_torque, solve_ball_trajectory)
from ballbot_drake.planning.body import (
    FreeformBodyTrajectory, SechBodyTrajectory, SplineSechBodyTrajectory)
from ballbot_drake.planning.checks import PlanningError
from ballbot_drake.planning.freeform import (
    FreeformLimits, FreeformPlan, plan_freeform_move)
from ballbot_drake.planning.freeform_3d import plan_freeform_move_3d
from ballbot_drake.planning.nelder_mead import plan_static_move_nelder_mead
from ballbot_drake.planning.plans import (
    Plan3D, PlanarPlan, PlaneState, PlaneTrajectories, SolveInfo,
    StaticPlan, Waypoint, WaypointPlan, make_planar_plan)
from ballbot_drake.planning.primitives import (
    ComposedPath, Primitive, PrimitiveLibrary, compose,
    composed_plane_trajectories, generate_library)
from ballbot_drake.planning.static import (
    plan_static_move, plan_static_move_3d)
from ballbot_drake.planning.waypoints import (
    circular_arc_waypoints, plan_general_move, plan_waypoints)

from ballbot_drake.planning.maps import (
    FreeSpaceMap, MapError, Region, annular_corridor, bundled_maps,
    load_map, make_map)
from ballbot_drake.planning.corridor import (
    CorridorLimits, CorridorPlan, plan_arc_corridor, plan_corridor_move)
from ballbot_drake.planning.route import (
    NavigationPlan, Route, plan_navigation, plan_route)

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
    "FreeformLimits", "QuadratureGrid", "SolveInfo", "make_planar_plan",
    "FreeSpaceMap", "MapError", "Region", "annular_corridor",
    "bundled_maps", "load_map", "make_map", "CorridorLimits",
    "CorridorPlan", "plan_arc_corridor", "plan_corridor_move",
    "NavigationPlan", "Route", "plan_navigation", "plan_route",
]
