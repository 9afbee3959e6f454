"""ballbot_drake: the CMU ballbot of Nagarajan, Kantor and Hollis (2009) in
Drake's systems framework."""

from ballbot_drake.model.parameters import BallbotParameters, PARAMETER_NAMES
from ballbot_drake.model.plant import (
    BallbotPlant, BallbotPlant_, BallbotPlant3D, BallbotState, ParameterView,
    build_ballbot_3d)
from ballbot_drake.planning.body import SechBodyTrajectory
from ballbot_drake.simulation.closed_loop import build_closed_loop, simulate

__all__ = [
    "BallbotParameters", "PARAMETER_NAMES", "BallbotPlant", "BallbotPlant_",
    "BallbotPlant3D", "BallbotState", "ParameterView", "build_ballbot_3d",
    "SechBodyTrajectory", "build_closed_loop", "simulate",
]
