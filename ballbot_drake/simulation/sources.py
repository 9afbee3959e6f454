"""The plan as Drake sources: each plane's trajectories (Eq. 9 body,
Eq. 8 ball, Eq. 14 torque) played by TrajectorySources, the body and
ball ones also stacked into one (stacked_plan)."""

import numpy as np

from pydrake.polynomial import Polynomial
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource, MatrixGain, Multiplexer, TrajectorySource)
from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.planning import PlaneTrajectories

#: Body and ball breaks this close (s, relative above 1 s) are the same
#: breaks (the planners' differ by rounding, ~4e-15 s).
BREAK_TOLERANCE = 1e-9
#: How long (s) the stacked plan's held segments last before its start
#: and after its end (past them it is held all the same).
HOLD_S = 1e6
#: The rows of stacked_plan: [phi_p, phidot_p, theta_p, thetadot_p].
STACKED_ROWS = ("phi_p", "phidot_p", "theta_p", "thetadot_p")
#: The rows of plan_state ([theta_p, phi_p, thetadot_p, phidot_p]) in
#: stacked_plan's.
PLAN_STATE_ROWS = (2, 0, 3, 1)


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


def stacked_plan(plane_plan, rows=(0, 1, 2, 3)):
    """One PiecewisePolynomial of the plane's [phi_p, phidot_p, theta_p,
    thetadot_p] (STACKED_ROWS; ``rows`` picks and orders them) that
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
        [segment[list(rows)] for segment in segments], list(times))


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


def PlanSource(plane_plan=None, theta_hold=0.0):
    """The trajectory source of one plane, a Diagram named
    "trajectory_source" (Drake TrajectorySources inside).

    .. pydrake_system::

        name: trajectory_source
        output_ports:
        - phi_plan
        - theta_plan
        - plan_state
        - feedforward_torque

    phi_plan: [phi_p, phidot_p]; theta_plan: [theta_p, thetadot_p];
    plan_state: [theta_p, phi_p, thetadot_p, phidot_p]; feedforward_torque:
    [tau] of Eq. 14.  Past the plan's end the angles hold and the rates
    and torque are zero.  Without a plan (pure balancing) it outputs
    phi_p = 0 and theta_p = theta_hold at rest.
    """
    builder = DiagramBuilder()
    if plane_plan is None:
        body = builder.AddNamedSystem("body", ConstantVectorSource([0., 0.]))
        ball = builder.AddNamedSystem(
            "ball", ConstantVectorSource([float(theta_hold), 0.0]))
        torque = builder.AddNamedSystem("torque", ConstantVectorSource([0.]))
    else:
        body = builder.AddNamedSystem(
            "body", TrajectorySource(plane_plan.body,
                                     output_derivative_order=1))
        # [theta_p, thetadot_p] held after the end: thetadot_p(tf) ~ 0 by
        # the plan's terminal condition.
        ball = builder.AddNamedSystem("ball",
                                      TrajectorySource(plane_plan.ball))
        torque = builder.AddNamedSystem(
            "torque", TrajectorySource(plane_plan.torque))
    mux = builder.AddNamedSystem("plan_state_mux", Multiplexer([2, 2]))
    # [phi, phidot, theta, thetadot] -> [theta, phi, thetadot, phidot]
    order = builder.AddNamedSystem("plan_state_order", MatrixGain(np.array(
        [[0., 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 1, 0, 0]])))
    builder.Connect(body.get_output_port(), mux.get_input_port(0))
    builder.Connect(ball.get_output_port(), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), order.get_input_port())
    builder.ExportOutput(body.get_output_port(), "phi_plan")
    builder.ExportOutput(ball.get_output_port(), "theta_plan")
    builder.ExportOutput(order.get_output_port(), "plan_state")
    builder.ExportOutput(torque.get_output_port(), "feedforward_torque")
    diagram = builder.Build()
    diagram.set_name("trajectory_source")
    return diagram


class PlanPorts:
    """One plane's plan in a closed-loop builder, added only as far as it
    is used: "phi_plan" (a TrajectorySource of phi_p with its rate),
    "theta_plan", "feedforward_torque" (TrajectorySources), "plan"
    ([phi_p, phidot_p, theta_p, thetadot_p]) and "plan_state" ([theta_p,
    phi_p, thetadot_p, phidot_p]), each of the last two ONE
    TrajectorySource of stacked_plan (a mux of phi_plan and theta_plan
    where the body and ball breaks differ).  Without a plan each is a
    ConstantVectorSource (phi_p = 0, theta_p = theta_hold).  With
    ``external`` each is instead the diagram input "<name>_<plane>" (the
    closed loop opened at its plan, for the fused path).  ``stacked``:
    {"plan" or "plan_state": its stacked_plan of this plane_plan} made
    before (a rebuild reuses them; stacked_trajectories() returns those
    made or reused here)."""

    def __init__(self, builder, plane, plane_plan=None, theta_hold=0.0,
                 external=False, stacked=None):
        self._builder, self._plane = builder, plane
        self._plan, self._hold = plane_plan, float(theta_hold)
        self.external = external
        self._ports, self._inputs = {}, set()
        self._stacked = dict(stacked or {})

    def stacked_plan(self, name):
        """The stacked PiecewisePolynomial of ``name`` ("plan" or
        "plan_state") this plane plays (made, or reused from
        ``stacked``), or None (no plan, or the body and ball breaks
        differ); no source is added."""
        if self._plan is None or name not in ("plan", "plan_state"):
            return None
        if name not in self._stacked:
            rows = PLAN_STATE_ROWS if name == "plan_state" else (0, 1, 2, 3)
            try:
                self._stacked[name] = stacked_plan(self._plan, rows)
            except ValueError:
                return None
        return self._stacked[name]

    def stacked_trajectories(self):
        """{name: PiecewisePolynomial} of the stacked sources made so far
        (for the ``stacked`` of a rebuild on the same plan)."""
        return dict(self._stacked)

    def port(self, name):
        """The OutputPort of ``name`` (not with external)."""
        if name not in self._ports:
            self._ports[name] = self._add(name)
        return self._ports[name]

    def connect(self, name, input_port):
        """Feeds ``name`` into input_port."""
        if not self.external:
            self._builder.Connect(self.port(name), input_port)
            return
        exported = f"{name}_{self._plane}"
        if exported in self._inputs:
            self._builder.ConnectInput(exported, input_port)
        else:
            self._builder.ExportInput(input_port, exported)
            self._inputs.add(exported)

    def _add(self, name):
        builder, plan = self._builder, self._plan
        system_name = f"{name}_source_{self._plane}"
        if name in ("plan", "plan_state") and plan is not None:
            trajectory = self.stacked_plan(name)  # None: the mux below
            if trajectory is not None:
                return builder.AddNamedSystem(
                    system_name, TrajectorySource(trajectory)
                ).get_output_port()
        if name == "plan" and plan is not None:
            mux = builder.AddNamedSystem(f"plan_mux_{self._plane}",
                                         Multiplexer([2, 2]))
            builder.Connect(self.port("phi_plan"), mux.get_input_port(0))
            builder.Connect(self.port("theta_plan"), mux.get_input_port(1))
            return mux.get_output_port()
        if name == "plan_state" and plan is not None:
            mux = builder.AddNamedSystem(f"plan_state_mux_{self._plane}",
                                         Multiplexer([2, 2]))
            order = builder.AddNamedSystem(
                f"plan_state_order_{self._plane}", MatrixGain(np.array(
                    [[0., 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 1],
                     [0, 1, 0, 0]])))
            builder.Connect(self.port("phi_plan"), mux.get_input_port(0))
            builder.Connect(self.port("theta_plan"), mux.get_input_port(1))
            builder.Connect(mux.get_output_port(), order.get_input_port())
            return order.get_output_port()
        if plan is None:
            value = {"phi_plan": [0.0, 0.0], "theta_plan": [self._hold, 0.0],
                     "feedforward_torque": [0.0],
                     "plan": [0.0, 0.0, self._hold, 0.0],
                     "plan_state": [self._hold, 0.0, 0.0, 0.0]}[name]
            system = ConstantVectorSource(value)
        elif name == "phi_plan":
            system = TrajectorySource(plan.body, output_derivative_order=1)
        else:
            system = TrajectorySource(
                plan.ball if name == "theta_plan" else plan.torque)
        return builder.AddNamedSystem(system_name, system).get_output_port()
