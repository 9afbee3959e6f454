"""The recoverable region under the drive limit, and its policy as a
controller, by dynamic programming: Drake's FittedValueIteration on a
barycentric mesh of the planar plant's state.

The reduced state.  The plant's dynamics (Eq. 1-5, friction on the
relative rate thetadot) do not depend on the ball angle theta: a
recovery is the same wherever the ball is.  The mesh therefore has the
one value theta = 0 (a BarycentricMesh projects any other theta onto
it), and value iteration runs on s = [phi, thetadot, phidot] (rad,
rad/s).  "Recoverable": some torque history within +-torque_limit brings
s to rest upright (the robot can then roll home slowly); where the ball
ends is not part of the problem.

The cost, per second, is g(s) = min(1, |s / s_scale|^2) (s_scale:
DpMesh.cost_scale): 1 (minimum time) away from upright rest, a quadratic
regulator near it; with the discount gamma per time_step h, a state
from which the robot cannot recover (it stays at the mesh's lean edge,
fallen) costs J_max = h / (1 - gamma), and one that rests after T
seconds about J_max (1 - gamma^(T / h)).  The region is {J < RECOVERED
J_max}: recovered within about 23 s at the default gamma.

The floor's friction (the 3D robot on a floor of friction mu).  A
recovery in one plane of the 3D robot is the plane's as long as the
ball rolls; the floor then carries a tangential force of at most mu
times its normal force, both affine in the drive torque at a given
state (model.planar_floor_force).  With friction=mu the value iteration
runs the no-slip plane with the commanded torque clipped to the
interval the floor carries (FrictionLimitedTorque): its region is that
of the torque histories that keep the ball rolling.

As a controller (DpController) the policy recovers far from rest and
hands over to the PID cascade near it.
"""

import dataclasses
import time
from pathlib import Path

import numpy as np

from pydrake import math as drake_math
from pydrake.math import BarycentricMesh
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import (
    DynamicProgrammingOptions, FittedValueIteration)
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    BarycentricMeshSystem, ConstantVectorSource, MatrixGain, Multiplexer)

from ballbot_drake.control.base import ControllerDiagram
from ballbot_drake.control.gains import as_gains
from ballbot_drake.control.pid import SELECT_PHI, SELECT_THETA, PidCascade
from ballbot_drake.model import BallbotParameters, BallbotPlant, dynamics
from ballbot_drake.model.files import write_file
from ballbot_drake.model.multibody_signals import (
    add_symbolic, planar_floor_force)

#: The bundled policy (python diagrams/recoverable_region.py writes it).
BUNDLED_POLICY = Path(__file__).resolve().parent.parent / "data" / \
    "dp_policy.npz"
#: The fraction of J_max below which a mesh state counts as recoverable.
RECOVERED = 0.9


@dataclasses.dataclass(frozen=True)
class DpMesh:
    """The mesh and the value iteration's settings.  Each axis is 0 and
    +- its positive nodes, graded (dense near upright rest, where the
    policy regulates, and at the lean where the region ends; coarse
    elsewhere, where it only has to recover):
    phi (deg), thetadot (rad/s), phidot (deg/s); torques: the number of
    levels in [-limit, limit]; time_step (s), discount per step,
    cost_scale [phi deg, thetadot rad/s, phidot deg/s]."""
    phi_deg: tuple = (0.5, 1, 2, 3, 4.5, 6.5, 9, 12, 15, 18, 19.5, 21, 22,
                      23, 24, 27, 30)
    thetadot: tuple = (0.5, 1, 2, 3.5, 5.5, 8, 11, 15, 20, 25, 30, 35, 40)
    phidot_deg_s: tuple = (3, 6, 10, 15, 22, 30, 40, 55, 75, 100, 125,
                           150)
    torques: int = 7
    time_step: float = 0.02
    discount: float = 0.999
    cost_scale: tuple = (2.0, 1.0, 10.0)

    def axes(self):
        """The three axes of s in SI units (rad, rad/s), ascending."""
        return [scale * np.concatenate([-np.flip(nodes), [0.0], nodes])
                for scale, nodes in zip(
                    (np.pi / 180, 1.0, np.pi / 180),
                    (np.asarray(self.phi_deg, dtype=float),
                     np.asarray(self.thetadot, dtype=float),
                     np.asarray(self.phidot_deg_s, dtype=float)))]

    def state_grid(self):
        """The mesh of the plant state [theta, phi, thetadot, phidot]
        (theta: the one value 0)."""
        return [{0.0}] + [set(axis) for axis in self.axes()]

    def scale(self):
        return np.array([np.radians(self.cost_scale[0]),
                         self.cost_scale[1],
                         np.radians(self.cost_scale[2])])


@dataclasses.dataclass
class DpPolicy:
    """A value iteration's result: the mesh, the torque limit, the cost-
    to-go J and the policy's torque at every mesh point (in the order of
    BarycentricMesh(mesh.state_grid()).get_all_mesh_points()), what it
    cost (solve_s, s of wall clock) and the floor friction mu its torques
    were limited by (friction; None: the drive limit alone)."""
    mesh: DpMesh
    torque_limit: float
    J: np.ndarray
    torque: np.ndarray
    solve_s: float = 0.0
    friction: float = None

    @property
    def J_max(self):
        return self.mesh.time_step / (1.0 - self.mesh.discount)

    def recoverable(self):
        """Boolean array over the mesh points: J < RECOVERED J_max."""
        return self.J < RECOVERED * self.J_max

    def grid_shape(self):
        """(phi, thetadot, phidot) point counts: J.reshape(grid_shape(),
        order="F") indexes [i_phi, i_thetadot, i_phidot]."""
        return tuple(len(axis) for axis in self.mesh.axes())

    def system(self):
        """The policy pi(x) as Drake's BarycentricMeshSystem: input the
        plant state [theta, phi, thetadot, phidot] (theta projected to
        the mesh's 0), output [tau] (N m), the mesh's torques
        interpolated."""
        return BarycentricMeshSystem(BarycentricMesh(self.mesh.state_grid()),
                                     self.torque[None, :])

    def save(self, filename):
        """Writes the policy as a numpy .npz (every field), through the
        one writer (model.files.write_file); returns the path."""
        fields = {f"mesh_{k}": np.asarray(v) for k, v in
                  dataclasses.asdict(self.mesh).items()}
        return write_file(filename, lambda f: np.savez_compressed(
            f, torque_limit=self.torque_limit, J=self.J,
            torque=self.torque, solve_s=self.solve_s,
            friction=np.nan if self.friction is None else self.friction,
            **fields))

    @classmethod
    def load(cls, filename=BUNDLED_POLICY):
        """A saved policy (default: the bundled one); ValueError naming
        a file that is missing or is not one."""
        try:
            with np.load(filename) as data:
                mesh = DpMesh(**{
                    f.name: _field(data[f"mesh_{f.name}"])
                    for f in dataclasses.fields(DpMesh)})
                friction = float(data["friction"]) if (
                    "friction" in data.files) else np.nan  # saved before
                policy = cls(mesh, float(data["torque_limit"]),
                             data["J"].copy(), data["torque"].copy(),
                             float(data["solve_s"]),
                             None if np.isnan(friction) else friction)
        except (OSError, KeyError, ValueError) as e:
            raise ValueError(f"cannot read a DP policy from {filename}: "
                             f"{e}") from e
        if policy.J.shape != policy.torque.shape or policy.J.size != int(
                np.prod(policy.grid_shape())):
            raise ValueError(f"{filename}: the policy's arrays do not fit "
                             f"its mesh")
        return policy


def push_state(impulse, parameters=None):
    """The state [theta, phi, thetadot, phidot] just after a horizontal
    impulse (N s) on the body's centre of mass of the robot upright at
    rest: qdot = M^-1 Q, Q the generalized impulse (Eq. 1's M at phi =
    0)."""
    p = parameters or BallbotParameters()
    M = np.asarray(dynamics.mass_matrix(p, 0.0), dtype=float)
    Q = np.asarray(dynamics.body_force_generalized(p, 0.0, impulse),
                   dtype=float)
    return np.concatenate([[0.0, 0.0], np.linalg.solve(M, Q)])


def recoverable_at(policy, states):
    """Whether each of ``states`` (rows of [theta, phi, thetadot,
    phidot]) is in the policy's recoverable region: J interpolated on
    the mesh (BarycentricMesh) below RECOVERED J_max; states outside the
    mesh's box are not."""
    mesh = BarycentricMesh(policy.mesh.state_grid())
    tops = [axis[-1] for axis in policy.mesh.axes()]
    out = []
    for x in np.atleast_2d(states):
        inside = np.all(np.abs(x[1:]) <= tops)
        value = mesh.Eval(policy.J[None, :], np.asarray(x, dtype=float))[0]
        out.append(bool(inside and value < RECOVERED * policy.J_max))
    return np.array(out)


def _field(value):
    value = value.tolist()
    return tuple(value) if isinstance(value, list) else value


def friction_limits(parameters, mu, states):
    """The torques (N m) that keep the floor's friction demand of the
    no-slip planar robot within mu at each of ``states`` (4, n): (lo,
    hi) arrays with lo <= tau <= hi exactly where |F_t| <= mu F_n.  Both
    forces are affine in tau (model.planar_floor_force), F_t = f0 + f1
    tau, F_n = n0 + n1 tau, so each side of |F_t| <= mu F_n bounds tau
    from one side, or from the other where its coefficient f1 -+ mu n1
    is negative (a large mu: the torque loads the floor faster than it
    pushes), or not at all (+-inf).  Where no torque rolls (lo > hi)
    both are the torque of least demand, F_t = 0."""
    x = np.repeat(np.asarray(states, dtype=float), 2, axis=1)
    tangential, excess = planar_floor_force(
        parameters, x, np.tile([0.0, 1.0], x.shape[1] // 2))
    normal = (parameters.m_ball + parameters.m_body) * parameters.g + excess
    f0, f1 = tangential[0::2], tangential[1::2] - tangential[0::2]
    n0, n1 = normal[0::2], normal[1::2] - normal[0::2]
    lo = np.full(f0.shape, -np.inf)
    hi = np.full(f0.shape, np.inf)
    # F_t <= mu F_n: (f1 - mu n1) tau <= mu n0 - f0; -F_t <= mu F_n:
    # -(f1 + mu n1) tau <= mu n0 + f0.
    for c, b in ((f1 - mu * n1, mu * n0 - f0),
                 (-(f1 + mu * n1), mu * n0 + f0)):
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = b / c
        hi = np.where(c > 0, np.minimum(hi, bound), hi)
        lo = np.where(c < 0, np.maximum(lo, bound), lo)
        never = (c == 0) & (b < 0)
        lo, hi = np.where(never, np.inf, lo), np.where(never, -np.inf, hi)
    rolls = lo <= hi
    return np.where(rolls, lo, -f0 / f1), np.where(rolls, hi, -f0 / f1)


class FrictionLimitedTorque(LeafSystem):
    """The drive torque within what the floor's friction carries: tau =
    clip(u, lo(x), hi(x)) with (lo, hi) the no-slip planar robot's
    friction_limits at the floor friction mu, then within
    +-torque_limit (N m).

    .. pydrake_system::

        name: friction_limited_torque
        input_ports:
        - torque_command
        - state
        output_ports:
        - torque

    torque_command: [u] (N m); state: [theta, phi, thetadot, phidot];
    torque: [tau] (N m)."""

    def __init__(self, parameters, mu, torque_limit):
        super().__init__()
        if not 0 < mu < np.inf:
            raise ValueError(f"the floor friction mu must be > 0 and "
                             f"finite, got {mu!r}")
        if not 0 < torque_limit < np.inf:
            raise ValueError(f"torque_limit must be > 0 N m and finite, got "
                             f"{torque_limit!r}")
        self._parameters, self._mu = parameters, float(mu)
        self._limit = float(torque_limit)
        self._command = self.DeclareVectorInputPort("torque_command", 1)
        self._state = self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorOutputPort("torque", 1, self._calc)
        self.set_name("friction_limited_torque")

    def _calc(self, context, output):
        x = self._state.Eval(context)
        lo, hi = friction_limits(self._parameters, self._mu, x[:, None])
        tau = min(hi[0], max(lo[0], self._command.Eval(context)[0]))
        output.SetAtIndex(0, min(self._limit, max(-self._limit, tau)))


def friction_limited_plant(parameters, mu, torque_limit):
    """The planar plant (BallbotPlant, body_force 0) behind a
    FrictionLimitedTorque: a Diagram with the input port "torque_command"
    and the plant's state as its state and output "state"."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", BallbotPlant(
        parameters=parameters))
    limit = builder.AddSystem(FrictionLimitedTorque(parameters, mu,
                                                    torque_limit))
    zero = builder.AddNamedSystem("no_body_force", ConstantVectorSource(
        [0.0]))
    builder.Connect(zero.get_output_port(),
                    plant.GetInputPort("body_force"))
    builder.Connect(limit.GetOutputPort("torque"),
                    plant.GetInputPort("torque"))
    builder.Connect(plant.GetOutputPort("state"), limit.GetInputPort("state"))
    builder.ExportInput(limit.GetInputPort("torque_command"),
                        "torque_command")
    builder.ExportOutput(plant.GetOutputPort("state"), "state")
    return builder.Build()


def solve_recoverable(torque_limit, mesh=DpMesh(), parameters=None,
                      friction=None):
    """Value iteration (Drake's FittedValueIteration) for the planar
    plant (BallbotPlant: Coulomb friction through its smoothed sgn) on
    ``mesh`` with torques within +-torque_limit (N m): a DpPolicy.  With
    a floor friction mu = ``friction`` the plant runs behind a
    FrictionLimitedTorque (friction_limited_plant): the commanded torque
    is clipped to what the floor carries without slipping."""
    parameters = parameters or BallbotParameters()
    if friction is None:
        plant = BallbotPlant(parameters=parameters)
        port = plant.GetInputPort("torque")
    else:
        plant = friction_limited_plant(parameters, friction, torque_limit)
        port = plant.GetInputPort("torque_command")
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    if friction is None:
        plant.GetInputPort("body_force").FixValue(context, [0.0])
    options = DynamicProgrammingOptions()
    options.input_port_index = port.get_index()
    options.discount_factor = mesh.discount
    options.convergence_tol = 1e-4
    scale = mesh.scale()

    def cost(context):
        x = context.get_continuous_state_vector().CopyToVector()
        return min(1.0, float(np.sum((x[1:] / scale)**2)))

    torques = [set(np.linspace(-torque_limit, torque_limit,
                               int(mesh.torques)))]
    start = time.perf_counter()
    policy, J = FittedValueIteration(simulator, cost, mesh.state_grid(),
                                     torques, mesh.time_step, options)
    spent = time.perf_counter() - start
    points = BarycentricMesh(mesh.state_grid()).get_all_mesh_points()
    at = policy.CreateDefaultContext()
    torque = np.empty(points.shape[1])
    for k, x in enumerate(points.T):
        policy.get_input_port().FixValue(at, x)
        torque[k] = policy.get_output_port().Eval(at)[0]
    return DpPolicy(mesh, float(torque_limit), np.ravel(J), torque, spent,
                    friction)


#: The hand-over's scale [lean (rad), lean rate (rad/s)] of an error
#: (the balancing PID's, or the body's relative to the plan) at which
#: the hand-over starts (radius 1, the cascade alone inside) and, at
#: twice it, ends (the policy alone).
HANDOVER_SCALE = (np.radians(1.0), np.radians(5.0))


def handover_weight(error, scale=HANDOVER_SCALE):
    """The PID cascade's share w of the torque for a lean error [lean,
    rate] (rad, rad/s; DpController takes the larger of the balancing
    PID's and the body's relative to the plan): with r = |error / scale|,
    w = 1 for r <= 1, 0 for r >= 2, 2 - r between (continuous in the
    state).  Scalar-generic (float, AutoDiffXd, symbolic Expression)."""
    r = drake_math.sqrt((error[0] / scale[0])**2
                        + (error[1] / scale[1])**2)
    return drake_math.min(1.0, drake_math.max(0.0, 2.0 - r))


class DpController(ControllerDiagram):
    """The DP policy, handed over to the PID cascade near rest, a Diagram
    named "dp_controller":

        tau = w tau_pid + (1 - w) pi([0, phi - phi_p, thetadot -
              thetadot_p, phidot - phidot_p]),
        w = max(handover_weight([phi - phi_d, phidot - phidot_d]),
                handover_weight([phi - phi_p, phidot - phidot_p])),

    with pi the policy's barycentric interpolation (Drake's
    BarycentricMeshSystem), tau_pid the PID cascade's torque (pid.py's
    PidCascade at the policy's torque_limit: its balancing PID about phi_d
    = phi_p + phi_c, phi_c its tracking law's).  Far from rest the policy
    brings the robot's state relative to the plan to rest (its problem:
    the ball's position is not part of it); once the balancing PID's
    error, or the body's lean and rate relative to the plan (the policy's
    own rest: upright far from the plan, where the cascade's phi_d is
    held at its compensation limit), is within HANDOVER_SCALE the
    cascade alone brings the ball home
    and holds it there (the policy's few torque levels act as a relay
    near rest; the PID's continuous torque comes to rest); between, a
    continuous blend.

    .. pydrake_system::

        name: dp_controller
        input_ports:
        - plan_state
        - state
        output_ports:
        - torque
        - phi_compensation

    plan_state: the planned x_p = [theta_p, phi_p, thetadot_p, phidot_p];
    state: the plant's x; phi_compensation: [phi_c] of the cascade's
    tracking law (rad); torque: [tau] (N m), within the policy's
    torque_limit (a ValueError for another torque_limit than the
    policy's; None: not checked); gains: the cascade's (None: the
    defaults); parameters: the robot its braking curve is designed for
    (PidCascade; None: Table I's).  The states: the two PIDs' integrals
    (continuous) and the blend's one constant state
    (model.multibody_signals.add_symbolic)."""

    def __init__(self, policy=None, torque_limit=None, gains=None,
                 parameters=None):
        super().__init__()
        policy = policy or DpPolicy.load()
        if torque_limit is not None and torque_limit != policy.torque_limit:
            raise ValueError(
                f"the DP policy was computed for a drive limit of "
                f"{policy.torque_limit:g} N m; got torque_limit = "
                f"{torque_limit:g} (python diagrams/recoverable_region.py "
                f"--torque-limit N computes another)")
        self.policy = policy
        gains = as_gains(gains)
        builder = DiagramBuilder()
        cascade = builder.AddNamedSystem("pid_cascade", PidCascade(
            gains, torque_limit=policy.torque_limit, parameters=parameters))
        builder.ExportInput(cascade.get_state_input_port(), "state")
        for name, select in (("theta_plan", SELECT_THETA),
                             ("phi_plan", SELECT_PHI)):
            rows = builder.AddNamedSystem(f"dp_{name}", MatrixGain(select))
            builder.Connect(rows.get_output_port(), cascade.GetInputPort(name))
            if name == "theta_plan":
                builder.ExportInput(rows.get_input_port(), "plan_state")
            else:
                builder.ConnectInput("plan_state", rows.get_input_port())
        # [0, phi - phi_p, thetadot - thetadot_p, phidot - phidot_p].
        inputs = builder.AddNamedSystem("dp_inputs", Multiplexer([4, 4]))
        builder.ConnectInput("state", inputs.get_input_port(0))
        builder.ConnectInput("plan_state", inputs.get_input_port(1))
        relative = np.diag([0.0, 1.0, 1.0, 1.0])
        error = builder.AddNamedSystem("dp_error", MatrixGain(
            np.hstack([relative, -relative])))
        law = builder.AddNamedSystem("dp_policy", policy.system())
        builder.Connect(inputs.get_output_port(), error.get_input_port())
        builder.Connect(error.get_output_port(), law.get_input_port())

        def blend(u):
            # u = [x (4), x_p (4), phi_d, phidot_d, tau_dp, tau_pid].
            w = drake_math.max(
                handover_weight([u[1] - u[8], u[3] - u[9]]),
                handover_weight([u[1] - u[5], u[3] - u[7]]))
            return [w * u[11] + (1.0 - w) * u[10]]
        torque = add_symbolic(builder, "dp_handover", [
            inputs.get_output_port(), cascade.GetOutputPort("phi_desired"),
            law.get_output_port(), cascade.GetOutputPort("torque")], blend)
        builder.ExportOutput(torque, "torque")
        builder.ExportOutput(cascade.GetOutputPort("phi_compensation"),
                             "phi_compensation")
        self.finish(builder, "dp_controller", gains)
