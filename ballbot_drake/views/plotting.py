"""Figures in the style of the paper's (matplotlib, Agg backend, units on
every axis).  Each function returns the Figure; save_figure writes it."""

from pathlib import Path

import numpy as np

from ballbot_drake.model import PLANES
from ballbot_drake.model.files import write_file
from ballbot_drake.simulation.runs import as_list, made_by, run_labels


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
def _runs(runs, labels):
    """(runs as a list, a label per run: None for one run without
    labels, else the labels or runs.run_labels of their configs)."""
    runs = as_list(runs)
    if not runs:
        raise ValueError("no runs to plot")
    if labels is None:
        labels = [None] if len(runs) == 1 else run_labels(
            [run.config for run in runs])
    if len(labels) != len(runs):
        raise ValueError(f"{len(labels)} labels for {len(runs)} runs")
    return runs, list(labels)


def _name(label, what, main=False):
    """A curve's legend entry: ``what`` for one unlabelled run; else the
    run's label on its ``main`` curve only (_styles says what each line
    style is)."""
    if label is None:
        return what
    return label if main else "_nolegend_"


def _palette(k, label):
    """role -> colour of run k's curves: the run's colour; for one
    unlabelled run, one colour per role (a cycle index, or a colour) so
    its curves stand apart."""
    if label is not None:
        return lambda role: f"C{k}"
    return lambda role: role if isinstance(role, str) else f"C{role}"


def _styles(axes, labels, styles):
    """With labelled runs, grey legend entries [(style, what)] on every
    axis with curves, saying what each line style shows."""
    if labels[0] is None:
        return
    for a in np.ravel(axes):
        if a.lines:
            for style, what in styles:
                a.plot([], [], style, color="grey", label=what)


def _figure(runs, rows, ax, title):
    """(figure, planes, axes[row, plane column]): new axes per plane of
    the runs (titled with made_by) or the given ``ax`` (one Axes, or
    rows x planes of them)."""
    plt = pyplot()
    planes = [p for p in PLANES if any(p in run.states for run in runs)]
    if ax is None:
        fig, axes = plt.subplots(
            rows, len(planes), squeeze=False, sharex="col",
            figsize=(6 * len(planes), 3.8 * rows), layout="constrained")
        fig.suptitle(f"{title}\n{made_by(runs)}")
    else:
        axes = np.asarray(ax, dtype=object).reshape(rows, len(planes))
        fig = axes.flat[0].figure
    for column, plane in enumerate(planes):
        axes[0, column].set_title(_PLANE_LABEL[plane])
        axes[-1, column].set_xlabel("time [s]")
        for a in axes[:, column]:
            a.grid(True, alpha=0.3)
    return fig, planes, axes


def _legend(axes):
    for a in np.ravel(axes):
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)


def _degrees(run, plane, signal):
    t, values = run.logs[plane][signal]
    return t, np.degrees(values[0])


def plot_compensation(runs, *, ax=None, labels=None):
    """Fig. 7: the desired body angle phi_d = phi_p + phi_c and the
    feedback compensation phi_c, per plane, of one run or several
    (a controller without a tracking PID, e.g. the LQR, has only phi_p:
    the title says so)."""
    runs, labels = _runs(runs, labels)
    has_compensation = all("phi_compensation" in logs for run in runs
                           for logs in run.logs.values())
    fig, planes, axes = _figure(
        runs, 1, ax,
        "Desired body angle with feedback compensation (paper Fig. 7)"
        if has_compensation else
        "Planned body angle phi_p (no tracking PID, so no phi_c)")
    styles = ((":", "planned phi_p", "phi_plan"),
              ("--", "desired phi_d", "phi_desired"),
              ("-", "compensation phi_c", "phi_compensation"))
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = _palette(k, label)
        for column, plane in enumerate(planes):
            if plane not in run.logs:
                continue
            for i, (style, what, signal) in enumerate(styles):
                if signal in run.logs[plane]:
                    axes[0, column].plot(
                        *_degrees(run, plane, signal), style, color=c(i),
                        label=_name(label, what, signal == "phi_plan"))
            axes[0, column].set_ylabel("angle [deg]")
    _styles(axes, labels, [s[:2] for s in styles])
    _legend(axes)
    return fig


def plot_body_tracking(runs, *, ax=None, labels=None,
                       title="Body-angle tracking (paper Fig. 8)"):
    """Fig. 8: the body angle phi (solid) against what the balancing
    controller was commanded (dashed): phi_d (the tracking PID's phi_p +
    phi_c) when logged, else the plan's phi_p (which an open-loop or LQR
    run only plans); one run or several."""
    runs, labels = _runs(runs, labels)
    fig, planes, axes = _figure(runs, 1, ax, title)
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = _palette(k, label)
        for column, plane in enumerate(planes):
            if plane not in run.logs:
                continue
            a = axes[0, column]
            desired = "phi_desired" if "phi_desired" in run.logs[plane] \
                else "phi_plan"
            a.plot(*_degrees(run, plane, desired), "--", color=c(0),
                   label=_name(label, "commanded phi_d" if desired ==
                               "phi_desired" else "planned phi_p"))
            a.plot(run.times[plane], np.degrees(run.states[plane][1]),
                   color=c(1), label=_name(label, "actual phi", True))
            a.set_ylabel("body angle [deg]")
    _styles(axes, labels, (("--", "commanded (or planned)"),
                           ("-", "actual phi")))
    _legend(axes)
    return fig


def plot_ball_tracking(runs, *, ax=None, labels=None):
    """Fig. 9: the ball angle (solid) against the planned theta_p
    (dashed), and below the floor error r (theta - theta_p) in mm; one
    run or several (``ax``: 2 x planes Axes)."""
    runs, labels = _runs(runs, labels)
    fig, planes, axes = _figure(runs, 2, ax,
                                "Ball-angle tracking (paper Fig. 9)")
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = _palette(k, label)
        for column, plane in enumerate(planes):
            if plane not in run.logs:
                continue
            t, plan = run.logs[plane]["theta_plan"]
            theta = run.states[plane][0]
            axes[0, column].plot(t, plan[0], "--", color=c(0),
                                 label=_name(label, "planned theta_p"))
            axes[0, column].plot(t, theta, color=c(1),
                                 label=_name(label, "actual theta", True))
            axes[1, column].plot(t, 1e3 * run.r * (theta - plan[0]),
                                 color=c("k"), label=_name(label, "_", 1))
            axes[0, column].set_ylabel("ball angle [rad]")
            axes[1, column].set_ylabel("floor error r (theta - theta_p) "
                                       "[mm]")
    _styles(axes[:1], labels, (("--", "planned theta_p"),
                               ("-", "actual theta")))
    _legend(axes)
    return fig


def plot_floor_path(runs, *, ax=None, labels=None, title=None,
                    target=None):
    """Fig. 10: the ball's path on the floor, planned r (theta_p + phi_p)
    (dashed) and actual (solid), start (circle) and end (cross) marked,
    each run's distance from ``target`` (default: its goal_m, the plan's
    end) in the legend; one run or several.  Runs in one plane are drawn
    as x(t), since their floor path is a line."""
    runs, labels = _runs(runs, labels)
    plt = pyplot()
    planes = [p for p in PLANES if any(p in run.states for run in runs)]
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 5) if len(planes) == 2
                               else (7, 4))
        ax.set_title(f"{title or 'Trajectory on the floor (paper Fig. 10)'}"
                     f"\n{made_by(runs)}")
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = _palette(k, label)
        t = run.times[next(iter(run.states))]
        actual, planned = [], []
        for plane in planes:
            logs = run.logs.get(plane)
            actual.append(run.floor_position(plane)[0] if logs else
                          np.zeros_like(t))
            planned.append(run.r * (logs["theta_plan"][1][0] + logs[
                "phi_plan"][1][0]) if logs else np.zeros_like(t))
        goal = np.asarray(run.goal_m if target is None else target,
                          dtype=float)[[PLANES.index(p) for p in planes]]
        end = np.array([a[-1] for a in actual])
        error = f"{1e3 * np.linalg.norm(end - goal):.1f} mm from the goal"
        if run.metrics.get("fell"):
            error += f" (fell at t = {run.metrics['fell_at_s']:.2f} s)"
        xs, ps = (actual, planned) if len(planes) == 2 else \
            ([t, actual[0]], [t, planned[0]])
        ax.plot(ps[0], ps[1], "--", color=c(0),
                label=_name(label, "planned"))
        ax.plot(xs[0], xs[1], color=c(1), label=_name(
            label, "actual") if label is None else f"{label}, {error}")
        ax.plot([xs[0][0]], [xs[1][0]], "o", color=c(2),
                label=_name(label, "start"))
        ax.plot([xs[0][-1]], [xs[1][-1]], "x", color=c(3), ms=9,
                label=_name(label, f"end, {error}"))
    if len(planes) == 2:
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{planes[0]} [m]")
    ax.grid(True, alpha=0.3)
    _styles(ax, labels, (("--", "planned"), ("-", "actual"),
                         ("o", "start"), ("x", "end")))
    ax.legend(fontsize=8)
    return ax.figure


def plot_torque(runs, *, ax=None, labels=None):
    """The motor torque per plane, of one run or several."""
    runs, labels = _runs(runs, labels)
    fig, planes, axes = _figure(runs, 1, ax, "Motor torque")
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = _palette(k, label)
        for column, plane in enumerate(planes):
            if plane in run.torques:
                axes[0, column].plot(run.times[plane], run.torques[plane],
                                     color=c(0),
                                     label=_name(label, "_", True))
            axes[0, column].set_ylabel("torque [N m]")
    _legend(axes)
    return fig


#: The figures write_closed_loop_figures writes: file stem -> function.
CLOSED_LOOP_FIGURES = {
    "fig7_compensation": plot_compensation,
    "fig8_body_tracking": plot_body_tracking,
    "fig9_ball_tracking": plot_ball_tracking,
    "fig10_floor_path": plot_floor_path,
    "torque": plot_torque,
}


def write_closed_loop_figures(runs, directory, prefix="", labels=None,
                              names=CLOSED_LOOP_FIGURES):
    """Writes Fig. 7-10 and the torque (``names``: a subset of
    CLOSED_LOOP_FIGURES) of one run or several as PNGs; returns the
    paths."""
    directory = Path(directory)
    return [save_figure(CLOSED_LOOP_FIGURES[name](runs, labels=labels),
                        directory / f"{prefix}{name}.png")
            for name in names]


def plot_bode(models, omega=None, title="Loop gains L(j omega)"):
    """Bode plot of loop gains L = -G of broken loops: models = {label:
    LinearModel}.  The phase is unwrapped and put in the branch where it
    crosses -180 deg at the phase crossovers; the gain crossovers (phase
    margin) and phase crossovers (gain margins) are marked with bars and
    their values listed in the legend (below the axes, so no label sits
    on another)."""
    from ballbot_drake.analysis import loop_gain, margins
    plt = pyplot()
    omega = np.logspace(-2, 3, 2000) if omega is None else omega
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(7.5, 7.5), sharex=True,
                                     layout="constrained")
    for i, (label, model) in enumerate(models.items()):
        color = f"C{i}"
        L = loop_gain(model, omega)
        m = margins(model)
        gms = ", ".join(f"{k:.3g} at {w:.3g} rad/s"
                        for w, k in m.gain_margins) or "none"
        pms = ", ".join(f"{pm:.1f} deg at {w:.3g} rad/s"
                        for w, pm in m.phase_margins_deg) or "none"
        mag.semilogx(omega, 20 * np.log10(np.abs(L)), color=color,
                     label=f"{label}\n    GM k = {gms}; PM {pms}")
        degrees = np.degrees(np.unwrap(np.angle(L)))
        # The branch where the phase sits in (-360, 0] at the first gain
        # crossover (or the first sample).
        w_ref = m.phase_margins_deg[0][0] if m.phase_margins_deg else \
            omega[0]
        ref = np.interp(np.log(w_ref), np.log(omega), degrees)
        degrees -= 360.0 * np.ceil(ref / 360.0)
        phase.semilogx(omega, degrees, color=color)
        for w_c, pm in m.phase_margins_deg:
            phase.plot([w_c, w_c], [-180.0, -180.0 + pm], color=color,
                       lw=2.5)
        for w_g, k in m.gain_margins:
            # |L(j w_g)| = 1 / k: the bar spans 0 dB to the curve.
            mag.plot([w_g, w_g], [0.0, -20 * np.log10(k)], color=color,
                     lw=2.5)
    mag.axhline(0.0, color="grey", lw=0.8)
    phase.axhline(-180.0, color="grey", lw=0.8)
    mag.set_ylabel("|L| [dB]")
    phase.set_ylabel("phase of L [deg]")
    phase.set_xlabel("frequency [rad/s]")
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(*mag.get_legend_handles_labels(), loc="outside lower "
               "center", fontsize=8)
    fig.suptitle(title + ":\ngain margins (k at -180 deg, bars on |L|) and "
                 "phase margins (bars on the phase)")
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
