"""The planar plant with exact Coulomb friction and stiction: a hybrid
LeafSystem whose ball-body joint either slips (friction D_c sgn + D_v
thetadot with a fixed sign) or sticks (thetadot = 0 held exactly while the
friction it needs stays within D_c), switching at witness-function events.

Unlike the smoothed sgn of BallbotPlant (friction="coulomb"), there is no
stiff band at zero speed: the integrator takes non-stiff steps through the
stick phases, and a torque below D_c holds the ball exactly (no creep).
It is float-only (the mode logic does not convert to AutoDiffXd; use
BallbotPlant for Linearize and gradients).
"""

import numpy as np

from pydrake.systems.framework import (
    LeafSystem, UnrestrictedUpdateEvent, WitnessFunctionDirection)

from ballbot_drake import dynamics
from ballbot_drake.parameters import BallbotParameters, inertia_coefficients

STICK = 0.0


class BallbotPlantStickSlip(LeafSystem):
    """Ports as BallbotPlant: inputs "torque" and "body_force" (N m, N;
    unconnected means zero), outputs "state" ([theta, phi, thetadot,
    phidot]) and "position" ([x, xdot], x = r (theta + phi)).  The mode
    (+1 / -1 slipping forwards / backwards, 0 stuck) is a discrete state,
    set at initialization from the state and inputs."""

    def __init__(self, parameters=None):
        LeafSystem.__init__(self)
        p = BallbotParameters() if parameters is None else parameters
        if not isinstance(p, BallbotParameters):
            raise TypeError(f"parameters must be BallbotParameters, got "
                            f"{type(p).__name__}")
        self._p = p
        index = self.DeclareContinuousState(2, 2, 0)
        self._mode = self.DeclareDiscreteState(1)
        self._torque = self.DeclareVectorInputPort("torque", 1)
        self._force = self.DeclareVectorInputPort("body_force", 1)
        self.DeclareStateOutputPort("state", index)
        self.DeclareVectorOutputPort("position", 2, self._position,
                                     {self.xc_ticket()})
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self._stop = self.MakeWitnessFunction(
            "slip stops", WitnessFunctionDirection.kPositiveThenNonPositive,
            self._slip_witness, UnrestrictedUpdateEvent(self._on_stop))
        self._break = self.MakeWitnessFunction(
            "stiction breaks",
            WitnessFunctionDirection.kPositiveThenNonPositive,
            self._stick_witness, UnrestrictedUpdateEvent(self._on_break))

    @property
    def default_parameters(self):
        return self._p

    def get_torque_input_port(self):
        return self._torque

    def get_body_force_input_port(self):
        return self._force

    def mode(self, context):
        return context.get_discrete_state(self._mode).GetAtIndex(0)

    # -- mechanics ---------------------------------------------------------
    def _inputs(self, context):
        tau = self._torque.Eval(context)[0] if self._torque.HasValue(
            context) else 0.0
        force = self._force.Eval(context)[0] if self._force.HasValue(
            context) else 0.0
        return tau, force

    def _stuck_motion(self, x, tau, force):
        """(phiddot with the joint locked, the friction torque that lock
        needs)."""
        p = self._p
        phi, thetadot, phidot = x[1], x[2], x[3]
        s, c = np.sin(phi), np.cos(phi)
        _, beta, _ = inertia_coefficients(p)
        m11, m12, m22 = dynamics._mass_entries(p, c)
        push = dynamics.body_force_generalized(p, phi, force)
        coriolis = dynamics._coriolis_entry(p, s, phidot)
        phiddot = (push[1] - coriolis - dynamics._gravity_entry(p, s)) / m22
        needed = tau + push[0] - m12 * phiddot - coriolis - p.D_v * thetadot
        return phiddot, needed

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        tau, force = self._inputs(context)
        mode = self.mode(context)
        if mode == STICK:
            phiddot, _ = self._stuck_motion(x, tau, force)
            xdot = [x[2], x[3], 0.0, phiddot]
        else:
            p = self._p
            qdd = dynamics.generalized_acceleration(
                p, x[:2], x[2:], tau - p.D_c * mode, "viscous",
                body_force=force)
            xdot = [x[2], x[3], qdd[0], qdd[1]]
        derivatives.get_mutable_vector().SetFromVector(xdot)

    def _position(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector()
        r = self._p.r
        output.SetFromVector([r * (x[0] + x[1]), r * (x[2] + x[3])])

    # -- mode switching ----------------------------------------------------
    def _choose(self, x, tau, force):
        """The mode at rest (thetadot = 0): stuck if the lock needs no
        more than D_c, else slipping the way the torque pushes."""
        _, needed = self._stuck_motion(x, tau, force)
        return STICK if abs(needed) <= self._p.D_c else float(
            np.sign(needed))

    def _initialize(self, context, state):
        x = context.get_continuous_state_vector().CopyToVector()
        if x[2] != 0.0:
            mode = float(np.sign(x[2]))
        else:
            mode = self._choose(x, *self._inputs(context))
        state.get_mutable_discrete_state().get_mutable_vector(
            self._mode).SetAtIndex(0, mode)

    def _slip_witness(self, context):
        mode = self.mode(context)
        if mode == STICK:
            return 1.0
        return mode * context.get_continuous_state_vector()[2]

    def _stick_witness(self, context):
        if self.mode(context) != STICK:
            return 1.0
        x = context.get_continuous_state_vector().CopyToVector()
        _, needed = self._stuck_motion(x, *self._inputs(context))
        return self._p.D_c - abs(needed)

    def _set(self, state, x, mode):
        state.get_mutable_discrete_state().get_mutable_vector(
            self._mode).SetAtIndex(0, mode)
        state.get_mutable_continuous_state().get_mutable_vector() \
            .SetFromVector(x)

    def _on_stop(self, context, event, state):
        x = context.get_continuous_state_vector().CopyToVector()
        x[2] = 0.0
        self._set(state, x, self._choose(x, *self._inputs(context)))

    def _on_break(self, context, event, state):
        x = context.get_continuous_state_vector().CopyToVector()
        _, needed = self._stuck_motion(x, *self._inputs(context))
        self._set(state, x, float(np.sign(needed)))

    def DoGetWitnessFunctions(self, context):
        return [self._stop, self._break]
