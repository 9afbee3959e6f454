"""Figures in the style of the paper's (matplotlib, Agg backend, units on
every axis).  Each function returns the Figure; save_figure writes it."""

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, filename):
    filename = Path(filename)
    filename.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(filename, dpi=110, bbox_inches="tight")
    _pyplot().close(fig)
    return filename


def plot_static_plan(plan, title="Planned trajectories (paper Fig. 6)"):
    """Fig. 6: (a) the planned body angle phi_p, (b) the ball angle
    theta_p from the dynamic constraint, of a StaticPlan or PlanarPlan."""
    plt = _pyplot()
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
    plt = _pyplot()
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
