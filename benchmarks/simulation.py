"""Simulation benchmark: the 3D (0, 0) -> (1, 1) m closed loop (PID
cascade, Coulomb friction on, Table I) in Drake's Simulator, against the
same closed loop written as one scipy.integrate.solve_ivp right-hand side,
in one process, for both friction models: the smoothed sgn (the default
plant) and exact Coulomb friction with stiction (the stick-slip plant; the
scipy loop restarts at event-detected mode switches).  Prints wall time,
real-time factor, integrator steps and the accuracy of each (against the
same model integrated at 1e-10 / 1e-9: the largest floor-path error during
the planned move and the final error), and each Drake row's speed ratio
against the fastest scipy row of its model that is at least as accurate.

    python benchmarks/simulation.py [--repeats N]
"""

import argparse
import os

# One core per process for every row alike: numpy's OpenBLAS threads spin
# after the planner's calls and steal the core the integrators run on.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from scipy.integrate import solve_ivp

from _timing import median_time
from ballbot_drake import BallbotParameters
from ballbot_drake.model import dynamics
from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.control import ControllerGains
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.model.stick_slip import STICK, stuck_motion


def _cascade(plan, gains):
    """The PID cascade of build_closed_loop (tracking on, no feedforward)
    for the hand-written loops: control(t, y, i) = (tau, phi_d - phi,
    theta_p - theta) of plane i, with y per plane [theta, phi, thetadot,
    phidot, z_b, z_t], z_b = int(phi_d - phi), z_t = int(theta_p -
    theta)."""
    g = gains
    planes = ("x", "y")
    bodies = {pl: plan.planes[pl].body_trajectory() for pl in planes}
    body_rates = {pl: bodies[pl].MakeDerivative(1) for pl in planes}
    balls = {pl: plan.planes[pl].ball for pl in planes}
    end, limit = plan.tf, g.compensation_limit

    def control(t, y, i):
        pl = planes[i]
        theta, phi, thetadot, phidot, z_b, z_t = y[6 * i:6 * i + 6]
        phi_p = bodies[pl].value(t)[0, 0]
        phidot_p = body_rates[pl].value(t)[0, 0] if t <= end else 0.0
        theta_p, thetadot_p = balls[pl].value(t)[:, 0]
        if t > end:
            thetadot_p = 0.0
        e = theta_p - theta
        u_t = g.track_kp * e + g.track_ki * z_t + g.track_kd * (
            thetadot_p - thetadot)
        phi_d = phi_p + min(max(u_t, -limit), limit)
        tau = (g.balance_kp * (phi - phi_d) - g.balance_ki * z_b
               + g.balance_kd * (phidot - phidot_p))
        return tau, phi_d - phi, e
    return control


def _loop_rhs(control, acceleration):
    """The solve_ivp right-hand side of both planes: acceleration(i, x,
    tau) is plane i's (thetaddot, phiddot) at x = [theta, phi, thetadot,
    phidot]."""
    def rhs(t, y):
        out = np.empty(12)
        for i in range(2):
            x = y[6 * i:6 * i + 4]
            tau, e_b, e_t = control(t, y, i)
            qdd = acceleration(i, x, tau)
            out[6 * i:6 * i + 6] = [x[2], x[3], qdd[0], qdd[1], e_b, e_t]
        return out
    return rhs


def scipy_closed_loop(plan, gains, parameters, t_final, rtol, atol,
                      method="RK45"):
    """The PID cascade of build_closed_loop (tracking on, no feedforward)
    as one hand-written right-hand side: per plane [theta, phi, thetadot,
    phidot, z_b, z_t] with z_b = int(phi_d - phi), z_t = int(theta_p -
    theta)."""
    p = parameters
    rhs = _loop_rhs(_cascade(plan, gains), lambda i, x, tau:
                    dynamics.generalized_acceleration(p, x[:2], x[2:], tau,
                                                      "coulomb"))

    solution = solve_ivp(rhs, (0.0, t_final), np.zeros(12), method=method,
                         rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(solution.message)
    y = solution.y
    return (solution.t, p.r * (y[0] + y[1])), solution.t.size - 1


def scipy_stick_slip_loop(plan, gains, parameters, t_final, rtol, atol,
                          method="RK45"):
    """The same PID cascade around the exact-Coulomb (stick-slip) plant of
    BallbotPlantStickSlip, hand-written for solve_ivp: per plane a mode
    (+1 / -1 slipping, 0 stuck), switched at terminal events (a slip stops
    when thetadot reaches 0; a stiction breaks when the friction the locked
    joint needs reaches D_c), integration restarted after each switch.
    Returns ((t, x), steps, mode switches)."""
    p = parameters
    control = _cascade(plan, gains)
    modes = [STICK, STICK]

    def needed(t, y, i):
        return stuck_motion(p, y[6 * i:6 * i + 4], control(t, y, i)[0])[1]

    def acceleration(i, x, tau):
        if modes[i] == STICK:
            return 0.0, stuck_motion(p, x, tau)[0]
        return dynamics.generalized_acceleration(
            p, x[:2], x[2:], tau - p.D_c * modes[i], "viscous")
    rhs = _loop_rhs(control, acceleration)

    def make_event(i):
        def event(t, y):
            if modes[i] == STICK:
                return p.D_c - abs(needed(t, y, i))
            return modes[i] * y[6 * i + 2]
        event.terminal, event.direction = True, -1
        return event

    def at_rest(t, y, i):
        n = needed(t, y, i)
        return STICK if abs(n) <= p.D_c else float(np.sign(n))

    events = [make_event(0), make_event(1)]
    t, y = 0.0, np.zeros(12)
    modes[:] = [at_rest(t, y, i) for i in range(2)]
    times, states, steps, switches = [np.zeros(1)], [y[:, None]], 0, 0
    while t < t_final:
        solution = solve_ivp(rhs, (t, t_final), y, method=method, rtol=rtol,
                             atol=atol, events=events)
        if solution.status < 0:
            raise RuntimeError(solution.message)
        steps += solution.t.size - 1
        times.append(solution.t[1:])
        states.append(solution.y[:, 1:])
        t, y = solution.t[-1], solution.y[:, -1].copy()
        for i in range(2):
            if solution.status == 1 and solution.t_events[i].size:
                switches += 1
                t, y = solution.t_events[i][0], solution.y_events[i][0].copy()
                if modes[i] == STICK:
                    modes[i] = float(np.sign(needed(t, y, i)))
                else:
                    y[6 * i + 2] = 0.0
                    modes[i] = at_rest(t, y, i)
    t, y = np.concatenate(times), np.concatenate(states, axis=1)
    return (t, p.r * (y[0] + y[1])), steps, switches


def _errors(path, reference, tf):
    """(max |x - x_ref| for t <= tf, |x(end) - x_ref(end)|) in mm, plane
    x, with the reference interpolated at the run's own sample times."""
    t, x = path
    x_ref = np.interp(t, *reference)
    during = t <= tf
    return (1e3 * np.max(np.abs(x - x_ref)[during]),
            1e3 * abs(x[-1] - reference[1][-1]))


def _drake_path(result):
    x, _ = result.floor_position("x")
    return result.times["x"], x


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    t_final = plan.tf + 8.0
    gains = ControllerGains()
    references = {}
    for model, integrator, accuracy in (("smoothed", "runge_kutta5", 1e-10),
                                        ("stick-slip", "runge_kutta3", 1e-9)):
        references[model] = _drake_path(simulate(
            build_closed_loop(plan, plant=PLANTS[model]), t_final=t_final,
            accuracy=accuracy, integrator=integrator, max_step=0.01))
    rows = []  # (model, name, wall, steps, move error, final error)
    for model, plant, integrator, accuracy, max_step in DRAKE_ROWS:
        loop = build_closed_loop(plan, plant=plant)

        def run(loop=loop, integrator=integrator, accuracy=accuracy,
                max_step=max_step):
            return simulate(loop, t_final=t_final, accuracy=accuracy,
                            integrator=integrator, max_step=max_step)
        wall, result = median_time(run, args.repeats)
        label = "Python plant, " if plant == "python" else ""
        rows.append(("Drake", model, f"{label}{INTEGRATOR_NAMES[integrator]}"
                     f" {accuracy:g}, max step {max_step:g}", wall,
                     result.metrics["integrator_steps"],
                     *_errors(_drake_path(result), references[model],
                              plan.tf)))
    for model, method, rtol in SCIPY_ROWS:
        loop = scipy_closed_loop if model == "smoothed" else \
            scipy_stick_slip_loop
        wall, output = median_time(
            lambda loop=loop, method=method, rtol=rtol: loop(
                plan, gains, p, t_final, rtol=rtol, atol=rtol * 1e-3,
                method=method), args.repeats)
        path, steps = output[0], output[1]
        rows.append(("scipy", model, f"solve_ivp {method} rtol {rtol:g}",
                     wall, steps, *_errors(path, references[model], plan.tf)))
    print(f"3D (0,0)->(1,1) m closed loop, {t_final:.1f} s simulated, "
          f"Coulomb friction, PID cascade; errors in mm against the same "
          f"model at 1e-10 (smoothed sgn) / 1e-9 (stick-slip)")
    print(f"{'':6s} {'friction model':11s} {'integration':42s} "
          f"{'wall [s]':>8s} {'x real':>7s} {'steps':>6s} {'move err':>9s} "
          f"{'final err':>9s}  {'vs scipy at least as accurate':s}")
    for tool, model, name, wall, steps, move, final in rows:
        versus = ""
        if tool == "Drake":
            rivals = [r for r in rows if r[0] == "scipy" and r[1] == model
                      and r[5] <= move]
            if rivals:
                best = min(rivals, key=lambda r: r[3])
                versus = f"{best[3] / wall:5.2f}x ({best[2]})"
            else:
                versus = "(no scipy row as accurate)"
        print(f"{tool:6s} {model:11s} {name:42s} {wall:8.3f} "
              f"{t_final / wall:7.0f} {steps:6d} {move:9.4f} {final:9.4f}  "
              f"{versus}")
    print("x real: times faster than real time; the last column is the "
          "fastest scipy row of the same friction model whose move error "
          "is no larger, over this row's wall time (> 1: Drake faster).")


PLANTS = {"smoothed": "symbolic", "stick-slip": "stick_slip"}
INTEGRATOR_NAMES = {"radau3": "Radau3", "runge_kutta3": "RK3",
                    "implicit_euler": "implicit Euler"}
# (friction model, plant, integrator, accuracy, max step [s])
DRAKE_ROWS = (
    ("smoothed", "symbolic", "implicit_euler", 1e-2, 1.0),
    ("smoothed", "symbolic", "radau3", 1e-2, 1.0),
    ("smoothed", "symbolic", "radau3", 1e-2, 0.2),
    ("smoothed", "symbolic", "radau3", 1e-2, 0.1),
    ("smoothed", "symbolic", "radau3", 1e-3, 1.0),
    # simulate()'s defaults, which the CLI and the diagrams/ scripts use.
    ("smoothed", "symbolic", "radau3", 1e-5, 0.1),
    ("smoothed", "symbolic", "runge_kutta3", 1e-5, 0.1),
    ("smoothed", "python", "radau3", 1e-2, 1.0),
    ("stick-slip", "stick_slip", "radau3", 1e-2, 1.0),
    ("stick-slip", "stick_slip", "runge_kutta3", 1e-2, 1.0),
    ("stick-slip", "stick_slip", "runge_kutta3", 1e-2, 0.1),
    ("stick-slip", "stick_slip", "runge_kutta3", 1e-3, 1.0),
)
# (friction model, solve_ivp method, rtol); atol = rtol / 1000.
SCIPY_ROWS = (
    ("smoothed", "LSODA", 1e-1),
    ("smoothed", "LSODA", 1e-2),
    ("smoothed", "LSODA", 1e-3),
    ("smoothed", "Radau", 1e-2),
    ("smoothed", "RK45", 1e-5),
    ("stick-slip", "RK45", 1e-2),
    ("stick-slip", "LSODA", 1e-2),
    ("stick-slip", "LSODA", 1e-3),
    ("stick-slip", "RK45", 1e-3),
)


if __name__ == "__main__":
    main()
