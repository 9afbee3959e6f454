"""Sech (the paper's Eq. 9) against free-form minimum-time lean profiles
under the same limits, planned and run in closed loop."""

import numpy as np

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake.simulation import build_loop, simulate
from ballbot_drake.planning import plan_freeform_move
from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import plan_static_move


def matched_limits(sech_plan, max_lean_rate=np.radians(2.0),
                   max_lean_accel=np.radians(5.0)):
    """Rate and acceleration bounds for the free-form plan that the sech
    plan itself satisfies (so the comparison is under the same limits)."""
    t = np.linspace(sech_plan.t0, sech_plan.tf, 20001)
    _, phidot, phiddot = sech_plan.body.evaluate(t)
    return (max(max_lean_rate, 1.001 * np.max(np.abs(phidot))),
            max(max_lean_accel, 1.001 * np.max(np.abs(phiddot))))


def compare(distance, max_lean, *, parameters=None, closed_loop=True,
            settle=8.0):
    """One row: both plans' move time, peak lean, peak torque and, with
    closed_loop, the final error of the PID run with Coulomb friction."""
    p = parameters or BallbotParameters()
    sech = plan_static_move(p, 0.0, distance / p.r, max_lean=max_lean)
    rate, accel = matched_limits(sech)
    free = plan_freeform_move(p, 0.0, distance / p.r, max_lean=max_lean,
                              max_lean_rate=rate, max_lean_accel=accel)
    row = {"distance_m": distance, "max_lean_deg": float(np.degrees(
        max_lean))}
    for name, plan in (("sech", sech), ("free", free)):
        row[f"{name}_tf_s"] = float(plan.tf - plan.t0)
        row[f"{name}_peak_lean_deg"] = float(np.degrees(plan.peak_lean))
        row[f"{name}_peak_torque_Nm"] = float(plan.peak_torque)
        if closed_loop:
            m = simulate(build_loop(plan), settle_time=settle,
                         simulator_config=SimulatorConfig(
                             integration_scheme="runge_kutta3",
                             accuracy=1e-3)).metrics
            row[f"{name}_final_error_m"] = float(abs(
                m["final_position_m"][0] - distance))
            row[f"{name}_fell"] = m["fell"]
    return row
