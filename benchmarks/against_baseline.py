"""This checkout against a baseline commit, side by side in one run.

    python benchmarks/against_baseline.py --baseline 97c20a3 --repeats 3

The baseline is checked out into a temporary git worktree; every case
runs in a fresh subprocess of this interpreter, the baseline's and this
checkout's alternated (so a slower minute of the machine hits both), and
prints a table of medians and the ratio now / baseline:

- "simulate (1, 1) m": `ballbot-drake simulate --x 1 --y 1 --json`,
  real-time factor sim_time_s / wall_time_s (the default path);
- "simulate (1, 1) m --fast": the same with --fast;
- "Monte Carlo, noise" / "Monte Carlo, no noise": analysis.montecarlo of
  the (1, 1) m move on 2 thread workers, samples per second over
  --samples samples after a warm-up sample (the loops built, the plan
  made);
- "generated loop, one evaluation": CPU time of one derivative
  evaluation (the run's over the integrator's evaluations) in the 31.2 s
  Runge-Kutta 3 1e-4 run of the generated (1, 1) m loop (the baseline's
  fused one), a Monte Carlo sample's integration without its monitor
  (lower is faster).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SIMULATE = """
import contextlib, io, json, sys
from ballbot_drake.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    main(["simulate", "--x", "1", "--y", "1", "--json", *sys.argv[1:]])
m = json.loads(out.getvalue())
print(json.dumps(m["sim_time_s"] / m["wall_time_s"]))
"""

MONTECARLO = """
import json, sys, time
from ballbot_drake.analysis import MonteCarloSpec, montecarlo
noise, samples = sys.argv[1] == "noise", int(sys.argv[2])
spec = MonteCarloSpec(sensor_noise=noise)
montecarlo(samples=2, workers=2, target=(1.0, 1.0), spec=spec, seed=99)
start = time.perf_counter()
montecarlo(samples=samples, workers=2, target=(1.0, 1.0), spec=spec)
print(json.dumps(samples / (time.perf_counter() - start)))
"""

EVALUATION = """
import json, time
from pydrake.systems.analysis import (
    ApplySimulatorConfig, Simulator, SimulatorConfig)
from ballbot_drake import BallbotParameters
from ballbot_drake.planning import plan_static_move_3d
plan = plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (1.0, 1.0))
try:
    from ballbot_drake.simulation import build_loop
    loop = build_loop(plan, path="generated")
except ImportError:  # the baseline's fused path
    from ballbot_drake.simulation import build_fused_closed_loop
    loop = build_fused_closed_loop(plan)
simulator = Simulator(loop.diagram)
ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3",
                                     accuracy=1e-4, max_step_size=0.1),
                     simulator)
start = time.process_time()
simulator.AdvanceTo(loop.end_time + 8.0)
evaluations = simulator.get_integrator().get_num_derivative_evaluations()
print(json.dumps(1e6 * (time.process_time() - start) / evaluations))
"""


def run(tree, code, *args):
    """The number a case prints, run with ``tree``'s ballbot_drake."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=tree,
                         env=env, check=True, capture_output=True,
                         text=True).stdout
    return float(out.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="97c20a3",
                        help="the baseline commit (default %(default)s)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--samples", type=int, default=16)
    args = parser.parse_args()
    cases = [("simulate (1, 1) m, x real time", SIMULATE, ()),
             ("simulate (1, 1) m --fast, x real time", SIMULATE,
              ("--fast",)),
             ("Monte Carlo, noise, samples/s", MONTECARLO,
              ("noise", str(args.samples))),
             ("Monte Carlo, no noise, samples/s", MONTECARLO,
              ("quiet", str(args.samples))),
             ("generated loop, one evaluation, us", EVALUATION, ())]
    with tempfile.TemporaryDirectory() as tmp:
        baseline = Path(tmp) / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add",
                        "--detach", str(baseline), args.baseline],
                       check=True, capture_output=True)
        try:
            print(f"| case | baseline {args.baseline} | now | now / "
                  f"baseline |\n|---|---|---|---|")
            for name, code, case_args in cases:
                values = {"baseline": [], "now": []}
                for _ in range(args.repeats):
                    values["baseline"].append(run(baseline, code,
                                                  *case_args))
                    values["now"].append(run(ROOT, code, *case_args))
                old, new = (statistics.median(values[k])
                            for k in ("baseline", "now"))
                print(f"| {name} | {old:.4g} | {new:.4g} | "
                      f"{new / old:.2f} |", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove",
                            "--force", str(baseline)], check=True)


if __name__ == "__main__":
    main()
