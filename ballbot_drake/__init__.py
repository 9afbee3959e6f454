"""ballbot_drake: the CMU ballbot of Nagarajan, Kantor and Hollis (2009) in
Drake's systems framework."""

from ballbot_drake.model import (
    PAPER_MAX_LEAN, BallbotParameters, BallbotPlant, BallbotPlant3D,
    BallbotPlant_, BallbotState, PARAMETER_NAMES, build_ballbot_3d)
from ballbot_drake.planning import SechBodyTrajectory
from ballbot_drake.simulation import (
    build_closed_loop, build_loop, generate, simulate)
from ballbot_drake.analysis import sweep

__all__ = [
    "PAPER_MAX_LEAN", "BallbotParameters", "PARAMETER_NAMES", "BallbotPlant",
    "BallbotPlant_", "BallbotPlant3D", "BallbotState", "build_ballbot_3d",
    "SechBodyTrajectory", "build_closed_loop", "build_loop", "generate",
    "simulate", "sweep",
]
