"""Draws the closed-loop Diagram (planar, PID balancing + tracking) with
Drake's Graphviz output: writes the .dot file and, where Graphviz's `dot`
is installed, a PNG (by default into out/draw_diagram/; the copy in docs/
was made with `--out docs/closed_loop_diagram`)."""

import argparse
import shutil
import subprocess
from pathlib import Path


from ballbot_drake.model import PAPER_MAX_LEAN, BallbotParameters
from ballbot_drake.simulation import build_closed_loop
from ballbot_drake.planning import plan_static_move


def closed_loop_graphviz(*, max_depth=1):
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN)
    loop = build_closed_loop(plan, feedforward=True)
    return loop.diagram.GetGraphvizString(max_depth=max_depth)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="out/draw_diagram/closed_loop_diagram",
                        help="path without suffix (default: %(default)s)")
    parser.add_argument("--max-depth", type=int, default=1)
    args = parser.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    dot_file = out.with_suffix(".dot")
    dot_file.write_text(closed_loop_graphviz(max_depth=args.max_depth))
    print(f"wrote {dot_file}")
    if shutil.which("dot"):
        png = out.with_suffix(".png")
        subprocess.run(["dot", "-Tpng", "-Gdpi=70", str(dot_file), "-o",
                        str(png)], check=True)
        print(f"wrote {png}")
    else:
        print("Graphviz `dot` not found: only the .dot file was written")


if __name__ == "__main__":
    main()
