"""The paper's controllers (Sec. VI) as Drake systems, their gains, and the
gain design from the model.

Balancing controller (Fig. 4): a PID on the body angle,
    tau = Kp (phi - phi_d) + Ki int (phi - phi_d) dt + Kd (phidot - phidot_d),
built from Drake's PidController (which computes kp (q_d - q) + ..., so its
gains are the negatives of Kp, Ki, Kd here).

Tracking controller (Fig. 5): a PID on the ball-angle error,
    phi_c = sat(Kp_t e + Ki_t int e dt + Kd_t edot),  e = theta_p - theta,
added to the planned body angle: phi_d = phi_p + phi_c (Eq. 15).

Units: angles rad, rates rad/s, torques N m.
"""

import dataclasses
from pathlib import Path

import numpy as np

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.controllers import (
    LinearQuadraticRegulator, PidController)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder, Integrator, Linearize, MatrixGain, Multiplexer, Saturation)

from ballbot_drake.model import BallbotParameters

# Plant state x = [theta, phi, thetadot, phidot].
_SELECT_PHI = np.array([[0.0, 1, 0, 0], [0, 0, 0, 1]])
_SELECT_THETA = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0]])


@dataclasses.dataclass(kw_only=True)
class ControllerGains:
    """All controller gains in one place (loadable from YAML).

    Balancing PID on phi (Kp N m/rad, Ki N m/(rad s), Kd N m s/rad), in the
    sign convention tau = Kp (phi - phi_d) + ...; tracking PID on theta
    (Kp_t rad/rad, Ki_t rad/(rad s), Kd_t rad s/rad) with output saturation
    compensation_limit (rad); LQR weights (diagonal Q on [theta, phi,
    thetadot, phidot, int(theta_p - theta)], scalar R).

    The defaults are design_gains(BallbotParameters()) with the default
    poles, rounded to six digits (see design_gains; tests check they
    agree).  Achieved closed-loop poles (1/s): -40.0, -9.87, -3.29,
    -0.869 +- 0.488j, -0.473.  The LQR weights favour a stiff ball
    position: with Coulomb friction the stick-slip cycle around the goal
    has an amplitude ~ D_c over the position stiffness.
    """
    balance_kp: float = 8255.56
    balance_ki: float = 4689.44
    balance_kd: float = 2856.21
    track_kp: float = 0.0228911
    track_ki: float = 0.00903725
    track_kd: float = 0.0194287
    compensation_limit: float = float(np.radians(2.0))
    lqr_q: tuple = (1000.0, 1000.0, 1.0, 10.0, 10.0)
    lqr_r: float = 1e-2

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            values = value if isinstance(value, (tuple, list)) else [value]
            for v in values:
                if not np.isfinite(v):
                    raise ValueError(f"ControllerGains.{field.name} must be "
                                     f"finite, got {value!r}")
        for name in ("balance_kp", "balance_kd", "compensation_limit",
                     "lqr_r"):
            if getattr(self, name) <= 0:
                raise ValueError(f"ControllerGains.{name} must be > 0, got "
                                 f"{getattr(self, name)!r}")
        for name in ("balance_ki", "track_kp", "track_ki", "track_kd"):
            if getattr(self, name) < 0:
                raise ValueError(f"ControllerGains.{name} must be >= 0, got "
                                 f"{getattr(self, name)!r}")
        self.lqr_q = tuple(float(v) for v in self.lqr_q)
        if len(self.lqr_q) != 5 or min(self.lqr_q) < 0:
            raise ValueError(f"ControllerGains.lqr_q must be 5 numbers >= 0, "
                             f"got {self.lqr_q!r}")

    def save_yaml(self, filename):
        mirror = _GainsYaml(**{**dataclasses.asdict(self),
                               "lqr_q": list(self.lqr_q)})
        Path(filename).write_text(yaml_dump_typed(mirror), encoding="utf-8")

    @classmethod
    def load_yaml(cls, filename=None, *, data=None):
        """Loads (missing keys keep the defaults) and validates."""
        kwargs = dict(data=data) if data is not None else dict(
            filename=str(filename))
        source = "<string>" if data is not None else filename
        try:
            loaded = yaml_load_typed(schema=_GainsYaml, **kwargs)
        except Exception as e:
            raise ValueError(f"cannot read ControllerGains from {source}: "
                             f"{e}") from e
        return cls(**dataclasses.asdict(loaded))


@dataclasses.dataclass
class _GainsYaml:
    """The YAML schema of ControllerGains (lists instead of tuples; loaded
    field by field, then validated by ControllerGains)."""
    balance_kp: float = ControllerGains.balance_kp
    balance_ki: float = ControllerGains.balance_ki
    balance_kd: float = ControllerGains.balance_kd
    track_kp: float = ControllerGains.track_kp
    track_ki: float = ControllerGains.track_ki
    track_kd: float = ControllerGains.track_kd
    compensation_limit: float = ControllerGains.compensation_limit
    lqr_q: list[float] = dataclasses.field(
        default_factory=lambda: list(ControllerGains.lqr_q))
    lqr_r: float = ControllerGains.lqr_r


# ---------------------------------------------------------------------------
# Linear analysis at upright (used by the design and by the analysis).

def upright_linearization(parameters=None, friction="viscous"):
    """(A, B) of the planar plant at upright rest, x = [theta, phi,
    thetadot, phidot], u = tau.  friction="viscous" keeps D_v; the
    linearization of the smoothed Coulomb term (slope D_c / v_s at rest)
    is a different matter, see ballbot_drake.analysis."""
    from ballbot_drake.model import BallbotPlant
    p = BallbotParameters() if parameters is None else parameters
    plant = BallbotPlant(parameters=p, friction=friction)
    context = plant.CreateDefaultContext()
    plant.get_torque_input_port().FixValue(context, [0.0])
    linear = Linearize(
        plant, context,
        input_port_index=plant.get_torque_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index())
    return linear.A(), linear.B()


def pid_closed_loop_matrix(A, B, gains, tracking=True):
    """The closed-loop A of plant + balancing PID (+ tracking PID) at
    upright, regulating to rest (planned trajectory zero).  State
    [x (4), z_b = int(phi_d - phi), z_t = int(theta_p - theta)]
    (z_t only with tracking)."""
    g = gains
    n = 6 if tracking else 5
    Acl = np.zeros((n, n))
    Acl[:4, :4] = A
    # phi_d as a row over the closed-loop state.
    phi_d = np.zeros(n)
    if tracking:
        phi_d[0] = -g.track_kp
        phi_d[2] = -g.track_kd
        phi_d[5] = g.track_ki
    # tau = Kp (phi - phi_d) + Ki (-z_b) + Kd phidot   (phidot_d = 0)
    tau = -g.balance_kp * phi_d
    tau[1] += g.balance_kp
    tau[3] += g.balance_kd
    tau[4] -= g.balance_ki
    Acl[:4] += np.outer(B[:, 0], tau)
    Acl[4] = phi_d
    Acl[4, 1] -= 1.0
    if tracking:
        Acl[5, 0] = -1.0
    return Acl


# Chosen by simulating the 1 m move with Coulomb friction: slower designs
# (e.g. (2, 5, 20) and 0.5) leave a stick-slip cycle of +-2.6 cm around
# the goal; these leave +-3.4 mm.
DEFAULT_BALANCE_POLES = (3.0, 10.0, 40.0)
DEFAULT_TRACK_POLES = (0.8, 0.8, 0.8)


def _inner_gains(parameters, poles):
    """Balancing PID for the inner loop alone, phi'' = lambda^2 phi - b tau:
    s^3 + b Kd s^2 + (b Kp - lambda^2) s + b Ki = prod (s + pole)."""
    p = parameters
    det = p.alpha * p.gamma - p.beta**2
    b = (p.alpha + p.beta) / det
    lam2 = p.alpha * p.beta * p.g / (p.r * det)
    c = np.poly([-w for w in poles])
    return np.array([(c[2] + lam2) / b, c[3] / b, c[1] / b])


def _outer_gains(A, B, inner, pole):
    """Tracking PID placing a triple pole at -pole of the full six-state
    loop with the balancing gains fixed: the characteristic polynomial is
    affine in the tracking gains, so this is a 3x3 linear solve."""
    def closed(k):
        return pid_closed_loop_matrix(A, B, ControllerGains(
            balance_kp=inner[0], balance_ki=inner[1], balance_kd=inner[2],
            track_kp=k[0], track_ki=k[1], track_kd=k[2]))
    p0 = np.poly(closed(np.zeros(3)))
    Q = [np.poly(closed(e)) - p0 for e in np.eye(3)]

    def at(c, d):
        return np.polyval(np.polyder(c, d) if d else c, -pole)
    M = np.array([[at(Q[i], d) for i in range(3)] for d in range(3)])
    return np.linalg.solve(M, -np.array([at(p0, d) for d in range(3)]))


def design_gains(parameters=None, *, balance_poles=DEFAULT_BALANCE_POLES,
                 track_poles=DEFAULT_TRACK_POLES,
                 compensation_limit=np.radians(2.0)):
    """PID gains for the paper's cascade from the upright linearization
    (viscous friction D_v; the Coulomb torque is a bias that the
    integrators remove), by pole placement.

    The cascade couples the loops: the tracking D term acts on the
    relative ball rate thetadot, which the unactuated dynamics tie to the
    body rate, (alpha + beta) thetadot'' ~ beta g / r phi - (alpha + gamma
    + 2 beta) phidot', so it feeds a multiple of phidot back into phi_d.
    With a triple pole for each loop designed separately the loop is
    unstable (tests/test_controllers.py); the design is therefore made on
    the full six-state loop:

    1. a starting point: balancing gains for poles (-40, -2, -2) of the
       inner loop alone, then the tracking gains that put a triple pole at
       -0.3 on the full loop (an exact 3x3 linear solve);
    2. least squares on the log-gains matching the full characteristic
       polynomial to prod(s + pole) over balance_poles + track_poles
       (1/s units).  The PID structure cannot reach every pole set
       exactly; the result is returned with its achieved poles in
       ``closed_loop_poles(gains)``.

    Returns ControllerGains.
    """
    from scipy.optimize import least_squares
    p = BallbotParameters() if parameters is None else parameters
    poles = tuple(balance_poles) + tuple(track_poles)
    if len(poles) != 6 or not all(np.isfinite(w) and w > 0 for w in poles):
        raise ValueError(f"need three balance and three track poles > 0, "
                         f"got {balance_poles!r}, {track_poles!r}")
    A, B = upright_linearization(p, "viscous")
    inner = _inner_gains(p, (40.0, 2.0, 2.0))
    outer = _outer_gains(A, B, inner, 0.3)
    x0 = np.concatenate([inner, outer])
    if np.any(x0 <= 0):
        raise ValueError("the starting design has a non-positive gain")
    target = np.poly([-w for w in poles]).real

    def make(x):
        k = x0 * np.exp(x)
        return ControllerGains(
            balance_kp=k[0], balance_ki=k[1], balance_kd=k[2],
            track_kp=k[3], track_ki=k[4], track_kd=k[5],
            compensation_limit=compensation_limit)

    def residual(x):
        c = np.poly(pid_closed_loop_matrix(A, B, make(x))).real
        return (c[1:] - target[1:]) / target[1:]

    solution = least_squares(residual, np.zeros(6), xtol=1e-15, ftol=1e-15,
                             gtol=1e-15, max_nfev=5000)
    gains = make(solution.x)
    if np.max(np.linalg.eigvals(pid_closed_loop_matrix(A, B, gains)).real) \
            >= 0:
        raise ValueError(f"no stabilizing PID gains near the poles "
                         f"{poles!r}")
    return gains


def closed_loop_poles(gains, parameters=None, tracking=True):
    """Eigenvalues of the linearized PID cascade at upright (viscous)."""
    A, B = upright_linearization(parameters, "viscous")
    return np.sort_complex(np.linalg.eigvals(
        pid_closed_loop_matrix(A, B, gains, tracking)))


# ---------------------------------------------------------------------------
# Systems.

def BalancingController(gains: ControllerGains):
    """The balancing PID (Sec. VI-A, Fig. 4) as a Diagram named
    "balancing_controller".

    .. pydrake_system::

        name: balancing_controller
        input_ports:
        - phi_desired
        - state
        output_ports:
        - torque

    phi_desired: [phi_d, phidot_d] (rad, rad/s); state: the plant's
    [theta, phi, thetadot, phidot]; torque: [tau] (N m).  The integral of
    the error is the continuous state of Drake's PidController.
    """
    builder = DiagramBuilder()
    pid = builder.AddNamedSystem(
        "phi_pid", PidController(
            state_projection=_SELECT_PHI, kp=[-gains.balance_kp],
            ki=[-gains.balance_ki], kd=[-gains.balance_kd]))
    builder.ExportInput(pid.get_input_port_desired_state(), "phi_desired")
    builder.ExportInput(pid.get_input_port_estimated_state(), "state")
    builder.ExportOutput(pid.get_output_port_control(), "torque")
    diagram = builder.Build()
    diagram.set_name("balancing_controller")
    return diagram


def TrackingController(gains: ControllerGains):
    """The feedback trajectory tracking controller (Sec. VI-B, Fig. 5) as a
    Diagram named "tracking_controller".

    .. pydrake_system::

        name: tracking_controller
        input_ports:
        - theta_plan
        - phi_plan
        - state
        output_ports:
        - phi_desired
        - phi_compensation

    theta_plan: [theta_p, thetadot_p]; phi_plan: [phi_p, phidot_p]; state:
    the plant's state; phi_compensation: [phi_c] = the saturated PID output
    on e = theta_p - theta; phi_desired: [phi_p + phi_c, phidot_p] (Eq. 15;
    the rate of phi_c is not fed forward, so the balancing PID's D term
    acts on the measured rate for the compensation part).
    """
    builder = DiagramBuilder()
    pid = builder.AddNamedSystem(
        "theta_pid", PidController(
            state_projection=_SELECT_THETA, kp=[gains.track_kp],
            ki=[gains.track_ki], kd=[gains.track_kd]))
    limit = gains.compensation_limit
    saturation = builder.AddNamedSystem(
        "compensation_saturation", Saturation([-limit], [limit]))
    # [phi_c] -> [phi_c, 0]: the compensation's rate is not fed forward.
    lift = builder.AddNamedSystem(
        "compensation_lift", MatrixGain(np.array([[1.0], [0.0]])))
    adder = builder.AddNamedSystem("eq15_sum", Adder(2, 2))
    builder.Connect(pid.get_output_port_control(),
                    saturation.get_input_port())
    builder.Connect(saturation.get_output_port(), lift.get_input_port())
    builder.Connect(lift.get_output_port(), adder.get_input_port(0))
    builder.ExportInput(pid.get_input_port_desired_state(), "theta_plan")
    builder.ExportInput(adder.get_input_port(1), "phi_plan")
    builder.ExportInput(pid.get_input_port_estimated_state(), "state")
    builder.ExportOutput(adder.get_output_port(), "phi_desired")
    builder.ExportOutput(saturation.get_output_port(), "phi_compensation")
    diagram = builder.Build()
    diagram.set_name("tracking_controller")
    return diagram


def lqr_gain(parameters=None, gains=None):
    """The LQR gain K (1 x 5) on [x - x_p, int(theta_p - theta)] of the
    upright linearization (viscous friction) augmented with the integral of
    the ball-angle error, from Drake's LinearQuadraticRegulator; and S."""
    p = BallbotParameters() if parameters is None else parameters
    g = ControllerGains() if gains is None else gains
    A, B = upright_linearization(p, "viscous")
    # z' = theta_p - theta = -(x - x_p)[0].
    Aa = np.zeros((5, 5))
    Aa[:4, :4] = A
    Aa[4, 0] = -1.0
    Ba = np.vstack([B, [[0.0]]])
    K, S = LinearQuadraticRegulator(Aa, Ba, np.diag(g.lqr_q),
                                    np.array([[g.lqr_r]]))
    return K, S


def LqrController(parameters=None, gains=None):
    """An LQR alternative to the PID cascade: tau = -K [x - x_p, z] with
    z = int(theta_p - theta) dt (an integrator for the Coulomb bias), from
    Drake's LinearQuadraticRegulator on the upright linearization.  A
    Diagram named "lqr_controller".

    .. pydrake_system::

        name: lqr_controller
        input_ports:
        - plan_state
        - state
        output_ports:
        - torque

    plan_state: the planned [theta_p, phi_p, thetadot_p, phidot_p].
    """
    K, _ = lqr_gain(parameters, gains)
    builder = DiagramBuilder()
    # error = x - x_p
    error = builder.AddNamedSystem("state_error", Adder(2, 4))
    negate = builder.AddNamedSystem("negate_plan", MatrixGain(-np.eye(4)))
    builder.Connect(negate.get_output_port(), error.get_input_port(1))
    integrand = builder.AddNamedSystem(
        "theta_error", MatrixGain(np.array([[-1.0, 0, 0, 0]])))
    integrator = builder.AddNamedSystem("theta_error_integral",
                                        Integrator(1))
    builder.Connect(error.get_output_port(), integrand.get_input_port())
    builder.Connect(integrand.get_output_port(), integrator.get_input_port())
    mux = builder.AddNamedSystem("lqr_mux", Multiplexer([4, 1]))
    builder.Connect(error.get_output_port(), mux.get_input_port(0))
    builder.Connect(integrator.get_output_port(), mux.get_input_port(1))
    gain = builder.AddNamedSystem("lqr_gain", MatrixGain(-K))
    builder.Connect(mux.get_output_port(), gain.get_input_port())
    builder.ExportInput(negate.get_input_port(), "plan_state")
    builder.ExportInput(error.get_input_port(0), "state")
    builder.ExportOutput(gain.get_output_port(), "torque")
    diagram = builder.Build()
    diagram.set_name("lqr_controller")
    return diagram
