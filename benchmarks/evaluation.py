"""What the generated loop's model coefficients in the context cost, and
where a Monte Carlo sample's time goes.

The 3D (1, 1) m loop's generated SymbolicVectorSystem (simulation.
generate: the coefficients its last input, from a source whose value is
in the context) against the same expressions with every product by
coefficients a quotient by a derived coefficient, expanded where that
reads fewer variables (expanded), that with the products' positive
coefficients as divisions (reciprocals: experiments), and with the
coefficients substituted as constants (all built here only, for this
comparison):

- the expression trees of its time derivatives and outputs as
  ``Unapply`` shows them (a sum's coefficients as product nodes; no
  subtree shared): nodes, variable reads
  (each a look-up in its Environment), coefficient reads (derived ones
  included), and the maximal coefficient-only subtrees (the
  coefficient-only terms of a sum or factors of a product counted
  together): what evaluating the coefficient-only parts once per
  parameter set could fold further; and the time derivatives' nodes,
  reads and std::pow calls as Drake's evaluator walks them
  (_walk.walked: a sum's terms no product nodes);
- one derivative evaluation: each system alone, fed constant inputs, in
  a 31.2 s run from a lean (Runge-Kutta 3 at 1e-4, a Monte Carlo
  sample's integration), the run's CPU time over the integrator's
  evaluations (Drake's C++ throughout).

Then a sample's 31.2 s run on the generated loop: simulate() (its
per-step monitor, the logs of every signal at every step, the metrics)
against AdvanceTo alone, and with the logger publishing every 10 s.
CPU time, the least of interleaved repeats (the machine's other work
only adds to it).

    python benchmarks/evaluation.py [--repeats N]
"""

import argparse
import time

import numpy as np

from pydrake.symbolic import Expression, ExpressionKind, Variable
from pydrake.systems.analysis import (
    ApplySimulatorConfig, Simulator, SimulatorConfig)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource, SymbolicVectorSystem)

from ballbot_drake import BallbotParameters
from ballbot_drake.model import COEFFICIENT_NAMES, coefficients_vector
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import build_closed_loop, generate, simulate
from ballbot_drake.simulation.generated import loop_expressions

from _walk import walked

RUN = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-4,
                      max_step_size=0.1)
LEAVES = (ExpressionKind.Constant, ExpressionKind.Var)


def constant_coefficients(e, values):
    """(system, its input, its trees): the loop's expressions ``e``
    (loop_expressions) with the coefficients substituted by ``values``
    (no coefficient input)."""
    given = {v: Expression(k) for v, k in zip(e["c"], values)}
    trees = [t.Substitute(given) for t in list(e["xdot"]) + list(e["y"])]
    n = len(e["x"])
    return (SymbolicVectorSystem(state=e["x"], input=e["u"],
                                 dynamics=trees[:n], output=trees[n:]),
            np.zeros(len(e["u"])), trees)


def quotients(e, values):
    """(system, its input, its trees, its coefficient variables): the
    loop's expressions ``e`` with every product of coefficient factors
    and other factors, k c1 c2 f g, a quotient of the other factors by a
    derived coefficient, (f g) / d with d = 1 / (k c1 c2), one more
    input computed from ``values`` (Drake's evaluator raises every factor
    of a product with std::pow; a quotient is one division)."""
    ids = {v.get_id() for v in e["c"]}
    derived = {}  # product text -> (variable, product)

    def only_c(a):
        return all(v.get_id() in ids for v in a.GetVariables())

    def rewrite(a):
        if isinstance(a, float) or (isinstance(a, Expression)
                                    and a.get_kind() in LEAVES):
            return a
        apply, args = a.Unapply()
        if not (isinstance(a, Expression)
                and a.get_kind() == ExpressionKind.Mul):
            return apply(*[rewrite(b) for b in args])
        mine = [b for b in args[1:] if only_c(b)]
        rest = [rewrite(b) for b in args[1:] if not only_c(b)]
        if not mine or not rest:
            return apply(args[0], *mine, *rest)
        product = apply(args[0], *mine)
        key = product.to_string()
        if key not in derived:
            derived[key] = (Variable(f"d{len(derived)}"), product)
        return apply(1.0, *rest) / derived[key][0]

    trees = [rewrite(t) for t in list(e["xdot"]) + list(e["y"])]
    d = [v for v, _ in derived.values()]
    given = dict(zip(e["c"], values))
    n = len(e["x"])
    return (SymbolicVectorSystem(
        state=e["x"], input=np.concatenate([e["u"], e["c"], d]),
        dynamics=trees[:n], output=trees[n:]),
        np.concatenate([np.zeros(len(e["u"])), values,
                        [1.0 / p.Evaluate(given) for _, p in
                         derived.values()]]), trees, list(e["c"]) + d)


#: The model coefficients every valid BallbotParameters makes > 0 (the
#: inertia coefficients, g, r, l; D_c and D_v may be 0).
POSITIVE = ("alpha", "beta", "gamma", "g", "r", "l")


def _system(e, trees, values):
    """(system, its input, its trees, its coefficient variables) of the
    loop's expressions ``e`` rewritten as ``trees``."""
    n = len(e["x"])
    return (SymbolicVectorSystem(
        state=e["x"], input=np.concatenate([e["u"], e["c"]]),
        dynamics=trees[:n], output=trees[n:]),
        np.concatenate([np.zeros(len(e["u"])), values]), trees,
        list(e["c"]))


def _bottom_up(rewrite, t):
    """t with ``rewrite`` applied to every subtree, leaves first."""
    if isinstance(t, float) or t.get_kind() in LEAVES:
        return t
    apply, args = t.Unapply()
    return rewrite(apply(*[_bottom_up(rewrite, a) for a in args]))


def _fewer_reads(t, x):
    """x where it reads fewer variables than t and calls pow no more
    often, else t."""
    (_, r0, p0), (_, r1, p1) = walked([t]), walked([x])
    return x if r1 < r0 and p1 <= p0 else t


def _expanded_sum(t):
    """t's polynomial shell expanded (Expand) with its other subtrees
    (min, max, sqrt, sin, a pow of a non-constant exponent...) held
    whole, where that reads fewer variables (_fewer_reads): the
    anti-windup integrand's repeated compensation angle added up once."""
    if t.get_kind() not in (ExpressionKind.Add, ExpressionKind.Mul):
        return t
    held = {}

    def hold(s):
        if isinstance(s, float) or s.get_kind() in LEAVES:
            return s
        kind = s.get_kind()
        if kind in (ExpressionKind.Add, ExpressionKind.Mul) or (
                kind == ExpressionKind.Pow
                and s.Unapply()[1][1].get_kind() == LEAVES[0]):
            apply, args = s.Unapply()
            return apply(*[hold(a) for a in args])
        key = s.to_string()
        if key not in held:
            held[key] = (Variable(f"h{len(held)}"), s)
        return Expression(held[key][0])

    whole = hold(t).Expand().Substitute({v: s for v, s in held.values()})
    return _fewer_reads(t, _fewer_reads(t, t.Expand()) if whole.EqualTo(
        t) else whole)


def expanded(e, values):
    """The loop's expressions ``e`` with every subtree expanded where
    that reads fewer variables and calls pow no more often (whole, or
    its polynomial shell: _expanded_sum)."""
    def rewrite(t):
        return _expanded_sum(_fewer_reads(t, t.Expand()))
    return _system(e, [_bottom_up(rewrite, t)
                       for t in list(e["xdot"]) + list(e["y"])], values)


def reciprocals(e, values):
    """expanded's expressions with each product's factors that are
    positive coefficients (POSITIVE) divisions by their reciprocals,
    f c = f / (1 / c) (Drake's evaluator raises every factor of a product
    with std::pow; a division is one operation; c > 0 for every valid
    robot): the products with one other factor no products at all."""
    positive = {v.get_id() for v, name in zip(e["c"], COEFFICIENT_NAMES)
                if name in POSITIVE}

    def rewrite(t):
        if t.get_kind() != ExpressionKind.Mul:
            return t
        k, *factors = t.Unapply()[1]
        mine, rest = [], []
        for f in factors:
            base, n = f.Unapply()[1] if f.get_kind() == ExpressionKind.Pow \
                else (f, Expression(1.0))
            if (base.get_kind() == LEAVES[1] and n.get_kind() == LEAVES[0]
                    and n.Evaluate() in (1.0, 2.0) and next(iter(
                        base.GetVariables())).get_id() in positive):
                mine += [base] * int(n.Evaluate())
            else:
                rest.append(f)
        if not mine:
            return t
        if not rest:
            out, mine = Expression(k) * mine[0], mine[1:]
        elif len(rest) == 1:
            out = rest[0] if k == 1.0 else rest[0] / (1.0 / k)
        else:
            out = t.Unapply()[0](k, *rest)
        for c in mine:
            out = out / (1.0 / c)
        return out
    system, inputs, trees, c = expanded(e, values)
    return _system(e, [_bottom_up(rewrite, t) for t in trees], values)


def census(trees, coefficients):
    """{"nodes", "reads", "coefficient reads", "coefficient-only
    subtrees", "distinct" (of those subtrees), "distinct_nodes",
    "variables" (distinct)} of the expression ``trees`` walked as
    trees."""
    ids = {v.get_id() for v in coefficients}
    count = dict.fromkeys(("nodes", "reads", "coefficient reads",
                           "coefficient-only subtrees"), 0)
    distinct, nodes, variables = set(), set(), set()

    def leaf(e):
        return isinstance(e, float) or (
            isinstance(e, Expression) and e.get_kind() in LEAVES)

    def walk(e):  # whether e is coefficient-only
        if isinstance(e, float) or (isinstance(e, Expression)
                                    and e.get_kind() == LEAVES[0]):
            return True
        if isinstance(e, Expression) and e.get_kind() == LEAVES[1]:
            count["reads"] += 1
            variables.add(e.to_string())
            mine = next(iter(e.GetVariables())).get_id() in ids
            count["coefficient reads"] += mine
            return mine
        count["nodes"] += 1
        nodes.add(e.to_string())
        args = e.Unapply()[1]
        only = [walk(a) for a in args]
        if all(only):
            return True
        folded = [a for a, o in zip(args, only) if o and not (
            isinstance(a, float) or a.get_kind() == LEAVES[0])]
        if isinstance(e, Expression) and e.get_kind() in (
                ExpressionKind.Add, ExpressionKind.Mul):
            if len(folded) > 1 or (len(folded) == 1
                                   and not leaf(folded[0])):
                distinct.add(" ".join(sorted(a.to_string()
                                             for a in folded)))
                count["coefficient-only subtrees"] += 1
        else:
            for a in folded:
                if not leaf(a):
                    distinct.add(a.to_string())
                    count["coefficient-only subtrees"] += 1
        return False

    for e in trees:
        if walk(e) and not leaf(e):
            distinct.add(e.to_string())
            count["coefficient-only subtrees"] += 1
    count.update(distinct=len(distinct), distinct_nodes=len(nodes),
                 variables=len(variables))
    return count


def alone(system, inputs, rows):
    """(CPU s per derivative evaluation, evaluations) of ``system``
    alone, fed ``inputs``, in the 31.2 s run from a 0.05 rad lean of each
    plane (its phi rows ``rows``)."""
    builder = DiagramBuilder()
    builder.Connect(builder.AddSystem(ConstantVectorSource(
        inputs)).get_output_port(),
        builder.AddSystem(system.Clone()).get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    x = np.zeros(context.num_continuous_states())
    x[rows] = 0.05
    context.SetContinuousState(x)
    simulator = Simulator(diagram, context)
    ApplySimulatorConfig(RUN, simulator)
    start = time.process_time()
    simulator.AdvanceTo(31.2, interruptible=False)
    evaluations = simulator.get_integrator().get_num_derivative_evaluations()
    return (time.process_time() - start) / evaluations, evaluations


def run(loop):
    """CPU s of the 31.2 s run, AdvanceTo alone."""
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(RUN, simulator)
    start = time.process_time()
    simulator.AdvanceTo(loop.end_time + 8.0, interruptible=False)
    return time.process_time() - start


def simulated(loop):
    start = time.process_time()
    simulate(loop, simulator_config=RUN, settle_time=8.0)
    return time.process_time() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--only", type=int, choices=range(8),
        help="run only this row, once (0-4 the systems alone, printing "
        "their derivative evaluations, 5-7 the sample's runs), for an "
        "instruction count: valgrind --tool=callgrind "
        "--collect-atstart=no --toggle-collect='*Simulator*AdvanceTo*'")
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    separate = build_closed_loop(plan)
    generated = generate(separate)
    e = loop_expressions(separate)
    values = coefficients_vector(p)
    c, zero = e["c"], np.zeros(len(e["u"]))
    rows = {
        "generated: coefficients in the context": (
            generated.loop, np.concatenate([zero, values]),
            list(e["xdot"]) + list(e["y"]), c),
        "the same, products by coefficients as quotients": quotients(
            e, values),
        "the same, expanded where that reads fewer variables": expanded(
            e, values),
        "expanded, products by positive coefficients as divisions":
        reciprocals(e, values),
        "coefficients as constants": constant_coefficients(e, values)
        + (c,)}
    phi = [int(r[1]) for r in generated.state_rows.values()]
    sparse = generate(build_closed_loop(plan, log_period_s=10.0))
    cases = {"simulate() (monitor, logs every step, metrics)":
             lambda: simulated(generated),
             "AdvanceTo alone (logs every step)": lambda: run(generated),
             "AdvanceTo alone, logs every 10 s": lambda: run(sparse)}
    if args.only is not None and args.only < len(rows):
        system, inputs, _, _ = list(rows.values())[args.only]
        print(alone(system, inputs, phi)[1])
        return
    if args.only is not None:
        list(cases.values())[args.only - len(rows)]()
        return
    per = {name: [] for name in rows}
    sample = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, (system, inputs, _, _) in rows.items():
            per[name].append(alone(system, inputs, phi)[0])
        for name, case in cases.items():
            sample[name].append(case())
    print(f"least of {args.repeats} interleaved repeats, CPU time")
    print("| generated system | tree nodes | variable reads | coefficient "
          "reads | coefficient-only subtrees | time derivatives walked: "
          "nodes, reads, std::pow calls | one evaluation [us] | "
          "ratio |\n|---|---|---|---|---|---|---|---|")
    least = {name: min(per[name]) for name in rows}
    for name, (_, _, trees, coefficients) in rows.items():
        n = census(trees, coefficients)
        print(f"| {name} | {n['nodes']} ({n['distinct_nodes']} distinct) | "
              f"{n['reads']} ({n['variables']} variables) | "
              f"{n['coefficient reads']} | {n['coefficient-only subtrees']}"
              f" ({n['distinct']} distinct) | "
              f"{', '.join(map(str, walked(trees[:len(e['x'])])))} | "
              f"{1e6 * least[name]:.1f} | "
              f"{least[name] / least['coefficients as constants']:.2f} |")
    base = min(sample[next(iter(cases))])
    print("\n| a sample's 31.2 s run | CPU [s] | share |\n|---|---|---|")
    for name in cases:
        s = min(sample[name])
        print(f"| {name} | {s:.3f} | {s / base:.2f} |")


if __name__ == "__main__":
    main()
