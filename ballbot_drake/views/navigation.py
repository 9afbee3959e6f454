"""Views of navigation among walls: the map (free polygons, walls,
shrunken regions) with the planned and executed ball-centre paths, the
arc corridor beside the paper's arc, and walls in the Meshcat animation.
"""


import numpy as np

from pydrake.geometry import Box, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from ballbot_drake.views.animation import (
    local_meshcat, write_html_animation, write_static_html, page_title)
from ballbot_drake.views.plotting import pyplot

WALL_HEIGHT = 0.5   # m, in the animation
WALL_THICKNESS = 0.03


def _draw_polygon(ax, vertices, **style):
    closed = np.vstack([vertices, vertices[:1]])
    ax.fill(closed[:, 0], closed[:, 1], **style)


def draw_map(ax, free_map, route=None):
    """Free polygons (light), shrunken regions (dashed; the route's
    filled) and walls (black) on a matplotlib Axes."""
    for V in free_map.polygons:
        _draw_polygon(ax, V, color="0.92", zorder=0)
    visited = set(route.sources) if route is not None else set()
    for region in free_map.regions:
        closed = np.vstack([region.vertices, region.vertices[:1]])
        if region.source in visited:
            _draw_polygon(ax, region.vertices, color="tab:green",
                          alpha=0.12, zorder=1)
        ax.plot(closed[:, 0], closed[:, 1], "--", color="tab:green",
                lw=0.8, zorder=1)
    for p, q in free_map.walls:
        ax.plot([p[0], q[0]], [p[1], q[1]], color="k", lw=2.5, zorder=2)


def plot_navigation(navigation_plan, executed=None, metrics=None):
    """The map, the route's regions and geometric path, the planned ball
    centre and (``executed``: (n, 2) m) the executed one."""
    plt = pyplot()
    nav = navigation_plan
    fig, ax = plt.subplots(figsize=(7, 6))
    draw_map(ax, nav.free_map, nav.route)
    w = nav.route.waypoints
    ax.plot(w[:, 0], w[:, 1], ":", color="0.4", label="route (GCS)")
    planned = nav.floor_path(nav.plan.dense_times(2001))
    ax.plot(planned[0], planned[1], "--", color="tab:blue", lw=2,
            label=f"planned (min clearance "
                  f"{nav.min_wall_clearance_m:.3f} m)")
    if executed is not None:
        label = "executed"
        if metrics is not None:
            label += (f" (min clearance "
                      f"{metrics['min_wall_clearance_m']:.3f} m)")
        ax.plot(executed[:, 0], executed[:, 1], color="tab:red", lw=1.2,
                label=label)
    ax.plot(*w[0], "o", color="k", label="start")
    ax.plot(*w[-1], "*", color="k", ms=12, label="goal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{nav.free_map.name}: clearance "
                 f"{nav.free_map.clearance:g} m, move "
                 f"{nav.tf:.2f} s")
    return fig


def plot_arc_comparison(paper_plan, paper_executed, corridor_plan,
                        corridor_executed, *, radius=1.0,
                        centre=(1.0, 0.0), half_width=0.01):
    """The paper's three-configuration arc and the corridor arc: (a) the
    floor paths with the circle and the corridor, (b) each path's
    distance from the circle along the move (mm)."""
    plt = pyplot()
    c = np.asarray(centre, dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    angle = np.linspace(np.pi / 2, np.pi, 400)
    for rr, style in ((radius, "k-"), (radius - half_width, "k:"),
                      (radius + half_width, "k:")):
        axes[0].plot(c[0] + rr * np.cos(angle), c[1] + rr * np.sin(angle),
                     style, lw=0.8)
    series = (("paper arc (3 configurations)", paper_plan, paper_executed,
               "tab:orange"),
              ("corridor arc (within 1 cm)", corridor_plan,
               corridor_executed, "tab:blue"))
    for label, plan, executed, color in series:
        t = np.linspace(plan.t0, plan.tf, 2001)
        planned = plan.floor_path(t)
        axes[0].plot(planned[0], planned[1], "--", color=color,
                     label=f"{label}, planned")
        axes[0].plot(executed[:, 0], executed[:, 1], color=color, lw=0.8,
                     label=f"{label}, executed")
        deviation = np.linalg.norm(planned.T - c, axis=1) - radius
        axes[1].plot(t - plan.t0, 1e3 * deviation, "--", color=color,
                     label=f"{label}, planned")
    axes[1].axhspan(-1e3 * half_width, 1e3 * half_width, color="tab:blue",
                    alpha=0.08, label="corridor")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_aspect("equal")
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("time from the start of the move [s]")
    axes[1].set_ylabel("distance from the circle [mm]")
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle("The circular arc (0, 0) -> (1, 1) m: the paper's "
                 "Fig. 11-12 plan and the corridor plan")
    return fig


def add_walls(meshcat, free_map, *, height=WALL_HEIGHT,
              thickness=WALL_THICKNESS):
    """Draws each wall segment of ``free_map`` as a thin box in
    ``meshcat`` under /walls."""
    for i, (p, q) in enumerate(free_map.walls):
        length = float(np.linalg.norm(q - p))
        if length < 1e-9:
            continue
        middle = 0.5 * (p + q)
        yaw = float(np.arctan2(q[1] - p[1], q[0] - p[0]))
        path = f"/walls/{i}"
        meshcat.SetObject(path, Box(length, thickness, height),
                          Rgba(0.35, 0.35, 0.4, 0.8))
        meshcat.SetTransform(path, RigidTransform(
            RotationMatrix.MakeZRotation(yaw),
            [middle[0], middle[1], height / 2]))


def write_navigation_animation(result, filename, navigation_plan):
    """The Meshcat replay of write_html_animation with the map's walls:
    the replay is recorded first (it clears the scene), then the walls
    are added and the page exported again."""
    with local_meshcat() as meshcat:
        write_html_animation(result, filename, plan=navigation_plan,
                             meshcat=meshcat)
        add_walls(meshcat, navigation_plan.free_map)
        return write_static_html(meshcat, filename, page_title(result))
