"""The planners' input checks and their error type: what a bad request
raises (ValueError naming the value) and what an infeasible one raises
(PlanningError)."""

import numpy as np


class PlanningError(RuntimeError):
    """A plan could not be found (infeasible request or solver failure)."""


def check_finite_value(name, value):
    """Raises ValueError unless ``value`` is a finite number."""
    try:
        ok = np.isfinite(float(value))
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a finite number, got {value!r}") from None
    if not ok:
        raise ValueError(f"{name} must be finite, got {value!r}")


def check_positive(name, value, allow_none=True):
    """Raises ValueError unless ``value`` is finite and > 0 (or None when
    ``allow_none``)."""
    if value is None and allow_none:
        return
    check_finite_value(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def check_tf_bounds(tf_bounds):
    """(min, max) as floats, 0 < min < max < inf; else ValueError."""
    tf_min, tf_max = (float(b) for b in tf_bounds)
    if not (0 < tf_min < tf_max and np.isfinite(tf_max)):
        raise ValueError(f"tf_bounds must satisfy 0 < min < max, got "
                         f"{tf_bounds!r}")
    return tf_min, tf_max


def check_choice(name, value, choices):
    """Raises ValueError unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; expected one of "
                         f"{choices}")


def format_deg(angle):
    """An angle (rad) for an error message, in degrees ("None" if None)."""
    return "None" if angle is None else f"{np.degrees(angle):g} deg"


def check_terminal(plane, terminal_tolerance, method):
    """Raises PlanningError if a replayed PlanarPlan misses its terminal
    state by more than ``terminal_tolerance`` (rad, rad/s)."""
    errors = (abs(plane.terminal_position_error),
              abs(plane.terminal_velocity_error))
    if not max(errors) <= terminal_tolerance:
        raise PlanningError(
            f"{method} returned a plan whose terminal errors "
            f"({errors[0]:.3g} rad, {errors[1]:.3g} rad/s) exceed the "
            f"tolerance {terminal_tolerance:g}")
