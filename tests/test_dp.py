"""The dynamic-programming region and policy (control/dp.py): a tiny
value iteration, its file, the policy as a controller, the push's
state against angular momentum, and the bundled policy."""

import numpy as np
import pytest

from pydrake.math import BarycentricMesh

from ballbot_drake import BallbotParameters
from ballbot_drake.cli_run import GOAL_TOLERANCE
from ballbot_drake.control import ControllerGains
from ballbot_drake.control.dp import (
    DpController, DpMesh, DpPolicy, push_state, recoverable_at,
    solve_recoverable)
from ballbot_drake.simulation import build_loop, simulate

TINY = DpMesh(phi_deg=(10.0, 30.0), thetadot=(20.0,),
              phidot_deg_s=(50.0, 150.0), torques=3, time_step=0.05,
              discount=0.99)


@pytest.fixture(scope="module")
def tiny():
    return solve_recoverable(25.0, TINY)


def test_tiny_value_iteration(tiny, tmp_path):
    """Upright rest costs nothing and is recoverable; the lean at the
    mesh's 30 deg edge, falling further, is not; the file round-trips."""
    assert tiny.J.shape == tiny.torque.shape == (5 * 3 * 5,)
    J = tiny.J.reshape(tiny.grid_shape(), order="F")
    assert J[2, 1, 2] == pytest.approx(0.0, abs=1e-9)
    assert recoverable_at(tiny, [[0.0, 0.0, 0.0, 0.0]])[0]
    assert not recoverable_at(tiny, [[0.0, np.radians(30), 0.0,
                                      np.radians(150)]])[0]
    assert np.all(np.abs(tiny.torque) <= 25.0 + 1e-9)
    tiny.save(tmp_path / "p.npz")
    loaded = DpPolicy.load(tmp_path / "p.npz")
    assert loaded.mesh == tiny.mesh and loaded.torque_limit == 25.0
    np.testing.assert_array_equal(loaded.J, tiny.J)


def test_the_controller_is_the_policy_about_the_tracking_lean(tiny):
    """tau = pi([0, phi - phi_d, 0, phidot - phidot_d]): on the plan's
    ball (no tracking error, phi_d = phi_p) the policy's value at a mesh
    point offset by the plan; with a ball error, about phi_d = phi_p +
    phi_c, phi_c the paper's linear tracking law's (by hand)."""
    controller = DpController(tiny, torque_limit=25.0,
                              gains=ControllerGains(braking_share=0.0))
    context = controller.CreateDefaultContext()
    mesh = BarycentricMesh(TINY.state_grid())
    points = mesh.get_all_mesh_points()
    plan = np.array([0.4, 0.01, 0.2, 0.0])
    controller.GetInputPort("plan_state").FixValue(context, plan)
    at_rest = np.flatnonzero(points[2] == 0.0)
    for k in at_rest[[0, 7, -1]]:
        controller.GetInputPort("state").FixValue(context,
                                                  plan + points[:, k])
        np.testing.assert_allclose(
            controller.GetOutputPort("torque").Eval(context),
            [tiny.torque[k]], rtol=1e-9, atol=1e-9)
    g = controller.gains
    x = np.array([0.3, 0.2, 0.5, -0.3])  # 0.1 rad behind, 0.3 rad/s ahead
    controller.GetInputPort("state").FixValue(context, x)
    phi_c = np.clip(g.track_kp * 0.1 + g.track_kd * -0.3,
                    -g.compensation_limit, g.compensation_limit)
    expected = mesh.Eval(tiny.torque[None, :],
                         [0.0, x[1] - plan[1] - phi_c, 0.0, x[3] - plan[3]])
    np.testing.assert_allclose(
        controller.GetOutputPort("torque").Eval(context), expected,
        rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="drive limit of 25 N m; got "
                                         "torque_limit = 50"):
        DpController(tiny, torque_limit=50.0)


def test_push_state_carries_the_impulse_moment():
    """The impulse I at the centre of mass (height r + l) gives the robot
    the angular momentum I (r + l) about the ball's floor contact (the
    floor's impulsive force acts there)."""
    p = BallbotParameters()
    _, _, thd, phd = push_state(10.0, p)
    ball = thd + phd  # the ball's absolute rate
    momentum = (p.I_ball + p.m_ball * p.r**2) * ball + p.I_body * phd \
        + p.m_body * (p.r + p.l) * (p.r * ball + p.l * phd)
    assert momentum == pytest.approx(10.0 * (p.r + p.l), rel=1e-12)


def test_missing_policy_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="cannot read a DP policy from"):
        DpPolicy.load(tmp_path / "none.npz")


def test_the_bundled_policy_comes_home_from_a_lean():
    """--controller dp holding its place from 8 deg: the ball runs out
    and the tracking law brings it back; within the goal tolerance of
    the start from 12 s on (the policy's torque steps leave a small
    rocking about it: docs/control.md)."""
    loop = build_loop(None, controller="dp")
    result = simulate(loop, t_final=15.0, initial_states={
        "x": [0.0, np.radians(8.0), 0.0, 0.0]})
    assert not result.metrics["fell"]
    assert result.metrics["peak_torque_Nm"] <= 25.0 + 1e-9
    x, _ = result.floor_position("x")
    late = result.times["x"] >= 12.0
    assert np.max(np.abs(x)) > 0.3  # the lean did send it away
    assert np.max(np.abs(x[late])) < GOAL_TOLERANCE


def test_a_tiny_policy_search_improves_its_objective():
    """diagrams/policy_search.py's CMA-ES on one short challenge (a 15 deg
    lean, 6 s, without the 1 m move's constraint) for two generations:
    never worse than the default gains, and better here."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent
                           / "diagrams"))
    import policy_search
    best, value, start, history = policy_search.search(
        generations=2, population=4, challenges=((15.0, 0.0, 6.0),),
        tracking=False, log=lambda text: None)
    assert len(history) == 2 and value < start
    assert policy_search.objective(
        best, "pid", None, None, ((15.0, 0.0, 6.0),)) == value


def test_the_policy_refuses_an_unlimited_drive():
    from ballbot_drake import build_closed_loop
    with pytest.raises(ValueError, match=r"controller 'dp': its policy is "
                       r"computed for a drive limit of 25 N m"):
        build_closed_loop(None, controller="dp", torque_limit_Nm=None)
