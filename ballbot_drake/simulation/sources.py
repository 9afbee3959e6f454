"""The plan as Drake sources: every plane's body (Eq. 9) and ball
(Eq. 8) trajectories stacked into one TrajectorySource where they share
breaks (stacked_plan, stack_rows), and the Eq. 14 torque."""

import numpy as np

from pydrake.polynomial import Polynomial
from pydrake.systems.primitives import (
    ConstantVectorSource, Multiplexer, TrajectorySource)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.planning import PlaneTrajectories

#: Body and ball breaks this close (s, relative above 1 s) are the same
#: breaks (the planners' differ by rounding, ~4e-15 s).
BREAK_TOLERANCE = 1e-9
#: How long (s) the stacked plan's held segments last before its start
#: and after its end (past them it is held all the same).
HOLD_S = 1e6


def plane_trajectories(plan):
    """{plane: PlaneTrajectories} of a plan (any plan of
    ballbot_drake.planning: its plane_trajectories()), or such a dict."""
    if isinstance(plan, dict):
        if not all(isinstance(v, PlaneTrajectories) for v in plan.values()):
            raise TypeError("a dict plan must map planes to "
                            "PlaneTrajectories")
        return dict(plan)
    if not hasattr(plan, "plane_trajectories"):
        raise TypeError(f"cannot play a plan of type "
                        f"{type(plan).__name__}")
    return plan.plane_trajectories()


def stacked_plan(plane_plan):
    """One PiecewisePolynomial of the plane's [phi_p, phidot_p, theta_p,
    thetadot_p] that
    equals the separate sources exactly: TrajectorySource(body,
    output_derivative_order=1) and TrajectorySource(ball), segment by
    segment (the same polynomials), held past the ends as they hold
    (the angles and theta's rate row at their end values, phidot_p
    zero).  ValueError if the body and ball breaks differ (beyond
    BREAK_TOLERANCE) or they are not PiecewisePolynomials."""
    body, ball = plane_plan.body, plane_plan.ball
    if not all(isinstance(f, PiecewisePolynomial) for f in (body, ball)):
        raise ValueError(
            f"stacked_plan needs PiecewisePolynomial body and ball "
            f"trajectories, got {type(body).__name__} and "
            f"{type(ball).__name__}")
    breaks = np.asarray(body.get_segment_times())
    other = np.asarray(ball.get_segment_times())
    if breaks.shape != other.shape or np.any(
            np.abs(breaks - other) > BREAK_TOLERANCE * np.maximum(
                1.0, np.abs(breaks))):
        raise ValueError(
            f"the body and ball trajectories have different breaks "
            f"({breaks.size} and {other.size}); stack them only on "
            f"shared breaks")
    rate = body.derivative(1)

    def held(t, trajectory):
        column = trajectory.value(t)[:, 0]
        values = [column[0], 0.0] if trajectory is body else list(column)
        return _column([Polynomial(float(v)) for v in values])

    first = [held(body.start_time(), body), held(ball.start_time(), ball)]
    last = [held(body.end_time(), body), held(ball.end_time(), ball)]
    segments = [np.vstack(first)]
    for k in range(body.get_number_of_segments()):
        segments.append(_column([
            body.getPolynomial(k, 0, 0), rate.getPolynomial(k, 0, 0),
            ball.getPolynomial(k, 0, 0), ball.getPolynomial(k, 1, 0)]))
    segments.append(np.vstack(last))
    times = np.concatenate([
        [breaks[0] - HOLD_S], breaks[:-1],
        [np.nextafter(breaks[-1], np.inf), breaks[-1] + HOLD_S]])
    return PiecewisePolynomial(
        segments, list(times))


def stack_rows(trajectories):
    """ONE PiecewisePolynomial of the ``trajectories``' rows stacked in
    order, segment by segment (the same polynomials, so the same values);
    ValueError if their breaks differ."""
    breaks = trajectories[0].get_segment_times()
    for trajectory in trajectories[1:]:
        if trajectory.get_segment_times() != breaks:
            raise ValueError("stack_rows needs trajectories with the same "
                             "breaks")
    return PiecewisePolynomial(
        [np.vstack([t.getPolynomialMatrix(k) for t in trajectories])
         for k in range(trajectories[0].get_number_of_segments())],
        list(breaks))


def _column(polynomials):
    column = np.empty((len(polynomials), 1), dtype=object)
    column[:, 0] = polynomials
    return column


def plan_source(builder, plans, planes, config):
    """Adds the sources of the plans ({plane: PlaneTrajectories}; none:
    balancing in place, [0, 0, 0, 0]) for ``planes``: ONE TrajectorySource
    "plan_source" of every plane's stacked_plan where they share breaks,
    else one per plane (a mux of the body and ball sources where a
    plane's own breaks differ); and each plane's Eq. 14 torque where
    config feeds it forward.  Returns {(planes or plane, "plan" or
    "feedforward_torque"): OutputPort}: the key (planes, "plan") when
    one port feeds all planes' plans."""
    ports = {}
    if not plans:
        ports[planes, "plan"] = builder.AddNamedSystem(
            "plan_source", ConstantVectorSource(np.zeros(4 * len(planes)))
        ).get_output_port()
    else:
        stacked = []
        for plane in planes:
            try:
                stacked.append(stacked_plan(plans[plane]))
            except ValueError:
                stacked.append(None)
        merged = None
        if all(s is not None for s in stacked):
            try:
                merged = stack_rows(stacked)
            except ValueError:
                pass
        if merged is not None:
            ports[planes, "plan"] = builder.AddNamedSystem(
                "plan_source", TrajectorySource(merged)).get_output_port()
        else:
            for plane, trajectory in zip(planes, stacked):
                ports[plane, "plan"] = _plane_source(
                    builder, plane, plans[plane], trajectory)
    if config.feedforward or config.controller == "none":
        for plane in planes:
            ports[plane, "feedforward_torque"] = builder.AddNamedSystem(
                f"feedforward_source_{plane}",
                TrajectorySource(plans[plane].torque) if plans
                else ConstantVectorSource([0.0])).get_output_port()
    return ports


def _plane_source(builder, plane, plane_plan, stacked):
    """One plane's [phi_p, phidot_p, theta_p, thetadot_p] source: its
    stacked plan, or a mux of the body and ball sources."""
    if stacked is not None:
        return builder.AddNamedSystem(f"plan_source_{plane}",
                                      TrajectorySource(stacked)
                                      ).get_output_port()
    body = builder.AddNamedSystem(f"body_source_{plane}", TrajectorySource(
        plane_plan.body, output_derivative_order=1))
    ball = builder.AddNamedSystem(f"ball_source_{plane}",
                                  TrajectorySource(plane_plan.ball))
    mux = builder.AddNamedSystem(f"plan_mux_{plane}", Multiplexer([2, 2]))
    builder.Connect(body.get_output_port(), mux.get_input_port(0))
    builder.Connect(ball.get_output_port(), mux.get_input_port(1))
    return mux.get_output_port()
