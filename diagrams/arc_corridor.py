"""The circular arc (0, 0) -> (1, 1) m about (1, 0) twice: the paper's
three-configuration plan (Fig. 11-12) and the path-following corridor
plan (the ball centre within 1 cm of the circle at every time, through
the paper's middle point), each run in closed loop with Coulomb friction.
Prints both runs' distance from the circle and writes one figure."""

import argparse
import json

import numpy as np

from ballbot_drake.planning.corridor import CorridorLimits, plan_arc_corridor
from ballbot_drake.simulation import run_arc
from ballbot_drake.simulation.navigation import executed_path, run_arc_corridor
from ballbot_drake.views import save_figure
from ballbot_drake.views.navigation import plot_arc_comparison

from _common import out_dir


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-lean-deg", type=float, default=1.0)
    parser.add_argument("--half-width", type=float, default=0.01,
                        help="corridor half width, m")
    parser.add_argument("--out", default="out/arc_corridor")
    args = parser.parse_args()
    out = out_dir(args.out)
    lean = np.radians(args.max_lean_deg)
    _, paper_result, paper_plan = run_arc(max_lean=lean)
    paper_path = executed_path(paper_result)
    t = np.linspace(paper_plan.t0, paper_plan.tf, 20001)
    planned = paper_plan.floor_path(t).T
    paper = {
        "move_time_s": paper_plan.tf - paper_plan.t0,
        "planned_max_circle_deviation_m": float(np.max(np.abs(
            np.linalg.norm(planned - [1.0, 0.0], axis=1) - 1.0))),
        "executed_max_circle_deviation_m": float(np.max(np.abs(
            np.linalg.norm(paper_path - [1.0, 0.0], axis=1) - 1.0)))}
    plan = plan_arc_corridor(half_width=args.half_width,
                             limits=CorridorLimits(max_lean=lean))
    metrics, result = run_arc_corridor(plan)
    keys = ("move_time_s", "planned_max_circle_deviation_m",
            "executed_max_circle_deviation_m", "final_error_m",
            "planning_time_s")
    print(json.dumps({"paper_arc": paper,
                      "corridor_arc": {k: metrics[k] for k in keys}}))
    save_figure(plot_arc_comparison(paper_plan, paper_path, plan,
                                    executed_path(result),
                                    half_width=args.half_width),
                out / "arc_corridor.png")


if __name__ == "__main__":
    main()
