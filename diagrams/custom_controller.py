"""A controller of your own in the closed loop: runs a move (the paper's
1 m by default, Coulomb friction on) balanced by a PD on the lean phi
plus a PD on the ball error theta, built from Drake's Adder and
MatrixGain; prints the linearized closed loop's poles and the run's
summary (writes no files; README.md, "a controller of your own", shows
the same use).

Any System with input ports "state" (the measured [theta, phi, thetadot,
phidot]) and "plan_state" (the planned one, same order) and output port
"torque" plugs in:

    loop = build_closed_loop(plan, make_controller=lambda plane: PdPd())

The gains were picked on the upright linearization (viscous friction,
Table I; ballbot_drake.control.upright_linearization): pole placement at
(-40, -8, -4, -3) 1/s gives K ~ [266, 7980, 196, 3414]; rounded to the
gains below, the linearized closed loop of the wired Diagram (Drake's
Linearize, see closed_loop_poles) has the eigenvalues

    -17.41 +- 15.47j, -2.441 +- 0.826j   (1/s)

all stable and well damped (zeta 0.75 and 0.95).  Without an integral
the Coulomb friction leaves a small offset: the 1 m move ends 2.1 mm past
its goal (the paper's PID cascade: 2.6 mm short), leaning at most
0.411 deg.
"""

import numpy as np

from pydrake.systems.framework import (
    DiagramBuilder, InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import Adder, Linearize, MatrixGain

from ballbot_drake import BallbotParameters, build_closed_loop, simulate
from ballbot_drake.model import PAPER_MAX_LEAN
from ballbot_drake.planning import plan_static_move

#: tau = K (x - x_p), x = [theta, phi, thetadot, phidot]: a PD on the ball
#: error (N m/rad, N m s/rad) and a PD on the lean (N m/rad, N m s/rad).
BALL_KP, LEAN_KP, BALL_KD, LEAN_KD = 250.0, 8000.0, 200.0, 3400.0

#: The eigenvalues (1/s) of the linearized closed loop with these gains.
POLES = (-17.41 - 15.47j, -17.41 + 15.47j, -2.441 - 0.826j,
         -2.441 + 0.826j)


def PdPd(gains=(BALL_KP, LEAN_KP, BALL_KD, LEAN_KD)):
    """The controller, a Diagram: torque = K (state - plan_state).

    .. pydrake_system::

        name: pd_pd_controller
        input_ports:
        - state
        - plan_state
        output_ports:
        - torque
    """
    builder = DiagramBuilder()
    error = builder.AddNamedSystem("error", Adder(2, 4))
    negate = builder.AddNamedSystem("negate_plan", MatrixGain(-np.eye(4)))
    gain = builder.AddNamedSystem("gain", MatrixGain(np.array([gains])))
    builder.Connect(negate.get_output_port(), error.get_input_port(1))
    builder.Connect(error.get_output_port(), gain.get_input_port())
    builder.ExportInput(error.get_input_port(0), "state")
    builder.ExportInput(negate.get_input_port(), "plan_state")
    builder.ExportOutput(gain.get_output_port(), "torque")
    diagram = builder.Build()
    diagram.set_name("pd_pd_controller")
    return diagram


def closed_loop_poles():
    """Eigenvalues of Drake's Linearize of the wired closed loop (pure
    balancing, viscous friction) with PdPd."""
    loop = build_closed_loop(None, friction="viscous",
                             make_controller=lambda plane: PdPd())
    linear = Linearize(loop.diagram, loop.diagram.CreateDefaultContext(),
                       input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput)
    return np.sort_complex(np.linalg.eigvals(linear.A()))


def run(*, distance=1.0, settle=8.0):
    """The move of ``distance`` m (the shortest sech plan under the paper's
    0.41 deg lean) with PdPd; returns (metrics, result, plan), the metrics
    with final_error_m."""
    p = BallbotParameters()
    plan = plan_static_move(p, 0.0, distance / p.r, max_lean=PAPER_MAX_LEAN)
    loop = build_closed_loop(plan, make_controller=lambda plane: PdPd())
    result = simulate(loop, settle_time=settle)
    metrics = dict(result.metrics)
    metrics["final_error_m"] = abs(metrics["final_position_m"][0] - distance)
    return metrics, result, plan


def build_parser():
    """The command line (diagrams/ on the path, as when run as a script)."""
    from _common import add_json_flag, make_parser, number
    parser = make_parser(__doc__.split("\n\n")[0])
    parser.add_argument("--distance", type=number(), default=1.0,
                        metavar="M",
                        help="length of the move along x, m "
                        "(default: %(default)g)")
    add_json_flag(parser)
    return parser


def main(argv=None):
    from _common import report
    args = build_parser().parse_args(argv)
    print("linearized closed-loop poles:", np.round(closed_loop_poles(), 3))
    metrics, _, _ = run(distance=args.distance)
    report(f"{args.distance:g} m, a user's PD + PD controller", metrics,
           as_json=args.json)


if __name__ == "__main__":
    main()
