"""The ``navigate`` command: plan a move among a map's walls (route by
GCS, minimum-time corridor plan) and run it in closed loop with Coulomb
friction.  Exit code 0 when the goal is reached within 2 cm, 1 when it
is missed, 2 for bad input (one line on stderr)."""

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

from ballbot_drake import progress
from ballbot_drake.cli_checks import add_run_file_flags, bounded, check_save


def _point(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as e:
        raise argparse.ArgumentTypeError(
            f"expected X,Y in m, got {text!r}") from e
    if len(values) != 2 or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected X,Y in m, got {text!r}")
    return tuple(values)


def attach_points(argv):
    """argv with "--start -0.5,-0.5" as "--start=-0.5,-0.5" (argparse
    takes a value that starts with "-" for an option)."""
    out = []
    for arg in argv:
        if out and out[-1] in ("--start", "--goal") and re.match(
                r"-[0-9.]", arg):
            out[-1] += "=" + arg
        else:
            out.append(arg)
    return out


def add_navigate_parser(subparsers):
    """Adds ``navigate`` to an argparse subparsers object; returns it."""
    from ballbot_drake.planning.maps import bundled_maps
    parser = subparsers.add_parser(
        "navigate", help="move among walls: plan in a map's corridor and "
        "run it in closed loop", description=__doc__)
    parser.add_argument("--map", required=True, help="a map YAML file, or "
                        f"a bundled map: {', '.join(bundled_maps())}")
    parser.add_argument("--start", required=True, type=_point,
                        help="X,Y in m")
    parser.add_argument("--goal", required=True, type=_point,
                        help="X,Y in m")
    parser.add_argument("--max-lean-deg", type=bounded("max_lean_deg"),
                        default=1.0, help="bound on the body's tilt, deg, "
                        "in (0, 90) (default %(default)g)")
    parser.add_argument("--json", action="store_true",
                        help="print the metrics as JSON")
    parser.add_argument("--plots", metavar="DIR",
                        help="write navigation.png (walls, regions, paths) "
                        "into DIR (default none)")
    parser.add_argument("--html", metavar="FILE",
                        help="write the Meshcat animation, walls included "
                        "(default none)")
    add_run_file_flags(parser)
    parser.set_defaults(run=run_navigate)
    return parser


def _summary(metrics):
    return (f"{metrics['map']}: route through regions "
            f"{metrics['route_regions']} ({metrics['route_length_m']:.2f} m)"
            f"; move {metrics['move_time_s']:.2f} s; min wall clearance "
            f"planned {metrics['planned_min_wall_clearance_m']:.4f} m, "
            f"executed {metrics['min_wall_clearance_m']:.4f} m (map "
            f"clearance {metrics['clearance_m']:g} m); goal error "
            f"{1e3 * metrics['goal_error_m']:.1f} mm"
            f"{'' if metrics['reached_goal'] else ' (MISSED)'}; planning "
            f"{metrics['planning_time_s']:.1f} s")


def run_navigate(args):
    """Runs the command for parsed ``args``; returns the exit code."""
    from ballbot_drake.planning import PlanningError
    from ballbot_drake.planning.corridor import CorridorLimits
    from ballbot_drake.planning.maps import MapError, load_map
    from ballbot_drake.planning.route import plan_navigation
    from ballbot_drake.simulation.navigation import (
        executed_path, run_navigation)
    from ballbot_drake.cli_checks import (
        CommandError, check_output_directory, check_output_file)
    try:
        check_output_directory("--plots", args.plots)
        check_output_file("--html", args.html)
        check_save("--save", args.save)
    except CommandError as e:
        print(f"ballbot-drake navigate: error: {e}", file=sys.stderr)
        return 2
    try:
        free_map = load_map(args.map)
    except (MapError, ValueError, OSError) as e:
        print(f"ballbot-drake navigate: error: --map: "
              f"{str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    try:
        limits = CorridorLimits(max_lean=np.radians(args.max_lean_deg))
        with progress.status("planning") as line:
            plan = plan_navigation(free_map, args.start, args.goal,
                                   limits=limits, progress=line.describe)
    except (MapError, PlanningError, ValueError, RuntimeError,
            OSError) as e:
        message = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"ballbot-drake navigate: error: {message}", file=sys.stderr)
        return 2
    with progress.status("simulating"):
        metrics, result = run_navigation(
            plan, log_period=args.log_period or 0.0)
    keys = ("map", "start_m", "goal_m", "clearance_m", "route_regions",
            "route_length_m", "move_time_s", "planning_time_s",
            "planned_min_wall_clearance_m", "min_wall_clearance_m",
            "goal_error_m", "goal_tolerance_m", "reached_goal",
            "max_path_deviation_m", "peak_lean_deg", "peak_torque_Nm",
            "fell", "final_position_m", "solver")
    if args.save:
        result.metrics = {key: metrics[key] for key in keys}
        result.config.update(map=args.map, start_m=list(args.start),
                             goal_m=list(args.goal),
                             max_lean_deg=args.max_lean_deg)
        result.save(args.save)
    if args.json:
        print(json.dumps({key: metrics[key] for key in keys}))
    else:
        print(_summary(metrics))
    if args.plots:
        from ballbot_drake.views import save_figure
        from ballbot_drake.views.navigation import plot_navigation
        out = Path(args.plots)
        save_figure(plot_navigation(plan, executed_path(result), metrics),
                    out / "navigation.png")
    if args.html:
        from ballbot_drake.views.navigation import (
            write_navigation_animation)
        write_navigation_animation(result, args.html, plan)
    return 0 if metrics["reached_goal"] else 1
