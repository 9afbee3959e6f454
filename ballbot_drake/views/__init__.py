"""Views: the paper's figures and the Meshcat animation."""

from ballbot_drake.views.animation import write_html_animation
from ballbot_drake.views.plotting import (
    plot_bode, plot_body_tracking, plot_floor_path,
    plot_region_of_attraction, plot_root_locus, plot_static_plan,
    plot_waypoint_plan, pyplot, save_figure, write_closed_loop_figures)

__all__ = [
    "write_html_animation", "plot_bode", "plot_body_tracking",
    "plot_floor_path", "plot_region_of_attraction", "plot_root_locus",
    "plot_static_plan", "plot_waypoint_plan", "pyplot", "save_figure",
    "write_closed_loop_figures",
]
