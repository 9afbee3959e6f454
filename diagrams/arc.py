"""Verified run 4: the circular arc of the paper's Fig. 11-12, (0, 0) ->
(1, 1) m through a non-static middle configuration, run in closed loop
(the paper planned it but never ran it).  Reports the deviation from the
planned floor path and the final error; writes the figures."""

import argparse

from ballbot_drake.planning import circular_arc_waypoints
from ballbot_drake.views import (
    plot_waypoint_plan, save_figure, write_closed_loop_figures)
from ballbot_drake.simulation import run_arc

from _common import default_out, out_dir, report, wrote


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speed", type=float, default=0.1,
                        help="speed through the middle point, m/s")
    parser.add_argument("--max-lean-deg", type=float, default=1.0)
    parser.add_argument("--out", default=str(default_out(__file__)),
                        help="output folder (default: %(default)s)")
    parser.add_argument("--html")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    import numpy as np
    out = out_dir(args.out)
    metrics, result, plan = run_arc(speed=args.speed,
                                    max_lean=np.radians(args.max_lean_deg))
    report("circular arc (0, 0) -> (1, 1) m", metrics, as_json=args.json)
    wrote(write_closed_loop_figures(result, plan, out),
          save_figure(plot_waypoint_plan(plan, circular_arc_waypoints(
              speed=args.speed)), out / "fig11_12_plan.png"))
    if args.html:
        from ballbot_drake.views import write_html_animation
        wrote(write_html_animation(result, args.html, plan=plan))


if __name__ == "__main__":
    main()
