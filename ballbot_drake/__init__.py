"""ballbot_drake: the CMU ballbot of Nagarajan, Kantor and Hollis (2009) in
Drake's systems framework."""

from ballbot_drake.parameters import BallbotParameters, PARAMETER_NAMES
from ballbot_drake.plant import (
    BallbotPlant, BallbotPlant_, BallbotPlant3D, BallbotState, ParameterView,
    build_ballbot_3d)

__all__ = [
    "BallbotParameters", "PARAMETER_NAMES", "BallbotPlant", "BallbotPlant_",
    "BallbotPlant3D", "BallbotState", "ParameterView", "build_ballbot_3d",
]
