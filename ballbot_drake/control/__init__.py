"""The control layer: gains (gains.py), their design from the upright
linearization (design.py), and the controllers as Drake Diagrams: the
paper's balancing and tracking PIDs and their cascade (pid.py) and an
LQR (lqr.py), each integral with anti-windup (antiwindup.py); and the
recoverable region and its policy by dynamic programming (dp.py)."""

from ballbot_drake.control.design import (
    DEFAULT_BALANCE_POLES, DEFAULT_TRACK_POLES, closed_loop,
    closed_loop_matrix, closed_loop_poles, design_gains, inner_loop_gains,
    pid_closed_loop_matrix, upright_linearization)
from ballbot_drake.control.gains import ControllerGains
from ballbot_drake.control.lqr import LqrController, lqr_gain
from ballbot_drake.control.pid import (
    BalancingController, PidCascade, TrackingController)
from ballbot_drake.control.stability import (
    UnstableGainsError, check_closed_loop_stable)

__all__ = [
    "BalancingController", "ControllerGains", "DEFAULT_BALANCE_POLES",
    "DEFAULT_TRACK_POLES", "LqrController", "PidCascade",
    "TrackingController", "closed_loop", "closed_loop_matrix",
    "closed_loop_poles", "design_gains", "inner_loop_gains", "lqr_gain",
    "pid_closed_loop_matrix", "upright_linearization",
    "check_closed_loop_stable", "UnstableGainsError",
]
