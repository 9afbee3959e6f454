"""The planar plant evaluated in C++: the equations of
ballbot_drake.model.dynamics evaluated once on symbolic variables and handed
to Drake's SymbolicVectorSystem."""

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource, MatrixGain, Multiplexer, SymbolicVectorSystem)

from ballbot_drake.model import dynamics
from ballbot_drake.model.parameters import (
    BallbotParameters, COEFFICIENT_NAMES, ModelCoefficients)


def check_parameters(parameters):
    """BallbotParameters (default Table I); TypeError for anything else."""
    if parameters is None:
        return BallbotParameters()
    if not isinstance(parameters, BallbotParameters):
        raise TypeError(f"parameters must be BallbotParameters, got "
                        f"{type(parameters).__name__}")
    return parameters


def check_velocity_scale(friction_velocity_scale):
    """v_s > 0 of the smoothed sgn, as a float."""
    v_s = float(friction_velocity_scale)
    if not (np.isfinite(v_s) and v_s > 0.0):
        raise ValueError(f"friction_velocity_scale must be finite and > 0, "
                         f"got {friction_velocity_scale!r}")
    return v_s


class SymbolicPlantDiagram(Diagram):
    """The interface the C++-evaluated plants share with BallbotPlant.

    Input ports "torque" [tau] (N m) and "body_force" [F] (N), both must be
    connected; output ports "state" [theta, phi, thetadot, phidot] (rad,
    rad/s) and "position" [x, xdot] (m, m/s) with x = r (theta + phi).

    The parameters are context values: the ConstantVectorSource
    "coefficients" holds the ModelCoefficients the dynamics read (fewer
    symbols than the raw parameters, so cheaper to evaluate) and
    "parameters" the BallbotParameters they were computed from (a record
    for get_ballbot_parameters, read by no system); set_ballbot_parameters
    writes both.  The "position" output uses the
    ball radius the plant was built with, so r cannot be changed in a
    context.
    """

    #: Integrators (simulate's names) this plant cannot be run with.
    refused_integrators = ()

    def _build(self, parameters, state_derivative, num_extra=0,
               extra_systems=None):
        """Builds the diagram into self: a SymbolicVectorSystem "dynamics"
        (state x, input [tau, F, ModelCoefficients, extra]) whose
        derivative is state_derivative(coefficients, x, tau, F, extra)
        evaluated once on symbolic variables.  ``extra_systems(builder,
        core, mux, coefficients)`` adds what feeds the extra inputs (mux
        port 3)."""
        self._parameters = parameters
        builder = DiagramBuilder()
        x = MakeVectorVariable(4, "x")
        u = MakeVectorVariable(2, "u")
        cv = MakeVectorVariable(len(COEFFICIENT_NAMES), "c")
        extra = MakeVectorVariable(num_extra, "e") if num_extra else []
        xdot = state_derivative(
            ModelCoefficients(*[Expression(v) for v in cv]),
            [Expression(v) for v in x], Expression(u[0]), Expression(u[1]),
            [Expression(v) for v in extra])
        core = builder.AddNamedSystem("dynamics", SymbolicVectorSystem(
            state=x, input=np.concatenate([u, cv, extra]), dynamics=xdot,
            output=x))
        position = builder.AddNamedSystem("position", MatrixGain(
            parameters.r * np.array([[1.0, 1, 0, 0], [0, 0, 1, 1]])))
        coefficients = builder.AddNamedSystem(
            "coefficients", ConstantVectorSource(
                np.array(ModelCoefficients.of(parameters))))
        sizes = [1, 1, len(COEFFICIENT_NAMES)] + (
            [num_extra] if num_extra else [])
        mux = builder.AddNamedSystem("input_mux", Multiplexer(sizes))
        builder.Connect(coefficients.get_output_port(),
                        mux.get_input_port(2))
        builder.Connect(mux.get_output_port(), core.get_input_port())
        builder.Connect(core.get_output_port(), position.get_input_port())
        builder.ExportInput(mux.get_input_port(0), "torque")
        builder.ExportInput(mux.get_input_port(1), "body_force")
        builder.ExportOutput(core.get_output_port(), "state")
        builder.ExportOutput(position.get_output_port(), "position")
        if extra_systems is not None:
            extra_systems(builder, core, mux, coefficients)
        self._coefficients = coefficients
        self._record = builder.AddNamedSystem(
            "parameters", ConstantVectorSource(parameters.to_vector()))
        builder.BuildInto(self)

    @property
    def default_parameters(self) -> BallbotParameters:
        return self._parameters

    def get_torque_input_port(self):
        return self.GetInputPort("torque")

    def get_body_force_input_port(self):
        return self.GetInputPort("body_force")

    def get_state_output_port(self):
        return self.GetOutputPort("state")

    def get_position_output_port(self):
        return self.GetOutputPort("position")

    def set_ballbot_parameters(self, context, parameters):
        """Writes BallbotParameters into this plant's context (the model
        coefficients the dynamics read); r must be the built one."""
        if not isinstance(parameters, BallbotParameters):
            raise TypeError(f"parameters must be BallbotParameters, got "
                            f"{type(parameters).__name__}")
        if parameters.r != self._parameters.r:
            raise ValueError(
                f"the plant's position output is built for r = "
                f"{self._parameters.r}; build a new plant for r = "
                f"{parameters.r}")
        for source, value in (
                (self._record, parameters.to_vector()),
                (self._coefficients,
                 np.array(ModelCoefficients.of(parameters)))):
            source.get_mutable_source_value(self.GetMutableSubsystemContext(
                source, context)).SetFromVector(value)

    def get_ballbot_parameters(self, context) -> BallbotParameters:
        """The BallbotParameters in this plant's context."""
        return BallbotParameters.from_vector(self._record.get_source_value(
            self.GetSubsystemContext(self._record, context)).CopyToVector())


class BallbotPlantSymbolic(SymbolicPlantDiagram):
    """The planar plant of BallbotPlant evaluated in C++: a Diagram named
    "ballbot_plant_symbolic" around a Drake SymbolicVectorSystem whose
    dynamics are ballbot_drake.model.dynamics.state_derivative evaluated
    once on symbolic state, input and coefficient variables (the very same
    equation as BallbotPlant; tests check they agree).  About 4 times
    cheaper per evaluation than the Python LeafSystem, and its AutoDiff
    Jacobians (implicit integrators, Linearize) run in C++.  Ports and
    parameters: see SymbolicPlantDiagram.
    """

    def __init__(self, parameters=None, friction="coulomb",
                 friction_velocity_scale=(
                     dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
        Diagram.__init__(self)
        parameters = check_parameters(parameters)
        dynamics.check_friction_model(friction)
        v_s = check_velocity_scale(friction_velocity_scale)
        self._friction, self._velocity_scale = friction, v_s
        self._build(parameters, lambda c, x, tau, force, extra:
                    dynamics.state_derivative(c, x, tau, friction, v_s,
                                              force))
        self.set_name("ballbot_plant_symbolic")

    @property
    def friction(self) -> str:
        return self._friction

    @property
    def friction_velocity_scale(self) -> float:
        return self._velocity_scale
