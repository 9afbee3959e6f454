"""Coulomb friction at upright: the describing function of the relay
D_c sgn(thetadot) closed around the linear loop, its predicted stick-slip
limit cycle, and the cycle as a simulation gives it."""

import dataclasses

import numpy as np

from ballbot_drake.model import BallbotParameters
from ballbot_drake.simulation import build_closed_loop
from ballbot_drake.analysis.linear import LinearModel, port_linearization
from ballbot_drake.analysis.loop_margins import negative_real_crossings


def friction_loop(gains=None, parameters=None, controller="pid"):
    """The linear loop seen by the Coulomb friction torque at upright
    (build_closed_loop's Diagram with no plan, the BallbotPlant LeafSystem
    and viscous friction only): input a torque disturbance on the actuated
    row (where D_c sgn(thetadot) acts), output thetadot, with the
    controllers closed."""
    closed = build_closed_loop(
        None, controller=controller, gains=gains,
        plant_parameters=parameters, controller_parameters=parameters,
        friction="viscous", plant="planar", disturbance_input=True)
    model = port_linearization(closed, "torque_disturbance_x", "state_x")
    thetadot = slice(2, 3)
    return LinearModel(model.A, model.B, model.C[thetadot],
                       model.D[thetadot])


@dataclasses.dataclass
class LimitCycle:
    """A describing-function prediction: the ball's relative rate
    thetadot ~ amplitude sin(omega t) (rad/s), so the floor position
    oscillates by about r amplitude / omega (m)."""
    omega: float
    period_s: float
    thetadot_amplitude: float
    position_amplitude_m: float


def predict_friction_limit_cycle(gains=None, parameters=None,
                                 controller="pid"):
    """Harmonic balance of the Coulomb relay N(a) = 4 D_c / (pi a) (a: the
    thetadot amplitude) with the linear loop G(s) from the friction torque
    (entering with a minus sign) to thetadot: 1 + N(a) G(j omega) = 0
    needs G(j omega) real and negative, a = 4 D_c |G| / pi.  Returns the
    LimitCycle predictions (one per crossing, most oscillatory first), or
    [] when none is predicted."""
    p = BallbotParameters() if parameters is None else parameters
    model = friction_loop(gains, p, controller)

    def G(w):
        return model.frequency_response(w)[:, 0, 0]
    omega = np.logspace(-2, 3, 20001)
    cycles = []
    for w, value in negative_real_crossings(G, omega, G(omega)):
        amplitude = 4 * p.D_c * abs(value) / np.pi
        cycles.append(LimitCycle(omega=float(w),
                                 period_s=float(2 * np.pi / w),
                                 thetadot_amplitude=float(amplitude),
                                 position_amplitude_m=float(
                                     p.r * amplitude / w)))
    return sorted(cycles, key=lambda c: -c.position_amplitude_m)


def measure_limit_cycle(result, plane="x", after=None):
    """Period and amplitudes of the oscillation in a SimulationResult after
    time ``after`` (default: the last half): (period_s, thetadot amplitude,
    floor-position amplitude m), from the zero crossings of thetadot - mean
    and half the peak-to-peak values; None without three crossings."""
    t = result.times[plane]
    x = result.states[plane]
    start = t[-1] / 2 if after is None else after
    keep = t >= start
    t, thetadot = t[keep], x[2, keep]
    position = result.parameters.r * (x[0, keep] + x[1, keep])
    centred = thetadot - np.mean(thetadot)
    up = np.flatnonzero((centred[:-1] < 0) & (centred[1:] >= 0))
    if len(up) < 3:
        return None
    period = float(np.mean(np.diff(t[up])))
    return (period, float((thetadot.max() - thetadot.min()) / 2),
            float((position.max() - position.min()) / 2))
