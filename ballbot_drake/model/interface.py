"""What the planar plants share: BallbotPlant (a LeafSystem) and
BallbotPlantStickSlip (a Diagram) both derive from
PlantInterface, so a caller never branches on the plant's type; and the
argument checks their constructors share."""

import numpy as np

from pydrake.common.containers import namedview

from ballbot_drake.model import dynamics
from ballbot_drake.model.parameters import BallbotParameters

#: A view of the planar state x = [theta, phi, thetadot, phidot].
BallbotState = namedview("BallbotState",
                         ["theta", "phi", "thetadot", "phidot"])


def require_parameters(parameters) -> BallbotParameters:
    """``parameters`` if it is BallbotParameters; TypeError otherwise."""
    if not isinstance(parameters, BallbotParameters):
        raise TypeError(f"parameters must be BallbotParameters, got "
                        f"{type(parameters).__name__}")
    return parameters


def check_parameters(parameters) -> BallbotParameters:
    """BallbotParameters (None: Table I); TypeError for anything else."""
    if parameters is None:
        return BallbotParameters()
    return require_parameters(parameters)


def check_velocity_scale(friction_velocity_scale) -> float:
    """v_s > 0 of the smoothed sgn (rad/s), as a float; ValueError naming
    the value otherwise."""
    v_s = float(friction_velocity_scale)
    if not (np.isfinite(v_s) and v_s > 0.0):
        raise ValueError(f"friction_velocity_scale must be finite and > 0, "
                         f"got {friction_velocity_scale!r}")
    return v_s


class PlantInterface:
    """The interface of every planar ballbot plant.

    Ports (by name): inputs "torque" [tau] (N m) and "body_force" [F] (N,
    horizontal, at the body's centre of mass); outputs "state" x =
    [theta, phi, thetadot, phidot] (rad, rad/s) and "position" [x, xdot]
    (m, m/s) with x = r (theta + phi).

    Each plant defines set_ballbot_parameters(context, p) and
    get_ballbot_parameters(context) (the physical parameters live in the
    context), sets ``_parameters``, ``_friction`` and ``_velocity_scale``
    and answers ``_state_context`` / ``_mutable_state_context`` (the
    context holding the four continuous states, given the plant's own)
    and ``_model_parameters`` (what the energies read).  The rest is here:
    port accessors, default_parameters, friction, get_state / set_state
    and the energies.  (Drake's DoCalcKineticEnergy and
    DoCalcPotentialEnergy cannot be overridden from Python in pydrake
    1.51, so the energies are plain methods.)
    """

    @property
    def default_parameters(self) -> BallbotParameters:
        """The BallbotParameters a new context starts with."""
        return self._parameters

    @property
    def friction(self) -> str:
        """The model of D (Eq. 5): "none", "viscous" or "coulomb"."""
        return self._friction

    @property
    def friction_velocity_scale(self):
        """v_s of the smoothed sgn, tanh(thetadot / v_s) (rad/s); None
        for a plant with the exact sgn."""
        return self._velocity_scale

    def get_torque_input_port(self):
        return self.GetInputPort("torque")

    def get_body_force_input_port(self):
        return self.GetInputPort("body_force")

    def get_state_output_port(self):
        return self.GetOutputPort("state")

    def get_position_output_port(self):
        return self.GetOutputPort("position")

    def get_state(self, context) -> BallbotState:
        """The state x in this plant's context, as a BallbotState."""
        return BallbotState(self._state_context(context)
                            .get_continuous_state_vector().CopyToVector())

    def set_state(self, context, x):
        """Sets the state x = [theta, phi, thetadot, phidot] in this
        plant's context."""
        x = np.asarray(x)
        if x.shape != (4,):
            raise ValueError(
                f"the ballbot state is [theta, phi, thetadot, phidot]; "
                f"got shape {x.shape}")
        self._mutable_state_context(context).SetContinuousState(x)

    def set_planar_states(self, context, states):
        """set_state from {plane: x} of the one plane this plant serves
        (the interface of plants serving several planes)."""
        if len(states) != 1:
            raise ValueError(f"a planar plant serves one plane; got states "
                             f"for {sorted(states)}")
        self.set_state(context, next(iter(states.values())))

    def floor_record(self, root_context):
        """What this plant logged on the floor during a run (in the
        Simulator's root context): None for the planar plants (see
        BallbotMultibody.floor_record)."""
        return None

    def kinetic_energy(self, context):
        """dynamics.kinetic_energy at the context's state [J]."""
        x = self.get_state(context)
        return dynamics.kinetic_energy(self._model_parameters(context),
                                       [x.theta, x.phi],
                                       [x.thetadot, x.phidot])

    def potential_energy(self, context):
        """dynamics.potential_energy at the context's state [J]."""
        x = self.get_state(context)
        return dynamics.potential_energy(self._model_parameters(context),
                                         [x.theta, x.phi])

    def total_energy(self, context):
        """Kinetic plus potential energy [J]."""
        return (self.kinetic_energy(context)
                + self.potential_energy(context))


class DiagramPlantInterface(PlantInterface):
    """PlantInterface for a Diagram plant whose [theta, phi, thetadot,
    phidot] is the continuous state of its subsystem ``self._core`` and
    whose energies read get_ballbot_parameters."""

    def _state_context(self, context):
        return self.GetSubsystemContext(self._core, context)

    def _mutable_state_context(self, context):
        return self.GetMutableSubsystemContext(self._core, context)

    def _model_parameters(self, context):
        return self.get_ballbot_parameters(context)
