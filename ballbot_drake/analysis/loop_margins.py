"""Loop margins: the closed loop at upright rest broken at one signal,
its loop gain L(s), gain, phase and delay margins, and the loop closed
again with a scaled gain.  Frequencies in rad/s."""

import dataclasses

import numpy as np

from ballbot_drake.simulation import build_closed_loop
from ballbot_drake.analysis.linear import port_linearization


#: broken_loop's loops and where build_closed_loop breaks them.
LOOP_BREAKS = {"balancing": "torque", "tracking": "phi_compensation"}


def broken_loop(*, loop="balancing", controller="pid", tracking=True,
                gains=None, parameters=None, friction="viscous"):
    """The planar closed loop at upright rest (build_closed_loop's Diagram
    with no plan and the BallbotPlant LeafSystem), broken at one signal:

    loop="balancing": at the motor torque (input: the plant's torque,
        output: the controller's torque command);
    loop="tracking": at the body-angle compensation phi_c (input: phi_c
        into the sum phi_d = phi_p + phi_c, output: the tracking PID's
        saturated phi_c; the pid controller with tracking only).

    Returns the LinearModel from the break's input to its output; the
    loop gain (negative-feedback convention, 1 + L = 0 closes it) is
    L(s) = -G(s).
    """
    if loop not in LOOP_BREAKS:
        raise ValueError(f"unknown loop {loop!r}; expected one of "
                         f"{tuple(LOOP_BREAKS)}")
    closed = build_closed_loop(
        None, controller=controller, tracking=tracking, gains=gains,
        plant_parameters=parameters, controller_parameters=parameters,
        friction=friction, plant="planar", break_loop=LOOP_BREAKS[loop])
    return port_linearization(closed, "break_in_x", "break_out_x")


@dataclasses.dataclass
class Margins:
    """Stability margins of a loop gain L(s).

    gain_margins: [(omega, k)] where k L(j omega) = -1 (phase crossovers):
        the loop stays stable for gain factors strictly between the largest
        k < 1 (lower_gain_margin) and the smallest k > 1
        (upper_gain_margin).
    phase_margins_deg: [(omega_c, pm)] at the gain crossovers |L| = 1.
    delay_margin_s: min over crossovers of pm / omega_c.
    """
    gain_margins: list
    lower_gain_margin: float
    upper_gain_margin: float
    phase_margins_deg: list
    delay_margin_s: float


def loop_gain(model, omega):
    """L(j omega) = -G(j omega) of a single-input single-output break."""
    return -model.frequency_response(omega)[:, 0, 0]


def refine_crossing(f, a, b):
    """A sign change of f in [a, b] (0 < a < b) by 60 geometric
    bisections."""
    fa = f(a)
    for _ in range(60):
        m = np.sqrt(a * b)
        fm = f(m)
        if np.sign(fm) == np.sign(fa):
            a, fa = m, fm
        else:
            b = m
    return np.sqrt(a * b)


def sign_changes(values):
    """The indices i where values[i] and values[i + 1] differ in sign."""
    return np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))


def negative_real_crossings(response, omega, values):
    """[(w, response(w))] where the complex frequency response crosses the
    negative real axis, from the sweep ``values`` = response(omega)
    refined by bisection (``response``: omega array -> complex array)."""
    def at(w):
        return response([w])[0]
    crossings = []
    for i in sign_changes(values.imag):
        w = refine_crossing(lambda x: at(x).imag, omega[i], omega[i + 1])
        value = at(w)
        if value.real < 0:
            crossings.append((w, value))
    return crossings


def margins(model, omega=None):
    """Margins of L = -G from a dense frequency sweep with bisection
    refinement of the crossings."""
    if omega is None:
        omega = np.logspace(-3, 4, 20001)

    def L(w):
        return loop_gain(model, w)
    sweep = L(omega)
    gms = [(float(w), float(1.0 / abs(value)))
           for w, value in negative_real_crossings(L, omega, sweep)]
    pms = []
    for i in sign_changes(np.abs(sweep) - 1.0):
        w = refine_crossing(lambda x: abs(L([x])[0]) - 1.0, omega[i],
                            omega[i + 1])
        pm = (np.degrees(np.angle(L([w])[0])) + 180.0) % 360.0
        if pm > 180:
            pm -= 360
        pms.append((float(w), float(pm)))
    lower = max([k for _, k in gms if k < 1.0], default=0.0)
    upper = min([k for _, k in gms if k > 1.0], default=np.inf)
    delays = [np.radians(pm) / w for w, pm in pms if pm > 0]
    return Margins(gain_margins=gms, lower_gain_margin=lower,
                   upper_gain_margin=upper, phase_margins_deg=pms,
                   delay_margin_s=float(min(delays)) if delays else 0.0)


def closed_loop_with_gain(model, k):
    """The A of the loop closed with u = k y (scaled loop gain k)."""
    A, B, C, D = model.A, model.B, model.C, model.D
    I_kD = np.eye(D.shape[0]) - k * D
    return A + k * B @ np.linalg.solve(I_kD, C)
