"""The planning layer (paper Sec. IV-V): body-angle trajectories, the ball
trajectory they force, and the planners that choose them.

Modules, in dependency order: checks (input checks, PlanningError), body
(Eq. 9, Eq. 12), ball (Eq. 8 / Eq. 11 by quadrature, Eq. 14 along a plan),
plans (the plan types), toolkit (the programs' shared parts, Eq. 10),
nelder_mead (the paper's reference procedure), waypoints (Sec. V, Eq. 13),
static (Sec. IV, and 3D), freeform (beyond the sech class), primitives
(a library of free-form moves, composed).
"""

from ballbot_drake.planning.ball import (
    QuadratureGrid, planned_torque, solve_ball_trajectory)
from ballbot_drake.planning.body import (
    SechBodyTrajectory, SplineSechBodyTrajectory)
from ballbot_drake.planning.checks import PlanningError
from ballbot_drake.planning.freeform import (
    FreeformBodyTrajectory, FreeformLimits, FreeformPlan, plan_freeform_move,
    plan_freeform_move_3d)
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
]
