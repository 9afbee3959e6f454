"""The recoverable region under the drive limit by dynamic programming:
Drake's FittedValueIteration on a mesh of the planar robot's reduced
state [phi, thetadot, phidot] (control/dp.py), with torques within
+-torque_limit (default simulate's 25 N m).  Writes the policy (the
bundled ballbot_drake/data/dp_policy.npz by default, which --controller
dp runs), prints its cost and the region's extent as JSON, and writes
the figure of the region at thetadot = 0 (--out: region.png) with the
PID's (default and searched gains) and the LQR's simulated regions
(analysis.roa_grid) on a (lean, lean rate) grid.  Several minutes: the
mesh (DpMesh) is 29 x 23 x 25 points, 7 torque levels."""

import json

import numpy as np

from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import PassThrough

from ballbot_drake.analysis import roa_grid
from ballbot_drake.control import ControllerGains
from ballbot_drake.control.dp import (
    BUNDLED_POLICY, DpMesh, DpPolicy, push_state, recoverable_at,
    solve_recoverable)
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, simulate)
from ballbot_drake.views import pyplot, save_figure

from _common import add_out_option, make_parser, number, out_dir, wrote

SEARCHED_PID = BUNDLED_POLICY.parent / "searched_gains_pid.yaml"


def extent(policy):
    """The region's largest lean at rest (deg) and largest push at rest
    (N s, the impulse's immediate state; the mesh's box bounds both)."""
    leans = np.linspace(0.0, policy.mesh.phi_deg[-1], 301)
    at_rest = recoverable_at(policy, [[0, np.radians(a), 0, 0]
                                      for a in leans])
    pushes = np.linspace(0.0, 400.0, 401)
    pushed = recoverable_at(policy, [push_state(i) for i in pushes])
    return {"largest_lean_at_rest_deg": float(leans[at_rest].max()),
            "largest_push_at_rest_Ns": float(pushes[pushed].max()),
            "recoverable_fraction_of_mesh": float(
                policy.recoverable().mean())}


def figure(policy, grid=13, t_final=20.0):
    """The region at thetadot = 0 (filled) and the simulated starts on a
    grid that the PID (default and searched gains) and the LQR recover
    (analysis.roa_grid over t_final s; markers)."""
    plt = pyplot()
    phi = np.linspace(-policy.mesh.phi_deg[-1], policy.mesh.phi_deg[-1], 121)
    rate = np.linspace(-policy.mesh.phidot_deg_s[-1],
                       policy.mesh.phidot_deg_s[-1], 121)
    inside = recoverable_at(policy, [
        [0, np.radians(a), 0, np.radians(w)] for w in rate for a in phi])
    fig, ax = plt.subplots(figsize=(7, 5.2))
    ax.contourf(phi, rate, inside.reshape(len(rate), len(phi)),
                levels=[0.5, 1.5], colors=["#cfe8cf"])
    ax.contour(phi, rate, inside.reshape(len(rate), len(phi)),
               levels=[0.5], colors=["green"])
    sim_phi = np.linspace(-24, 24, grid)
    sim_rate = np.linspace(-100, 100, grid)
    searched = ControllerGains.load_yaml(SEARCHED_PID)
    for label, controller, gains, marker, size, color in (
            ("pid", "pid", None, "o", 60, "C0"),
            ("pid, searched gains", "pid", searched, "^", 22, "C1"),
            ("lqr", "lqr", None, "s", 22, "C3")):
        ok = roa_grid(sim_phi, sim_rate, controller=controller, gains=gains,
                      torque_limit=policy.torque_limit, t_final=t_final)
        P, R = np.meshgrid(sim_phi, sim_rate, indexing="ij")
        ax.scatter(P[ok], R[ok], marker=marker, s=size, facecolors="none",
                   edgecolors=color, label=f"{label} recovers (simulated "
                   f"{t_final:g} s, {ok.mean():.0%} of the grid)")
    ax.plot([], [], color="green", label="DP bound: some torque within "
            "the limit recovers")
    ax.set_xlabel("initial lean phi [deg]")
    ax.set_ylabel("initial lean rate [deg/s]")
    ax.set_title(f"Recoverable region at rest (thetadot = 0), |tau| <= "
                 f"{policy.torque_limit:g} N m")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8)
    return fig


def policy_controller(policy):
    """The value iteration's own policy as a controller (build_closed_loop's
    make_controller contract): tau = pi(x), the plan_state unused (rest
    upright is the goal)."""
    builder = DiagramBuilder()
    plan = builder.AddNamedSystem("plan_state", PassThrough(4))
    law = builder.AddNamedSystem("dp_policy", policy.system())
    builder.ExportInput(plan.get_input_port(), "plan_state")
    builder.ExportInput(law.get_input_port(), "state")
    builder.ExportOutput(law.get_output_port(), "torque")
    return builder.Build()


def friction_demand(policy, leans, t_final=10.0):
    """{lean deg: the 3D robot's (plant "multibody", simulate's floor
    friction) run of the policy from that lean at rest for t_final s:
    fell, peak friction demand, slipped}, RK3 at 1 ms steps."""
    out = {}
    for lean in leans:
        loop = build_closed_loop(None, plant="multibody",
                                 controller=lambda plane: policy_controller(
                                     policy))
        m = simulate(loop, t_final=t_final, initial_states={
            "x": [0.0, np.radians(lean), 0.0, 0.0]},
            simulator_config=SimulatorConfig(
                integration_scheme="runge_kutta3", accuracy=1e-3,
                max_step_size=1e-3)).metrics
        out[lean] = {k: m[k] for k in ("fell", "peak_friction_demand",
                                       "slipped")}
    return out


def build_parser():
    parser = make_parser(__doc__)
    parser.add_argument("--torque-limit", type=number(above=0.0),
                        default=ClosedLoopConfig.torque_limit_Nm,
                        metavar="N_M", help="the drive limit, N m "
                        "(default: simulate's, %(default)g)")
    parser.add_argument("--policy", default=str(BUNDLED_POLICY),
                        metavar="FILE", help="where to write the policy "
                        "(.npz; default: the bundled one)")
    parser.add_argument("--load", action="store_true",
                        help="read --policy instead of computing it")
    parser.add_argument("--friction-leans", nargs="+",
                        type=number(minimum=0.0, maximum=90.0),
                        metavar="DEG", help="also run the policy on the 3D "
                        "robot (mu = 0.5) from these leans at rest and "
                        "print its peak friction demand (default: none)")
    add_out_option(parser, __file__)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    if args.load:
        policy = DpPolicy.load(args.policy)
    else:
        policy = solve_recoverable(args.torque_limit, DpMesh())
        policy.save(args.policy)
        wrote(args.policy)
    summary = {"torque_limit_Nm": policy.torque_limit,
               "mesh_points": int(policy.J.size),
               "torque_levels": int(policy.mesh.torques),
               "time_step_s": policy.mesh.time_step,
               "solve_s": policy.solve_s, **extent(policy)}
    if args.friction_leans:
        summary["friction_demand_3d"] = friction_demand(
            policy, args.friction_leans)
    wrote(save_figure(figure(policy), out_dir(args.out) / "region.png"))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
