"""The 3D ballbot as two decoupled planar plants, one per plane (the
paper's assumptions (ii) and (iii))."""

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer

from ballbot_drake.model import dynamics
from ballbot_drake.model.parameters import PLANES
from ballbot_drake.model.plant import BallbotPlant


def build_ballbot_3d(builder: DiagramBuilder, *, parameters=None,
                     friction="coulomb",
                     friction_velocity_scale=(
                         dynamics.DEFAULT_FRICTION_VELOCITY_SCALE),
                     parameters_y=None):
    """Adds the 3D ballbot as two decoupled planar plants to ``builder``.

    Sign convention (right-handed world frame, z up):
      - plane "x" (sagittal, x-z): theta_x, phi_x; phi_x > 0 leans the body
        towards +x, which is a rotation about +y: pitch = +phi_x.  The ball
        centre is at x = r (theta_x + phi_x).
      - plane "y" (coronal, y-z): theta_y, phi_y; phi_y > 0 leans the body
        towards +y, which is a rotation about -x: roll = -phi_y.  The ball
        centre is at y = r (theta_y + phi_y).

    Returns a dict with the two plants ("plant_x", "plant_y") and the
    "position" system whose output is [x, y, xdot, ydot].
    """
    parameters_y = parameters if parameters_y is None else parameters_y
    plants = {}
    for plane, p in zip(PLANES, (parameters, parameters_y)):
        plants[plane] = builder.AddNamedSystem(
            f"plant_{plane}",
            BallbotPlant(parameters=p, friction=friction,
                         friction_velocity_scale=friction_velocity_scale))
    mux = builder.AddNamedSystem("position_mux", Multiplexer([2, 2]))
    # [x, xdot, y, ydot] -> [x, y, xdot, ydot]
    permutation = np.array([[1., 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0],
                            [0, 0, 0, 1]])
    position = builder.AddNamedSystem("position", MatrixGain(permutation))
    for i, plane in enumerate(PLANES):
        builder.Connect(plants[plane].get_position_output_port(),
                        mux.get_input_port(i))
    builder.Connect(mux.get_output_port(), position.get_input_port())
    return {"plant_x": plants["x"], "plant_y": plants["y"],
            "position": position}


def BallbotPlant3D(*, parameters=None, friction="coulomb",
                   friction_velocity_scale=(
                       dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
    """The 3D ballbot as a Diagram named "ballbot_3d" with input ports
    "torque_x", "torque_y" (N m) and output ports "state_x", "state_y"
    (each [theta, phi, thetadot, phidot]) and "position" ([x, y, xdot, ydot],
    m and m/s).  See build_ballbot_3d for the sign convention."""
    builder = DiagramBuilder()
    parts = build_ballbot_3d(
        builder, parameters=parameters, friction=friction,
        friction_velocity_scale=friction_velocity_scale)
    for plane in PLANES:
        plant = parts[f"plant_{plane}"]
        builder.ExportInput(plant.get_torque_input_port(), f"torque_{plane}")
        builder.ExportOutput(plant.get_state_output_port(), f"state_{plane}")
    builder.ExportOutput(parts["position"].get_output_port(), "position")
    diagram = builder.Build()
    diagram.set_name("ballbot_3d")
    return diagram
