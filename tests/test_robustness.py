"""Robustness studies, Monte Carlo (local processes and Dask), and bad
input properties."""

import numpy as np
import pytest

from hypothesis import given, settings, strategies as st
from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake import BallbotParameters
from ballbot_drake.model import PAPER_MAX_LEAN, dynamics
from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.planning import PlanningError, plan_static_move
from ballbot_drake.analysis import (
    MonteCarloSpec, broken_loop, margins, max_push, mismatch_study,
    montecarlo)


def test_mismatch_of_body_mass():
    rows = mismatch_study(fields=("m_body",), fractions=(0.2,))
    assert len(rows) == 2
    for _field, _fraction, _run, error, fell, _ in rows:
        assert not fell
        assert error < 0.02


def test_plant_parameters_per_context_equal_a_rebuilt_plant():
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 0.5 / p.r, max_lean=PAPER_MAX_LEAN)
    heavy = p.scaled(m_body=1.2, D_c=0.7)
    per_context = simulate(build_closed_loop(plan), plant_parameters=heavy,
                           settle_time=2.0)
    rebuilt = simulate(build_closed_loop(plan, plant_parameters=heavy),
                       settle_time=2.0)
    np.testing.assert_allclose(per_context.metrics["final_position_m"],
                               rebuilt.metrics["final_position_m"], rtol=0,
                               atol=1e-6)  # m
    np.testing.assert_allclose(per_context.states["x"][:, -1],
                               rebuilt.states["x"][:, -1], rtol=0,
                               atol=1e-6)  # rad, rad/s


def _recovers_from_push(force, duration=0.1):
    """Pure balancing pushed at t = 1 s: the lean never passes 30 deg and
    ends within 0.5 deg of upright (max_push's "survives")."""
    loop = build_closed_loop(None, push={"x": {
        "start_s": 1.0, "duration_s": duration, "force_N": force}})
    m = simulate(loop, t_final=10.0, fall_limit_deg=90.0,
                 simulator_config=SimulatorConfig(accuracy=1e-4)).metrics
    return m["peak_lean_deg"] < 30.0 and abs(m["final_lean_deg"][0]) < 0.5


def test_largest_push_at_rest_is_the_survival_boundary():
    """The bisection's answer is survived and a push one tolerance
    harder is not; 10 N s (100 N for 0.1 s) is survived in
    test_closed_loop, so the boundary lies above it."""
    impulse = max_push(tolerance=20.0)
    force = impulse / 0.1
    assert force > 100.0
    assert _recovers_from_push(force)
    assert not _recovers_from_push(force + 20.0)


def test_sample_and_hold_beyond_the_delay_margin_fails():
    """The balancing loop's delay margin is 24.5 ms; with the paper's
    unlimited drive a 25 Hz sample and hold (about 1.5 periods = 60 ms
    of delay) loses the robot, 200 Hz does not.  With the default 25 N m
    drive limit the 25 Hz loop does not fall but never settles: the
    saturation bounds an oscillation of the lean (over 1 deg peak to
    peak in the last 4 s)."""
    delay_margin = margins(broken_loop(loop="balancing")).delay_margin_s
    np.testing.assert_allclose(delay_margin, 0.0245, atol=5e-5)
    assert 1.5 * 0.005 < delay_margin < 1.5 * 0.04
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 0.3 / p.r, max_lean=PAPER_MAX_LEAN)

    def run(period, torque_limit):
        return simulate(build_closed_loop(plan, control_period_s=period,
                                          torque_limit_Nm=torque_limit),
                        simulator_config=SimulatorConfig(accuracy=1e-4))
    fast = run(0.005, None).metrics
    slow = run(0.04, None).metrics
    assert not fast["fell"] and abs(fast["final_position_m"][0] - 0.3) < 0.01
    assert slow["fell"]
    limited = run(0.04, 25.0)
    lean = limited.states["x"][1]
    late = limited.times["x"] > limited.times["x"][-1] - 4.0
    assert not limited.metrics["fell"]
    assert np.degrees(np.ptp(lean[late])) > 1.0
    assert limited.metrics["peak_torque_Nm"] == pytest.approx(25.0)


def test_montecarlo_is_reproducible_and_worker_independent():
    spec = MonteCarloSpec(sigma_phi_deg=0.0, sigma_theta=0.0)
    one = montecarlo(samples=2, seed=5, workers=1, target=(0.3, 0.2),
                     spec=spec)
    two = montecarlo(samples=2, seed=5, workers=2, target=(0.3, 0.2),
                     spec=spec)
    np.testing.assert_allclose(one["errors"], two["errors"], rtol=0,
                               atol=1e-6)  # m
    assert one["success_rate"] == 1.0
    other = montecarlo(samples=2, seed=6, workers=1, target=(0.3, 0.2),
                       spec=spec)
    assert np.max(np.abs(one["errors"] - other["errors"])) > 1e-6


def test_montecarlo_on_a_dask_local_cluster():
    """The Dask path's results equal the local ones.  Its workers are
    threads of this process (a process pool's pickling and spawned
    workers are tested above, with workers = 2)."""
    distributed = pytest.importorskip("distributed")
    spec = MonteCarloSpec(sigma_phi_deg=0.0, sigma_theta=0.0)
    local = montecarlo(samples=2, seed=5, workers=1, target=(0.3, 0.2),
                       spec=spec)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  processes=False, dashboard_address=":0"
                                  ) as cluster:
        with distributed.Client(cluster) as client:
            remote = montecarlo(samples=2, seed=5, target=(0.3, 0.2),
                                spec=spec, scheduler=client)
    np.testing.assert_allclose(remote["errors"], local["errors"], rtol=0,
                               atol=1e-6)  # m


physical_mass = st.floats(1e-3, 1e4)
physical_length = st.floats(0.05, 10.0)


def test_montecarlo_bad_input():
    with pytest.raises(ValueError, match="samples must be an integer >= 1"):
        montecarlo(samples=0)


# Property-based: no input makes the model return NaN silently.

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
positive = st.floats(1e-3, 1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(m_body=physical_mass, l=physical_length, I_body=st.floats(1e-3, 1.0),
       r=physical_length,
       phi=st.floats(-3.0, 3.0), rates=st.tuples(finite, finite),
       tau=finite)
def test_dynamics_finite_for_valid_parameters(m_body, l, I_body, r, phi,
                                             rates, tau):
    # I_body as a fraction of its largest consistent value
    p = BallbotParameters(m_body=m_body, l=l, I_body=I_body * m_body * 100,
                          r=r)
    xdot = dynamics.state_derivative(p, np.array([0.0, phi, *rates]), tau)
    assert np.all(np.isfinite(xdot))


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(["m_body", "m_ball", "r", "l", "I_body",
                             "I_ball", "D_c", "D_v", "g"]),
       value=st.one_of(st.just(float("nan")), st.just(float("inf")),
                       st.floats(-1e6, -1e-9)))
def test_every_bad_parameter_raises(name, value):
    with pytest.raises(ValueError, match=name):
        BallbotParameters(**{name: value})


@pytest.mark.parametrize("target, match", [
    (float("nan"), "theta_target must be finite"),
    (float("inf"), "theta_target must be finite"),
    (float("-inf"), "theta_target must be finite"),
    (0.0, "nothing to plan")])
def test_planner_refuses_a_target_it_cannot_plan_to(target, match):
    with pytest.raises(ValueError, match=match):
        plan_static_move(BallbotParameters(), 0.0, target,
                         max_lean=np.radians(1.0))


def test_planner_reports_a_target_beyond_its_tf_bounds():
    with pytest.raises(PlanningError, match="no static plan"):
        plan_static_move(BallbotParameters(), 0.0, 1000.0,
                         max_lean=np.radians(1.0))


@settings(max_examples=25, deadline=None)
@given(distance=st.floats(1e-6, 300.0), sign=st.sampled_from([-1, 1]))
def test_planner_returns_a_finite_plan_for_every_reachable_target(
        distance, sign):
    """Every target up to 300 rad (32 m, tf = 70 s at a 1 deg lean) is
    planned: finite, on target, within the lean bound."""
    p = BallbotParameters()
    max_lean = np.radians(1.0)
    plan = plan_static_move(p, 0.0, sign * distance, max_lean=max_lean)
    assert np.isfinite(plan.tf) and np.isfinite(plan.a1)
    assert abs(plan.terminal_position_error) < 1e-6
    assert abs(plan.a1) <= max_lean * (1 + 1e-6)
