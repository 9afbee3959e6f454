"""Planning benchmark: the paper's 1 m static move (0.41 deg lean limit,
shortest time) with the MathematicalProgram planner, with the paper's
Nelder-Mead + ODE procedure, and with Drake's DirectCollocation on the
full plant; and the circular-arc waypoint plan.  Median wall time of
repeated runs in one process; prints a table and the speed ratios.

    python benchmarks/planning.py [--repeats N]
"""

import argparse
import functools

import numpy as np

from pydrake.planning import DirectCollocation
from pydrake.solvers import SnoptSolver

from _timing import median_time
from ballbot_drake import BallbotParameters, BallbotPlant
from ballbot_drake.model import PAPER_MAX_LEAN
from ballbot_drake.parallel import ordered_map
from ballbot_drake.planning import (
    circular_arc_waypoints, plan_static_move, plan_waypoints)

MAX_LEAN = PAPER_MAX_LEAN


def direct_collocation(p, num_knots=41):
    """Min-time 1 m move on the full plant (viscous friction: with the
    smoothed Coulomb term SNOPT hit its iteration limit), |phi| <=
    0.41 deg at the knots, rest to rest; returns (tf, end error, peak
    lean at the knots)."""
    plant = BallbotPlant(parameters=p, friction="viscous")
    context = plant.CreateDefaultContext()
    dircol = DirectCollocation(
        plant, context, num_time_samples=num_knots, minimum_time_step=0.05,
        maximum_time_step=1.5,
        input_port_index=plant.get_torque_input_port().get_index())
    prog = dircol.prog()
    goal = np.array([1 / p.r, 0.0, 0.0, 0.0])
    prog.AddBoundingBoxConstraint(np.zeros(4), np.zeros(4),
                                  dircol.initial_state())
    prog.AddBoundingBoxConstraint(goal, goal, dircol.final_state())
    for i in range(num_knots):
        prog.AddBoundingBoxConstraint(-MAX_LEAN, MAX_LEAN,
                                      dircol.state(i)[1])
    dircol.AddEqualTimeIntervalsConstraints()
    dircol.AddFinalCost(dircol.time())
    # Initial guess: a straight line in theta over 20 s.
    for i in range(num_knots):
        prog.SetInitialGuess(dircol.state(i),
                             [goal[0] * i / (num_knots - 1), 0, 0, 0])
    prog.SetInitialGuess(dircol.time_step(0), [20.0 / (num_knots - 1)])
    result = SnoptSolver().Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"DirectCollocation failed: "
                           f"{result.get_solution_result()}")
    x = dircol.ReconstructStateTrajectory(result)
    end = x.value(x.end_time()).ravel()
    knots = np.array([result.GetSolution(dircol.state(i))
                      for i in range(num_knots)])
    return (x.end_time(), max(abs(end[0] - goal[0]), abs(end[2])),
            np.max(np.abs(knots[:, 1])))


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    p = BallbotParameters()
    target = 1 / p.r
    rows = []

    t_mp, plan = median_time(lambda: plan_static_move(
        p, 0.0, target, max_lean=MAX_LEAN), args.repeats)
    plan_sech_tf = plan.tf
    rows.append(("MathematicalProgram (SNOPT, Eq. 9)", t_mp, plan.tf,
                 abs(plan.terminal_position_error),
                 abs(plan.terminal_velocity_error), plan.peak_lean))
    t_ip, plan = median_time(lambda: plan_static_move(
        p, 0.0, target, max_lean=MAX_LEAN, method="ipopt"), args.repeats)
    rows.append(("MathematicalProgram (IPOPT, Eq. 9)", t_ip, plan.tf,
                 abs(plan.terminal_position_error),
                 abs(plan.terminal_velocity_error), plan.peak_lean))
    nm_repeats = max(1, min(args.repeats, 3))
    t_nm, plan = median_time(lambda: plan_static_move(
        p, 0.0, target, max_lean=MAX_LEAN, method="nelder-mead",
        weights=(1e2, 1e2, 1e-3, 0.0)), nm_repeats)
    rows.append(("Nelder-Mead + RK45 (paper)", t_nm, plan.tf,
                 abs(plan.terminal_position_error),
                 abs(plan.terminal_velocity_error), plan.peak_lean))
    t_dc, (tf_dc, err_dc, lean_dc) = median_time(
        lambda: direct_collocation(p), nm_repeats)
    rows.append(("DirectCollocation, full plant", t_dc, tf_dc, err_dc,
                 float("nan"), lean_dc))

    print(f"{'method':38s} {'time [s]':>10s} {'tf [s]':>8s} "
          f"{'|theta err|':>12s} {'|thetadot err|':>14s} "
          f"{'peak lean [deg]':>15s}")
    for name, t, tf, e_pos, e_vel, lean in rows:
        print(f"{name:38s} {t:10.4f} {tf:8.3f} {e_pos:12.2e} "
              f"{e_vel:14.2e} {np.degrees(lean):15.4f}")
    print(f"ratio Nelder-Mead / MathematicalProgram: {t_nm / t_mp:8.0f}x")
    print(f"ratio DirectCollocation / MathematicalProgram: "
          f"{t_dc / t_mp:8.1f}x")

    from ballbot_drake.planning import plan_freeform_move
    t_free, free = median_time(lambda: plan_freeform_move(
        p, 0.0, target, max_lean=MAX_LEAN), max(1, min(args.repeats, 3)))
    print(f"free-form 1 m plan (IPOPT, 24 segments, |phi| <= "
          f"{np.degrees(MAX_LEAN):g} deg, "
          f"|phidot| <= 2 deg/s, |phiddot| <= 5 deg/s^2): {t_free:.3f} s, "
          f"move time {free.tf:.3f} s (sech: {t_mp:.4f} s, move time "
          f"{plan_sech_tf:.3f} s)")

    from ballbot_drake.planning import generate_library
    for workers in (1, 2):
        library, seconds = generate_library(
            distances=(0.5, 1.0, 2.0, 3.0, 4.0), leans_deg=(0.5, 1.0, 2.0),
            map=functools.partial(ordered_map, workers=workers))
        print(f"primitive library, {len(library.primitives)} plans on "
              f"{workers} worker(s): {seconds:.2f} s, "
              f"{len(library.primitives) / seconds:.2f} plans/s")

    t_one, one = median_time(lambda: plan_waypoints(
        p, circular_arc_waypoints()[:1]), args.repeats)
    print(f"circular arc, first segment (the 9-parameter generalized plan, "
          f"to the moving middle configuration): {t_one:.3f} s, "
          f"{one.info.iterations} evaluations (target < 0.100 s)")
    t_arc, arc = median_time(lambda: plan_waypoints(
        p, circular_arc_waypoints()), args.repeats)
    print(f"circular arc, both segments in one program (9 + 5 = 14 "
          f"parameters, 1 deg lean): {t_arc:.3f} s, {arc.info.iterations} "
          f"evaluations")


if __name__ == "__main__":
    main()
