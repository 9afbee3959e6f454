"""Draws the closed-loop Diagram: builds the planar closed loop of the
1 m move (PID balancing + tracking, Eq. 14 feedforward) and writes its
Graphviz .dot file and, where Graphviz's `dot` is installed, a PNG, at
--out (out/draw_diagram/closed_loop_diagram.dot, .png); prints each path.

The copy docs/closed_loop_diagram.{dot,png} (shown in docs/control.md)
was made with `--out docs/closed_loop_diagram`."""

import shutil
import subprocess
from pathlib import Path

from ballbot_drake.model import PAPER_MAX_LEAN, BallbotParameters
from ballbot_drake.simulation import build_closed_loop
from ballbot_drake.planning import plan_static_move

from _common import make_parser, number


def closed_loop_graphviz(*, max_depth=2):
    """The Graphviz source of the 1 m move's closed loop (Eq. 14
    feedforward on), nested Diagrams drawn to ``max_depth``."""
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN)
    loop = build_closed_loop(plan, feedforward=True)
    return loop.diagram.GetGraphvizString(max_depth=max_depth)


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--out", metavar="PATH",
                        default="out/draw_diagram/closed_loop_diagram",
                        help="path without suffix (default: %(default)s)")
    parser.add_argument("--max-depth", type=number(minimum=0, integer=True),
                        default=2, metavar="N",
                        help="levels of nested Diagrams drawn, 1: the "
                        "'loop' subsystem as one block (default: "
                        "%(default)s: its systems)")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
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
