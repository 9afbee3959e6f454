"""Robustness studies: model mismatch and the largest survivable push.
The planner and controllers always use the nominal BallbotParameters; the
simulated plant's parameters are set per run in its context (the diagram
is built once)."""

import numpy as np

from ballbot_drake.model import BallbotParameters, PAPER_MAX_LEAN
from ballbot_drake.planning import plan_static_move, plan_static_move_3d
from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake.simulation import (
    ClosedLoopConfig, build_loop, simulate)

MISMATCH_FIELDS = ("m_body", "I_body", "l", "D_c")


def mismatch_study(*, fractions=(-0.2, 0.2), fields=MISMATCH_FIELDS,
                   parameters=None):
    """The 1 m and the (1, 1) m runs with each of ``fields`` of the
    simulated plant off by each fraction (planner and controllers keep the
    nominal model).  Returns rows (field, fraction, run, final error m,
    fell, peak lean deg)."""
    p = parameters or BallbotParameters()
    plans = {
        "1 m": plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN),
        "(1, 1) m": plan_static_move_3d(p, (0, 0), (1, 1)),
    }
    targets = {"1 m": (1.0, 0.0), "(1, 1) m": (1.0, 1.0)}
    loops = {name: build_loop(plan, plant_parameters=p,
                              controller_parameters=p)
             for name, plan in plans.items()}
    rows = []
    for field in fields:
        for fraction in fractions:
            plant = p.scaled(**{field: 1.0 + fraction})
            for name, loop in loops.items():
                m = simulate(loop, plant_parameters=plant).metrics
                goal = targets[name]
                error = float(np.hypot(m["final_position_m"][0] - goal[0],
                                       m["final_position_m"][1] - goal[1]))
                rows.append((field, fraction, name, error, m["fell"],
                             m["peak_lean_deg"]))
    return rows


def max_push(*, during_move=False, duration=0.1, upper=2000.0,
             tolerance=1.0, controller="pid", parameters=None,
             torque_limit=ClosedLoopConfig.torque_limit_Nm):
    """The largest push (N, held for ``duration`` s, so impulse = F
    duration N s) on the body that the loop survives, by bisection on the
    force: at rest (push at t = 1 s) or mid-move (the 1 m move, pushed
    forward at the plan's peak speed, t = tf / 2).  "Survives": never past
    30 deg and back within 0.5 deg of the plan's lean at the end.
    torque_limit: the drive's saturation, N m (default the closed loop's
    traction-feasible 25 N m; None: the paper's unlimited drive)."""
    p = parameters or BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN) \
        if during_move else None
    t_push = plan.tf / 2 if during_move else 1.0
    t_final = (plan.tf + 8.0) if during_move else 10.0

    def survives(force):
        loop = build_loop(plan, controller=controller,
                                 torque_limit_Nm=torque_limit,
                                 push={"x": {"start_s": t_push,
                                             "duration_s": duration,
                                             "force_N": force}})
        m = simulate(loop, t_final=t_final, simulator_config=SimulatorConfig(
            integration_scheme="runge_kutta3", accuracy=1e-4)).metrics
        return (not m["fell"]) and abs(m["final_lean_deg"][0]) < 0.5

    lo, hi = 0.0, upper
    if survives(hi):
        return hi * duration
    while hi - lo > tolerance:
        mid = (lo + hi) / 2
        if survives(mid):
            lo = mid
        else:
            hi = mid
    return lo * duration
