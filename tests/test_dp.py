"""The dynamic-programming region and policy (control/dp.py): a tiny
value iteration, its file, the policy as a controller, the push's
state against angular momentum, and the bundled policy."""

import numpy as np
import pytest

from pydrake.math import BarycentricMesh

from ballbot_drake import BallbotParameters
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


def test_the_controller_is_the_policy_at_the_mesh_points(tiny):
    """tau = pi(x - x_p): at a mesh point offset by the plan, the
    policy's value there."""
    controller = DpController(tiny, torque_limit=25.0)
    context = controller.CreateDefaultContext()
    points = BarycentricMesh(TINY.state_grid()).get_all_mesh_points()
    plan = np.array([0.4, 0.01, 0.2, 0.0])
    for k in (0, 40, 74):
        controller.GetInputPort("plan_state").FixValue(context, plan)
        controller.GetInputPort("state").FixValue(context,
                                                  plan + points[:, k])
        np.testing.assert_allclose(
            controller.GetOutputPort("torque").Eval(context),
            [tiny.torque[k]], rtol=1e-9, atol=1e-9)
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


def test_the_bundled_policy_balances_from_a_lean():
    """--controller dp: the bundled policy keeps the robot up from 8 deg
    (it does not hold the position: docs/control.md)."""
    loop = build_loop(None, controller="dp")
    metrics = simulate(loop, t_final=3.0, initial_states={
        "x": [0.0, np.radians(8.0), 0.0, 0.0]}).metrics
    assert not metrics["fell"] and metrics["peak_torque_Nm"] <= 25.0 + 1e-9
    assert abs(metrics["final_lean_deg"][0]) < 4.0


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
