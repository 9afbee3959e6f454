"""The model layer: the robot's parameters, the paper's equations of motion
(ballbot_drake.model.dynamics) and the plants built from them."""

from ballbot_drake.model.parameters import (
    BallbotParameters, COEFFICIENT_NAMES, ModelCoefficients, PAPER_MAX_LEAN,
    PARAMETER_NAMES, PLANES, inertia_coefficients)
from ballbot_drake.model.ranges import RANGES, Range
from ballbot_drake.model.yaml_io import (
    YamlInputError, error_location, key_location, read_json_lines,
    read_text, strict_yaml_load)
from ballbot_drake.model.interface import (
    BallbotState, DiagramPlantInterface, PlantInterface)
from ballbot_drake.model.multibody import (
    BallbotMultibody, MultibodyParameters)
from ballbot_drake.model.multibody_chain import PlanarChain
from ballbot_drake.model.multibody_signals import (
    planar_floor_force, planar_friction_demand)
from ballbot_drake.model.plant import (
    BallbotPlant, BallbotPlant_, CoefficientView, coefficients_vector)
from ballbot_drake.model.plant3d import (
    BallbotPlant3D, body_tilt, build_ballbot_3d)
from ballbot_drake.model.stick_slip import BallbotPlantStickSlip

__all__ = [
    "BallbotParameters", "COEFFICIENT_NAMES", "ModelCoefficients",
    "PAPER_MAX_LEAN", "PARAMETER_NAMES", "PLANES", "inertia_coefficients",
    "BallbotPlant", "BallbotPlant3D", "BallbotPlant_", "BallbotState",
    "CoefficientView", "coefficients_vector", "build_ballbot_3d",
    "BallbotPlantStickSlip", "PlantInterface", "DiagramPlantInterface",
    "RANGES", "Range", "YamlInputError", "read_json_lines", "read_text",
    "strict_yaml_load", "key_location", "error_location", "body_tilt",
    "BallbotMultibody",
    "MultibodyParameters", "PlanarChain",
    "planar_floor_force", "planar_friction_demand",
]
