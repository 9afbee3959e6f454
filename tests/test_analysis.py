"""Controller analysis against independent computations."""

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis import (
    broken_loop, closed_loop_linearization, closed_loop_with_gain,
    lqr_lyapunov_certificate, margins, measure_limit_cycle,
    plant_linearization, predict_friction_limit_cycle, roa_grid)
from ballbot_drake.simulation import build_closed_loop
from ballbot_drake.control import (
    ControllerGains, LqrController, closed_loop_matrix, closed_loop_poles)
from ballbot_drake.simulation import run_balance


def test_plant_linearization_and_what_the_balancing_pid_cannot_see():
    result = plant_linearization(friction="none")
    p = BallbotParameters()
    det = p.alpha * p.gamma - p.beta**2
    lam = np.sqrt(p.alpha * p.beta * p.g / (p.r * det))
    np.testing.assert_allclose(result["eigenvalues"], [-lam, 0, 0, lam],
                               atol=1e-9)
    assert result["controllable"]
    # Measuring only [phi, phidot], the ball angle theta is unobservable
    # (and with friction "none" so is thetadot).
    directions = result["unobservable_by_balancing_pid"]
    assert directions.shape[1] == 2
    np.testing.assert_allclose(np.abs(directions[1]), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(directions[3]), 0.0, atol=1e-12)
    viscous = plant_linearization(friction="viscous")
    assert viscous["unobservable_by_balancing_pid"].shape[1] == 1


def test_closed_loop_linearization_matches_gains_by_hand():
    loop = build_closed_loop(None, friction="viscous")
    np.testing.assert_allclose(closed_loop_linearization(loop).eigenvalues,
                               closed_loop_poles(ControllerGains()),
                               rtol=1e-6)


@pytest.mark.parametrize("loop, controller", [
    ("balancing", "pid"), ("tracking", "pid"), ("balancing", "lqr")])
def test_broken_loop_closed_again_is_the_wired_closed_loop(loop,
                                                          controller):
    """Closing the break with unit gain gives the poles of the unbroken
    Diagram (and, for the PID cascade, the design's poles by hand)."""
    model = broken_loop(loop=loop, controller=controller)
    closed = closed_loop_linearization(build_closed_loop(
        None, controller=controller, friction="viscous", plant="planar"))
    poles = np.sort_complex(np.linalg.eigvals(
        closed_loop_with_gain(model, 1.0)))
    np.testing.assert_allclose(poles, closed.eigenvalues, atol=1e-8)
    if controller == "pid":
        np.testing.assert_allclose(
            poles, np.sort_complex(closed_loop_poles(ControllerGains())),
            rtol=1e-6)


@pytest.mark.parametrize("kwargs, match", [
    (dict(loop="elevator"), "unknown loop 'elevator'"),
    (dict(loop="tracking", controller="lqr"),
     "phi_compensation' needs the pid controller with tracking")])
def test_broken_loop_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        broken_loop(**kwargs)


@pytest.mark.parametrize("loop, controller", [
    ("balancing", "pid"), ("tracking", "pid"), ("balancing", "lqr")])
def test_gain_margins_put_poles_on_the_imaginary_axis(loop, controller):
    """Independent check of each gain margin: the loop closed with the
    gain scaled by k has eigenvalues +-j omega exactly there, and the
    nominal loop (k = 1) is stable."""
    model = broken_loop(loop=loop, controller=controller)
    result = margins(model)
    assert result.gain_margins
    for omega, k in result.gain_margins:
        eig = np.linalg.eigvals(closed_loop_with_gain(model, k))
        closest = eig[np.argmin(np.abs(eig - 1j * omega))]
        np.testing.assert_allclose(closest, 1j * omega, atol=1e-6)
    assert np.max(np.linalg.eigvals(closed_loop_with_gain(model, 1.0))
                  .real) < 0
    assert result.lower_gain_margin < 1 < result.upper_gain_margin


def test_balancing_loop_margins():
    result = margins(broken_loop(loop="balancing"))
    np.testing.assert_allclose(result.lower_gain_margin, 0.0854, atol=2e-4)
    assert result.upper_gain_margin == np.inf
    (omega_c, pm), = result.phase_margins_deg
    np.testing.assert_allclose(pm, 77.58, atol=0.05)
    np.testing.assert_allclose(result.delay_margin_s,
                               np.radians(pm) / omega_c, rtol=1e-12)


def test_phase_margin_matches_a_delay_that_destabilizes():
    """Independently: a loop delay of the delay margin puts L e^{-s tau}
    through -1 at the crossover (|L| = 1 there)."""
    model = broken_loop(loop="balancing")
    result = margins(model)
    omega_c, pm = result.phase_margins_deg[0]
    L = -model.frequency_response([omega_c])[0, 0, 0]
    delayed = L * np.exp(-1j * omega_c * result.delay_margin_s)
    np.testing.assert_allclose(delayed, -1.0, atol=1e-6)


def test_describing_function_predicts_the_simulated_stick_slip_cycle():
    predicted = predict_friction_limit_cycle()[0]
    _, result, _ = run_balance(initial_lean_deg=0.5, t_final=50.0)
    period, rate_amplitude, position_amplitude = measure_limit_cycle(
        result, after=20.0)
    # First-harmonic balance of a relay in a loop whose waveform is far
    # from sinusoidal: agreement to about 25 %.
    np.testing.assert_allclose(period, predicted.period_s, rtol=0.3)
    np.testing.assert_allclose(rate_amplitude, predicted.thetadot_amplitude,
                               rtol=0.35)
    np.testing.assert_allclose(position_amplitude,
                               predicted.position_amplitude_m, rtol=0.3)


def test_without_coulomb_friction_there_is_no_cycle():
    p = BallbotParameters(D_c=0.0)
    _, result, _ = run_balance(initial_lean_deg=0.5, t_final=40.0,
                               parameters=p)
    cycle = measure_limit_cycle(result, after=25.0)
    assert cycle is None or cycle[2] < 1e-4


def test_region_of_attraction_grid():
    ok = roa_grid(np.array([0.0, 2.0, 40.0]), np.array([0.0]),
                  torque_limit=50.0, t_final=4.0)
    assert ok[0, 0] and ok[1, 0] and not ok[2, 0]


def test_lyapunov_certificate_is_the_lqr_controllers_cost_to_go():
    """The certificate's S solves the Lyapunov equation of the LqrController
    loop as Drake linearizes it (plant + controller wired, state [x, z]):
    A' S + S A + Q + K' R K = 0 with the controller's K."""
    cert = lqr_lyapunov_certificate(samples=1500, seed=1)
    controller = LqrController()
    A, K = closed_loop_matrix(controller), controller.K
    G = ControllerGains()
    Q = np.diag(G.lqr_q) + G.lqr_r * K.T @ K
    np.testing.assert_allclose(A.T @ cert.S + cert.S @ A + Q, 0.0,
                               atol=1e-9 * np.abs(cert.S).max())


def test_lyapunov_certificate_is_consistent_with_simulation():
    cert = lqr_lyapunov_certificate(samples=1500, seed=1)
    assert cert.rho > 0
    S = cert.S
    # A start on the certified boundary (phi only) is recovered in
    # simulation with the same torque limit.
    phi = np.sqrt(cert.rho / S[1, 1]) * 0.99
    assert cert.contains([0, phi, 0, 0, 0])
    metrics, _, _ = run_balance(initial_lean_deg=np.degrees(phi),
                                controller="lqr", torque_limit=50.0,
                                t_final=6.0)
    assert not metrics["fell"]
    assert abs(metrics["final_lean_deg"][0]) < 0.1
