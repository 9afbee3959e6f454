"""A self-contained 3D animation of a closed-loop run: Drake's Meshcat with
a recording, exported with StaticHtml (the page needs no server and no
network).  Frame convention as ballbot_drake.plant.build_ballbot_3d:
pitch = +phi_x (about +y), roll = -phi_y (about +x)."""

from pathlib import Path

import numpy as np

from pydrake.geometry import Box, Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw


def _plane_series(result, plane, times):
    if plane not in result.states:
        return np.zeros((4, times.size))
    return np.array([np.interp(times, result.times[plane], row)
                     for row in result.states[plane]])


def write_html_animation(result, filename, *, plan=None, fps=30.0,
                         body_radius=0.12, meshcat=None):
    """Writes an HTML file replaying ``result`` (a SimulationResult): the
    ball, the body (a cylinder with its centre of mass l above the ball
    centre), a marker on the ball showing its rotation, the planned floor
    path (if ``plan``) and the actual one.  Returns the path."""
    filename = Path(filename)
    r = result.parameters.r
    parameters_l = result.parameters.l
    meshcat = meshcat or Meshcat()
    meshcat.Delete()
    meshcat.SetObject("/floor", Box(4.0, 4.0, 0.01), Rgba(0.85, 0.85, 0.85))
    meshcat.SetTransform("/floor", RigidTransform([0.5, 0.5, -0.005]))
    meshcat.SetObject("/ballbot/ball", Sphere(r), Rgba(0.2, 0.3, 0.8, 1.0))
    meshcat.SetObject("/ballbot/ball/marker", Sphere(0.25 * r),
                      Rgba(0.9, 0.8, 0.1))
    meshcat.SetTransform("/ballbot/ball/marker",
                         RigidTransform([0.0, 0.0, r]))
    # A cylinder from the top of the ball to 2 l - r, centred at the
    # body's centre of mass l above the ball centre.
    meshcat.SetObject("/ballbot/body", Cylinder(
        body_radius, 2 * (parameters_l - r)), Rgba(0.7, 0.2, 0.2, 0.9))
    t_end = max(result.times[plane][-1] for plane in result.times)
    times = np.arange(0.0, t_end, 1.0 / fps)
    sx = _plane_series(result, "x", times)
    sy = _plane_series(result, "y", times)
    x, y = r * (sx[0] + sx[1]), r * (sy[0] + sy[1])
    path = np.vstack([x, y, 0.002 * np.ones_like(x)])
    meshcat.SetLine("/path/actual", path, 2.0, Rgba(0.1, 0.6, 0.1))
    if plan is not None and hasattr(plan, "floor_path"):
        t_plan = np.linspace(plan.t0, plan.tf, 500)
        planned = plan.floor_path(t_plan)
        meshcat.SetLine("/path/planned", np.vstack(
            [planned, 0.004 * np.ones(t_plan.size)]), 2.0,
            Rgba(0.2, 0.2, 0.9))
    meshcat.StartRecording(fps, set_visualizations_while_recording=False)
    for i, t in enumerate(times):
        pitch, roll = sx[1, i], -sy[1, i]
        centre = [x[i], y[i], r]
        meshcat.SetTransform("/ballbot/ball", RigidTransform(
            RollPitchYaw(-(sy[0, i] + sy[1, i]), sx[0, i] + sx[1, i], 0.0),
            centre), t)
        body = RigidTransform(RollPitchYaw(roll, pitch, 0.0), centre)
        # The cylinder's axis is its z; its centre sits l up the body.
        meshcat.SetTransform("/ballbot/body", body.multiply(
            RigidTransform([0.0, 0.0, parameters_l])), t)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    filename.parent.mkdir(parents=True, exist_ok=True)
    filename.write_text(meshcat.StaticHtml(), encoding="utf-8")
    return filename
