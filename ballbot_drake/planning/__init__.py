"""The planning layer (paper Sec. IV-V): body-angle trajectories, the ball
trajectory they force, and the planners that choose them."""

from ballbot_drake.planning.core import *  # noqa: F401,F403
from ballbot_drake.planning.core import (  # noqa: F401
    PlanningError, plan_static_move, solve_ball_trajectory)
