"""A hallway with a corner, (0, 0) -> (3, 0) -> (3, 2) m, followed with the
motion-primitive library without stopping at the corner (the y leg starts
while the x leg brakes), in closed loop with Coulomb friction.  Generates
the library (or loads --library FILE, rejecting a stale or corrupted one),
writes the floor-path figure and, with --html, the Meshcat animation."""

import argparse
import json

import numpy as np

from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.views import plot_floor_path, save_figure
from ballbot_drake.planning import (
    PrimitiveLibrary, compose, composed_plane_trajectories,
    generate_library)
from ballbot_drake.parallel import terminal_progress

from _common import out_dir, report


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--library", help="a saved library file")
    parser.add_argument("--save-library", help="write the library here")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--overlap", type=float, default=0.5)
    parser.add_argument("--lean-deg", type=float, default=1.0)
    parser.add_argument("--out", default="out/hallway")
    parser.add_argument("--html")
    args = parser.parse_args()
    out = out_dir(args.out)
    if args.library:
        library = PrimitiveLibrary.load(args.library)
    else:
        library, seconds = generate_library(
            leans_deg=(0.5, args.lean_deg, 2.0), workers=args.workers,
            progress=terminal_progress)
        print(f"generated {len(library.primitives)} primitives in "
              f"{seconds:.1f} s")
        if args.save_library:
            library.save(args.save_library)
    waypoints = [(3.0, 0.0), (3.0, 2.0)]
    path = compose(library, waypoints, max_lean=np.radians(args.lean_deg),
                   overlap=args.overlap)
    plans = composed_plane_trajectories(path)
    result = simulate(build_closed_loop(plans))
    metrics = dict(result.metrics)
    metrics["path_tf_s"] = path.tf
    metrics["final_error_m"] = float(np.hypot(
        metrics["final_position"][0] - 3.0,
        metrics["final_position"][1] - 2.0))
    report(f"hallway (0,0)->(3,0)->(3,2) m, overlap {args.overlap:g}",
           metrics)
    print(json.dumps({"path_tf_s": path.tf,
                      "final_error_m": metrics["final_error_m"]}))
    save_figure(plot_floor_path(result), out / "floor_path.png")
    if args.html:
        from ballbot_drake.views import write_html_animation
        write_html_animation(result, args.html)


if __name__ == "__main__":
    main()
