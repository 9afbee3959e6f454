"""What the generated loop's model coefficients in the context cost, and
where a Monte Carlo sample's time goes.

The 3D (1, 1) m loop's generated SymbolicVectorSystem (the coefficients
its last input, from a source whose value is in the context, as
simulation.generate makes it) against the same expressions with the
coefficients substituted as constants (built here only, for this
comparison):

- the expression trees of its time derivatives and outputs, as Drake's
  evaluator walks them (it shares no subtree): nodes, variable reads
  (each a look-up in its Environment), coefficient reads, and the
  maximal coefficient-only subtrees (the coefficient-only terms of a sum
  or factors of a product counted together): what evaluating the
  coefficient-only parts once per parameter set could fold;
- the 31.2 s run (Runge-Kutta 3 at 1e-4, a Monte Carlo sample's
  integration) and one derivative evaluation in it (the run's CPU time
  over the integrator's evaluations: Drake's C++ throughout).

Then a sample's 31.2 s run on the generated loop: simulate() (its
per-step monitor, the logs of every signal at every step, the metrics)
against AdvanceTo alone, and with the logger publishing every 10 s.
CPU time, medians of interleaved repeats.

    python benchmarks/evaluation.py [--repeats N]
"""

import argparse
import statistics
import time

import numpy as np

from pydrake.symbolic import Expression, ExpressionKind, MakeVectorVariable
from pydrake.systems.analysis import (
    ApplySimulatorConfig, Simulator, SimulatorConfig)
from pydrake.systems.primitives import SymbolicVectorSystem

from ballbot_drake import BallbotParameters
from ballbot_drake.model import coefficients_vector
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import build_closed_loop, generate, simulate
from ballbot_drake.simulation.builder import assemble

RUN = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-4,
                      max_step_size=0.1)
LEAVES = (ExpressionKind.Constant, ExpressionKind.Var)


def expressions(loop):
    """(time derivatives, outputs, coefficient variables) of the generated
    ``loop``'s system, evaluated on fresh variables."""
    symbolic = loop.loop.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    x = MakeVectorVariable(context.num_continuous_states(), "x")
    n = len(coefficients_vector(loop.parameters))
    u = MakeVectorVariable(symbolic.get_input_port().size() - n, "u")
    c = MakeVectorVariable(n, "c")
    context.SetContinuousState([Expression(v) for v in x])
    symbolic.get_input_port().FixValue(
        context, [Expression(v) for v in np.concatenate([u, c])])
    return (x, u, symbolic.EvalTimeDerivatives(context).CopyToVector(),
            symbolic.get_output_port().Eval(context), c)


def constant_coefficients(loop, parameters):
    """The generated ``loop`` with its coefficient inputs substituted by
    ``parameters``' values (and no coefficient input), and its
    expressions."""
    x, u, xdot, y, c = expressions(loop)
    values = {v: Expression(k) for v, k in
              zip(c, coefficients_vector(parameters))}
    xdot = [e.Substitute(values) for e in xdot]
    y = [e.Substitute(values) for e in y]
    return assemble(
        SymbolicVectorSystem(state=x, input=u, dynamics=xdot, output=y),
        planes=tuple(loop.layout), parts={p: {} for p in loop.layout},
        layout=loop.layout, inputs=loop.inputs[:-1], plans=loop.plan,
        config=loop.config, parameters=parameters,
        state_rows=loop.state_rows), xdot + y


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


def run(loop):
    """(CPU s, derivative evaluations) of the 31.2 s run, AdvanceTo
    alone."""
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(RUN, simulator)
    start = time.process_time()
    simulator.AdvanceTo(loop.end_time + 8.0, interruptible=False)
    return (time.process_time() - start,
            simulator.get_integrator().get_num_derivative_evaluations())


def simulated(loop):
    start = time.process_time()
    simulate(loop, simulator_config=RUN, settle_time=8.0)
    return time.process_time() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    generated = generate(build_closed_loop(plan))
    constant, baked = constant_coefficients(generated, p)
    _, _, xdot, y, c = expressions(generated)
    rows = {"coefficients in the context": (generated, list(xdot) + list(y)),
            "coefficients as constants": (constant, baked)}
    sparse = generate(build_closed_loop(plan, log_period_s=10.0))
    cases = {"simulate() (monitor, logs every step, metrics)":
             lambda: simulated(generated),
             "AdvanceTo alone (logs every step)":
             lambda: run(generated)[0],
             "AdvanceTo alone, logs every 10 s": lambda: run(sparse)[0]}
    runs = {name: [] for name in rows}
    sample = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, (loop, _) in rows.items():
            runs[name].append(run(loop))
        for name, case in cases.items():
            sample[name].append(case())
    print(f"median of {args.repeats} interleaved repeats, CPU time")
    print("| generated system | tree nodes | variable reads | coefficient "
          "reads | coefficient-only subtrees | one evaluation [us] | "
          "ratio | 31.2 s run [s] |\n|---|---|---|---|---|---|---|---|")
    per = {name: statistics.median(s / n for s, n in runs[name])
           for name in rows}
    for name, (_, trees) in rows.items():
        n = census(trees, c)
        print(f"| {name} | {n['nodes']} ({n['distinct_nodes']} distinct) | "
              f"{n['reads']} ({n['variables']} variables) | "
              f"{n['coefficient reads']} | {n['coefficient-only subtrees']}"
              f" ({n['distinct']} distinct) | {1e6 * per[name]:.1f} | "
              f"{per[name] / per['coefficients as constants']:.2f} | "
              f"{statistics.median(s for s, _ in runs[name]):.3f} |")
    base = statistics.median(sample[next(iter(cases))])
    print("\n| a sample's 31.2 s run | CPU [s] | share |\n|---|---|---|")
    for name in cases:
        s = statistics.median(sample[name])
        print(f"| {name} | {s:.3f} | {s / base:.2f} |")


if __name__ == "__main__":
    main()
