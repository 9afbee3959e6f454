"""The generated path: a built closed loop's "loop" subsystem (the
separate systems: plants, sensing, controllers, actuation) converted with
ToSymbolic() and evaluated once on symbolic state, input and model
coefficients, handed to ONE SymbolicVectorSystem with the same input and
output and the plants' model coefficients as one more input, fed by a
ConstantVectorSource whose value is a parameter of the context: one
built loop serves every set of plant parameters.  Nothing of it is
written by hand: it is the separate loop to rounding
(tests/test_generated.py)."""

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable, Variable
from pydrake.systems.primitives import SymbolicVectorSystem

from ballbot_drake.model import COEFFICIENT_NAMES
from ballbot_drake.simulation.builder import (
    COEFFICIENTS, assemble, build_closed_loop)


def generation_refusal(loop):
    """Why the closed loop ``loop`` has no generated path ("" if it has
    one): its "loop" subsystem must have the ports "inputs" and "outputs"
    only, convert to symbolic and have continuous state only, no discrete
    or abstract state (the planar BallbotPlant and Drake's controller
    systems; not the stick-slip or multibody plant, a control_period_s's
    sample-and-hold, break_loop or disturbance_input ports, or a user's
    System without a symbolic conversion or with a sampled state)."""
    return _converted(loop)[1]


def _converted(loop):
    """(loop.loop converted to symbolic, "") or (None, why it has no
    generated path: generation_refusal)."""
    config = loop.config
    refused = [(config.plant != "planar", f"plant {config.plant!r}"),
               (bool(config.control_period_s), "control_period_s"),
               (bool(config.break_loop), "break_loop"),
               (config.disturbance_input, "disturbance_input")]
    given = [name for wrong, name in refused if wrong]
    if given:
        return None, f"got {', '.join(given)}"
    if loop.generated:
        return None, "the loop is generated already"
    try:
        symbolic = loop.loop.ToSymbolic()
    except RuntimeError as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        return None, f"its systems do not convert to symbolic ({first})"
    context = symbolic.CreateDefaultContext()
    if context.num_discrete_state_groups() or context.num_abstract_states():
        return None, ("its systems have discrete or abstract state (a "
                      "sampled controller)")
    return symbolic, ""


def generate(loop):
    """The generated path of the built ClosedLoop ``loop`` (ValueError
    with generation_refusal's reason if it has none): the same diagram
    with its "loop" subsystem replaced by a SymbolicVectorSystem of the
    same input, output and continuous state (in the same order), and the
    model coefficients of the plants (one vector: every plane's plant has
    the same robot) its last input, from the ConstantVectorSource
    builder.COEFFICIENTS (a new context holds the loop's parameters;
    ClosedLoop.set_parameters writes others)."""
    return _generated(loop, *_converted(loop))


def loop_expressions(loop, symbolic=None):
    """The built ClosedLoop ``loop``'s "loop" subsystem evaluated on fresh
    variables (``symbolic``: its symbolic conversion, made here if None):
    {"t", "x", "u", "c" (the plants' model coefficients), "xdot", "y" (its
    output), "rows" (the plants' state rows in x)}."""
    if symbolic is None:
        symbolic = loop.loop.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    t = Variable("t")
    context.SetTime(Expression(t))
    x = MakeVectorVariable(context.num_continuous_states(), "x")
    context.SetContinuousState([Expression(v) for v in x])
    c = MakeVectorVariable(len(COEFFICIENT_NAMES), "c")
    for part in loop.planes.values():
        plant = symbolic.GetSubsystemByName(part["plant"].get_name())
        plant.GetMyMutableContextFromRoot(
            context).get_mutable_numeric_parameter(0).SetFromVector(
                [Expression(v) for v in c])
    port = symbolic.GetInputPort("inputs")
    u = MakeVectorVariable(port.size(), "u")
    port.FixValue(context, [Expression(v) for v in u])
    return {"t": t, "x": x, "u": u, "c": c,
            "xdot": symbolic.EvalTimeDerivatives(context).CopyToVector(),
            "y": symbolic.GetOutputPort("outputs").Eval(context),
            "rows": {plane: _rows(x, symbolic, part["plant"].get_name(),
                                  context)
                     for plane, part in loop.planes.items()}}


def _generated(loop, symbolic, reason):
    """generate's loop from _converted's (symbolic conversion of
    loop.loop, reason it has none)."""
    if reason:
        raise ValueError(f"this loop has no generated path: {reason}")
    e = loop_expressions(loop, symbolic)
    system = SymbolicVectorSystem(
        time=e["t"], state=e["x"], input=np.concatenate([e["u"], e["c"]]),
        dynamics=e["xdot"], output=e["y"])
    system.set_name("loop")
    return assemble(
        system, planes=tuple(loop.layout), parts={p: {} for p in loop.layout},
        layout=loop.layout, plans=loop.plan, config=loop.config,
        inputs=loop.inputs + [(None, COEFFICIENTS, len(e["c"]))],
        parameters=loop.parameters, state_rows=e["rows"], gains=loop.gains)


def _rows(x, symbolic, plant_name, context):
    """The rows of x that the plant ``plant_name``'s continuous state is
    (its state in the symbolic context is x's variables)."""
    plant = symbolic.GetSubsystemByName(plant_name)
    state = plant.GetMyContextFromRoot(
        context).get_continuous_state_vector().CopyToVector()
    index = {v.get_id(): k for k, v in enumerate(x)}
    rows = []
    for e in state:
        variables = list(e.GetVariables())
        if len(variables) != 1 or not e.EqualTo(Expression(variables[0])):
            raise ValueError(f"the state of {plant_name!r} is not a pick of "
                             f"the loop's continuous state")
        rows.append(index[Variable.get_id(variables[0])])
    return np.array(rows)


#: build_loop's paths: "separate" (build_closed_loop), "generated"
#: (generate of it; ValueError where it has none) and "auto" (generated
#: where the loop has that path, generation_refusal, else separate).
PATHS = ("separate", "generated", "auto")


def build_loop(plan=None, *, path="auto", **options):
    """build_closed_loop(plan, **options), run on ``path`` (one of
    PATHS)."""
    if path not in PATHS:
        raise ValueError(f"unknown path {path!r}; expected one of {PATHS}")
    loop = build_closed_loop(plan, **options)
    if path == "separate":
        return loop
    symbolic, reason = _converted(loop)
    if reason and path == "auto":
        return loop
    return _generated(loop, symbolic, reason)
