"""The plan types: what the planners return, and what each plan plays in
closed loop (plane_trajectories(): {plane: PlaneTrajectories}).

Angles in rad, times in s; plane names are ballbot_drake.model.PLANES.
"""

import copy
import dataclasses

import numpy as np

from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import BallbotParameters, PLANES, dynamics
from ballbot_drake.planning.ball import (
    ball_quintic, piecewise_values, planned_torque, torque_along,
    torque_trajectory)
from ballbot_drake.planning.checks import check_finite_value


@dataclasses.dataclass(frozen=True)
class PlaneTrajectories:
    """What one plane plays in closed loop: phi_p (1x1), [theta_p;
    thetadot_p] (2x1) and the Eq. 14 torque (1x1), as Drake trajectories.
    Every plan's plane_trajectories() returns {plane: PlaneTrajectories}."""
    body: PiecewisePolynomial
    ball: PiecewisePolynomial
    torque: PiecewisePolynomial

    @property
    def end_time(self):
        return self.body.end_time()


@dataclasses.dataclass(frozen=True)
class PlanarPlan:
    """A planned move in one plane.

    body: the body-angle trajectory (SechBodyTrajectory, Eq. 9, or
        SplineSechBodyTrajectory, Eq. 12), rad.
    ball: [theta_p, thetadot_p] as a 2x1 PiecewisePolynomial (rad, rad/s).
    theta_target, thetadot_target: the ball's goal at tf (rad, rad/s).
    terminal_position_error, terminal_velocity_error: theta_p(tf) minus
        goal and thetadot_p(tf) minus goal, from the replayed ball trajectory.
    peak_lean: max |phi_p| (rad), peak_torque: max |tau| of Eq. 14 (N m),
        both on a dense grid.
    friction, velocity_scale: the friction model of Eq. 14's D_a the plan
        was made for (velocity_scale: v_s of the smoothed sgn, rad/s).
    """
    body: object
    ball: PiecewisePolynomial
    theta_start: float
    thetadot_start: float
    theta_target: float
    thetadot_target: float
    terminal_position_error: float
    terminal_velocity_error: float
    peak_lean: float
    peak_torque: float
    friction: str
    parameters: BallbotParameters
    velocity_scale: float = dynamics.DEFAULT_FRICTION_VELOCITY_SCALE

    @property
    def t0(self):
        return self.body.t0

    @property
    def tf(self):
        return self.body.tf

    def torque(self, times):
        """Eq. 14 along the plan at times (N m)."""
        return planned_torque(self.parameters, self.body, self.ball, times,
                              self.friction, self.velocity_scale)

    def torque_trajectory(self):
        """Eq. 14 along the plan as a 1x1 PiecewisePolynomial."""
        return torque_trajectory(self.parameters, self.body, self.ball,
                                 self.friction, self.velocity_scale)

    def body_trajectory(self):
        """phi_p as a 1x1 PiecewisePolynomial."""
        return self.body.to_piecewise_polynomial()

    def plane_trajectories(self, plane=PLANES[0]):
        """{plane: PlaneTrajectories}: a planar plan plays in ``plane``."""
        return {plane: PlaneTrajectories(
            self.body_trajectory(), self.ball, self.torque_trajectory())}

    def floor_position(self, times):
        """x = r (theta + phi) along the plan (m)."""
        times = np.asarray(times, dtype=float)
        return self.parameters.r * (self.ball.vector_values(times)[0]
                                    + self.body.value(times))


def dense_times(body, num=4001):
    """The times on which plans measure their peaks."""
    return np.linspace(body.t0, body.tf, num)


def make_planar_plan(parameters, body, theta_start, thetadot_start,
                     theta_target, thetadot_target, friction="coulomb",
                     velocity_scale=dynamics.DEFAULT_FRICTION_VELOCITY_SCALE):
    """Replays a body trajectory through solve_ball_trajectory and
    measures it: the terminal errors and peaks of a PlanarPlan."""
    ball, breaks, _, dc = ball_quintic(parameters, body, theta_start,
                                       thetadot_start)
    end = ball.value(body.tf).ravel()
    times = dense_times(body)
    body_values = body.evaluate(times)
    tau = torque_along(parameters, body, times, body_values,
                       piecewise_values(breaks, dc, times), friction,
                       velocity_scale)
    return PlanarPlan(
        body=body, ball=ball, theta_start=float(theta_start),
        thetadot_start=float(thetadot_start),
        theta_target=float(theta_target),
        thetadot_target=float(thetadot_target),
        terminal_position_error=float(end[0] - theta_target),
        terminal_velocity_error=float(end[1] - thetadot_target),
        peak_lean=float(np.max(np.abs(body_values[0]))),
        peak_torque=float(np.max(np.abs(tau))),
        friction=friction, parameters=parameters,
        velocity_scale=float(velocity_scale))


@dataclasses.dataclass(frozen=True)
class SolveInfo:
    solver: str
    iterations: int       # function evaluations of the solver's callbacks
    solve_time: float     # s, wall clock of the solve
    status: str


class PlaneResult:
    """Properties of a plan that live in its PlanarPlan ``plane``."""

    @property
    def body(self):
        return self.plane.body

    @property
    def ball(self):
        return self.plane.ball

    @property
    def terminal_position_error(self):
        return self.plane.terminal_position_error

    @property
    def terminal_velocity_error(self):
        return self.plane.terminal_velocity_error

    @property
    def peak_lean(self):
        return self.plane.peak_lean

    @property
    def peak_torque(self):
        return self.plane.peak_torque

    def plane_trajectories(self):
        """{"x": PlaneTrajectories}: a planar plan plays in plane x."""
        return self.plane.plane_trajectories()


@dataclasses.dataclass(frozen=True)
class StaticPlan(PlaneResult):
    """A static-to-static move in one plane (Sec. IV): Eq. 9 with
    a1, a2 (rad) and tf (s) from t0."""
    a1: float
    a2: float
    tf: float
    t0: float
    plane: PlanarPlan
    info: SolveInfo

    def to_dict(self):
        """JSON-ready summary in degrees and seconds."""
        return {
            "a1_deg": float(np.degrees(self.a1)),
            "a2_deg": float(np.degrees(self.a2)),
            "tf_s": float(self.tf - self.t0),
            "terminal_position_error_rad": float(
                self.terminal_position_error),
            "terminal_velocity_error_rad_per_s": float(
                self.terminal_velocity_error),
            "peak_lean_deg": float(np.degrees(self.peak_lean)),
            "peak_torque_Nm": float(self.peak_torque),
            "solver": self.info.solver,
            "iterations": self.info.iterations,
            "solve_time_s": self.info.solve_time,
        }


@dataclasses.dataclass(frozen=True)
class PlaneState:
    """The state of one plane: ball angle theta (relative to the body) and
    body lean phi, with rates (rad, rad/s)."""
    theta: float = 0.0
    thetadot: float = 0.0
    phi: float = 0.0
    phidot: float = 0.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            check_finite_value(field.name, getattr(self, field.name))

    def floor(self, r):
        """(position, velocity) of the ball centre on the floor (m, m/s)."""
        return r * (self.theta + self.phi), r * (self.thetadot + self.phidot)

    @classmethod
    def at_rest(cls, position, r):
        """Static at a floor position (m)."""
        return cls(theta=position / r)


def plane_plan_from_floor(parameters, body, start, target_position,
                          target_velocity, friction, phi_f=0.0,
                          phidot_f=0.0,
                          velocity_scale=(
                              dynamics.DEFAULT_FRICTION_VELOCITY_SCALE)):
    """A PlanarPlan whose goals are floor targets, expressed as the ball
    angle at tf: theta_target = x / r - phi_f with the planned end lean
    phi_f (Eq. 12 ends there exactly; Eq. 9 ends within 2.5e-4 a2 of 0)."""
    r = parameters.r
    return make_planar_plan(
        parameters, body, start.theta, start.thetadot,
        target_position / r - phi_f, target_velocity / r - phidot_f,
        friction, velocity_scale)


@dataclasses.dataclass(frozen=True)
class Plan3D:
    """A move of the 3D robot: one PlanarPlan per plane, a shared tf;
    ``decision``: the planner's decision variables by name, angles in rad
    (a1_rad, direction_rad, phidot_xf_rad_per_s, ...)."""
    x: PlanarPlan
    y: PlanarPlan
    t0: float
    tf: float
    info: SolveInfo
    decision: dict

    @property
    def planes(self):
        return dict(zip(PLANES, (self.x, self.y)))

    def plane_trajectories(self):
        """{plane: PlaneTrajectories} of both planes."""
        return {plane: plan.plane_trajectories(plane)[plane]
                for plane, plan in self.planes.items()}

    def floor_path(self, times):
        """Planned (x, y) of the ball centre at times, shape (2, n) (m)."""
        return np.vstack([self.x.floor_position(times),
                          self.y.floor_position(times)])

    def end_state(self, plane):
        """The planned PlaneState at tf."""
        plan = self.planes[plane]
        ball = plan.ball.value(self.tf).ravel()
        phi, phidot, _ = plan.body.evaluate(np.array(self.tf))
        return PlaneState(theta=float(ball[0]), thetadot=float(ball[1]),
                          phi=float(phi), phidot=float(phidot))

    @property
    def peak_lean(self):
        """max sqrt(phi_x^2 + phi_y^2) along the plan (rad)."""
        t = dense_times(self.x.body)
        return float(np.max(np.hypot(self.x.body.value(t),
                                     self.y.body.value(t))))

    def to_dict(self):
        """JSON-ready summary: the decision in degrees (a1_rad becomes
        a1_deg), m, m/s, N m and s."""
        out = dict(_in_degrees(key, v) for key, v in self.decision.items())
        planes = (self.x, self.y)
        out.update({
            "tf_s": float(self.tf - self.t0),
            "terminal_position_error_m": [
                float(plan.parameters.r * plan.terminal_position_error)
                for plan in planes],
            "terminal_velocity_error_m_per_s": [
                float(plan.parameters.r * plan.terminal_velocity_error)
                for plan in planes],
            "peak_lean_deg": float(np.degrees(self.peak_lean)),
            "peak_torque_Nm": [plan.peak_torque for plan in planes],
            "solver": self.info.solver,
            "iterations": self.info.iterations,
            "solve_time_s": self.info.solve_time,
        })
        return out


def _in_degrees(key, value):
    """(key, value) of a decision entry at the surface: radians (_rad,
    _rad_per_s) in degrees (_deg, _deg_per_s)."""
    for inside, outside in (("_rad_per_s", "_deg_per_s"), ("_rad", "_deg")):
        if key.endswith(inside):
            return key[:-len(inside)] + outside, float(np.degrees(value))
    return key, float(value)


@dataclasses.dataclass(frozen=True)
class Waypoint:
    """A floor configuration: position (x, y) (m) and velocity (m/s)."""
    position: tuple
    velocity: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name in ("position", "velocity"):
            value = getattr(self, name)
            if len(value) != 2:
                raise ValueError(f"Waypoint {name} must be (x, y), got "
                                 f"{value!r}")
            for v in value:
                check_finite_value(f"Waypoint {name}", v)
        object.__setattr__(self, "position",
                           tuple(float(v) for v in self.position))
        object.__setattr__(self, "velocity",
                           tuple(float(v) for v in self.velocity))

    @property
    def static(self):
        return self.velocity == (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class WaypointPlan:
    """Consecutive Plan3D segments; phi and phidot continuous at joins."""
    segments: tuple
    info: SolveInfo

    @property
    def t0(self):
        return self.segments[0].t0

    @property
    def tf(self):
        return self.segments[-1].tf

    def segment_at(self, t):
        for segment in self.segments:
            if t <= segment.tf:
                return segment
        return self.segments[-1]

    def floor_path(self, times):
        times = np.asarray(times, dtype=float)
        out = np.empty((2, times.size))
        for i, t in enumerate(times):
            out[:, i] = self.segment_at(t).floor_path(np.array([t]))[:, 0]
        return out

    def _concatenate(self, pieces):
        pp = copy.copy(pieces[0])
        for piece in pieces[1:]:
            pp.ConcatenateInTime(piece)
        return pp

    def body_trajectory(self, plane):
        """phi_p of one plane over all segments (PiecewisePolynomial)."""
        return self._concatenate([s.planes[plane].body_trajectory()
                                  for s in self.segments])

    def ball_trajectory(self, plane):
        """[theta_p, thetadot_p] of one plane over all segments."""
        return self._concatenate([s.planes[plane].ball
                                  for s in self.segments])

    def torque_trajectory(self, plane):
        return self._concatenate([s.planes[plane].torque_trajectory()
                                  for s in self.segments])

    def plane_trajectories(self):
        """{plane: PlaneTrajectories} of both planes over all segments."""
        return {plane: PlaneTrajectories(
            self.body_trajectory(plane), self.ball_trajectory(plane),
            self.torque_trajectory(plane)) for plane in PLANES}

    @property
    def peak_lean(self):
        return max(segment.peak_lean for segment in self.segments)

    @property
    def final_errors(self):
        """Floor position and velocity errors at the last waypoint (m,
        m/s), per plane."""
        last = self.segments[-1]
        r = last.x.parameters.r
        return ([r * last.x.terminal_position_error,
                 r * last.y.terminal_position_error],
                [r * last.x.terminal_velocity_error,
                 r * last.y.terminal_velocity_error])
