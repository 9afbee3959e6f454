"""The paper's reference procedure (Sec. IV, VII-A): Nelder-Mead on the
Eq. 10 cost with an ODE solve of Eq. 8 per evaluation.  Kept to compare
against; the MathematicalProgram planners (planning.static) are ~300 times
faster and meet the terminal conditions exactly."""

import time

import numpy as np

from ballbot_drake.model import dynamics
from ballbot_drake.planning.ball import planned_torque, solve_ball_trajectory
from ballbot_drake.planning.body import DEFAULT_K, SechBodyTrajectory
from ballbot_drake.planning.checks import check_terminal
from ballbot_drake.planning.plans import (
    SolveInfo, StaticPlan, make_planar_plan)
from ballbot_drake.planning.toolkit import penalty_cost

_DEG = np.pi / 180.0


def _ode_terminal_state(p, body, theta_start, rtol, atol):
    """(theta(tf), thetadot(tf)) by integrating Eq. 8 with scipy's RK45."""
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        phi, phidot, phiddot = body.evaluate(t)
        return [y[1], dynamics.ball_acceleration(p, phi, phidot, phiddot)]
    sol = solve_ivp(rhs, (body.t0, body.tf), [theta_start, 0.0],
                    method="RK45", rtol=rtol, atol=atol)
    return sol.y[0, -1], sol.y[1, -1]


def _add_limit_penalties(cost, p, body, theta_start, max_lean, max_torque,
                         friction, lean_weight, velocity_scale):
    """cost plus lean_weight * excess^2 of the peak lean and of the peak
    Eq. 14 torque over their limits, on 201 points."""
    t = np.linspace(body.t0, body.tf, 201)
    if max_lean is not None:
        peak = np.max(np.abs(body.value(t)))
        cost += lean_weight * max(0.0, peak - max_lean)**2
    if max_torque is not None:
        ball = solve_ball_trajectory(p, body, theta_start, 0.0,
                                     num_segments=40)
        tau = planned_torque(p, body, ball, t, friction, velocity_scale)
        cost += lean_weight * max(0.0, np.max(np.abs(tau))
                                  - max_torque)**2
    return cost


def plan_static_move_nelder_mead(
        parameters, theta_start, theta_target, *, weights=(1e4, 1e4, 1e-3,
                                                          0.0),
        max_lean=None, max_torque=None, initial_guess=None,
        friction="coulomb", k=DEFAULT_K, t0=0.0, tf=None, rtol=1e-6,
        atol=1e-9, lean_weight=1e8, terminal_tolerance=1e-3,
        max_evaluations=4000,
        friction_velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """The paper's procedure (Sec. IV, VII-A): scipy's Nelder-Mead on Eq. 10
    over (a1, a2, tf), theta obtained each evaluation by integrating Eq. 8
    with an adaptive Runge-Kutta 4(5) (scipy's RK45, like MATLAB's ode45).

    At ode45's default tolerances (rtol = 1e-3, atol = 1e-6) theta(tf) is
    off by ~0.016 rad for the paper's move and, worse, jumps as the step
    sequence changes with the parameters; Nelder-Mead then stalls (from the
    paper's start it stopped 1.96 rad short).  The defaults here are
    rtol = 1e-6, atol = 1e-9.

    A lean or torque limit, if given, is added as the penalty
    lean_weight * (excess)^2 (Nelder-Mead is unconstrained).  The default
    start is the paper's (0.35 deg, -0.35 deg, 15 s).  A result whose
    terminal errors exceed ``terminal_tolerance`` (rad, rad/s) raises
    PlanningError.
    """
    from scipy.optimize import minimize

    p = parameters
    if initial_guess is None:
        sign = 1.0 if theta_target >= theta_start else -1.0
        initial_guess = (sign * 0.35 * _DEG, -sign * 0.35 * _DEG, 15.0)
    evaluations = [0]

    def J(x):
        evaluations[0] += 1
        a1, a2 = x[0] * _DEG, x[1] * _DEG
        T = tf if tf is not None else x[2]
        if T <= 0.05:
            return 1e12 * (1 + abs(T))
        body = SechBodyTrajectory(a1, a2, t0 + T, t0=t0, k=k)
        theta_f, thetadot_f = _ode_terminal_state(p, body, theta_start,
                                                  rtol, atol)
        cost = penalty_cost(theta_f - theta_target, thetadot_f, T, weights)
        return _add_limit_penalties(cost, p, body, theta_start, max_lean,
                                    max_torque, friction, lean_weight,
                                    friction_velocity_scale)

    x0 = [initial_guess[0] / _DEG, initial_guess[1] / _DEG]
    if tf is None:
        x0.append(initial_guess[2])
    start = time.perf_counter()
    result = minimize(J, x0, method="Nelder-Mead",
                      options=dict(xatol=1e-6, fatol=1e-10,
                                   maxfev=max_evaluations))
    elapsed = time.perf_counter() - start
    a1, a2 = result.x[0] * _DEG, result.x[1] * _DEG
    T = tf if tf is not None else result.x[2]
    body = SechBodyTrajectory(a1, a2, t0 + T, t0=t0, k=k)
    plane = make_planar_plan(p, body, theta_start, 0.0, theta_target, 0.0,
                             friction, friction_velocity_scale)
    check_terminal(plane, terminal_tolerance, "nelder-mead")
    info = SolveInfo(solver="nelder-mead", iterations=evaluations[0],
                     solve_time=elapsed, status=str(result.message))
    return StaticPlan(a1=a1, a2=a2, tf=t0 + T, t0=t0, plane=plane, info=info)
