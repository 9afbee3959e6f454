"""What the generated loop's model coefficients in the context cost: one
time-derivative evaluation of the 3D (1, 1) m loop's generated
SymbolicVectorSystem (the coefficients its last input, from a source
whose value is in the context, as simulation.generate makes it) against
the same expressions with the coefficients substituted as constants
(built here only, for this comparison), and the whole 31.2 s run
(Runge-Kutta 3 at 1e-4, a Monte Carlo sample's integration) of each, CPU
time, interleaved.

    python benchmarks/evaluation.py [--repeats N]
"""

import argparse
import statistics
import time

import numpy as np

from pydrake.symbolic import Expression, MakeVectorVariable
from pydrake.systems.analysis import (
    ApplySimulatorConfig, Simulator, SimulatorConfig)
from pydrake.systems.primitives import SymbolicVectorSystem

from ballbot_drake import BallbotParameters
from ballbot_drake.model import coefficients_vector
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import build_closed_loop, generate
from ballbot_drake.simulation.builder import assemble

RUN = SimulatorConfig(integration_scheme="runge_kutta3", accuracy=1e-4,
                      max_step_size=0.1)


def constant_coefficients(loop, parameters):
    """The generated ``loop`` with its coefficient inputs substituted by
    ``parameters``' values (and no coefficient input)."""
    symbolic = loop.loop.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    x = MakeVectorVariable(context.num_continuous_states(), "x")
    n = len(coefficients_vector(parameters))
    u = MakeVectorVariable(symbolic.get_input_port().size() - n, "u")
    c = MakeVectorVariable(n, "c")
    context.SetContinuousState([Expression(v) for v in x])
    symbolic.get_input_port().FixValue(
        context, [Expression(v) for v in np.concatenate([u, c])])
    values = {v: Expression(k) for v, k in
              zip(c, coefficients_vector(parameters))}
    xdot = [e.Substitute(values) for e in
            symbolic.EvalTimeDerivatives(context).CopyToVector()]
    y = [e.Substitute(values)
         for e in symbolic.get_output_port().Eval(context)]
    return assemble(
        SymbolicVectorSystem(state=x, input=u, dynamics=xdot, output=y),
        planes=tuple(loop.layout), parts={p: {} for p in loop.layout},
        layout=loop.layout, inputs=loop.inputs[:-1], plans=loop.plan,
        config=loop.config, parameters=parameters,
        state_rows=loop.state_rows)


def per_evaluation(system, coefficients, count=20000):
    """CPU s of one EvalTimeDerivatives at changing states (the
    coefficients appended to the input, where given)."""
    context = system.CreateDefaultContext()
    u = np.full(system.get_input_port().size()
                - (0 if coefficients is None else len(coefficients)), 0.01)
    if coefficients is not None:
        u = np.concatenate([u, coefficients])
    system.get_input_port().FixValue(context, u)
    n = context.num_continuous_states()
    start = time.process_time()
    for k in range(count):
        context.SetContinuousState(np.full(n, 1e-3 * (k % 7)))
        system.EvalTimeDerivatives(context)
    return (time.process_time() - start) / count


def run(loop, parameters):
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(RUN, simulator)
    start = time.process_time()
    simulator.AdvanceTo(loop.end_time + 8.0, interruptible=False)
    return time.process_time() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    generated = generate(build_closed_loop(plan))
    constant = constant_coefficients(generated, p)
    rows = {"coefficients in the context": (generated, True),
            "coefficients as constants": (constant, False)}
    evals = {name: [] for name in rows}
    runs = {name: [] for name in rows}
    for _ in range(args.repeats):
        for name, (loop, with_parameter) in rows.items():
            evals[name].append(per_evaluation(
                loop.loop, coefficients_vector(p) if with_parameter
                else None))
            runs[name].append(run(loop, p))
    base = statistics.median(evals["coefficients as constants"])
    print(f"median of {args.repeats} interleaved repeats, CPU time")
    print("| generated system | one evaluation [us] | ratio | 31.2 s run "
          "[s] |\n|---|---|---|---|")
    for name in rows:
        e = statistics.median(evals[name])
        print(f"| {name} | {1e6 * e:.1f} | {e / base:.2f} | "
              f"{statistics.median(runs[name]):.3f} |")


if __name__ == "__main__":
    main()
