"""A self-contained 3D animation of a closed-loop run: Drake's Meshcat with
a recording, exported with StaticHtml (the page needs no server and no
network).  Frame convention as ballbot_drake.model.build_ballbot_3d:
pitch = +phi_x (about +y), roll = -phi_y (about +x).

Drake's Meshcat always runs a websocket server while it exists; the one
made here listens on localhost only, quietly, and is closed when the file
is written."""

import contextlib
import html
import logging
import math
from pathlib import Path

import numpy as np

from pydrake.geometry import (
    Box, Cylinder, Meshcat, MeshcatParams, Rgba, Sphere)
from pydrake.math import RigidTransform, RollPitchYaw

from ballbot_drake.model.files import write_file
from ballbot_drake.simulation.runs import made_by

#: The camera's vertical field of view (deg): narrow, so the perspective
#: does not exaggerate the body's lean.
CAMERA_FOV_DEG = 30.0


@contextlib.contextmanager
def local_meshcat():
    """A Meshcat whose server listens on localhost only, created without
    its "Meshcat listening" log line."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        meshcat = Meshcat(MeshcatParams(host="localhost",
                                        show_stats_plot=False))
    finally:
        logger.setLevel(level)
    try:
        yield meshcat
    finally:
        del meshcat


def frame_camera(meshcat, xy, height):
    """A side view (from -y, slightly above) of the floor points ``xy``
    (2, n) and a robot ``height`` m tall, close enough that the robot
    fills a good part of the view."""
    lo, hi = np.min(xy, axis=1), np.max(xy, axis=1)
    centre = 0.5 * (lo + hi)
    half = max(0.5 * float(np.max(hi - lo)), 0.6 * height, 0.5)
    distance = 1.15 * half / math.tan(math.radians(CAMERA_FOV_DEG / 2))
    camera = Meshcat.PerspectiveCamera(fov=CAMERA_FOV_DEG)
    meshcat.SetCamera(camera)
    target = [centre[0], centre[1], 0.5 * height]
    meshcat.SetCameraPose([centre[0], centre[1] - distance,
                           0.5 * height + 0.25 * distance], target)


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
    path (if ``plan``) and the actual one.  ``meshcat``: draw into this
    one (e.g. with walls already added); default a local_meshcat().
    Returns the path."""
    filename = Path(filename)
    if meshcat is None:
        with local_meshcat() as meshcat:
            return write_html_animation(result, filename, plan=plan,
                                        fps=fps, body_radius=body_radius,
                                        meshcat=meshcat)
    r = result.parameters.r
    parameters_l = result.parameters.l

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
    lo = np.min([x, y], axis=1) - 1.0
    hi = np.max([x, y], axis=1) + 1.0
    size, middle = hi - lo, 0.5 * (lo + hi)
    meshcat.SetObject("/floor", Box(size[0], size[1], 0.01),
                      Rgba(0.85, 0.85, 0.85))
    meshcat.SetTransform("/floor", RigidTransform(
        [middle[0], middle[1], -0.005]))
    frame_camera(meshcat, np.array([x, y]), 2 * parameters_l)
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
    return write_static_html(meshcat, filename, page_title(result))


def page_title(result):
    """The page title of a run's animation: what made it (made_by) and
    where it went."""
    x, y = result.goal_m
    return f"ballbot_drake run to ({x:.3g}, {y:.3g}) m: {made_by(result)}"


def write_static_html(meshcat, filename, title):
    """Writes meshcat's scene and recording as a self-contained page
    titled ``title`` (model.files.write_file: whole or not at all);
    returns the path."""
    page = meshcat.StaticHtml().replace(
        "<title>Drake MeshCat</title>",
        f"<title>{html.escape(title)}</title>", 1)
    return write_file(filename, page)
