"""Controller analysis the paper does not have: linearization, loop
margins, the friction describing function, and the region of attraction.

All linear models come from Drake's Linearize of the same Diagrams that
are simulated (build_closed_loop), at upright rest.  Frequencies in rad/s,
angles in rad unless a name says deg.
"""

import dataclasses

import numpy as np

from pydrake.systems.framework import (
    DiagramBuilder, InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import (
    Adder, ConstantVectorSource, Linearize, MatrixGain, Multiplexer)

from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.control import (
    BalancingController, ControllerGains, LqrController, TrackingController,
    lqr_gain)
from ballbot_drake.model import BallbotParameters
from ballbot_drake.model import BallbotPlant


# ---------------------------------------------------------------------------
# Linearization.

@dataclasses.dataclass
class LinearModel:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def eigenvalues(self):
        return np.sort_complex(np.linalg.eigvals(self.A))

    def frequency_response(self, omega):
        """G(j omega) for each omega, shape (len(omega), outputs, inputs)."""
        n = self.A.shape[0]
        return np.array([self.C @ np.linalg.solve(1j * w * np.eye(n) - self.A,
                                                  self.B) + self.D
                         for w in np.atleast_1d(omega)])


def _linear(system, context, **ports):
    linear = Linearize(system, context, **ports)
    return LinearModel(linear.A(), linear.B(), linear.C(), linear.D())


def controllability_matrix(A, B):
    n = A.shape[0]
    return np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])


def observability_matrix(A, C):
    n = A.shape[0]
    return np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])


def unobservable_directions(A, C, tol=1e-9):
    """An orthonormal basis (columns) of the unobservable subspace."""
    O = observability_matrix(A, C)
    _, s, vt = np.linalg.svd(O)
    rank = int(np.sum(s > tol * max(s.max(), 1.0)))
    return vt[rank:].T


def plant_linearization(parameters=None, friction="viscous"):
    """The planar plant at upright rest, x = [theta, phi, thetadot,
    phidot], u = tau, y = x; with eigenvalues, controllability and what the
    balancing PID alone (which measures [phi, phidot]) cannot observe."""
    p = BallbotParameters() if parameters is None else parameters
    plant = BallbotPlant(parameters=p, friction=friction)
    context = plant.CreateDefaultContext()
    plant.get_torque_input_port().FixValue(context, [0.0])
    plant.get_body_force_input_port().FixValue(context, [0.0])
    model = _linear(
        plant, context,
        input_port_index=plant.get_torque_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index())
    C_balance = np.array([[0.0, 1, 0, 0], [0, 0, 0, 1]])
    return {
        "model": model,
        "eigenvalues": model.eigenvalues,
        "controllable": bool(np.linalg.matrix_rank(
            controllability_matrix(model.A, model.B)) == 4),
        "unobservable_by_balancing_pid": unobservable_directions(
            model.A, C_balance),
    }


def closed_loop_linearization(loop):
    """Drake's Linearize of a ClosedLoop's Diagram (all inputs internal):
    its A and eigenvalues."""
    context = loop.diagram.CreateDefaultContext()
    return _linear(loop.diagram, context,
                   input_port_index=InputPortSelection.kNoInput,
                   output_port_index=OutputPortSelection.kNoOutput)


# ---------------------------------------------------------------------------
# Loop transfer functions and margins.

def _plant_at_rest(builder, p, friction):
    plant = builder.AddNamedSystem("plant", BallbotPlant(parameters=p,
                                                         friction=friction))
    zero = builder.AddNamedSystem("zero_force", ConstantVectorSource([0.0]))
    builder.Connect(zero.get_output_port(), plant.get_body_force_input_port())
    return plant


def _regulator(builder, state, controller, tracking, p, g):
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


def _linear_io(builder):
    """Linearizes a built single-input single-output diagram at rest."""
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, [0.0])
    return _linear(diagram, context)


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
    plant = _plant_at_rest(builder, p, friction)
    state = plant.get_state_output_port()
    if loop == "balancing":
        command, _ = _regulator(builder, state, controller, tracking, p, g)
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
    return _linear_io(builder)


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


def margins(model, omega=None):
    """Margins of L = -G from a dense frequency sweep with bisection
    refinement of the crossings."""
    if omega is None:
        omega = np.logspace(-3, 4, 20001)
    L = loop_gain(model, omega)

    def refine(f, a, b):
        fa = f(a)
        for _ in range(60):
            m = np.sqrt(a * b)
            fm = f(m)
            if np.sign(fm) == np.sign(fa):
                a, fa = m, fm
            else:
                b = m
        return np.sqrt(a * b)

    def L_at(w):
        return loop_gain(model, [w])[0]
    gms = []
    imag = L.imag
    for i in np.flatnonzero(np.sign(imag[:-1]) != np.sign(imag[1:])):
        w = refine(lambda x: L_at(x).imag, omega[i], omega[i + 1])
        value = L_at(w)
        if value.real < 0:
            gms.append((float(w), float(1.0 / abs(value))))
    pms = []
    mag = np.abs(L) - 1.0
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        w = refine(lambda x: abs(L_at(x)) - 1.0, omega[i], omega[i + 1])
        phase = np.degrees(np.angle(L_at(w)))
        pm = (phase + 180.0) % 360.0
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


# ---------------------------------------------------------------------------
# Coulomb friction: the describing function.

def friction_loop(gains=None, parameters=None, controller="pid"):
    """The linear loop seen by the Coulomb friction torque at upright: input
    a torque disturbance on the actuated row (where D_c sgn(thetadot)
    acts), output thetadot, with the controllers closed and viscous
    friction only."""
    g = ControllerGains() if gains is None else gains
    p = BallbotParameters() if parameters is None else parameters
    builder = DiagramBuilder()
    plant = _plant_at_rest(builder, p, "viscous")
    total = builder.AddNamedSystem("torque_sum", Adder(2, 1))
    builder.Connect(total.get_output_port(), plant.get_torque_input_port())
    state = plant.get_state_output_port()
    command, _ = _regulator(builder, state, controller, True, p, g)
    builder.Connect(command, total.get_input_port(0))
    rate = builder.AddNamedSystem("thetadot", MatrixGain(
        np.array([[0.0, 0, 1, 0]])))
    builder.Connect(state, rate.get_input_port())
    builder.ExportInput(total.get_input_port(1), "friction_torque")
    builder.ExportOutput(rate.get_output_port(), "thetadot")
    return _linear_io(builder)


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
    omega = np.logspace(-2, 3, 20001)
    G = model.frequency_response(omega)[:, 0, 0]
    cycles = []
    for i in np.flatnonzero(np.sign(G.imag[:-1]) != np.sign(G.imag[1:])):
        a, b = omega[i], omega[i + 1]
        for _ in range(60):
            m = np.sqrt(a * b)
            gm = model.frequency_response([m])[0, 0, 0]
            ga = model.frequency_response([a])[0, 0, 0]
            if np.sign(gm.imag) == np.sign(ga.imag):
                a = m
            else:
                b = m
        w = np.sqrt(a * b)
        value = model.frequency_response([w])[0, 0, 0]
        if value.real < 0:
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
    and half the peak-to-peak values."""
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


# ---------------------------------------------------------------------------
# Region of attraction.

def roa_grid(phi_deg, phidot_deg_s, *, controller="pid", torque_limit=50.0,
             t_final=6.0, gains=None, parameters=None, friction="coulomb",
             success_lean_deg=0.5):
    """Simulates pure balancing from every (phi0, phidot0) of the grid
    (deg, deg/s) with the torque saturated at +-torque_limit (N m).
    Returns a boolean array [i_phi, i_phidot]: recovered (never fell,
    |phi| < success_lean_deg at t_final).  One Diagram is built; each
    start is a fresh context."""
    loop = build_closed_loop(None, controller=controller, gains=gains,
                             plant_parameters=parameters,
                             controller_parameters=parameters,
                             friction=friction, torque_limit=torque_limit)
    ok = np.zeros((len(phi_deg), len(phidot_deg_s)), dtype=bool)
    for i, phi in enumerate(phi_deg):
        for j, rate in enumerate(phidot_deg_s):
            result = simulate(loop, t_final=t_final, initial_states={
                "x": [0.0, np.radians(phi), 0.0, np.radians(rate)]},
                fall_limit_deg=60.0, integrator="runge_kutta3",
                accuracy=1e-4)
            m = result.metrics
            ok[i, j] = (not m["fell"]) and abs(
                m["final_lean_deg"][0]) < success_lean_deg
    return ok


@dataclasses.dataclass
class LyapunovCertificate:
    """V(x) = x^T S x on x = [theta, phi, thetadot, phidot, z] of the LQR
    loop; every sampled state with V <= rho had Vdot <= -margin * V."""
    S: np.ndarray
    rho: float
    samples_checked: int
    margin: float

    def contains(self, x):
        x = np.asarray(x)
        return float(x @ self.S @ x) <= self.rho


def lqr_lyapunov_certificate(*, parameters=None, gains=None,
                             torque_limit=50.0, samples=20000, margin=0.01,
                             seed=0, friction="viscous"):
    """An inner estimate of the LQR balancing loop's region of attraction:
    the LQR cost-to-go V = x^T S x (Drake's LinearQuadraticRegulator on the
    upright linearization with the integral of the ball error) and the
    largest sublevel set {V <= rho} on which every one of ``samples``
    states (drawn uniformly on ellipsoid shells) satisfies Vdot <= -margin V
    for the nonlinear plant with the torque saturated at torque_limit.
    Sampled, not proved: a dense-sampling certificate with a margin."""
    from ballbot_drake.model import dynamics

    p = BallbotParameters() if parameters is None else parameters
    K, S = lqr_gain(p, gains)
    K = K.ravel()
    rng = np.random.default_rng(seed)
    # Directions on the unit V-ellipsoid: x = L^-T u / |u|, S = L L^T.
    L = np.linalg.cholesky(S)
    u = rng.normal(size=(samples, 5))
    u /= np.linalg.norm(u, axis=1)[:, None]
    directions = np.linalg.solve(L.T, u.T).T   # V(direction) = 1
    radii = rng.uniform(0.0, 1.0, samples)**(1 / 5)

    def vdot(x):
        tau = np.clip(-x @ K, -torque_limit, torque_limit)
        xd = dynamics.state_derivative(p, x[:4], tau, friction)
        full = np.concatenate([xd, [-x[0]]])
        return 2 * x @ S @ full

    def ok(rho):
        for d, s in zip(directions, radii):
            x = d * np.sqrt(rho) * s
            v = s**2 * rho
            if v > 0 and vdot(x) > -margin * v:
                return False
        return True

    lo, hi = 0.0, 1.0
    while ok(hi) and hi < 1e12:
        lo, hi = hi, hi * 10
    for _ in range(30):
        mid = np.sqrt(lo * hi) if lo > 0 else hi / 10
        if ok(mid):
            lo = mid
        else:
            hi = mid
        if lo > 0 and hi / lo < 1.01:
            break
    return LyapunovCertificate(S=S, rho=float(lo), samples_checked=samples,
                               margin=margin)
