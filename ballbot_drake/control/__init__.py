"""The control layer: gains, their design, and the controllers (the
paper's balancing and tracking PIDs, the LQR) as Drake systems."""

from ballbot_drake.control.controllers import (
    BalancingController, ControllerGains, DEFAULT_BALANCE_POLES,
    DEFAULT_TRACK_POLES, LqrController, TrackingController,
    closed_loop_poles, design_gains, lqr_gain, pid_closed_loop_matrix,
    upright_linearization)

__all__ = [
    "BalancingController", "ControllerGains", "DEFAULT_BALANCE_POLES",
    "DEFAULT_TRACK_POLES", "LqrController", "TrackingController",
    "closed_loop_poles", "design_gains", "lqr_gain",
    "pid_closed_loop_matrix", "upright_linearization",
]
