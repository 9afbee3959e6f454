"""The generated path: a built closed loop's "loop" subsystem (the
separate systems: plants, sensing, controllers, actuation) converted with
ToSymbolic() and evaluated once on symbolic state, input and model
coefficients, handed to ONE SymbolicVectorSystem with the same input and
output and the plants' model coefficients (and coefficients derived from
them: quotients) as one more input, fed by a ConstantVectorSource whose
value is a parameter of the context: one built loop serves every set of
plant parameters.  Nothing of it is written by hand: it is the separate
loop to rounding (tests/test_generated.py)."""

import numpy as np

from pydrake.symbolic import (
    Expression, ExpressionKind, MakeVectorVariable, Variable)
from pydrake.systems.primitives import SymbolicVectorSystem

from ballbot_drake.model import COEFFICIENT_NAMES, coefficients_vector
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
    same input, output and continuous state (in the same order), its
    products by model coefficients rewritten as quotients (quotients);
    the plants' model coefficients (one vector: every plane's plant has
    the same robot) and the derived ones are its last input, from the
    ConstantVectorSource builder.COEFFICIENTS (a new context holds the
    loop's parameters; ClosedLoop.set_parameters writes others, and the
    generated loop's coefficient_input(parameters) is that input)."""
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
    x, c, n = e["x"], e["c"], len(e["x"])
    trees, d, products = quotients(list(e["xdot"]) + list(e["y"]), c)
    system = SymbolicVectorSystem(
        time=e["t"], state=x, input=np.concatenate([e["u"], c, d]),
        dynamics=trees[:n], output=trees[n:])
    system.set_name("loop")
    return assemble(
        system, planes=tuple(loop.layout), parts={p: {} for p in loop.layout},
        layout=loop.layout, plans=loop.plan, config=loop.config,
        inputs=loop.inputs + [(None, COEFFICIENTS, len(c) + len(d))],
        parameters=loop.parameters, state_rows=e["rows"], gains=loop.gains,
        coefficient_input=lambda parameters: np.concatenate(
            [coefficients_vector(parameters),
             reciprocals(products, c, coefficients_vector(parameters))]))


def quotients(trees, c):
    """(``trees`` with every product of factors of the coefficients ``c``
    only and other factors, k c1 c2 f g, a quotient of the other factors
    by a derived coefficient, (f g) / d with d = 1 / (k c1 c2); the
    derived coefficients' variables; their reciprocals' expressions, k c1
    c2): Drake's evaluator raises every factor of a product with
    std::pow and reads each coefficient a constant would have folded
    into the product's number; a quotient is one division.  Equal to the
    products to rounding; reciprocals gives the derived values."""
    ids = {v.get_id() for v in c}
    derived = {}  # product text -> (variable, product)

    def only_c(e):
        return all(v.get_id() in ids for v in e.GetVariables())

    def rewrite(e):
        if isinstance(e, float) or (isinstance(e, Expression) and (
                e.get_kind() in (ExpressionKind.Constant,
                                 ExpressionKind.Var))):
            return e
        apply, args = e.Unapply()
        if not (isinstance(e, Expression)
                and e.get_kind() == ExpressionKind.Mul):
            return apply(*[rewrite(a) for a in args])
        mine = [a for a in args[1:] if only_c(a)]
        rest = [rewrite(a) for a in args[1:] if not only_c(a)]
        if not mine or not rest:
            return apply(args[0], *mine, *rest)
        product = apply(args[0], *mine)
        key = product.to_string()
        if key not in derived:
            derived[key] = (Variable(f"d{len(derived)}"), product)
        return apply(1.0, *rest) / derived[key][0]

    trees = [rewrite(e) for e in trees]
    return (trees, [v for v, _ in derived.values()],
            [p for _, p in derived.values()])


def reciprocals(products, c, values):
    """1 / each of quotients' ``products`` at the coefficients ``c`` =
    ``values`` (inf where a product is 0: the quotient is then 0, as the
    product was)."""
    given = dict(zip(c, values))
    with np.errstate(divide="ignore"):
        return np.divide(1.0, [p.Evaluate(given) for p in products])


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
