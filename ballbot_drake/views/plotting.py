"""Figures in the style of the paper's (matplotlib, Agg backend, units on
every axis).  Each function returns the Figure; save_figure writes it."""

from pathlib import Path

import numpy as np

from ballbot_drake.model.files import write_file


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, filename):
    """Writes a Figure as PNG (model.files.write_file: whole or not at
    all) and closes it; returns the path."""
    try:
        return write_file(filename, lambda f: fig.savefig(
            f, dpi=110, bbox_inches="tight", format="png"))
    finally:
        pyplot().close(fig)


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
    r = plane.parameters.r if hasattr(plane, "parameters") else None
    summary = f"{plane.tf - plane.t0:.2f} s, peak lean " \
        f"{np.degrees(np.max(np.abs(plane.body.value(t)))):.2f} deg"
    if r is not None:
        distance = r * (plane.ball.value(plane.tf)[0, 0]
                        - plane.ball.value(plane.t0)[0, 0])
        summary = f"{distance:.2f} m in " + summary
    fig.suptitle(f"{title}: {summary}")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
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
                             squeeze=False, layout="constrained")
    fig.suptitle(title)
    return fig, dict(zip(planes, axes[0]))


def plot_compensation(result):
    """Fig. 7: the desired body angle phi_d = phi_p + phi_c and the
    feedback compensation phi_c, per plane (a controller without a
    tracking PID, e.g. the LQR, has only phi_p: the title says so)."""
    plt = pyplot()
    has_compensation = all("phi_compensation" in logs
                           for logs in result.logs.values())
    title = ("Desired body angle with feedback compensation (paper Fig. 7)"
             if has_compensation else
             "Planned body angle phi_p (no tracking PID, so no phi_c)")
    fig, axes = _plane_axes(plt, result, title)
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


def _plot_tracking(result, title, desired, actual, ylabel, error=None):
    """Per plane: a desired signal (times, values, label) dashed against
    the actual one; with ``error`` (a scale and a label), a second row of
    axes with (actual - desired) * scale on the actual's times."""
    plt = pyplot()
    planes = list(result.states)
    rows = 1 if error is None else 2
    fig, axes = plt.subplots(rows, len(planes), squeeze=False, sharex="col",
                             figsize=(6 * len(planes), 3.8 * rows),
                             layout="constrained")
    fig.suptitle(title)
    for column, plane in enumerate(planes):
        ax = axes[0, column]
        (t_d, v_d, label_d), (t_a, v_a, label_a) = desired(plane), \
            actual(plane)
        ax.plot(t_d, v_d, "--", label=label_d)
        ax.plot(t_a, v_a, label=label_a)
        ax.set_title(_PLANE_LABEL[plane])
        ax.set_ylabel(ylabel)
        ax.legend()
        if error is not None:
            scale, label = error
            axes[1, column].plot(
                t_a, scale * (v_a - np.interp(t_a, t_d, v_d)), color="k")
            axes[1, column].set_ylabel(label)
        axes[-1, column].set_xlabel("time [s]")
        for ax in axes[:, column]:
            ax.grid(True, alpha=0.3)
    return fig


def plot_body_tracking(result, title="Body-angle tracking (paper Fig. 8)"):
    """Fig. 8: the body angle phi against what the balancing controller
    was commanded: phi_d (the tracking PID's phi_p + phi_c) when logged,
    else the plan's phi_p (which an open-loop or LQR run only plans)."""
    def desired(plane):
        logs = result.logs[plane]
        if "phi_desired" in logs:
            t, values = logs["phi_desired"]
            return t, np.degrees(values[0]), "commanded phi_d"
        t, values = logs["phi_plan"]
        return t, np.degrees(values[0]), "planned phi_p"

    def actual(plane):
        return (result.times[plane], np.degrees(result.states[plane][1]),
                "actual phi")
    return _plot_tracking(result, title, desired, actual,
                          "body angle [deg]")


def plot_ball_tracking(result):
    """Fig. 9: the ball angle against the planned theta_p."""
    def desired(plane):
        t, values = result.logs[plane]["theta_plan"]
        return t, values[0], "planned theta_p"

    def actual(plane):
        return result.times[plane], result.states[plane][0], "actual theta"
    return _plot_tracking(
        result, "Ball-angle tracking (paper Fig. 9)", desired, actual,
        "ball angle [rad]",
        error=(1e3 * result.r, "floor error r (theta - theta_p) [mm]"))


def _planned_floor(plan, times):
    """{plane: planned floor position r (theta_p + phi_p)} of a plan (any
    object with plane_trajectories(), or such a dict), at ``times``."""
    if plan is None:
        return {}
    if isinstance(plan, dict):
        planes = plan
    elif hasattr(plan, "plane_trajectories"):
        planes = plan.plane_trajectories()
    else:
        return {}
    out = {}
    for plane, trajectories in planes.items():
        t = np.clip(times, trajectories.body.start_time(),
                    trajectories.body.end_time())
        out[plane] = (trajectories.ball.vector_values(t)[0]
                      + trajectories.body.vector_values(t)[0])
    return out


def plot_floor_path(result, plan=None, title=None, target=None):
    """Fig. 10: the ball's path on the floor, planned (dashed) and actual,
    start (green circle) and end (red cross) marked, the final error to
    ``target`` (default: the plan's end) in the legend.  A move in one
    plane is drawn as x(t), since its floor path is a line."""
    plt = pyplot()
    planes = list(result.states)
    times = result.times[planes[0]]
    actual = {plane: result.floor_position(plane)[0] for plane in planes}
    planned = {plane: result.r * v for plane, v in
               _planned_floor(plan, times).items()}
    end = np.array([actual[p][-1] for p in planes])
    if target is None and planned:  # the plan's end, not its value at
        # the last sample (a run that fell ends before the plan does)
        goal = _planned_floor(plan, np.array([np.inf]))
        target = [result.r * goal[p][-1] for p in planes]
    error = None if target is None else float(np.linalg.norm(
        end - np.asarray(target, dtype=float)))
    error_label = "" if error is None else \
        f", {1e3 * error:.1f} mm from the goal"
    if result.metrics.get("fell"):
        error_label += f" (fell at t = {result.metrics['fell_at_s']:.2f} s)"
    fig, ax = plt.subplots(figsize=(6, 5) if len(planes) == 2 else (7, 4))
    if len(planes) == 2:
        xs = [actual["x"], actual["y"]]
        if planned:
            ax.plot(planned["x"], planned["y"], "--", color="tab:blue",
                    label="planned")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        plane = planes[0]
        xs = [times, actual[plane]]
        if planned:
            ax.plot(times, planned[plane], "--", color="tab:blue",
                    label="planned")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{plane} [m]")
    ax.plot(xs[0], xs[1], color="tab:orange", label="actual")
    ax.plot([xs[0][0]], [xs[1][0]], "o", color="tab:green", label="start")
    ax.plot([xs[0][-1]], [xs[1][-1]], "x", color="tab:red", ms=9,
            label="end" + error_label)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(title or "Trajectory on the floor (paper Fig. 10)")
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
    """Bode plot of loop gains L = -G of broken loops: models = {label:
    LinearModel}.  The phase is unwrapped and put in the branch where it
    crosses -180 deg at the phase crossovers; the gain crossovers (phase
    margin) and phase crossovers (gain margins) are marked."""
    from ballbot_drake.analysis import loop_gain, margins
    plt = pyplot()
    omega = np.logspace(-2, 3, 2000) if omega is None else omega
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for i, (label, model) in enumerate(models.items()):
        color = f"C{i}"
        L = loop_gain(model, omega)
        m = margins(model)
        mag.semilogx(omega, 20 * np.log10(np.abs(L)), color=color,
                     label=label)
        degrees = np.degrees(np.unwrap(np.angle(L)))
        # The branch where the phase sits in (-360, 0] at the first gain
        # crossover (or the first sample).
        w_ref = m.phase_margins_deg[0][0] if m.phase_margins_deg else \
            omega[0]
        ref = np.interp(np.log(w_ref), np.log(omega), degrees)
        degrees -= 360.0 * np.ceil(ref / 360.0)
        phase.semilogx(omega, degrees, color=color, label=label)
        for w_c, pm in m.phase_margins_deg:
            phase.plot([w_c, w_c], [-180.0, -180.0 + pm], color=color,
                       lw=2.5)
            phase.annotate(f"PM {pm:.1f} deg", (w_c, -180.0 + pm),
                           color=color, fontsize=8, xytext=(6, 4 + 11 * i),
                           textcoords="offset points")
        for w_g, k in m.gain_margins:
            # |L(j w_g)| = 1 / k: the bar spans 0 dB to the curve.
            gm = -20 * np.log10(k)
            mag.plot([w_g, w_g], [0.0, gm], color=color, lw=2.5)
            mag.annotate(f"GM k = {k:.3g}", (w_g, gm), color=color,
                         fontsize=8, xytext=(6, -12 - 11 * i),
                         textcoords="offset points")
    mag.axhline(0.0, color="grey", lw=0.8)
    phase.axhline(-180.0, color="grey", lw=0.8)
    mag.set_ylabel("|L| [dB]")
    phase.set_ylabel("phase of L [deg]")
    phase.set_xlabel("frequency [rad/s]")
    mag.legend(fontsize=8)
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title + ":\ngain margins (k at -180 deg) and phase "
                 "margins marked")
    return fig


def plot_root_locus(model, gains=None, title="Root locus of the loop gain"):
    """Closed-loop eigenvalues as the loop gain is scaled by k."""
    from ballbot_drake.analysis import closed_loop_with_gain
    plt = pyplot()
    gains = np.logspace(-2, 1, 20000) if gains is None else gains
    fig, ax = plt.subplots(figsize=(7, 5))
    eig = np.array([np.linalg.eigvals(closed_loop_with_gain(model, k))
                    for k in gains])
    points = None
    for column in eig.T:
        points = ax.scatter(column.real, column.imag, c=np.log10(gains),
                            s=1, cmap="viridis", rasterized=True)
    fig.colorbar(points, ax=ax, label="log10 k (loop gain scale)")
    nominal = np.linalg.eigvals(closed_loop_with_gain(model, 1.0))
    ax.plot(nominal.real, nominal.imag, "rx", label="k = 1")
    ax.axvline(0.0, color="grey", lw=0.5)
    ax.set_xlabel("Re [1/s]")
    ax.set_ylabel("Im [1/s]")
    ax.set_xlim(-60, 10)
    ax.legend()
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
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
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2,
              fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    return fig


def plot_final_error_histogram(errors_m, title):
    """Histogram of Monte Carlo final errors (mm), integer count ticks."""
    from matplotlib.ticker import MaxNLocator
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(1e3 * np.asarray(errors_m, dtype=float), bins=20)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("final position error [mm]")
    ax.set_ylabel("samples")
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    return fig
