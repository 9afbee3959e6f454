"""The planners' input checks and their error type: what a bad request
raises (ValueError naming the value) and what an infeasible one raises
(PlanningError)."""

import numpy as np

from ballbot_drake.model.ranges import RANGES, real


class PlanningError(RuntimeError):
    """A plan could not be found (infeasible request or solver failure)."""


#: The largest magnitudes the planners accept (their entries of
#: model.ranges.RANGES): durations (s), torques (N m), floor distances (m)
#: and ball angles (rad).
MAX_DURATION = RANGES["planner duration"].high
MAX_TORQUE = RANGES["planner torque"].high
MAX_DISTANCE = RANGES["planner distance"].high
MAX_ANGLE = RANGES["planner ball angle"].high


def _text(value):
    """A value for a message: plain numbers, no numpy repr."""
    try:
        return repr(float(value))
    except (TypeError, ValueError, OverflowError):
        return repr(value)


def check_finite_value(name, value, limit=None):
    """Raises ValueError unless ``value`` is a finite number (of magnitude
    at most ``limit`` when given)."""
    try:
        number = real(name, value)
    except OverflowError:  # an int past float's range
        raise ValueError(f"{name} must be finite, got {value!r:.40}"
                         ) from None
    if limit is not None and abs(number) > limit:
        raise ValueError(f"{name} must be within +-{limit:g}, got "
                         f"{_text(value)}")


def check_positive(name, value, allow_none=True, limit=None):
    """Raises ValueError unless ``value`` is finite and > 0 (and <=
    ``limit`` when given), or None when ``allow_none``."""
    if value is None and allow_none:
        return
    check_finite_value(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be > 0, got {_text(value)}")
    if limit is not None and value > limit:
        raise ValueError(f"{name} must be <= {limit:g}, got "
                         f"{_text(value)}")


def floor_move(start, target, allow_hold=False):
    """(dx, dy, distance) of a floor move start -> target ((x, y) in m,
    each within MAX_DISTANCE); ValueError for a bad point or no move
    (unless allow_hold: distance 0)."""
    for name, value in (("start", start), ("target", target)):
        if len(value) != 2:
            raise ValueError(f"{name} must be (x, y) in m, got {value!r}")
        for v in value:
            check_finite_value(name, v, MAX_DISTANCE)
    dx, dy = target[0] - start[0], target[1] - start[1]
    distance = float(np.hypot(dx, dy))
    if distance == 0.0 and not allow_hold:
        raise ValueError("target equals start: nothing to plan")
    return dx, dy, distance


def check_lean(name, value, allow_none=True):
    """A lean limit (rad) in (0, 90 deg); messages in degrees."""
    if value is None and allow_none:
        return
    check_positive(name, value)
    if value >= np.pi / 2:
        raise ValueError(f"{name} must be < 90 deg, got "
                         f"{np.degrees(float(value)):g} deg")


def check_limits(limits):
    """The bounds of a free-form or corridor move (FreeformLimits,
    CorridorLimits): max_lean in (0, 90 deg), max_lean_rate,
    max_lean_accel and max_torque (None: unbounded) > 0 and within their
    RANGES entries; ValueError naming the field and the value."""
    check_lean("max_lean", limits.max_lean, allow_none=False)
    for name, entry in (("max_lean_rate", "planner lean rate"),
                        ("max_lean_accel", "planner lean acceleration")):
        check_positive(name, getattr(limits, name), allow_none=False,
                       limit=RANGES[entry].high)
    check_positive("max_torque", limits.max_torque, limit=MAX_TORQUE)


def check_tf_bounds(tf_bounds):
    """(min, max) as floats, 0 < min < max <= MAX_DURATION; else
    ValueError."""
    try:
        tf_min, tf_max = (float(b) for b in tf_bounds)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"tf_bounds must be two numbers (s), got "
                         f"{tf_bounds!r}") from None
    if not (0 < tf_min < tf_max <= MAX_DURATION):
        raise ValueError(f"tf_bounds must satisfy 0 < min < max <= "
                         f"{MAX_DURATION:g} s, got ({tf_min:g}, "
                         f"{tf_max:g})")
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
