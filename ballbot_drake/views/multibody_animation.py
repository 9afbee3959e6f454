"""A self-contained HTML replay of a run of the 3D MultibodyPlant ballbot
(BallbotMultibody, variant "contact"): its own SceneGraph geometry (the
ball sphere with its bands, the body cylinder, the floor) drawn by Drake's
MeshcatVisualizer at the logged plant states, so the page shows the rigid
bodies rolling, slipping and yawing as simulated."""

from pathlib import Path

import numpy as np

from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import DiagramBuilder

from ballbot_drake.model import BallbotMultibody, MultibodyParameters
from ballbot_drake.views.animation import (
    frame_camera, local_meshcat, write_static_html, page_title)


def write_multibody_html(result, filename, *, multibody=None, fps=30.0):
    """Writes an HTML file replaying ``result`` (a SimulationResult of a
    plant="multibody" run, whose plant_samples hold "multibody_state"):
    a fresh BallbotMultibody of result.parameters (``multibody``: its
    MultibodyParameters, for the geometry; by default those the run
    used, from its metrics) is set to each logged state at ``fps`` and
    published to a Meshcat recording.  Returns the path."""
    if "multibody_state" not in result.plant_samples:
        raise ValueError("the run has no multibody_state samples (it was "
                         "not a plant='multibody' contact run)")
    times, states = result.plant_samples["multibody_state"]
    filename = Path(filename)
    if multibody is None:
        multibody = MultibodyParameters(
            **result.metrics.get("multibody_parameters", {}))
    plant = BallbotMultibody(result.parameters, multibody)
    with local_meshcat() as meshcat:
        builder = DiagramBuilder()
        builder.AddSystem(plant)
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, plant.GetOutputPort("query"), meshcat,
            MeshcatVisualizerParams(publish_period=1.0 / fps))
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        mb = plant.multibody_plant()
        mb_context = mb.GetMyMutableContextFromRoot(context)
        positions = result.plant_samples.get("ball_centre")
        if positions is not None:
            frame_camera(meshcat, positions[1][:2],
                         2 * result.parameters.l)
        visualizer.StartRecording(False)
        for t in np.arange(times[0], times[-1], 1.0 / fps):
            i = min(int(np.searchsorted(times, t)), len(times) - 1)
            context.SetTime(float(t))
            mb.SetPositionsAndVelocities(mb_context, states[:, i])
            diagram.ForcedPublish(context)
        visualizer.StopRecording()
        visualizer.PublishRecording()
        return write_static_html(meshcat, filename, page_title(result))
