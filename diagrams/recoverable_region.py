"""The recoverable region under the drive limit by dynamic programming:
Drake's FittedValueIteration on a mesh of the planar robot's reduced
state [phi, thetadot, phidot] (control/dp.py), with torques within
+-torque_limit (default simulate's 25 N m) and, with --friction MU,
within what a floor of friction MU carries without slipping (the 3D
robot's floor).  Writes the policy (the
bundled ballbot_drake/data/dp_policy.npz by default, which --controller
dp runs), prints its cost and the region's extent as JSON, and writes
the figure of the region at thetadot = 0 (--out: region.png) with the
PID's (default and searched gains) and the LQR's simulated regions
(analysis.roa_grid) on a (lean, lean rate) grid; --handover checks
--controller dp's hand-over to the PID cascade.  Minutes: the
mesh (DpMesh) is 35 x 27 x 25 points, 7 torque levels."""

import json

import numpy as np

from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import PassThrough

from ballbot_drake.analysis import roa_grid
from ballbot_drake.control import ControllerGains
from ballbot_drake.cli_run import GOAL_TOLERANCE, SPEED_TOLERANCE
from ballbot_drake.control.dp import (
    BUNDLED_POLICY, HANDOVER_SCALE, DpMesh, DpPolicy, FrictionLimitedTorque,
    push_state, recoverable_at, solve_recoverable)
from ballbot_drake.model import BallbotParameters
from ballbot_drake.simulation import (
    ClosedLoopConfig, build_closed_loop, build_loop, simulate)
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
    upright is the goal); a policy computed under a floor friction
    (policy.friction) has its torque clipped to what the floor carries
    (dp.FrictionLimitedTorque), as in its value iteration."""
    builder = DiagramBuilder()
    plan = builder.AddNamedSystem("plan_state", PassThrough(4))
    law = builder.AddNamedSystem("dp_policy", policy.system())
    state = builder.AddNamedSystem("state", PassThrough(4))
    builder.ExportInput(plan.get_input_port(), "plan_state")
    builder.ExportInput(state.get_input_port(), "state")
    builder.Connect(state.get_output_port(), law.get_input_port())
    torque = law.get_output_port()
    if policy.friction is not None:
        limit = builder.AddSystem(FrictionLimitedTorque(
            BallbotParameters(), policy.friction, policy.torque_limit))
        builder.Connect(torque, limit.GetInputPort("torque_command"))
        builder.Connect(state.get_output_port(), limit.GetInputPort("state"))
        torque = limit.GetOutputPort("torque")
    builder.ExportOutput(torque, "torque")
    return builder.Build()


def handover_check(directions=8, rates=(-3.0, -1.0, 0.0, 1.0, 3.0),
                   t_final=30.0):
    """Runs from the hand-over's inner boundary (w = 1 just: the body's
    lean and rate relative to the plan at HANDOVER_SCALE (cos a, sin a),
    r = 1 of DpController's second handover_weight, for ``directions``
    angles a, each with the ball rates ``rates`` rad/s, at rest on the
    spot otherwise): the PID cascade alone (the law that acts inside) and
    --controller dp, each back within the goal tolerance and at rest at
    t_final; and the largest r of the balancing error (the first
    handover_weight's) that the cascade's runs reach."""
    counts = {"starts": 0, "cascade_rests": 0, "dp_rests": 0}
    names = {"pid": "cascade_rests", "dp": "dp_rests"}
    reach = 0.0
    for a in np.linspace(0.0, 2 * np.pi, directions, endpoint=False):
        error = np.multiply(HANDOVER_SCALE, [np.cos(a), np.sin(a)])
        for rate in rates:
            counts["starts"] += 1
            for controller, name in names.items():
                result = simulate(build_loop(None, controller=controller),
                                  t_final=t_final, initial_states={
                                      "x": [0.0, error[0], rate, error[1]]})
                m = result.metrics
                counts[name] += int(not m["fell"] and abs(
                    m["final_position_m"][0]) < GOAL_TOLERANCE and abs(
                        m["final_velocity_m_per_s"][0]) < SPEED_TOLERANCE)
                if controller == "pid":
                    t, desired = result.logs["x"]["phi_desired"]
                    x = result.states["x"]
                    times = result.times["x"]
                    reach = max(reach, float(np.max(np.hypot(*[
                        (x[row] - np.interp(times, t, desired[k]))
                        / HANDOVER_SCALE[k] for k, row in ((0, 1),
                                                           (1, 3))]))))
    return {**counts, "cascade_largest_r": reach}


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
    parser.add_argument("--friction", type=number(above=0.0),
                        metavar="MU", help="also limit the torque to what "
                        "a floor of this friction carries without slipping "
                        "(dp.FrictionLimitedTorque; default: the drive "
                        "limit alone)")
    parser.add_argument("--policy", metavar="FILE", help="where to write "
                        "the policy (.npz; default: the bundled one, with "
                        "--friction dp_policy_friction.npz in --out)")
    parser.add_argument("--load", action="store_true",
                        help="read --policy instead of computing it")
    parser.add_argument("--friction-leans", nargs="+",
                        type=number(minimum=0.0, maximum=90.0),
                        metavar="DEG", help="also run the policy on the 3D "
                        "robot (mu = 0.5) from these leans at rest and "
                        "print its peak friction demand (default: none)")
    parser.add_argument("--handover", action="store_true",
                        help="also run the hand-over check of --controller "
                        "dp (handover_check: 40 runs of each controller)")
    add_out_option(parser, __file__)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    out = out_dir(args.out)
    path = args.policy or (BUNDLED_POLICY if args.friction is None else
                           out / "dp_policy_friction.npz")
    if args.load:
        policy = DpPolicy.load(path)
    else:
        policy = solve_recoverable(args.torque_limit, DpMesh(),
                                   friction=args.friction)
        policy.save(path)
        wrote(path)
    summary = {"torque_limit_Nm": policy.torque_limit,
               "mesh_points": int(policy.J.size),
               "torque_levels": int(policy.mesh.torques),
               "time_step_s": policy.mesh.time_step,
               "floor_friction": policy.friction,
               "solve_s": policy.solve_s, **extent(policy)}
    if args.friction_leans:
        summary["friction_demand_3d"] = friction_demand(
            policy, args.friction_leans)
    if args.handover:
        summary["handover"] = handover_check()
    wrote(save_figure(figure(policy), out / "region.png"))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
