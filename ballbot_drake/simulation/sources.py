"""The plan as Drake sources: each plane's trajectories (Eq. 9 body,
Eq. 8 ball, Eq. 14 torque) played by TrajectorySources."""

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource, MatrixGain, Multiplexer, TrajectorySource)

from ballbot_drake.planning import PlaneTrajectories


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
