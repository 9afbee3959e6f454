"""Figures in the style of the paper's (matplotlib, Agg backend, units on
every axis).  Each function returns the Figure; save_figure writes it."""

from pathlib import Path

import numpy as np


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, filename):
    filename = Path(filename)
    filename.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(filename, dpi=110, bbox_inches="tight")
    pyplot().close(fig)
    return filename


def plot_static_plan(plan, title="Planned trajectories (paper Fig. 6)"):
    """Fig. 6: (a) the planned body angle phi_p, (b) the ball angle
    theta_p from the dynamic constraint, of a StaticPlan or PlanarPlan."""
    plt = pyplot()
    plane = getattr(plan, "plane", plan)
    t = np.linspace(plane.t0, plane.tf, 2001)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].plot(t, np.degrees(plane.body.value(t)))
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("body angle phi_p [deg]")
    axes[0].set_title("(a) planned body angle")
    axes[1].plot(t, plane.ball.vector_values(t)[0])
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("ball angle theta_p [rad]")
    axes[1].set_title("(b) planned ball angle (Eq. 11)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    return fig


def plot_waypoint_plan(plan, waypoints=None,
                       title="Piecewise plan (paper Fig. 11-12)"):
    """Fig. 11-12: the planned floor path and each plane's body and ball
    angles of a WaypointPlan."""
    plt = pyplot()
    t = np.linspace(plan.t0, plan.tf, 2001)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    path = plan.floor_path(t)
    axes[0].plot(path[0], path[1], label="planned")
    if waypoints is not None:
        axes[0].plot([0] + [w.position[0] for w in waypoints],
                     [0] + [w.position[1] for w in waypoints], "o",
                     label="configurations")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_aspect("equal")
    axes[0].legend()
    axes[0].set_title("floor path")
    for plane, style in (("x", "-"), ("y", "--")):
        body = plan.body_trajectory(plane)
        ball = plan.ball_trajectory(plane)
        axes[1].plot(t, np.degrees(body.vector_values(t)[0]), style,
                     label=f"phi_{plane}")
        axes[2].plot(t, ball.vector_values(t)[0], style,
                     label=f"theta_{plane}")
    for segment in plan.segments[:-1]:
        for ax in axes[1:]:
            ax.axvline(segment.tf, color="grey", lw=0.5)
    axes[1].set_ylabel("planned body angle [deg]")
    axes[2].set_ylabel("planned ball angle [rad]")
    for ax in axes[1:]:
        ax.set_xlabel("time [s]")
        ax.legend()
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    return fig


_PLANE_LABEL = {"x": "x (pitch plane)", "y": "y (roll plane)"}


def _plane_axes(plt, result, title):
    planes = list(result.states)
    fig, axes = plt.subplots(1, len(planes), figsize=(6 * len(planes), 3.8),
                             squeeze=False)
    fig.suptitle(title)
    return fig, dict(zip(planes, axes[0]))


def plot_compensation(result):
    """Fig. 7: the desired body angle phi_d = phi_p + phi_c and the
    feedback compensation phi_c, per plane."""
    plt = pyplot()
    fig, axes = _plane_axes(plt, result, "Desired body angle with feedback "
                            "compensation (paper Fig. 7)")
    for plane, ax in axes.items():
        logs = result.logs[plane]
        t, plan = logs["phi_plan"]
        ax.plot(t, np.degrees(plan[0]), label="planned phi_p")
        if "phi_desired" in logs:
            t, desired = logs["phi_desired"]
            ax.plot(t, np.degrees(desired[0]), label="desired phi_d")
        if "phi_compensation" in logs:
            t, comp = logs["phi_compensation"]
            ax.plot(t, np.degrees(comp[0]), label="compensation phi_c")
        ax.set_title(_PLANE_LABEL[plane])
        ax.set_xlabel("time [s]")
        ax.set_ylabel("angle [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    return fig


def _plot_tracking(result, title, desired, actual, ylabel):
    """Per plane: a desired signal (times, values) dashed against the
    actual one."""
    plt = pyplot()
    fig, axes = _plane_axes(plt, result, title)
    for plane, ax in axes.items():
        (t_d, v_d, label_d), (t_a, v_a, label_a) = desired(plane), \
            actual(plane)
        ax.plot(t_d, v_d, "--", label=label_d)
        ax.plot(t_a, v_a, label=label_a)
        ax.set_title(_PLANE_LABEL[plane])
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend()
    return fig


def plot_body_tracking(result):
    """Fig. 8: the balancing controller tracking the desired body angle."""
    def desired(plane):
        logs = result.logs[plane]
        t, values = logs["phi_desired" if "phi_desired" in logs
                         else "phi_plan"]
        return t, np.degrees(values[0]), "desired"

    def actual(plane):
        return (result.times[plane], np.degrees(result.states[plane][1]),
                "actual phi")
    return _plot_tracking(result, "Body-angle tracking (paper Fig. 8)",
                          desired, actual, "body angle [deg]")


def plot_ball_tracking(result):
    """Fig. 9: the ball angle against the planned theta_p."""
    def desired(plane):
        t, values = result.logs[plane]["theta_plan"]
        return t, values[0], "planned theta_p"

    def actual(plane):
        return result.times[plane], result.states[plane][0], "actual theta"
    return _plot_tracking(result, "Ball-angle tracking (paper Fig. 9)",
                          desired, actual, "ball angle [rad]")


def plot_floor_path(result, plan=None):
    """Fig. 10: the ball's path on the floor, planned and actual."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    x, _ = result.floor_position("x") if "x" in result.states else (
        None, None)
    if "y" in result.states:
        y, _ = result.floor_position("y")
    else:
        y = np.zeros_like(x)
    if plan is not None and hasattr(plan, "floor_path"):
        t = np.linspace(plan.t0, plan.tf, 1000)
        planned = plan.floor_path(t)
        ax.plot(planned[0], planned[1], "--", label="planned")
    ax.plot(x, y, label="actual")
    ax.plot([x[0]], [y[0]], "o", label="start")
    ax.plot([x[-1]], [y[-1]], "x", label="end")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("Trajectory on the floor (paper Fig. 10)")
    return fig


def plot_torque(result):
    """The motor torque per plane."""
    plt = pyplot()
    fig, axes = _plane_axes(plt, result, "Motor torque")
    for plane, ax in axes.items():
        ax.plot(result.times[plane], result.torques[plane])
        ax.set_title(_PLANE_LABEL[plane])
        ax.set_xlabel("time [s]")
        ax.set_ylabel("torque [N m]")
        ax.grid(True, alpha=0.3)
    return fig


def write_closed_loop_figures(result, plan, directory, prefix=""):
    """Writes Fig. 7-10 (and the torque) as PNGs; returns the paths."""
    directory = Path(directory)
    figures = {
        "fig7_compensation": plot_compensation(result),
        "fig8_body_tracking": plot_body_tracking(result),
        "fig9_ball_tracking": plot_ball_tracking(result),
        "fig10_floor_path": plot_floor_path(result, plan),
        "torque": plot_torque(result),
    }
    return [save_figure(fig, directory / f"{prefix}{name}.png")
            for name, fig in figures.items()]


def plot_bode(models, omega=None, title="Loop gains L(j omega)"):
    """Bode plot of loop gains L = -G of broken loops:
    models = {label: LinearModel}."""
    from ballbot_drake.analysis import loop_gain
    plt = pyplot()
    omega = np.logspace(-2, 3, 2000) if omega is None else omega
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for label, model in models.items():
        L = loop_gain(model, omega)
        mag.semilogx(omega, 20 * np.log10(np.abs(L)), label=label)
        # Unwrapped, shifted by whole turns to start in (-360, 0] deg.
        degrees = np.degrees(np.unwrap(np.angle(L)))
        degrees -= 360.0 * np.ceil(degrees[0] / 360.0)
        phase.semilogx(omega, degrees, label=label)
    mag.axhline(0.0, color="grey", lw=0.5)
    for line in (-540.0, -180.0, 180.0):
        phase.axhline(line, color="grey", lw=0.5)
    mag.set_ylabel("|L| [dB]")
    phase.set_ylabel("phase of L [deg]")
    phase.set_xlabel("frequency [rad/s]")
    mag.legend()
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    return fig


def plot_root_locus(model, gains=None, title="Root locus of the loop gain"):
    """Closed-loop eigenvalues as the loop gain is scaled by k."""
    from ballbot_drake.analysis import closed_loop_with_gain
    plt = pyplot()
    gains = np.logspace(-2, 1, 400) if gains is None else gains
    fig, ax = plt.subplots(figsize=(6.5, 5))
    eig = np.array([np.linalg.eigvals(closed_loop_with_gain(model, k))
                    for k in gains])
    for column in eig.T:
        ax.scatter(column.real, column.imag, c=np.log10(gains), s=3,
                   cmap="viridis")
    nominal = np.linalg.eigvals(closed_loop_with_gain(model, 1.0))
    ax.plot(nominal.real, nominal.imag, "rx", label="k = 1")
    ax.axvline(0.0, color="grey", lw=0.5)
    ax.set_xlabel("Re [1/s]")
    ax.set_ylabel("Im [1/s]")
    ax.set_xlim(-60, 10)
    ax.legend()
    ax.grid(True, alpha=0.3)
    ax.set_title(title + " (colour: log10 k)")
    return fig


def plot_region_of_attraction(phi_deg, phidot_deg_s, recovered,
                              certificate=None,
                              title="Region of attraction of balancing"):
    """The simulated grid (recovered or not) and, if given, the (phi,
    phidot) slice of a LyapunovCertificate's sublevel set."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 5))
    P, R = np.meshgrid(phi_deg, phidot_deg_s, indexing="ij")
    ax.scatter(P[recovered], R[recovered], c="tab:green", s=14,
               label="recovered (simulation)")
    ax.scatter(P[~recovered], R[~recovered], c="tab:red", s=14, marker="x",
               label="fell or not settled")
    if certificate is not None:
        S = certificate.S[np.ix_([1, 3], [1, 3])]
        angles = np.linspace(0, 2 * np.pi, 400)
        circle = np.vstack([np.cos(angles), np.sin(angles)])
        L = np.linalg.cholesky(S)
        ellipse = np.linalg.solve(L.T, circle) * np.sqrt(certificate.rho)
        ax.plot(np.degrees(ellipse[0]), np.degrees(ellipse[1]), "b-",
                label="certified V <= rho (LQR, sampled)")
    ax.set_xlabel("initial lean phi [deg]")
    ax.set_ylabel("initial lean rate [deg/s]")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    return fig
