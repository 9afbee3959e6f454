"""The one table of accepted ranges: every number a user gives the tool
(parameter, gain, scenario, multibody and planner fields, command-line
options) is checked against its entry here.

RANGES maps a name to a Range (low, high, unit, why; an end is open when
the value may only approach it).  check(name, value) returns the value
as a float, or raises ValueError naming the field, the value and the
range; number(name) is the command line's argparse type of an entry.
docs/refusals.md holds the table as refusals_table() prints it (a test
keeps them equal).
"""

import argparse
import math
import numbers
from typing import NamedTuple


class Range(NamedTuple):
    """[low, high] in ``unit``; ``why`` says what lies beyond."""
    low: float
    high: float
    unit: str
    why: str
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def interval(self, unit=True):
        """'(0, 1000] s', as the messages and docs/refusals.md show it."""
        closed = not self.high_open and math.isfinite(self.high)
        text = (f"{'(' if self.low_open else '['}{self.low:g}, "
                f"{self.high:g}{']' if closed else ')'}")
        return f"{text} {self.unit if unit else ''}".rstrip()

    def holds(self, value):
        return ((self.low < value if self.low_open else self.low <= value)
                and (value < self.high if self.high_open
                     else value <= self.high))


_ROBOT = "not a ballbot: the integration overflows or the robot ends km away"
_SIGN = "a negative gain pushes the robot over instead of back"
_PLAN = "the programs' squared terms overflow; not a move the robot makes"

RANGES = {
    # BallbotParameters (paper Table I).
    **{f"BallbotParameters.{name}": Range(1e-3, 1e4, "kg", _ROBOT)
       for name in ("m_body", "m_ball")},
    **{f"BallbotParameters.{name}": Range(1e-3, 10.0, "m", _ROBOT)
       for name in ("r", "l")},
    **{f"BallbotParameters.{name}": Range(0.0, 1e6, "kg m^2", _ROBOT,
                                          low_open=True)
       for name in ("I_body", "I_ball")},
    "BallbotParameters.D_c": Range(0.0, 1e3, "N m", _ROBOT),
    "BallbotParameters.D_v": Range(0.0, 1e3, "N m s/rad", _ROBOT),
    "BallbotParameters.g": Range(0.1, 100.0, "m/s^2", _ROBOT),
    # ControllerGains.
    **{f"ControllerGains.{name}": Range(0.0, math.inf, unit, _SIGN,
                                        low_open=True)
       for name, unit in (("balance_kp", "N m/rad"),
                          ("balance_kd", "N m s/rad"),
                          ("lqr_r", "1/(N m)^2"))},
    **{f"ControllerGains.{name}": Range(0.0, math.inf, unit, _SIGN)
       for name, unit in (("balance_ki", "N m/(rad s)"),
                          ("track_kp", "rad/rad"),
                          ("track_ki", "rad/(rad s)"),
                          ("track_kd", "rad s/rad"), ("lqr_q", ""))},
    "ControllerGains.compensation_limit_deg": Range(
        0.0, 90.0, "deg", "the tracking loop's lean command; past 90 deg "
        "the robot lies on the floor", low_open=True, high_open=True),
    "ControllerGains.braking_share": Range(
        0.0, 1.0, "", "the share of the compensation limit's deceleration "
        "the tracking loop brakes with; 0: no braking curve"),
    # MultibodyParameters (the 3D robot).
    "MultibodyParameters.body_yaw_inertia_kg_m2": Range(
        1e-4, 1e4, "kg m^2", _ROBOT),
    "MultibodyParameters.floor_friction": Range(
        0.0, 10.0, "", "a Coulomb coefficient: 0 is ice, rubber on "
        "concrete about 1", low_open=True),
    "MultibodyParameters.contact_stiffness_N_per_m": Range(
        1e5, 1e10, "N/m", "below, the robot sinks > 5 mm into the floor; "
        "above, stiffer than steel on steel", ),
    "MultibodyParameters.contact_dissipation_s_per_m": Range(
        0.0, 1e3, "s/m", "Hunt-Crossley dissipation: at 0 the ball bounces "
        "for ever, past 1e3 s/m the floor is glue", low_open=True),
    "MultibodyParameters.time_step_s": Range(
        1e-5, 2e-3, "s", "the ball-body Coulomb friction is explicit in "
        "time: stiction is lost past about 1.8 ms; below 1e-5 s a run "
        "takes millions of steps"),
    "MultibodyParameters.friction_velocity_scale_rad_per_s": Range(
        1e-5, 1.0, "rad/s", "v_s of Eq. 5's smoothed sgn: below, a jump the "
        "explicit step rings on; above, not Coulomb friction"),
    "MultibodyParameters.body_radius_m": Range(
        0.01, 2.0, "m", "the body cylinder (geometry only)"),
    # Scenario (and the simulate command's flags).
    "Scenario.target_x_m": Range(-1000.0, 1000.0, "m", _PLAN),
    "Scenario.target_y_m": Range(-1000.0, 1000.0, "m", _PLAN),
    "Scenario.max_lean_deg": Range(
        0.0, 90.0, "deg", "past 90 deg the robot lies on the floor",
        low_open=True, high_open=True),
    "Scenario.settle_s": Range(0.0, 600.0, "s", "a run's wall-time budget",
                               low_open=True),
    # ClosedLoopConfig.
    "ClosedLoopConfig.friction_velocity_scale_rad_per_s": Range(
        0.0, 1.0, "rad/s", "v_s of Eq. 5's smoothed sgn: above, not Coulomb "
        "friction", low_open=True),
    "ClosedLoopConfig.torque_limit_Nm": Range(
        0.0, 1e5, "N m", "the drive's saturation", low_open=True),
    "ClosedLoopConfig.control_period_s": Range(
        0.0, 10.0, "s", "the sample-and-hold period", low_open=True),
    "ClosedLoopConfig.log_period_s": Range(
        0.0, 10.0, "s", "the loggers' period (0: every step)"),
    "ClosedLoopConfig.sensor_noise_rad": Range(
        0.0, 1.0, "rad", "a sensor's standard deviation"),
    "ClosedLoopConfig.push.start_s": Range(
        0.0, 1e5, "s", "a run's step budget"),
    "ClosedLoopConfig.push.duration_s": Range(
        0.0, 1e3, "s", "a push, not a constant force", low_open=True),
    "ClosedLoopConfig.push.force_N": Range(
        -1e5, 1e5, "N", _ROBOT),
    # simulate() (and the simulate command's flags).
    "simulate.t_final": Range(0.0, 1e5, "s", "a run's step budget",
                              low_open=True),
    "simulate.max_step": Range(1e-6, 10.0, "s", "the integrator's largest "
                               "step: below, a run never ends"),
    "simulate.accuracy": Range(0.0, 1.0, "", "the integrator's relative "
                               "accuracy", low_open=True),
    "simulate.fall_limit_deg": Range(0.0, 90.0, "deg", "past 90 deg the "
                                     "robot lies on the floor",
                                     low_open=True),
    # The planners (planning.checks).
    "planner duration": Range(0.0, 1e4, "s", _PLAN, low_open=True),
    "planner torque": Range(0.0, 1e6, "N m", _PLAN, low_open=True),
    "planner distance": Range(-1e4, 1e4, "m", _PLAN),
    "planner ball angle": Range(-1e6, 1e6, "rad", _PLAN),
    "planner lean rate": Range(0.0, 1e3, "rad/s", _PLAN, low_open=True),
    "planner lean acceleration": Range(0.0, 1e4, "rad/s^2", _PLAN,
                                       low_open=True),
    "map clearance": Range(0.0, 100.0, "m", "the robot's footprint radius "
                           "plus a margin"),
    "map coordinate": Range(-1e4, 1e4, "m", "a floor position, as the "
                            "planner distance"),
    # Command-line options (the rest share the entries above).
    "--tf": Range(0.0, 1000.0, "s", _PLAN, low_open=True),
    "--max-torque": Range(0.0, 1e5, "N m", _PLAN, low_open=True),
    "--goal-tolerance": Range(0.0, 1000.0, "m", "success radius",
                              low_open=True),
    "--speed-tolerance": Range(0.0, 100.0, "m/s", "final speed of a "
                               "reached goal", low_open=True),
    "--sample-timeout": Range(0.0, 86400.0, "s", "a day per sample",
                              low_open=True),
    "--connect-timeout": Range(0.0, 600.0, "s", "reaching a scheduler",
                               low_open=True),
    "--initial-lean-deg": Range(-30.0, 30.0, "deg", "the default fall "
                                "limit is 30 deg"),
    "--samples": Range(1, 100_000, "", "a Monte Carlo run's size",
                       integer=True),
    "--seed": Range(0, math.inf, "", "a random seed", integer=True),
    "--workers": Range(1, math.inf, "", "worker threads", integer=True),
}


def _text(value):
    return repr(float(value)) if isinstance(value, numbers.Real) else repr(
        value)


def real(name, value):
    """float(value) for a finite real number (Python or numpy, not bool);
    ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or type(value).__name__ == "bool_":
        raise ValueError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number!r}")
    return number


def check(name, value, label=None):
    """float(value) when it is a finite real number in RANGES[name];
    ValueError "<label> must be in <range>, got <value>" otherwise
    (label defaults to name; "must be > 0" when the sign is wrong)."""
    label = label or name
    entry = RANGES[name]
    number = real(label, value)
    if entry.holds(number):
        return number
    accepted = entry.interval()
    if entry.low >= 0.0 and (number < 0.0 or number == 0.0 and (
            entry.low > 0.0 or entry.low_open)):
        sign = "> 0" if entry.low_open or entry.low > 0.0 else ">= 0"
        raise ValueError(f"{label} must be {sign}, got {number!r} "
                         f"(accepted: {accepted})")
    raise ValueError(f"{label} must be in {accepted}, got {number!r}")


def number(name):
    """An argparse type: a finite number (an integer for an integer
    entry) in RANGES[name]; argparse prefixes its errors with the flag."""
    entry = RANGES[name]

    def parse(text):
        kind = "an integer" if entry.integer else "a number"
        try:
            value = int(text) if entry.integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {kind}: {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if not entry.holds(value):
            bounds = f"in {entry.interval(unit=False)}" if math.isfinite(
                entry.high) else f">= {entry.low:g}"
            raise argparse.ArgumentTypeError(
                f"must be {bounds}, got {text!r}")
        return value
    parse.__name__ = name  # argparse names the type in its messages
    return parse


def refusals_table():
    """The Markdown table of RANGES, as docs/refusals.md holds it."""
    rows = ["| name | accepted | why |", "|---|---|---|"]
    rows += [f"| `{name}` | {entry.interval()} | {entry.why} |"
             for name, entry in RANGES.items()]
    return "\n".join(rows)
