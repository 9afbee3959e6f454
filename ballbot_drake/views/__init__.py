"""Views: the paper's figures and the Meshcat animation."""

from ballbot_drake.views.animation import local_meshcat, write_html_animation
from ballbot_drake.views.multibody_animation import write_multibody_html
from ballbot_drake.views.plotting import (
    plot_ball_tracking, plot_bode, plot_body_tracking, plot_compensation,
    plot_final_error_histogram, plot_floor_path, plot_torque,
    plot_region_of_attraction, plot_root_locus, plot_static_plan,
    plot_waypoint_plan, pyplot, save_figure, write_closed_loop_figures)

from ballbot_drake.views.sweep import plot_sweep
from ballbot_drake.views.navigation import (
    add_walls, draw_map, plot_arc_comparison, plot_navigation,
    write_navigation_animation)

__all__ = [
    "plot_sweep", "write_html_animation", "local_meshcat",
    "write_multibody_html",
    "plot_ball_tracking",
    "plot_compensation", "plot_final_error_histogram", "plot_torque",
    "plot_bode", "plot_body_tracking",
    "plot_floor_path", "plot_region_of_attraction", "plot_root_locus",
    "plot_static_plan", "plot_waypoint_plan", "pyplot", "save_figure",
    "write_closed_loop_figures",
    "add_walls", "draw_map", "plot_arc_comparison", "plot_navigation",
    "write_navigation_animation",
]
