"""Open-loop fall of the planar ballbot: simulates the unactuated plant
(no controller) from a small lean; prints the final lean and writes a
plot of lean angle and ball position to --out
(out/plant_fall/plant_fall.png).

The upright equilibrium is unstable, so the body falls and the ball
rolls back under it (Coulomb friction on)."""

from pathlib import Path

import numpy as np

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from ballbot_drake import BallbotParameters, BallbotPlant
from ballbot_drake.views import pyplot, save_figure

from _common import make_parser, number


def simulate_fall(*, initial_lean_deg=2.0, t_final=1.5, friction="coulomb",
                  parameters=None):
    """Returns (times [s], phi [rad], x [m]) of the unactuated fall."""
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "plant", BallbotPlant(parameters=parameters or BallbotParameters(),
                              friction=friction))
    state_log = LogVectorOutput(plant.get_state_output_port(), builder)
    position_log = LogVectorOutput(plant.get_position_output_port(), builder)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.set_state(plant.GetMyMutableContextFromRoot(context),
                    [0.0, np.radians(initial_lean_deg), 0.0, 0.0])
    simulator.AdvanceTo(t_final)
    states = state_log.FindLog(context)
    positions = position_log.FindLog(context)
    return states.sample_times(), states.data()[1], positions.data()[0]


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--lean-deg", type=number(minimum=-90.0,
                                                  maximum=90.0),
                        default=2.0, metavar="DEG",
                        help="initial lean, deg, in [-90, 90] "
                        "(default: %(default)g)")
    parser.add_argument("--t-final", type=number(above=0.0), default=1.5,
                        metavar="S",
                        help="simulated duration, s (default: %(default)g)")
    parser.add_argument("--out", type=Path, metavar="FILE",
                        default=Path("out/plant_fall/plant_fall.png"),
                        help="the PNG to write (default: %(default)s)")
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    t, phi, x = simulate_fall(initial_lean_deg=args.lean_deg,
                              t_final=args.t_final)
    fig, axes = pyplot().subplots(2, 1, sharex=True, figsize=(6, 5))
    axes[0].plot(t, np.degrees(phi))
    axes[0].set_ylabel("body lean phi [deg]")
    axes[1].plot(t, x)
    axes[1].set_ylabel("ball position x [m]")
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Unactuated ballbot falling from a "
                 f"{args.lean_deg:g} deg lean")
    path = save_figure(fig, args.out)
    print(f"final lean {np.degrees(phi[-1]):.1f} deg; wrote {path}")


if __name__ == "__main__":
    main()
