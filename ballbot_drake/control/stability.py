"""Checks that designed gains stabilize the upright linearization: the
PID cascade's closed-loop matrix (design.pid_closed_loop_matrix) or the
LQR's A - B K, refused with the gains named when an eigenvalue is not in
the open left half-plane."""

import numpy as np

from ballbot_drake.control.design import (
    pid_closed_loop_matrix, upright_linearization)
from ballbot_drake.control.gains import as_gains
from ballbot_drake.control.lqr import augmented_system, lqr_gain
from ballbot_drake.model import BallbotParameters

CONTROLLERS = ("pid", "lqr")

_PID_GAINS = ("balance_kp", "balance_ki", "balance_kd", "track_kp",
              "track_ki", "track_kd")


def _describe(gains, names):
    return ", ".join(f"{name} = {float(getattr(gains, name)):g}"
                     for name in names)


def _worst(eigenvalues):
    worst = eigenvalues[np.argmax(eigenvalues.real)]
    return f"{worst.real:.4g}{worst.imag:+.4g}j"


def check_closed_loop_stable(gains, parameters=None, controller="pid",
                             source=None):
    """Raises ValueError, naming ``source`` (e.g. the gains file) and the
    gains, unless the controller's linearized closed loop at upright
    (viscous friction) is asymptotically stable: every eigenvalue with
    real part < 0.  "pid": the cascade of Sec. VI (without the tracking
    loop when all its gains are 0: then the two zero eigenvalues of the
    free ball angle and rate are allowed); "lqr": the LQR designed from the gains'
    weights (lqr_gain checks it).  Returns the eigenvalues (1/s)."""
    g = as_gains(gains)
    p = BallbotParameters() if parameters is None else parameters
    where = f"{source}: " if source is not None else ""
    if controller == "lqr":
        try:
            K, _ = lqr_gain(p, g)
        except ValueError as e:
            raise ValueError(f"{where}{e}") from e
        return _lqr_eigenvalues(p, K)
    if controller != "pid":
        raise ValueError(f"unknown controller {controller!r}; expected one "
                         f"of {CONTROLLERS}")
    A, B = upright_linearization(p, "viscous")
    tracking = any(getattr(g, name) != 0 for name in _PID_GAINS[3:])
    eigenvalues = np.linalg.eigvals(pid_closed_loop_matrix(A, B, g,
                                                           tracking))
    # Without the tracking loop nothing holds the ball angle or its rate:
    # two structural zero eigenvalues.
    allowed_zero = 0 if tracking else 2
    zero = np.abs(eigenvalues) < 1e-9
    if np.any((eigenvalues.real >= 0) & ~zero) \
            or np.sum(zero) > allowed_zero \
            or not np.all(np.isfinite(eigenvalues)):
        raise ValueError(
            f"{where}the PID gains {_describe(g, _PID_GAINS)} do not "
            f"stabilize the upright robot: the linearized closed loop has "
            f"the eigenvalue {_worst(eigenvalues)} 1/s (needs real part "
            f"< 0)")
    return eigenvalues


def _lqr_eigenvalues(p, K):
    """Eigenvalues of the augmented LQR closed loop A_a - B_a K."""
    A, B = upright_linearization(p, "viscous")
    Aa, Ba = augmented_system(A, B)
    return np.linalg.eigvals(Aa - Ba @ np.asarray(K))
