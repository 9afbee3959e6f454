"""Loop margins: the closed loop at upright rest broken at one signal,
its loop gain L(s), gain, phase and delay margins, and the loop closed
again with a scaled gain.  Frequencies in rad/s."""

import dataclasses

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer

from ballbot_drake.control import (
    BalancingController, ControllerGains, LqrController, TrackingController)
from ballbot_drake.model import BallbotParameters, BallbotPlant
from ballbot_drake.analysis.linear import linearize


def plant_at_rest(builder, p, friction):
    plant = builder.AddNamedSystem("plant", BallbotPlant(parameters=p,
                                                         friction=friction))
    zero = builder.AddNamedSystem("zero_force", ConstantVectorSource([0.0]))
    builder.Connect(zero.get_output_port(), plant.get_body_force_input_port())
    return plant


def regulator(builder, state, controller, tracking, p, g):
    """The controller regulating to upright rest (zero plan); returns its
    torque output port (and the tracking controller, if any)."""
    if controller == "lqr":
        lqr = builder.AddNamedSystem("lqr", LqrController(p, g))
        plan = builder.AddNamedSystem("plan",
                                      ConstantVectorSource(np.zeros(4)))
        builder.Connect(plan.get_output_port(),
                        lqr.GetInputPort("plan_state"))
        builder.Connect(state, lqr.GetInputPort("state"))
        return lqr.GetOutputPort("torque"), None
    if controller != "pid":
        raise ValueError(f"unknown controller {controller!r}")
    balancing = builder.AddNamedSystem("balancing", BalancingController(g))
    builder.Connect(state, balancing.GetInputPort("state"))
    zero = builder.AddNamedSystem("zero_plan",
                                  ConstantVectorSource([0.0, 0.0]))
    if not tracking:
        builder.Connect(zero.get_output_port(),
                        balancing.GetInputPort("phi_desired"))
        return balancing.GetOutputPort("torque"), None
    track = builder.AddNamedSystem("tracking", TrackingController(g))
    builder.Connect(zero.get_output_port(), track.GetInputPort("theta_plan"))
    builder.Connect(zero.get_output_port(), track.GetInputPort("phi_plan"))
    builder.Connect(state, track.GetInputPort("state"))
    builder.Connect(track.GetOutputPort("phi_desired"),
                    balancing.GetInputPort("phi_desired"))
    return balancing.GetOutputPort("torque"), track


def linear_io(builder):
    """Linearizes a built single-input single-output diagram at rest."""
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, [0.0])
    return linearize(diagram, context)


def broken_loop(*, loop="balancing", controller="pid", tracking=True,
                gains=None, parameters=None, friction="viscous"):
    """The planar closed loop at upright rest, broken at one signal:

    loop="balancing": at the motor torque (input: the plant's torque,
        output: the controller's torque command);
    loop="tracking": at the body-angle compensation phi_c (input: phi_c
        into the sum phi_d = phi_p + phi_c, output: the tracking PID's
        saturated phi_c).

    Returns the LinearModel from the break's input to its output; the
    loop gain (negative-feedback convention, 1 + L = 0 closes it) is
    L(s) = -G(s).
    """
    g = ControllerGains() if gains is None else gains
    p = BallbotParameters() if parameters is None else parameters
    builder = DiagramBuilder()
    plant = plant_at_rest(builder, p, friction)
    state = plant.get_state_output_port()
    if loop == "balancing":
        command, _ = regulator(builder, state, controller, tracking, p, g)
        builder.ExportInput(plant.get_torque_input_port(), "break_in")
        builder.ExportOutput(command, "break_out")
    elif loop == "tracking":
        if controller != "pid":
            raise ValueError("only the pid controller has a phi_c to break")
        balancing = builder.AddNamedSystem("balancing",
                                           BalancingController(g))
        builder.Connect(state, balancing.GetInputPort("state"))
        track = builder.AddNamedSystem("tracking", TrackingController(g))
        zero = builder.AddNamedSystem("zero_plan",
                                      ConstantVectorSource([0.0, 0.0]))
        builder.Connect(zero.get_output_port(),
                        track.GetInputPort("theta_plan"))
        builder.Connect(zero.get_output_port(),
                        track.GetInputPort("phi_plan"))
        builder.Connect(state, track.GetInputPort("state"))
        # phi_d = [phi_c_in, 0] (the plan is zero at upright rest).
        mux = builder.AddNamedSystem("phi_d", Multiplexer([1, 1]))
        zero_rate = builder.AddNamedSystem("zero_rate",
                                           ConstantVectorSource([0.0]))
        builder.Connect(zero_rate.get_output_port(), mux.get_input_port(1))
        builder.Connect(mux.get_output_port(),
                        balancing.GetInputPort("phi_desired"))
        builder.Connect(balancing.GetOutputPort("torque"),
                        plant.get_torque_input_port())
        builder.ExportInput(mux.get_input_port(0), "break_in")
        builder.ExportOutput(track.GetOutputPort("phi_compensation"),
                             "break_out")
    else:
        raise ValueError(f"unknown loop {loop!r}; expected 'balancing' "
                         f"or 'tracking'")
    return linear_io(builder)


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
