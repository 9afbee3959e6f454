"""The ballbot as a 3D MultibodyPlant (ballbot_drake.model.multibody):
the exact planar cross-check, open-loop falls against the planar plant,
standing still, the sign convention in both planes, the parameters, the
traction metrics, and the closed loop through build_closed_loop."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from ballbot_drake.model import (
    PLANES, BallbotMultibody, BallbotParameters, BallbotPlant3D,
    MultibodyParameters, PlanarChain, dynamics, planar_friction_demand)
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.simulation.runs import traction_metrics

P = BallbotParameters()
#: Explicit third-order Runge-Kutta at accuracy 1e-3, steps <= 0.1 s.
RK3 = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-3)
DEG = np.pi / 180


def test_reduced_chain_dynamics_are_the_papers():
    """T^T M T and T^T (C v - tau_g) of the MultibodyPlant chain equal
    Eq. 2 and Eq. 3 + 4 at random states."""
    chain = PlanarChain(P)
    rng = np.random.default_rng(16)
    for x in rng.uniform(-1, 1, (200, 4)) * [10.0, 1.2, 5.0, 3.0]:
        M, bias = chain.reduced_dynamics(x)
        expected_bias = dynamics.coriolis_vector(P, x[1], x[3]) \
            + dynamics.gravity_vector(P, x[1])
        np.testing.assert_allclose(M, dynamics.mass_matrix(P, x[1]),
                                   rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(bias, expected_bias, rtol=1e-12,
                                   atol=1e-12)


def _open_loop(plant, initial, planar=False, t_final=1.0):
    """Zero torque and push from ``initial`` ({plane: x}) on ``plant``
    (BallbotPlant3D if ``planar``); the final state_x, state_y, position
    and the Simulator's context."""
    builder = DiagramBuilder()
    builder.AddSystem(plant)
    zero = builder.AddSystem(ConstantVectorSource([0.0]))
    for name in ("torque_x", "torque_y") + (
            () if planar else ("body_force_x", "body_force_y")):
        builder.Connect(zero.get_output_port(), plant.GetInputPort(name))
    logs = {name: LogVectorOutput(plant.GetOutputPort(name), builder)
            for name in ("state_x", "state_y", "position")}
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    x0 = {plane: np.zeros(4) for plane in PLANES}
    x0.update(initial)
    if planar:
        simulator.get_mutable_integrator().set_target_accuracy(1e-9)
        for plane in PLANES:
            plant.GetSubsystemByName(f"plant_{plane}").set_state(
                plant.GetSubsystemByName(f"plant_{plane}")
                .GetMyMutableContextFromRoot(context), x0[plane])
    else:
        plant.set_planar_states(plant.GetMyMutableContextFromRoot(context),
                                x0)
    simulator.AdvanceTo(t_final)
    return {name: log.FindLog(context).data()[:, -1]
            for name, log in logs.items()}, context


FALLS = [{"x": [0, 1 * DEG, 0, 0]}, {"y": [0, 1 * DEG, 0, 0]},
         {"x": [0, 1 * DEG, 0, 0], "y": [0, 1 * DEG, 0, 0]},
         {"x": [0.2, 1 * DEG, 0.5, 0], "y": [-0.1, -0.5 * DEG, 0, 0.01]}]


@pytest.fixture(scope="module")
def planar_falls():
    """BallbotPlant3D's final outputs from each of FALLS."""
    return [_open_loop(BallbotPlant3D(), initial, planar=True)[0]
            for initial in FALLS]


@pytest.mark.parametrize("variant, tolerance_deg",
                         [("coupler", 0.012), ("contact", 0.02)])
@pytest.mark.parametrize("fall", range(len(FALLS)))
def test_zero_torque_fall_matches_the_planar_plant(planar_falls, variant,
                                                   tolerance_deg, fall):
    """1 s of free fall from a tilt (the lean grows to 4.7-8.3 deg): both
    variants follow BallbotPlant3D within 20 um of floor position and a
    small lean difference: the 1 ms step's (0.005 deg per plane leaning
    from 1 deg; 0.0008 deg at 0.1 ms), plus for the 3D robot leaning in
    both planes their coupling, O(phi^2), 0.016 deg at 4.7 deg in each.
    A plane not tilted stays still (the sign convention of
    build_ballbot_3d in both planes)."""
    initial, planar = FALLS[fall], planar_falls[fall]
    model, _ = _open_loop(BallbotMultibody(variant=variant), initial)
    for plane in PLANES:
        ours, ref = model[f"state_{plane}"], planar[f"state_{plane}"]
        assert abs(ours[1] - ref[1]) < tolerance_deg * DEG, plane
        if plane not in initial:
            np.testing.assert_allclose(ours, 0.0, atol=1e-12)
    np.testing.assert_allclose(model["position"][:2],
                               planar["position"][:2], atol=2e-5)
    assert abs(planar["state_x"][1]) > 4 * DEG or "x" not in initial


def test_the_3d_robot_stands_still():
    """Upright at rest with no torque: it sinks m g / k into the floor,
    the floor carries its weight, and nothing drifts in 1 s."""
    plant = BallbotMultibody()
    out, context = _open_loop(plant, {})
    np.testing.assert_allclose(out["position"], 0.0, atol=1e-12)
    for plane in PLANES:
        np.testing.assert_allclose(out[f"state_{plane}"], 0.0, atol=1e-12)
    plant_context = plant.GetMyContextFromRoot(context)
    weight = (P.m_ball + P.m_body) * P.g
    force = plant.GetOutputPort("contact_force").Eval(plant_context)
    np.testing.assert_allclose(force, [0.0, 0.0, weight], rtol=1e-6,
                               atol=1e-9)
    mb = plant.multibody_plant()
    height = mb.GetJointByName("slide_z").get_translation(
        mb.GetMyContextFromRoot(context))
    # slide_z is the body's base: it sits 61 nm below the ball centre on
    # the ball constraint's (near-rigid) SAP compliance.
    np.testing.assert_allclose(P.r - height, weight / 1e7, rtol=2e-3)


def test_set_planar_states_reads_back_through_the_outputs():
    plant = BallbotMultibody()
    context = plant.CreateDefaultContext()
    mb = plant.multibody_plant()
    height = mb.GetJointByName("slide_z").get_translation(
        mb.GetMyContextFromRoot(context))
    # The default context stands at the static sink, m g / k.
    np.testing.assert_allclose(
        height, P.r - (P.m_ball + P.m_body) * P.g / 1e7, rtol=1e-12)
    states = {"x": [0.3, 0.02, -0.4, 0.1], "y": [-0.2, -0.03, 0.2, 0.05]}
    plant.set_planar_states(context, states)
    for plane in PLANES:
        np.testing.assert_allclose(
            plant.GetOutputPort(f"state_{plane}").Eval(context),
            states[plane], rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="states must map"):
        plant.set_planar_states(context, {"z": [0, 0, 0, 0]})


def test_parameters_live_in_the_context():
    plant = BallbotMultibody(variant="coupler")
    context = plant.CreateDefaultContext()
    assert plant.get_ballbot_parameters(context) == P
    heavier = P.scaled(m_body=1.2, I_body=1.1, D_c=0.5)
    plant.set_ballbot_parameters(context, heavier)
    assert plant.get_ballbot_parameters(context) == heavier
    with pytest.raises(ValueError, match="built for r = 0.1058"):
        plant.set_ballbot_parameters(context, P.replace(r=0.12))
    with pytest.raises(ValueError, match="floor_friction must be"):
        MultibodyParameters(floor_friction=0.0)
    with pytest.raises(ValueError, match="unknown variant 'planar'"):
        BallbotMultibody(variant="planar")


def test_traction_metrics():
    force = np.array([[0.0, 30.0, -80.0], [0.0, 40.0, 0.0],
                      [0.0, 500.0, 400.0]])
    slip = np.array([[0.0, 0.0, 0.03], [0.0, 0.001, 0.04]])
    metrics = traction_metrics(force, slip, times=[0.0, 0.5, 1.0])
    assert metrics["peak_friction_demand"] == pytest.approx(0.2)
    assert metrics["peak_slip_speed_m_per_s"] == pytest.approx(0.05)
    assert metrics["slipped"] and metrics["slip_time_s"] == 0.0
    with pytest.raises(ValueError, match="expected contact_force"):
        traction_metrics(force[:2], slip)


def test_planar_friction_demand_at_rest_and_under_torque():
    """Upright at rest nothing is needed; a torque tau on the resting
    robot needs |F_t| / F_n from the momentum balance."""
    states = np.zeros((4, 2))
    demand = planar_friction_demand(P, states, [0.0, 20.0], "none")
    assert demand[0] == 0.0
    qdd = dynamics.generalized_acceleration(P, [0, 0], [0, 0], 20.0, "none")
    m = P.m_ball + P.m_body
    expected = abs(m * P.r * qdd.sum() + P.m_body * P.l * qdd[1]) / (m * P.g)
    assert demand[1] == pytest.approx(expected, rel=1e-12)


def _balance(**options):
    loop = build_closed_loop(None, plant="multibody", **options)
    return simulate(loop, t_final=3.0, simulator_config=RK3,
                    initial_states={"x": [0.0, 2 * DEG, 0.0, 0.0]}).metrics


def test_default_gains_spin_the_ball_from_a_2_deg_tilt():
    """With the paper's unlimited drive (torque_limit_Nm None), Kp x 2 deg =
    288 N m needs several times the floor's mu N at mu = 0.5: the ball
    spins (fast at its contact point, for over half a second) and 3 s
    later the robot is over 0.1 m off."""
    metrics = _balance(floor_friction=0.5, torque_limit_Nm=None)
    assert metrics["slipped"] and metrics["peak_slip_speed_m_per_s"] > 5.0
    assert metrics["slip_time_s"] > 0.5
    assert abs(metrics["final_position_m"][0]) > 0.1
    assert metrics["peak_friction_demand"] == pytest.approx(0.5, abs=0.03)


def test_a_torque_limit_keeps_the_2_deg_recovery_on_mu_half():
    """With the drive capped at 25 N m (below mu m g r = 28 N m at
    mu = 0.5) the same gains recover without spinning."""
    metrics = _balance(floor_friction=0.5, torque_limit_Nm=25.0)
    assert not metrics["fell"] and metrics["peak_torque_Nm"] <= 25.0
    assert metrics["peak_friction_demand"] < 0.45
    assert not metrics["slipped"]
    assert abs(metrics["final_position_m"][0]) < 0.05
    assert abs(metrics["final_lean_deg"][0]) < 0.1


def test_a_diagonal_move_in_closed_loop_matches_the_planar_model():
    """(0.3, 0.3) m under a 2 deg lean limit, default gains, mu = 0.5:
    the 3D robot ends within 0.5 mm of the planar model and 1 cm of the
    goal, yaws less than 0.1 deg, needs the floor friction the planar
    model predicts (within 5 %) and never slips."""
    plan = plan_static_move_3d(P, (0.0, 0.0), (0.3, 0.3),
                               max_lean=2 * DEG)
    full = simulate(build_closed_loop(plan, plant="multibody",
                                      floor_friction=0.5),
                    settle_time=1.5, simulator_config=SimulatorConfig(
                        accuracy=1e-3, max_step_size=1e-3)).metrics
    planar = simulate(build_closed_loop(plan), settle_time=1.5)
    np.testing.assert_allclose(full["final_position_m"],
                               planar.metrics["final_position_m"], atol=5e-4)
    np.testing.assert_allclose(full["final_position_m"], [0.3, 0.3],
                               atol=1e-2)
    assert full["peak_yaw_deg"] < 0.1 and not full["slipped"]
    predicted = np.max(planar_friction_demand(
        P, planar.states, {k: planar.torques[k] for k in planar.states}))
    assert full["peak_friction_demand"] == pytest.approx(predicted,
                                                         rel=0.05)
    assert full["peak_friction_demand"] < 0.25


def test_the_html_replays_the_rigid_bodies(tmp_path):
    """A plant="multibody" run keeps its plant states (plant_samples) and
    write_multibody_html replays them with the plant's own geometry."""
    from ballbot_drake.views import write_multibody_html
    result = simulate(build_closed_loop(None, plant="multibody"),
                      t_final=0.3, simulator_config=RK3,
                      initial_states={"x": [0.0, 0.5 * DEG, 0.0, 0.0]})
    times, states = result.plant_samples["multibody_state"]
    assert states.shape == (25, times.size) and times[-1] == pytest.approx(
        0.3)
    path = write_multibody_html(result, tmp_path / "run.html")
    text = path.read_text(encoding="utf-8")
    assert "<html" in text.lower() and len(text) > 10_000
    planar = simulate(build_closed_loop(None), t_final=0.3)
    with pytest.raises(ValueError, match="no multibody_state samples"):
        write_multibody_html(planar, tmp_path / "planar.html")


def test_the_html_replay_draws_the_geometry_the_run_used(tmp_path):
    """A run's metrics name its MultibodyParameters, and the replay draws
    with them by default: the same page as with them given, not the one
    of the default body radius."""
    from ballbot_drake.views import write_multibody_html
    result = simulate(build_closed_loop(
        None, plant="multibody", floor_friction=0.8,
        multibody={"body_radius_m": 0.15}), t_final=0.05,
        simulator_config=RK3)
    used = result.metrics["multibody_parameters"]
    assert used["body_radius_m"] == 0.15 and used["floor_friction"] == 0.8

    def page(name, multibody=None):
        return write_multibody_html(result, tmp_path / name,
                                    multibody=multibody).read_text()
    default = page("default.html")
    assert default == page("used.html", MultibodyParameters(**used))
    assert default != page("other.html", MultibodyParameters(
        floor_friction=0.8))
