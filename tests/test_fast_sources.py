"""The stacked plan source equals the separate TrajectorySources."""

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.planning import PlaneTrajectories, plan_static_move_3d
from ballbot_drake.simulation import plane_trajectories
from ballbot_drake.simulation.sources import stacked_plan
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial


@pytest.fixture(scope="module")
def planes():
    p = BallbotParameters()
    return plane_trajectories(plan_static_move_3d(p, (0.0, 0.0),
                                                  (1.0, 0.6)))


def _outputs(systems, t):
    values = []
    for system in systems:
        context = system.CreateDefaultContext()
        context.SetTime(t)
        values.append(system.get_output_port().Eval(context))
    return np.concatenate(values)


@pytest.mark.parametrize("plane", ["x", "y"])
def test_stacked_plan_equals_the_separate_sources(planes, plane):
    plan = planes[plane]
    separate = [TrajectorySource(plan.body, output_derivative_order=1),
                TrajectorySource(plan.ball)]
    stacked = [TrajectorySource(stacked_plan(plan))]
    breaks = np.asarray(plan.body.get_segment_times())
    times = np.concatenate([
        np.linspace(-2.0, plan.end_time + 50.0, 1501), breaks,
        [plan.end_time, np.nextafter(plan.end_time, np.inf), 1e7]])
    past = 0
    for t in times:
        expected = _outputs(separate, t)
        np.testing.assert_allclose(_outputs(stacked, t), expected,
                                   rtol=0, atol=1e-12)
        past += t > plan.end_time
    assert past > 100
    # the held rate past the end is zero as the source's, not the end's
    assert abs(plan.body.derivative(1).value(plan.end_time)[0, 0]) > 1e-9


def test_stacked_plan_refuses_different_breaks(planes):
    plan = planes["x"]
    ball = PiecewisePolynomial.FirstOrderHold([0.0, 1.0, 2.0],
                                              np.zeros((2, 3)))
    with pytest.raises(ValueError, match="different breaks"):
        stacked_plan(PlaneTrajectories(body=plan.body, ball=ball,
                                       torque=plan.torque))
