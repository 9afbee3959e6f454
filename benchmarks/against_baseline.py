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

Then, for one `simulate --x 1 --y 1 --fast` run of each, the counts of
the integrator that simulate() ran (its Simulator recorded as it is
made): steps taken, derivative evaluations, step shrinkages from error
control and from substep (Newton) failures, and the run's wall time
(simulate's wall_time_s) per derivative evaluation (the median of the
repeats): whether a slower run takes more steps or dearer ones; and
what one evaluation walks: the nodes of the generated system's time
derivatives as Drake's evaluator walks them (a sum's terms carry their
coefficients: no product node), its variable reads (each a look-up in
its Environment) and its std::pow calls (one per factor of a product,
and per pow).
"""

import argparse
import json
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

COUNTS = """
import contextlib, io, json
import ballbot_drake.simulation.simulator as module
from pydrake.systems.analysis import Simulator
made = []
def recorded(*args):
    made.append(Simulator(*args))
    return made[-1]
module.Simulator = recorded
from ballbot_drake.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    main(["simulate", "--x", "1", "--y", "1", "--json", "--fast"])
i = made[-1].get_integrator()
n = i.get_num_derivative_evaluations()
print(json.dumps([i.get_num_steps_taken(), n,
                  i.get_num_step_shrinkages_from_error_control(),
                  i.get_num_step_shrinkages_from_substep_failures(),
                  1e6 * json.loads(out.getvalue())["wall_time_s"] / n]))
"""
CENSUS = """
import json, sys
from ballbot_drake import BallbotParameters
try:
    from ballbot_drake.planning import plan_static_move_3d
    from ballbot_drake.simulation import build_closed_loop
    from ballbot_drake.simulation.generated import loop_expressions
    loop = build_closed_loop(plan_static_move_3d(
        BallbotParameters(), (0.0, 0.0), (1.0, 1.0)))
    trees = list(loop_expressions(loop)["xdot"])
except ImportError:  # the baseline's fused path, its coefficients baked
    from ballbot_drake.control import ControllerGains
    from ballbot_drake.simulation.config import ClosedLoopConfig
    from ballbot_drake.simulation.fused import fused_plane_expressions
    trees = [t for plane in ("x", "y") for t in fused_plane_expressions(
        ClosedLoopConfig(), ControllerGains(), BallbotParameters(),
        plane)[2]]
sys.path.insert(0, sys.argv[1])
from _walk import walked
print(json.dumps(walked(trees)))
"""
CENSUS_ROWS = ("time derivatives: nodes walked", "variable reads",
               "std::pow calls")
COUNT_ROWS = ("integrator steps", "derivative evaluations",
              "step shrinkages from error control",
              "step shrinkages from substep failures",
              "wall time per evaluation, us")


def run(tree, code, *args):
    """The number a case prints, run with ``tree``'s ballbot_drake."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=tree,
                         env=env, check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="97c20a3",
                        help="the baseline commit (default %(default)s)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--counts-only", action="store_true",
                        help="only the --fast run's integrator counts")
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
            if not args.counts_only:
                print(f"| case | baseline {args.baseline} | now | now / "
                      f"baseline |\n|---|---|---|---|")
            for name, code, case_args in [] if args.counts_only else cases:
                values = {"baseline": [], "now": []}
                for _ in range(args.repeats):
                    values["baseline"].append(run(baseline, code,
                                                  *case_args))
                    values["now"].append(run(ROOT, code, *case_args))
                old, new = (statistics.median(values[k])
                            for k in ("baseline", "now"))
                print(f"| {name} | {old:.4g} | {new:.4g} | "
                      f"{new / old:.2f} |", flush=True)
            counts = {"baseline": [], "now": []}
            for _ in range(args.repeats):
                counts["baseline"].append(run(baseline, COUNTS))
                counts["now"].append(run(ROOT, COUNTS))
            print(f"\n| simulate (1, 1) m --fast | baseline {args.baseline} "
                  f"| now | now / baseline |\n|---|---|---|---|")
            for k, name in enumerate(COUNT_ROWS):
                old, new = (statistics.median(row[k] for row in counts[key])
                            for key in ("baseline", "now"))
                ratio = f"{new / old:.2f}" if old else "-"
                print(f"| {name} | {old:.4g} | {new:.4g} | {ratio} |",
                      flush=True)
            census = {key: run(tree, CENSUS, str(ROOT / "benchmarks"))
                      for key, tree in (("baseline", baseline),
                                        ("now", ROOT))}
            for k, name in enumerate(CENSUS_ROWS):
                old, new = census["baseline"][k], census["now"][k]
                print(f"| {name} | {old} | {new} | {new / old:.2f} |")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove",
                            "--force", str(baseline)], check=True)


if __name__ == "__main__":
    main()
