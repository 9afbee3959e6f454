"""Simulation benchmark: the 3D (0, 0) -> (1, 1) m closed loop (PID
cascade, Coulomb friction on, Table I) in Drake's Simulator, against the
same closed loop written as one scipy.integrate.solve_ivp right-hand side,
in one process.  Prints wall time, real-time factor, integrator steps and
the final position of each, and the speed ratios.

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
    y = solution.y[:, -1]
    return ([p.r * (y[0] + y[1]), p.r * (y[6] + y[7])], solution.t.size - 1,
            solution.nfev)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), (1.0, 1.0))
    t_final = plan.tf + 8.0
    gains = ControllerGains()
    rows = []
    for name, kwargs in (
            ("Drake, symbolic plant, Radau3", dict(plant="symbolic",
                                                  integrator="radau3")),
            ("Drake, symbolic plant, RK3", dict(plant="symbolic",
                                               integrator="runge_kutta3")),
            ("Drake, Python LeafSystem, RK3", dict(
                plant="python", integrator="runge_kutta3")),
            ("Drake, stick-slip plant (exact Coulomb), RK3", dict(
                plant="stick_slip", integrator="runge_kutta3"))):
        loop = build_closed_loop(plan, plant=kwargs["plant"])

        def run(loop=loop, integrator=kwargs["integrator"]):
            return simulate(loop, t_final=t_final, accuracy=1e-5,
                            integrator=integrator)
        wall, result = median_time(run, args.repeats)
        m = result.metrics
        rows.append((name, wall, m["integrator_steps"],
                     m["final_position"]))
    wall, (final, steps, nfev) = median_time(lambda: scipy_closed_loop(
        plan, gains, p, t_final, rtol=1e-5, atol=1e-8), args.repeats)
    rows.append(("scipy solve_ivp RK45, hand-written RHS", wall, steps,
                 final))
    wall, (final, steps, nfev) = median_time(lambda: scipy_closed_loop(
        plan, gains, p, t_final, rtol=1e-5, atol=1e-8, method="LSODA"),
        args.repeats)
    rows.append(("scipy solve_ivp LSODA, hand-written RHS", wall, steps,
                 final))
    print(f"3D (0,0)->(1,1) m closed loop, {t_final:.1f} s simulated, "
          f"Coulomb friction, PID cascade")
    print(f"{'implementation':42s} {'wall [s]':>9s} {'x real time':>12s} "
          f"{'steps':>7s}  final (x, y) [m]")
    for name, wall, steps, final in rows:
        print(f"{name:42s} {wall:9.3f} {t_final / wall:12.1f} {steps:7d}  "
              f"({final[0]:.4f}, {final[1]:.4f})")
    best_drake = min(r[1] for r in rows[:4])
    best_scipy = min(r[1] for r in rows[4:])
    print(f"ratio best scipy / best Drake: {best_scipy / best_drake:.2f}x")


if __name__ == "__main__":
    main()
