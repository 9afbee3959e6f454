"""Checks that designed gains stabilize the upright linearization: the
closed-loop matrix of the PID cascade or the LQR controller
(design.closed_loop_matrix), refused with the gains named when an
eigenvalue is not in the open left half-plane."""

import numpy as np

from ballbot_drake.control.design import (
    closed_loop_matrix, pid_closed_loop_matrix)
from ballbot_drake.control.gains import as_gains
from ballbot_drake.control.lqr import LqrController
from ballbot_drake.model import BallbotParameters

CONTROLLERS = ("pid", "lqr", "dp")


class UnstableGainsError(ValueError):
    """Gains that do not stabilize the upright linearization (or an LQR
    design that fails on them)."""

_PID_GAINS = ("balance_kp", "balance_ki", "balance_kd", "track_kp",
              "track_ki", "track_kd")


def _describe(gains, names):
    return ", ".join(f"{name} = {float(getattr(gains, name)):g}"
                     for name in names)


def _worst(eigenvalues):
    worst = eigenvalues[np.argmax(eigenvalues.real)]
    return f"{worst.real:.4g}{worst.imag:+.4g}j"


def check_closed_loop_stable(gains, parameters=None, controller="pid",
                             source=None, tracking=True):
    """Raises UnstableGainsError (a ValueError), naming ``source`` (e.g.
    the gains file) and the gains, unless the controller's linearized
    closed loop at upright (viscous friction) is asymptotically stable:
    every eigenvalue with real part < 0.  "pid": the cascade of Sec. VI
    (without the tracking loop when not ``tracking`` or all its gains are
    0: then the two zero eigenvalues of the free ball angle and rate are
    allowed); "dp": the same cascade (the DpController hands over to it
    near rest); "lqr": the LqrController of the gains' weights (lqr_gain
    checks its design).  Returns the eigenvalues (1/s)."""
    g = as_gains(gains)
    p = BallbotParameters() if parameters is None else parameters
    where = f"{source}: " if source is not None else ""
    if controller == "lqr":
        try:
            lqr = LqrController(p, g)
        except ValueError as e:
            raise UnstableGainsError(f"{where}{e}") from e
        return np.linalg.eigvals(closed_loop_matrix(lqr, p))
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; expected one "
                         f"of {CONTROLLERS}")
    # Near rest the DP controller is its PID cascade (control.dp): the
    # same linearization.
    tracking = tracking and any(getattr(g, name) != 0
                                for name in _PID_GAINS[3:])
    eigenvalues = np.linalg.eigvals(pid_closed_loop_matrix(g, p, tracking))
    # Without the tracking loop nothing holds the ball angle or its rate:
    # two structural zero eigenvalues.
    allowed_zero = 0 if tracking else 2
    zero = np.abs(eigenvalues) < 1e-9
    if np.any((eigenvalues.real >= 0) & ~zero) \
            or np.sum(zero) > allowed_zero \
            or not np.all(np.isfinite(eigenvalues)):
        raise UnstableGainsError(
            f"{where}the PID gains {_describe(g, _PID_GAINS)} do not "
            f"stabilize the upright robot: the linearized closed loop has "
            f"the eigenvalue {_worst(eigenvalues)} 1/s (needs real part "
            f"< 0)")
    return eigenvalues

