"""Simulation benchmark: the 3D (0, 0) -> (1, 1) m closed loop (PID
cascade, Coulomb friction on, Table I) in Drake's Simulator, against the
same closed loop written as one scipy.integrate.solve_ivp right-hand side,
in one process.  Prints wall time, real-time factor, integrator steps and
the accuracy of each (against the same model integrated at 1e-10 / 1e-9:
the largest floor-path error during the planned move and the final
error), and the speed ratios.

    python benchmarks/simulation.py [--repeats N]
"""

import argparse

import numpy as np

from scipy.integrate import solve_ivp

from _timing import median_time
from ballbot_drake import BallbotParameters, dynamics
from ballbot_drake.closed_loop import build_closed_loop, simulate
from ballbot_drake.controllers import ControllerGains
from ballbot_drake.planning import plan_static_move_3d


def scipy_closed_loop(plan, gains, parameters, t_final, rtol, atol,
                      method="RK45"):
    """The PID cascade of build_closed_loop (tracking on, no feedforward)
    as one hand-written right-hand side: per plane [theta, phi, thetadot,
    phidot, z_b, z_t] with z_b = int(phi_d - phi), z_t = int(theta_p -
    theta)."""
    p, g = parameters, gains
    bodies = {pl: plan.planes[pl].body_trajectory() for pl in ("x", "y")}
    body_rates = {pl: bodies[pl].MakeDerivative(1) for pl in ("x", "y")}
    balls = {pl: plan.planes[pl].ball for pl in ("x", "y")}
    end = plan.tf
    limit = g.compensation_limit

    def rhs(t, y):
        out = np.empty(12)
        for i, pl in enumerate(("x", "y")):
            theta, phi, thetadot, phidot, z_b, z_t = y[6 * i:6 * i + 6]
            phi_p = bodies[pl].value(t)[0, 0]
            phidot_p = body_rates[pl].value(t)[0, 0] if t <= end else 0.0
            theta_p, thetadot_p = balls[pl].value(t)[:, 0]
            if t > end:
                thetadot_p = 0.0
            e = theta_p - theta
            u_t = g.track_kp * e + g.track_ki * z_t + g.track_kd * (
                thetadot_p - thetadot)
            phi_c = min(max(u_t, -limit), limit)
            phi_d = phi_p + phi_c
            tau = (g.balance_kp * (phi - phi_d) - g.balance_ki * z_b
                   + g.balance_kd * (phidot - phidot_p))
            qdd = dynamics.generalized_acceleration(
                p, (theta, phi), (thetadot, phidot), tau, "coulomb")
            out[6 * i:6 * i + 6] = [thetadot, phidot, qdd[0], qdd[1],
                                    phi_d - phi, e]
        return out

    solution = solve_ivp(rhs, (0.0, t_final), np.zeros(12), method=method,
                         rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(solution.message)
    y = solution.y
    return (solution.t, p.r * (y[0] + y[1])), solution.t.size - 1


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
    for plant, integrator, accuracy in (("symbolic", "runge_kutta5", 1e-10),
                                        ("stick_slip", "runge_kutta3", 1e-9)):
        references[plant] = _drake_path(simulate(
            build_closed_loop(plan, plant=plant), t_final=t_final,
            accuracy=accuracy, integrator=integrator, max_step=0.01))
    rows = []
    drake_rows = (
        ("Drake, symbolic plant (smoothed sgn), Radau3 1e-2", "symbolic",
         "radau3", 1e-2, 1.0),
        ("Drake, symbolic plant (smoothed sgn), RK3 1e-5", "symbolic",
         "runge_kutta3", 1e-5, 0.1),
        ("Drake, Python LeafSystem plant, Radau3 1e-2", "python", "radau3",
         1e-2, 1.0),
        ("Drake, stick-slip plant (exact Coulomb), Radau3 1e-2",
         "stick_slip", "radau3", 1e-2, 1.0),
        ("Drake, stick-slip plant (exact Coulomb), RK3 1e-3", "stick_slip",
         "runge_kutta3", 1e-3, 1.0))
    for name, plant, integrator, accuracy, max_step in drake_rows:
        loop = build_closed_loop(plan, plant=plant)

        def run(loop=loop, integrator=integrator, accuracy=accuracy,
                max_step=max_step):
            return simulate(loop, t_final=t_final, accuracy=accuracy,
                            integrator=integrator, max_step=max_step)
        wall, result = median_time(run, args.repeats)
        reference = references["stick_slip" if plant == "stick_slip"
                               else "symbolic"]
        rows.append((name, wall, result.metrics["integrator_steps"],
                     *_errors(_drake_path(result), reference, plan.tf)))
    for method, rtol in (("LSODA", 1e-2), ("LSODA", 1e-3), ("RK45", 1e-5)):
        wall, (path, steps) = median_time(
            lambda method=method, rtol=rtol: scipy_closed_loop(
                plan, gains, p, t_final, rtol=rtol, atol=rtol * 1e-3,
                method=method), args.repeats)
        rows.append((f"scipy solve_ivp {method} rtol {rtol:g}, hand-written "
                     f"RHS", wall, steps,
                     *_errors(path, references["symbolic"], plan.tf)))
    print(f"3D (0,0)->(1,1) m closed loop, {t_final:.1f} s simulated, "
          f"Coulomb friction, PID cascade; errors in mm against the same "
          f"model at 1e-10 (smoothed) / 1e-9 (stick-slip)")
    print(f"{'implementation':54s} {'wall [s]':>9s} {'x real time':>12s} "
          f"{'steps':>7s} {'move err':>9s} {'final err':>9s}")
    for name, wall, steps, move, final in rows:
        print(f"{name:54s} {wall:9.3f} {t_final / wall:12.1f} {steps:7d} "
              f"{move:9.4f} {final:9.4f}")
    drake = {row[0]: row[1] for row in rows[:len(drake_rows)]}
    scipy = {row[0]: row[1] for row in rows[len(drake_rows):]}
    smooth = drake[drake_rows[0][0]]
    best_scipy = min(scipy.values())
    print(f"best scipy / Drake smoothed Radau3: {best_scipy / smooth:.2f}x; "
          f"best scipy / Drake stick-slip Radau3: "
          f"{best_scipy / drake[drake_rows[3][0]]:.2f}x")


if __name__ == "__main__":
    main()
