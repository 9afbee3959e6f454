"""The planar plant evaluated in C++: the equations of
ballbot_drake.model.dynamics evaluated once on symbolic variables and handed
to Drake's SymbolicVectorSystem."""

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource, MatrixGain, Multiplexer, SymbolicVectorSystem)

from ballbot_drake.model import dynamics
from ballbot_drake.model.interface import (
    DiagramPlantInterface, check_parameters, check_velocity_scale,
    require_parameters)
from ballbot_drake.model.parameters import (
    BallbotParameters, COEFFICIENT_NAMES, ModelCoefficients)


class SymbolicPlantDiagram(Diagram, DiagramPlantInterface):
    """The C++-evaluated plants: a Diagram with BallbotPlant's interface
    (PlantInterface).

    Input ports "torque" [tau] (N m) and "body_force" [F] (N), both must be
    connected; output ports "state" [theta, phi, thetadot, phidot] (rad,
    rad/s) and "position" [x, xdot] (m, m/s) with x = r (theta + phi).
    The state is the continuous state of the subsystem "dynamics".

    The parameters are context values: the ConstantVectorSource
    "coefficients" holds the ModelCoefficients the dynamics read (fewer
    symbols than the raw parameters, so cheaper to evaluate) and
    "parameters" the BallbotParameters they were computed from (a record
    for get_ballbot_parameters, read by no system); set_ballbot_parameters
    writes both.  The "position" output uses the
    ball radius the plant was built with, so r cannot be changed in a
    context.
    """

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
        self._core, self._coefficients = core, coefficients
        self._record = builder.AddNamedSystem(
            "parameters", ConstantVectorSource(parameters.to_vector()))
        builder.BuildInto(self)

    def set_ballbot_parameters(self, context, parameters):
        """Writes BallbotParameters into this plant's context (the model
        coefficients the dynamics read); r must be the built one."""
        require_parameters(parameters)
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
        self._friction = dynamics.check_friction_model(friction)
        self._velocity_scale = v_s = check_velocity_scale(
            friction_velocity_scale)
        self._build(parameters, lambda c, x, tau, force, extra:
                    dynamics.state_derivative(c, x, tau, friction, v_s,
                                              force))
        self.set_name("ballbot_plant_symbolic")
