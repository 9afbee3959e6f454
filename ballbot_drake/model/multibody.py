"""The ballbot as a Drake MultibodyPlant: the rigid ball and body in 3D.

Two variants, each a Diagram with a SceneGraph and real geometry (a ball
sphere with three bands, a body cylinder, a floor), and the interface of
BallbotPlant3D:

- ``"contact"``: the full 3D robot (multibody_chain.add_contact_robot).
  The body hangs on a chain from world: three slides (the ball centre)
  and pitch (+y), roll (-x) and yaw (z) revolutes about the ball centre,
  R_WB = R_y(pitch) R_x(-roll) R_z(yaw), singular only at a 90 deg roll.
  The ball sits on a QuaternionFloatingJoint in the body frame, its
  translation held at zero by a ball constraint (a BallRpyJoint or three
  revolutes for the ball would be singular once it has rolled pi/2; 1 m is
  9.45 rad).  The ball touches a floor (a box's top face) through point contact
  with Coulomb friction mu, solved by Drake's discrete SAP solver
  ("lagged" approximation); it may slip, spin and yaw.  The drive torque
  acts about the body's x and y axes, [-tau_y, tau_x, 0] on the ball with
  its reaction on the body; the ball-body friction of Eq. 5 acts on the
  relative rotation about those axes, and D_v alone about the body's yaw
  axis (the paper drives no yaw).
- ``"coupler"``: the paper's planar model, exactly, as two chains (one per
  plane): world -prismatic-> massless carrier -revolute psi-> ball
  -revolute theta-> body, with the rolling x = r psi a coupler
  constraint.  A cross-check of the 3D machinery against Eq. 1-5.

Sign convention (that of build_ballbot_3d): plane x leans towards +x, a
pitch +phi_x; plane y towards +y, a roll -phi_y; x = r (theta_x + phi_x),
y = r (theta_y + phi_y).  The outputs are what an encoder and an IMU
measure: phi_x, phi_y the body's pitch and roll (y-then-x Euler angles, so
phi_x = atan2(z_x, z_z) of the body's z axis exactly and phi_y to second
order in the leans) and their rates; thetadot the ball's rotation rate
relative to the body about the body's y axis (x) and -x axis (y), theta
its time integral (a DiscreteTimeIntegrator, as an encoder counts: slip
counts as motion).  The outputs are MatrixGains of the plant's state; the
drive, friction and push forces one small SymbolicVectorSystem: nothing
runs in Python per step.

The plant is discrete-time (the MultibodyPlant's time step): a Simulator's
integrator advances only the controllers' continuous states between its
updates (and one constant dummy state of the SymbolicVectorSystem, which
Drake 1.51 needs in a Diagram with continuous states; discrete_only=True
leaves it out, for a digital controller: build_closed_loop's PID
cascade on this plant).
"""

import dataclasses
import math
import typing

import numpy as np

from pydrake.geometry import (
    AddContactMaterial, Box, Cylinder, ProximityProperties,
    Sphere)
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig)
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource, LogVectorOutput, Multiplexer)

from ballbot_drake.model.multibody_chain import (
    add_contact_robot, add_coupler_chains, ball_inertia, body_inertia)
from ballbot_drake.model.multibody_signals import (
    floor_signals, wire_contact, wire_coupler)
from ballbot_drake.model.parameters import BallbotParameters, PLANES
from ballbot_drake.model.ranges import check

VARIANTS = ("contact", "coupler")


@dataclasses.dataclass(frozen=True, kw_only=True)
class MultibodyParameters:
    """What the 3D model needs beyond Table I (SI units, each field's in
    its name; RENAMED_KEYS maps the earlier names to the fields).

    - body_yaw_inertia_kg_m2 = 1.0: the body's moment of inertia about
      its own vertical axis, which the paper does not give; a uniform cylinder
      of the body's 51.7 kg and a 0.2 m radius (the CMU ballbot is about
      0.4 m across) has m R^2 / 2 = 1.03.  It sets how fast the free yaw
      spins up under the D_v coupling to the ball.
    - floor_friction = 0.5: the Coulomb coefficient mu between ball and
      floor (both geometries carry it, so Drake's combination is mu): a
      rubber-coated ball on a hard floor (the prototype had 1.0).
    - contact_stiffness_N_per_m = 1e7: the ball-floor point-contact
      stiffness; the robot's 54.1 kg then sinks 53 um, far below any length of
      interest.
    - contact_dissipation_s_per_m = 20: Hunt-Crossley dissipation; damps
      the contact's 70 Hz bounce within a few periods.
    - time_step_s = 1e-3: the discrete plant's step.  The ball-body
      Coulomb friction is applied from the state (explicit in time), as a
      stiff damper of slope D_c / v_s inside its band, so the step must
      stay below about 2 I_eff v_s / D_c ~ 1.8 ms: 1 ms holds stiction,
      10 ms loses it.
    - friction_velocity_scale_rad_per_s = 0.01: v_s of the smoothed sgn
      of Eq. 5, the planar plants' default.
    - body_radius_m = 0.2: the body cylinder's radius (geometry only).

    Raises:
        ValueError: naming the field and the value, for a value that is
            not a finite number in its range (model.ranges.RANGES).
    """

    RENAMED_KEYS: typing.ClassVar[dict] = {
        "body_yaw_inertia": "body_yaw_inertia_kg_m2",
        "contact_stiffness": "contact_stiffness_N_per_m",
        "contact_dissipation": "contact_dissipation_s_per_m",
        "time_step": "time_step_s",
        "friction_velocity_scale": "friction_velocity_scale_rad_per_s",
        "body_radius": "body_radius_m"}

    body_yaw_inertia_kg_m2: float = 1.0
    floor_friction: float = 0.5
    contact_stiffness_N_per_m: float = 1e7
    contact_dissipation_s_per_m: float = 20.0
    time_step_s: float = 1e-3
    friction_velocity_scale_rad_per_s: float = 0.01
    body_radius_m: float = 0.2

    def __post_init__(self):
        for field in dataclasses.fields(self):
            name = f"MultibodyParameters.{field.name}"
            object.__setattr__(self, field.name, check(
                name, getattr(self, field.name)))

    def replace(self, **changes) -> "MultibodyParameters":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


#: The collision floor's edge (m): a cube whose top face is the floor,
#: wider than any move.
FLOOR_SIZE_M = 1000.0


def register_geometry(plant, ball, body, p, mp, contact):
    """The ball sphere (with three bands so its rolling shows), the body
    cylinder and, for the contact variant, the floor's collision
    box with the contact material; visual floor always."""
    plant.RegisterVisualGeometry(ball, RigidTransform(), Sphere(p.r),
                                 "ball", [0.8, 0.2, 0.1, 1.0])
    for k, rpy in enumerate(([0, 0, 0], [math.pi / 2, 0, 0],
                             [0, math.pi / 2, 0])):
        plant.RegisterVisualGeometry(
            ball, RigidTransform(RotationMatrix.MakeXRotation(rpy[0])
                                 @ RotationMatrix.MakeYRotation(rpy[1])),
            Cylinder(1.01 * p.r, 0.01 * p.r), f"ball_band_{k}",
            [0.1, 0.1, 0.1, 1.0])
    plant.RegisterVisualGeometry(
        body, RigidTransform(),
        Cylinder(mp.body_radius_m, 2 * (p.l - p.r)), "body",
        [0.3, 0.4, 0.8, 0.8])
    if not contact:
        return
    properties = ProximityProperties()
    # Drake combines two point stiffnesses in series, k1 k2 / (k1 + k2)
    # (and the dissipations weighted by them): both surfaces at 2 k give k.
    AddContactMaterial(mp.contact_dissipation_s_per_m,
                       2 * mp.contact_stiffness_N_per_m,
                       CoulombFriction(mp.floor_friction,
                                       mp.floor_friction), properties)
    plant.RegisterCollisionGeometry(ball, RigidTransform(), Sphere(p.r),
                                    "ball", properties)
    # The floor: a box whose top face is z = 0 (a HalfSpace would do, but
    # Drake's deformable-contact engine warns that it cannot represent
    # one, although this plant has no deformable bodies).
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform([0, 0, -FLOOR_SIZE_M / 2]),
        Box(FLOOR_SIZE_M, FLOOR_SIZE_M, FLOOR_SIZE_M), "floor", properties)


def _add_floor_visual(plant):
    plant.RegisterVisualGeometry(
        plant.world_body(), RigidTransform([0, 0, -0.005]),
        Box(20, 20, 0.01), "floor", [0.7, 0.7, 0.7, 1.0])


class BallbotMultibody(Diagram):
    """The ballbot as a MultibodyPlant (see the module docstring), a
    Diagram named "ballbot_multibody" with the ports of BallbotPlant3D.

    .. pydrake_system::

        name: ballbot_multibody
        input_ports:
        - torque_x
        - torque_y
        - body_force_x
        - body_force_y
        output_ports:
        - state_x
        - state_y
        - position
        - query
        - multibody_state
        - yaw (contact only)
        - contact_force (contact only)

    - ``torque_x``, ``torque_y``: each plane's motor torque tau (N m);
      ``body_force_x``, ``body_force_y``: a horizontal push at the body's
      centre of mass (N).  All four must be connected (or fixed).
    - ``state_x``, ``state_y``: [theta, phi, thetadot, phidot] (rad,
      rad/s) as measured (module docstring); ``position``: the ball centre
      [x, y, xdot, ydot] (m, m/s).
    - ``query``: the SceneGraph's query port (for a MeshcatVisualizer);
      ``multibody_state``: the MultibodyPlant's state.
    - ``yaw``: [body yaw, yaw rate] (rad, rad/s); ``contact_force``: the
      floor's force on the ball in world [N] (of the last step).  The
      contact variant logs its state and contact force every step;
      floor_record reads them (the slip from
      multibody_signals.slip_velocity, after the run).

    Unlike the planar plants it is discrete-time (time step
    MultibodyParameters.time_step_s): a Simulator's integrator advances only
    the controllers' continuous states between its updates.

    Args:
        parameters: BallbotParameters (Table I by default).
        multibody: MultibodyParameters (the 3D-only parameters).
        variant: "contact" (the full 3D robot) or "coupler" (the planar
            model as two exact chains).
        discrete_only: the plant will sit only in Diagrams without
            continuous states (a digital controller): its drive system
            then carries no dummy continuous state (module docstring), so
            a Simulator takes only the discrete steps, about twice as
            fast.  In a Diagram with continuous states it aborts.
    """

    def __init__(self, parameters=None, multibody=None, *,
                 variant="contact", discrete_only=False):
        Diagram.__init__(self)
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}; expected one of "
                             f"{VARIANTS}")
        p = BallbotParameters() if parameters is None else parameters
        mp = MultibodyParameters() if multibody is None else multibody
        if not isinstance(p, BallbotParameters) or not isinstance(
                mp, MultibodyParameters):
            raise TypeError(f"expected BallbotParameters and "
                            f"MultibodyParameters, got {type(p).__name__} "
                            f"and {type(mp).__name__}")
        self._parameters, self._multibody, self._variant = p, mp, variant
        self._dummy_state = not discrete_only
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(
            time_step=mp.time_step_s, contact_model="point",
            discrete_contact_approximation="lagged"), builder)
        if variant == "contact":
            self._joints = add_contact_robot(
                plant, p, mp.body_yaw_inertia_kg_m2, p.r - self._sink())
            self._bodies = (plant.GetBodyByName("ball"),
                            plant.GetBodyByName("body"))
            register_geometry(plant, *self._bodies, p, mp, contact=True)
            _add_floor_visual(plant)
        else:
            self._chains = add_coupler_chains(plant, p,
                                              mp.body_yaw_inertia_kg_m2)
            for plane in PLANES:
                register_geometry(plant, *self._chains[plane][3:], p, mp,
                                   contact=False)
            _add_floor_visual(plant)
            self._bodies = tuple(b for plane in PLANES
                                 for b in self._chains[plane][3:])
        plant.Finalize()
        self._plant, self._encoder = plant, None
        self._build_ports(builder, plant, scene_graph)
        builder.BuildInto(self)
        self.set_name("ballbot_multibody")

    def _build_ports(self, builder, plant, scene_graph):
        p, mp = self._parameters, self._multibody
        self._friction = builder.AddNamedSystem(
            "friction", ConstantVectorSource([p.D_c, p.D_v]))
        inputs = builder.AddNamedSystem("drive_signals",
                                        Multiplexer([1, 1, 1, 1, 2]))
        builder.Connect(self._friction.get_output_port(),
                        inputs.get_input_port(4))
        names = [f"torque_{k}" for k in PLANES] + [
            f"body_force_{k}" for k in PLANES]
        for i, name in enumerate(names):
            builder.ExportInput(inputs.get_input_port(i), name)
        v_s = mp.friction_velocity_scale_rad_per_s
        if self._variant == "contact":
            self._encoder = wire_contact(
                builder, plant, self._joints, p, mp.time_step_s, v_s,
                inputs.get_output_port(), self._dummy_state)
        else:
            wire_coupler(builder, plant, self._chains, p.l, v_s,
                         inputs.get_output_port(), self._dummy_state)
            torques = builder.AddNamedSystem("torques", Multiplexer([1, 1]))
            for i, plane in enumerate(PLANES):
                builder.ConnectInput(f"torque_{plane}",
                                     torques.get_input_port(i))
            builder.Connect(torques.get_output_port(),
                            plant.get_actuation_input_port())
        builder.ExportOutput(scene_graph.get_query_output_port(), "query")
        builder.ExportOutput(plant.get_state_output_port(),
                             "multibody_state")
        self._floor_log = None
        if self._variant == "contact":
            floor = builder.AddNamedSystem("floor_signals", Multiplexer(
                [plant.num_multibody_states(), 3]))
            builder.Connect(plant.get_state_output_port(),
                            floor.get_input_port(0))
            builder.Connect(builder.GetSubsystemByName(
                "contact_force").get_output_port(), floor.get_input_port(1))
            self._floor_log = LogVectorOutput(
                floor.get_output_port(), builder,
                publish_period=mp.time_step_s)
            self._floor_log.set_name("log_floor")

    def floor_record(self, root_context):
        """What the contact variant logged on the floor during the run in
        ``root_context`` (the Simulator's), or None (the coupler): {"t_s":
        the sample times (n,), "multibody_state": the plant's states,
        "contact_force": the floor's force on the ball (3, n) [N], and
        floor_signals of the states ("position" [x, y, xdot, ydot], "yaw",
        "slip_velocity")}."""
        if self._floor_log is None:
            return None
        log = self._floor_log.FindLog(root_context)
        data = log.data()
        n = self._plant.num_multibody_states()
        return {"t_s": log.sample_times(), "multibody_state": data[:n],
                "contact_force": data[n:], **floor_signals(
                    self._plant, self._joints, self._parameters.r,
                    data[:n])}

    # ---- accessors ------------------------------------------------------
    @property
    def default_parameters(self) -> BallbotParameters:
        return self._parameters

    @property
    def multibody_parameters(self) -> MultibodyParameters:
        return self._multibody

    @property
    def variant(self) -> str:
        return self._variant

    def multibody_plant(self):
        """The MultibodyPlant inside (named "plant")."""
        return self._plant

    def _sink(self):
        """The ball centre's static sink into the floor, m g / k (m)."""
        p, mp = self._parameters, self._multibody
        return (p.m_ball + p.m_body) * p.g / mp.contact_stiffness_N_per_m

    def set_planar_states(self, context, states):
        """Sets the robot from each plane's [theta, phi, thetadot, phidot]
        ({plane: x}; a missing plane is at rest upright): the body leans
        (phi_x, phi_y) with no yaw, the ball rolls without slipping, the
        encoder reads theta, the ball centre is at r (theta + phi)."""
        x = {plane: np.zeros(4) for plane in PLANES}
        for plane, value in states.items():
            value = np.asarray(value, dtype=float)
            if plane not in PLANES or value.shape != (4,) or not np.all(
                    np.isfinite(value)):
                raise ValueError(f"states must map 'x' / 'y' to 4 finite "
                                 f"numbers, got {plane!r}: {value!r}")
            x[plane] = value
        plant_context = self.GetMutableSubsystemContext(self._plant,
                                                        context)
        if self._variant == "coupler":
            self._set_chain_states(plant_context, x)
            return
        self._set_contact_state(plant_context, x)
        self._encoder.set_integral_value(
            self.GetMutableSubsystemContext(self._encoder, context),
            [x["x"][0], x["y"][0]])

    def _set_chain_states(self, plant_context, x):
        r = self._parameters.r
        for plane, (slide, psi, theta, _, _) in self._chains.items():
            th, ph, thd, phd = x[plane]
            slide.set_translation(plant_context, r * (th + ph))
            slide.set_translation_rate(plant_context, r * (thd + phd))
            psi.set_angle(plant_context, th + ph)
            psi.set_angular_rate(plant_context, thd + phd)
            theta.set_angle(plant_context, th)
            theta.set_angular_rate(plant_context, thd)

    def _set_contact_state(self, plant_context, x):
        p, joints = self._parameters, self._joints
        (thx, phx, thdx, phdx), (thy, phy, thdy, phdy) = x["x"], x["y"]
        values = {"slide_x": (p.r * (thx + phx), None),
                  "slide_y": (p.r * (thy + phy), None),
                  "slide_z": (p.r - self._sink(), 0.0),
                  "pitch": (phx, phdx), "roll": (phy, phdy),
                  "yaw": (0.0, 0.0)}
        R_pitch = RotationMatrix.MakeYRotation(phx)
        R = R_pitch @ RotationMatrix.MakeXRotation(-phy)
        w_body = phdx * np.array([0.0, 1, 0]) - phdy * R_pitch.col(0)
        w_rel = np.array([-thdy, thdx, 0.0])
        w_ball = w_body + R.matrix() @ w_rel
        v_ball = np.cross(w_ball, [0.0, 0.0, p.r])  # rolling
        values["slide_x"] = (values["slide_x"][0], v_ball[0])
        values["slide_y"] = (values["slide_y"][0], v_ball[1])
        for name, (q, v) in values.items():
            if name.startswith("slide"):
                joints[name].set_translation(plant_context, q)
                joints[name].set_translation_rate(plant_context, v)
            else:
                joints[name].set_angle(plant_context, q)
                joints[name].set_angular_rate(plant_context, v)
        ball_joint = joints["ball"]
        ball_joint.SetQuaternion(plant_context, Quaternion())
        ball_joint.SetTranslation(plant_context, np.zeros(3))
        ball_joint.set_angular_velocity(plant_context, w_rel)
        ball_joint.set_translational_velocity(plant_context, np.zeros(3))

    # ---- parameters -----------------------------------------------------
    def set_ballbot_parameters(self, context, parameters):
        """Writes BallbotParameters into this plant's context: the masses
        and inertias (MultibodyPlant parameters) and D_c, D_v.  r, l and g
        are built into the geometry and the plant: a change raises."""
        if not isinstance(parameters, BallbotParameters):
            raise TypeError(f"parameters must be BallbotParameters, got "
                            f"{type(parameters).__name__}")
        for name in ("r", "l", "g"):
            if getattr(parameters, name) != getattr(self._parameters, name):
                raise ValueError(
                    f"the multibody plant is built for {name} = "
                    f"{getattr(self._parameters, name)}; build a new one "
                    f"for {name} = {getattr(parameters, name)}")
        plant_context = self.GetMutableSubsystemContext(self._plant, context)
        for b in self._bodies:
            b.SetSpatialInertiaInBodyFrame(
                plant_context, ball_inertia(parameters)
                if b.name().startswith("ball") else
                body_inertia(parameters,
                             self._multibody.body_yaw_inertia_kg_m2))
        self._friction.get_mutable_source_value(
            self.GetMutableSubsystemContext(self._friction, context)
        ).SetFromVector([parameters.D_c, parameters.D_v])

    def get_ballbot_parameters(self, context) -> BallbotParameters:
        """The BallbotParameters in this plant's context."""
        plant_context = self.GetSubsystemContext(self._plant, context)
        ball = [b for b in self._bodies if b.name().startswith("ball")][0]
        body = [b for b in self._bodies if b.name().startswith("body")][0]
        d_c, d_v = self._friction.get_source_value(
            self.GetSubsystemContext(self._friction, context)).CopyToVector()
        of_ball = ball.CalcSpatialInertiaInBodyFrame(plant_context)
        of_body = body.CalcSpatialInertiaInBodyFrame(plant_context)
        return self._parameters.replace(
            m_ball=of_ball.get_mass(), m_body=of_body.get_mass(),
            I_ball=of_ball.CalcRotationalInertia().get_moments()[0],
            I_body=of_body.CalcRotationalInertia().get_moments()[0],
            D_c=float(d_c), D_v=float(d_v))
