"""The dynamic-programming region and policy (control/dp.py): a tiny
value iteration (with and without the floor's friction limit), its
file, the policy handed over to the PID cascade as a controller, the
push's state against angular momentum, the friction limits, and the
bundled policy."""

import dataclasses

import numpy as np
import pytest

from pydrake.math import BarycentricMesh
from pydrake.symbolic import Variable

from ballbot_drake import BallbotParameters
from ballbot_drake.model import planar_friction_demand
from ballbot_drake.cli_run import GOAL_TOLERANCE, SPEED_TOLERANCE
from ballbot_drake.control import ControllerGains
from ballbot_drake.control.dp import (
    HANDOVER_SCALE, DpController, DpMesh, DpPolicy, FrictionLimitedTorque,
    friction_limits, handover_weight, push_state, recoverable_at,
    solve_recoverable)
from ballbot_drake.control.pid import PidCascade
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
    assert loaded.friction is None
    np.testing.assert_array_equal(loaded.J, tiny.J)


def test_the_handover_weight():
    """w = 1 within the scale's unit ellipse, 0 beyond twice it, linear in
    the radius between; the same expression on symbolic inputs."""
    a, b = HANDOVER_SCALE
    for error, w in (([0.0, 0.0], 1.0), ([a, 0.0], 1.0), ([0.0, -b], 1.0),
                     ([1.5 * a, 0.0], 0.5), ([0.6 * a, -0.8 * b], 1.0),
                     ([-1.2 * a, 1.6 * b], 0.0), ([0.0, 3 * b], 0.0)):
        assert handover_weight(error) == pytest.approx(w, abs=1e-12)
    e = [Variable("e"), Variable("edot")]
    expression = handover_weight(e)
    assert expression.Evaluate({e[0]: 1.5 * a, e[1]: 0.0}) == \
        pytest.approx(0.5, abs=1e-12)


def test_the_controller_hands_the_policy_over_to_the_cascade(tiny):
    """tau = w tau_pid + (1 - w) pi([0, phi - phi_p, thetadot - thetadot_p,
    phidot - phidot_p]): far from the plan the policy's value at a mesh
    point offset by the plan, near it the PID cascade's torque, between
    the blend (the ball on its plan: phi_d = phi_p)."""
    controller = DpController(tiny, torque_limit=25.0)
    context = controller.CreateDefaultContext()
    cascade = PidCascade(controller.gains, torque_limit=25.0)
    at = cascade.CreateDefaultContext()
    mesh = BarycentricMesh(TINY.state_grid())
    plan = np.array([0.4, 0.01, 0.2, 0.0])
    controller.GetInputPort("plan_state").FixValue(context, plan)
    cascade.GetInputPort("theta_plan").FixValue(at, plan[[0, 2]])
    cascade.GetInputPort("phi_plan").FixValue(at, plan[[1, 3]])
    a, b = HANDOVER_SCALE

    def torques(offset):
        controller.GetInputPort("state").FixValue(context, plan + offset)
        cascade.GetInputPort("state").FixValue(at, plan + offset)
        policy = mesh.Eval(tiny.torque[None, :], [0.0, *offset[1:]])[0]
        return (controller.GetOutputPort("torque").Eval(context)[0],
                cascade.GetOutputPort("torque").Eval(at)[0], policy)

    points = mesh.get_all_mesh_points()
    k = np.flatnonzero((points[1] != 0.0) & (points[2] != 0.0))[0]
    tau, _, policy = torques(points[:, k])  # 10 deg or more off: w = 0
    assert tau == pytest.approx(tiny.torque[k], abs=1e-9)
    assert policy == pytest.approx(tiny.torque[k], abs=1e-9)
    tau, pid, _ = torques(np.array([0.0, 0.5 * a, 0.0, 0.5 * b]))
    assert tau == pytest.approx(pid, abs=1e-9)
    tau, pid, policy = torques(np.array([0.0, 1.5 * a, 0.0, 0.0]))
    assert pid != pytest.approx(policy, abs=1.0)
    assert tau == pytest.approx(0.5 * (pid + policy), abs=1e-9)
    # Upright and still, the ball 3 m behind its plan: the tracking law's
    # phi_d is at its compensation limit (the balancing error alone
    # would give w = 0) but the body is at the policy's rest: the cascade.
    tau, pid, _ = torques(np.array([-30.0, 0.0, 0.0, 0.0]))
    assert abs(pid) > 1.0
    assert tau == pytest.approx(pid, abs=1e-9)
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


def test_the_dp_controller_comes_home_from_a_position_offset_at_rest():
    """At rest and upright 2 m from the plan's rest point (the policy's
    own rest: it gives no torque there), the hand-over gives the cascade
    the robot and it comes home."""
    loop = build_loop(None, controller="dp")
    result = simulate(loop, t_final=30.0, initial_states={
        "x": [2.0 / BallbotParameters().r, 0.0, 0.0, 0.0]})
    x, v = result.floor_position("x")
    assert not result.metrics["fell"]
    assert abs(x[-1]) < GOAL_TOLERANCE and abs(v[-1]) < SPEED_TOLERANCE


def test_missing_policy_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="cannot read a DP policy from"):
        DpPolicy.load(tmp_path / "none.npz")


def test_the_bundled_policy_comes_home_to_rest_from_a_lean():
    """--controller dp holding its place from 12 deg: the ball runs out,
    the policy rights the body and the cascade brings the ball back and
    holds it there: within the goal tolerance and at rest (slower than
    the goal's speed tolerance) for the run's last 2 s."""
    loop = build_loop(None, controller="dp")
    result = simulate(loop, t_final=12.0, initial_states={
        "x": [0.0, np.radians(12.0), 0.0, 0.0]})
    assert not result.metrics["fell"]
    assert result.metrics["peak_torque_Nm"] <= 25.0 + 1e-9
    # The cascade's tracking law is logged: at its limit while far out.
    assert result.metrics["peak_compensation_deg"] == pytest.approx(
        ControllerGains().compensation_limit_deg, rel=1e-9)
    x, v = result.floor_position("x")
    late = result.times["x"] >= 10.0
    assert np.max(np.abs(x)) > 1.0  # the lean did send it away
    assert np.max(np.abs(x[late])) < GOAL_TOLERANCE
    assert np.max(np.abs(v[late])) < SPEED_TOLERANCE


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


def test_the_friction_limits_are_where_the_demand_reaches_mu():
    """At lo and hi the no-slip robot's friction demand is mu (the floor
    carries them exactly), between it is less; FrictionLimitedTorque
    clips a command to them and to the drive limit."""
    p = BallbotParameters()
    states = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.35, 0.0, 0.0],
                       [0.0, 0.35, 5.0, -1.0], [0.0, -0.35, -5.0, 1.7]]).T
    lo, hi = friction_limits(p, 0.5, states)
    for tau in (lo, hi):
        np.testing.assert_allclose(planar_friction_demand(p, states, tau),
                                   0.5, rtol=1e-12)
    assert np.all(planar_friction_demand(p, states, (lo + hi) / 2) < 0.5)
    limit = FrictionLimitedTorque(p, 0.5, 25.0)
    context = limit.CreateDefaultContext()
    for k in range(states.shape[1]):
        limit.GetInputPort("state").FixValue(context, states[:, k])
        for command in (-40.0, -20.0, 0.0, 20.0, 40.0):
            limit.GetInputPort("torque_command").FixValue(context, [command])
            expected = np.clip(np.clip(command, lo[k], hi[k]), -25, 25)
            assert limit.GetOutputPort("torque").Eval(context)[0] == \
                pytest.approx(expected, abs=1e-12)
    with pytest.raises(ValueError, match="mu must be > 0 and finite, got 0"):
        FrictionLimitedTorque(p, 0.0, 25.0)
    with pytest.raises(ValueError, match="finite, got inf"):
        FrictionLimitedTorque(p, np.inf, 25.0)
    with pytest.raises(ValueError, match="torque_limit must be > 0 N m and "
                                         "finite, got -1"):
        FrictionLimitedTorque(p, 0.5, -1.0)
    # More friction carries more torque, never less; on a floor of mu = 10
    # one side stops bounding it where the torque loads the floor faster
    # than it pushes.
    wide_lo, wide_hi = friction_limits(p, 10.0, states)
    assert np.all(wide_lo <= lo) and np.all(wide_hi >= hi)
    inside = np.clip(np.zeros(states.shape[1]), wide_lo, wide_hi)
    assert np.all(planar_friction_demand(p, states, inside) <= 10.0)
    for tau in (wide_lo, wide_hi):
        finite = np.isfinite(tau)
        np.testing.assert_allclose(planar_friction_demand(
            p, states[:, finite], tau[finite]), 10.0, rtol=1e-9)


def test_a_tiny_friction_limited_value_iteration(tmp_path):
    """With the floor friction the value iteration runs the plant behind
    the friction limit: upright rest stays recoverable, and the policy's
    file keeps its mu."""
    mesh = dataclasses.replace(TINY, phi_deg=(30.0,), phidot_deg_s=(150.0,),
                               time_step=0.02)
    policy = solve_recoverable(25.0, mesh, friction=0.5)
    assert recoverable_at(policy, [[0.0, 0.0, 0.0, 0.0]])[0]
    assert DpPolicy.load(policy.save(tmp_path / "mu.npz")).friction == 0.5
    assert DpPolicy.load(tmp_path / "mu.npz").torque_limit == 25.0
