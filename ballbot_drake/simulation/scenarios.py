"""The verified closed-loop runs (paper Sec. VI-VII and beyond): each a
keyword-only function returning (metrics dict, SimulationResult, plan);
the scripts in diagrams/ and the tests call these."""

import numpy as np

from ballbot_drake.model import PAPER_MAX_LEAN

from ballbot_drake.simulation.builder import build_closed_loop
from ballbot_drake.simulation.simulator import simulate
from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import (
    circular_arc_waypoints, plan_static_move, plan_static_move_3d,
    plan_waypoints)



def settle_time(times, phi, band_deg=0.1):
    """The last time |phi| was outside band_deg (s); 0 if never."""
    outside = np.abs(np.degrees(phi)) > band_deg
    return float(times[outside][-1]) if np.any(outside) else 0.0


def run_balance(*, initial_lean_deg=2.0, push=None, t_final=10.0,
                controller="pid", gains=None, parameters=None,
                plant_parameters=None, torque_limit=None):
    """Pure balancing (phi_d = 0, station keeping at theta = 0) from an
    initial lean, optionally with a push (start_s, duration_s, force_N) on
    the body.  Adds settle_time_s (|phi| last above 0.1 deg)."""
    p = parameters or BallbotParameters()
    loop = build_closed_loop(
        None, controller=controller, gains=gains, plant_parameters=(
            plant_parameters or p), controller_parameters=p,
        torque_limit=torque_limit,
        push=None if push is None else {"x": tuple(push)})
    result = simulate(loop, t_final=t_final, initial_states={
        "x": [0.0, np.radians(initial_lean_deg), 0.0, 0.0]})
    metrics = dict(result.metrics)
    metrics["settle_time_s"] = settle_time(result.times["x"],
                                           result.states["x"][1])
    return metrics, result, None


def _run_plan(plan, target, *, parameters, plant_parameters, settle,
              **loop_options):
    """Simulates a plan on the plant model and adds the final error."""
    loop = build_closed_loop(plan, plant_parameters=plant_parameters or
                             parameters, controller_parameters=parameters,
                             **loop_options)
    result = simulate(loop, settle_time=settle)
    metrics = dict(result.metrics)
    metrics["target_position"] = list(target)
    metrics["final_error_m"] = float(np.hypot(
        metrics["final_position"][0] - target[0],
        metrics["final_position"][1] - target[1]))
    return metrics, result, plan


def run_move_1m(*, tracking=True, feedforward=False, controller="pid",
                gains=None, parameters=None, plant_parameters=None,
                distance=1.0, max_lean=PAPER_MAX_LEAN, settle=8.0,
                torque_limit=None):
    """The 1 m move of Sec. VII-A in one plane (shortest sech plan under
    the paper's 0.41 deg lean), planned on ``parameters`` and simulated on
    ``plant_parameters`` (default: the same)."""
    p = parameters or BallbotParameters()
    plan = plan_static_move(p, 0.0, distance / p.r, max_lean=max_lean)
    return _run_plan(plan, (distance, 0.0), parameters=p,
                     plant_parameters=plant_parameters, settle=settle,
                     controller=controller, tracking=tracking,
                     feedforward=feedforward, gains=gains,
                     torque_limit=torque_limit)


def run_move_3d(*, target=(1.0, 1.0), controller="pid", tracking=True,
                feedforward=False, gains=None, parameters=None,
                plant_parameters=None, max_lean=PAPER_MAX_LEAN, settle=8.0,
                approach="rotate", torque_limit=None):
    """The (0, 0) -> target move of the 3D robot (Fig. 7-10): both planes,
    one tf."""
    p = parameters or BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), tuple(target),
                               approach=approach, max_lean=max_lean)
    return _run_plan(plan, tuple(target), parameters=p,
                     plant_parameters=plant_parameters, settle=settle,
                     controller=controller, tracking=tracking,
                     feedforward=feedforward, gains=gains,
                     torque_limit=torque_limit)


def run_arc(*, controller="pid", gains=None, parameters=None,
            plant_parameters=None, max_lean=np.radians(1.0), speed=0.1,
            settle=8.0):
    """The circular arc of Fig. 11-12 in closed loop: the deviation of the
    floor path from the planned one and the final error."""
    p = parameters or BallbotParameters()
    waypoints = circular_arc_waypoints(speed=speed)
    plan = plan_waypoints(p, waypoints, max_lean=max_lean)
    loop = build_closed_loop(plan, controller=controller, gains=gains,
                             plant_parameters=plant_parameters or p,
                             controller_parameters=p)
    result = simulate(loop, settle_time=settle)
    metrics = dict(result.metrics)
    t = result.times["x"]
    x, _ = result.floor_position("x")
    y, _ = result.floor_position("y")
    planned = plan.floor_path(np.clip(t, plan.t0, plan.tf))
    metrics["max_path_deviation_m"] = float(np.max(np.hypot(
        x - planned[0], y - planned[1])))
    metrics["target_position"] = [1.0, 1.0]
    metrics["final_error_m"] = float(np.hypot(x[-1] - 1.0, y[-1] - 1.0))
    return metrics, result, plan


def run_open_loop(*, parameters=None, t_final=None):
    """The Eq. 14 feedforward torque of the 1 m plan alone, no feedback:
    the upright is unstable, so the robot falls (the run stops at the
    fall limit)."""
    p = parameters or BallbotParameters()
    plan = plan_static_move(p, 0.0, 1.0 / p.r, max_lean=PAPER_MAX_LEAN)
    loop = build_closed_loop(plan, controller="none")
    result = simulate(loop, t_final=t_final or plan.tf)
    return dict(result.metrics), result, plan
