"""Navigation among walls on the three bundled maps: the GCS route, the
minimum-time corridor plan and its closed-loop run (Coulomb friction).
Prints one row per map (move time, planned and executed minimum wall
clearance, goal error, planning time) and writes each map's figure."""

import argparse
import json

import numpy as np

from ballbot_drake.planning.corridor import CorridorLimits
from ballbot_drake.planning.route import plan_navigation
from ballbot_drake.planning.maps import load_map
from ballbot_drake.simulation.navigation import executed_path, run_navigation
from ballbot_drake.views import save_figure
from ballbot_drake.views.navigation import plot_navigation

from _common import out_dir

MOVES = (("hallway", (0.0, 0.0), (3.0, 2.0)),
         ("room_with_box", (0.5, 2.0), (3.5, 1.6)),
         ("two_routes", (0.5, 1.6), (4.5, 1.6)))


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-lean-deg", type=float, default=1.0)
    parser.add_argument("--out", default="out/navigate")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = out_dir(args.out)
    limits = CorridorLimits(max_lean=np.radians(args.max_lean_deg))
    print("| map | start -> goal (m) | route regions | move time (s) | "
          "planned min clearance (m) | executed min clearance (m) | goal "
          "error (mm) | planning time (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, start, goal in MOVES:
        plan = plan_navigation(load_map(name), start, goal, limits=limits)
        metrics, result = run_navigation(plan)
        save_figure(plot_navigation(plan, executed_path(result), metrics),
                    out / f"{name}.png")
        if args.json:
            print(json.dumps({k: v for k, v in metrics.items()
                              if not isinstance(v, dict)}))
        print(f"| {name} | {start} -> {goal} | {metrics['route_regions']} "
              f"| {metrics['move_time_s']:.2f} | "
              f"{metrics['planned_min_wall_clearance_m']:.4f} | "
              f"{metrics['min_wall_clearance_m']:.4f} | "
              f"{1e3 * metrics['goal_error_m']:.1f} | "
              f"{metrics['planning_time_s']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
