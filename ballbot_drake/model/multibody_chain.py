"""The ballbot's MultibodyPlant topologies: the planar chain that
cross-checks the paper's M, C and G (Eq. 2-4) against Drake's multibody
algorithms, the coupler chains of BallbotMultibody(variant="coupler") and
the 3D robot of variant="contact"."""

import numpy as np

from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame, PrismaticJoint, QuaternionFloatingJoint, RevoluteJoint,
    RotationalInertia, SpatialInertia)

from ballbot_drake.model.parameters import BallbotParameters, PLANES


def ball_inertia(p):
    """The ball's spatial inertia about its centre (isotropic I_ball)."""
    return SpatialInertia.MakeFromCentralInertia(
        p.m_ball, np.zeros(3),
        RotationalInertia(p.I_ball, p.I_ball, p.I_ball))


def body_inertia(p, yaw_inertia):
    """The body's spatial inertia about its centre of mass: I_body about
    the lean axes, ``yaw_inertia`` about its own vertical axis."""
    return SpatialInertia.MakeFromCentralInertia(
        p.m_body, np.zeros(3),
        RotationalInertia(p.I_body, p.I_body, yaw_inertia))


def _base_frame(plant, name, parent, height):
    return plant.AddFrame(FixedOffsetFrame(name, parent,
                                           RigidTransform([0, 0, height])))


class PlanarChain:
    """The planar robot as the chain world -prismatic x-> massless carrier
    -revolute phi-> body -revolute theta-> ball (a continuous
    MultibodyPlant), reduced to the paper's q = [theta, phi] by the
    constant rolling map (x, phi, theta) = T [theta, phi], x = r (theta +
    phi): no Tdot term, so

        M(q) = T^T M_chain T,   C + G = T^T (C_chain v - tau_g).
    """

    def __init__(self, parameters=None):
        p = BallbotParameters() if parameters is None else parameters
        plant = MultibodyPlant(0.0)
        carrier = plant.AddRigidBody("carrier", SpatialInertia.Zero())
        body = plant.AddRigidBody("body", body_inertia(p, p.I_body))
        ball = plant.AddRigidBody("ball", ball_inertia(p))
        joints = [plant.AddJoint(PrismaticJoint(
            "x", _base_frame(plant, "centre", plant.world_frame(), p.r),
            carrier.body_frame(), [1.0, 0, 0]))]
        joints.append(plant.AddJoint(RevoluteJoint(
            "phi", carrier.body_frame(),
            _base_frame(plant, "body_base", body.body_frame(), -p.l),
            [0, 1.0, 0])))
        joints.append(plant.AddJoint(RevoluteJoint(
            "theta", plant.GetFrameByName("body_base"), ball.body_frame(),
            [0, 1.0, 0])))
        plant.Finalize()
        self._plant, self._context = plant, plant.CreateDefaultContext()
        T = np.zeros((3, 2))  # rows in the plant's q order
        rolling = {"x": [p.r, p.r], "phi": [0.0, 1.0], "theta": [1.0, 0.0]}
        for joint in joints:
            T[joint.position_start()] = rolling[joint.name()]
        self.T = T

    def reduced_dynamics(self, x):
        """(M, C + G) of the reduced chain at x = [theta, phi, thetadot,
        phidot]: a 2x2 and a length-2 array (kg m^2, N m)."""
        x = np.asarray(x, dtype=float)
        self._plant.SetPositions(self._context, self.T @ x[:2])
        self._plant.SetVelocities(self._context, self.T @ x[2:])
        M = self._plant.CalcMassMatrix(self._context)
        bias = self._plant.CalcBiasTerm(self._context) \
            - self._plant.CalcGravityGeneralizedForces(self._context)
        return self.T.T @ M @ self.T, self.T.T @ bias


#: Per plane of the coupler chains: the slide axis, the ball's rolling
#: axis psi (x = r psi) and the theta joint's axis (body = psi - theta).
CHAIN_AXES = {"x": ([1., 0, 0], [0., 1, 0], [0., -1, 0]),
              "y": ([0., 1, 0], [-1., 0, 0], [1., 0, 0])}


def add_coupler_chains(plant, p, yaw_inertia):
    """Adds one chain per plane to ``plant`` (discrete, SAP): world
    -prismatic-> massless carrier -revolute psi-> ball -revolute theta->
    body, a coupler slide = r psi (rolling) and a JointActuator "drive_x"
    / "drive_y" on theta.  Returns {plane: (slide, psi, theta, ball,
    body)}."""
    chains = {}
    for plane in PLANES:
        slide_axis, psi_axis, theta_axis = CHAIN_AXES[plane]
        instance = plant.AddModelInstance(f"plane_{plane}")
        carrier = plant.AddRigidBody(f"carrier_{plane}", instance,
                                     SpatialInertia.Zero())
        ball = plant.AddRigidBody(f"ball_{plane}", instance, ball_inertia(p))
        body = plant.AddRigidBody(f"body_{plane}", instance,
                                  body_inertia(p, yaw_inertia))
        slide = plant.AddJoint(PrismaticJoint(
            f"slide_{plane}", _base_frame(plant, f"centre_{plane}",
                                          plant.world_frame(), p.r),
            carrier.body_frame(), slide_axis))
        psi = plant.AddJoint(RevoluteJoint(
            f"psi_{plane}", carrier.body_frame(), ball.body_frame(),
            psi_axis))
        theta = plant.AddJoint(RevoluteJoint(
            f"theta_{plane}", ball.body_frame(),
            _base_frame(plant, f"body_base_{plane}", body.body_frame(),
                        -p.l), theta_axis))
        plant.AddJointActuator(f"drive_{plane}", theta)
        plant.AddCouplerConstraint(slide, psi, p.r)
        chains[plane] = (slide, psi, theta, ball, body)
    return chains


#: The 3D robot's body chain from world: (name, type, axis), each joint
#: carrying a massless carrier to the next; "yaw" carries the body.
_BODY_CHAIN = (("slide_x", PrismaticJoint, [1., 0, 0]),
               ("slide_y", PrismaticJoint, [0., 1, 0]),
               ("slide_z", PrismaticJoint, [0., 0, 1]),
               ("pitch", RevoluteJoint, [0., 1, 0]),
               ("roll", RevoluteJoint, [-1., 0, 0]),
               ("yaw", RevoluteJoint, [0., 0, 1]))


def add_contact_robot(plant, p, yaw_inertia, height):
    """Adds the 3D robot to ``plant``: the body on a chain from world of
    three slides (the ball centre, the last at ``height``) and pitch (+y),
    roll (-x) and yaw (z) revolutes about the ball centre, so
    R_WB = R_y(pitch) R_x(-roll) R_z(yaw) (singular only at a 90 deg
    roll); the ball on a QuaternionFloatingJoint from the body's frame at
    the ball centre (its generalized velocity is the ball's rotation rate
    relative to the body in the body frame, what the encoders measure;
    its torque is the drive's, with the reaction on the body), the joint's
    translation held at zero by a ball constraint.  A BallRpyJoint or
    three revolutes for the ball would be singular once it has rolled
    pi/2 (1 m is 9.45 rad).  Returns {name: joint} (_BODY_CHAIN's names
    and "ball")."""
    instance = plant.AddModelInstance("ballbot")
    parent, joints = plant.world_frame(), {}
    for name, kind, axis in _BODY_CHAIN:
        child = plant.AddRigidBody(
            "body" if name == "yaw" else f"carrier_{name}", instance,
            body_inertia(p, yaw_inertia) if name == "yaw"
            else SpatialInertia.Zero())
        frame = _base_frame(plant, "body_base", child.body_frame(), -p.l) \
            if name == "yaw" else child.body_frame()
        joints[name] = plant.AddJoint(kind(name, parent, frame, axis))
        parent = frame
    joints["slide_z"].set_default_translation(height)
    ball = plant.AddRigidBody("ball", instance, ball_inertia(p))
    joints["ball"] = plant.AddJoint(QuaternionFloatingJoint(
        "ball", parent, ball.body_frame()))
    plant.AddBallConstraint(plant.GetBodyByName("body"), [0.0, 0.0, -p.l],
                            ball, np.zeros(3))
    return joints
