"""A motion-primitive library (the paper's Sec. VIII "collection of useful
behaviors"): free-form minimum-time static-to-static moves precomputed
over a grid of distances and lean limits, stored in one JSON file with
the model they were planned for, and composed per plane to follow floor
waypoints.

Composition uses the paper's decoupled planes: each plane plays its own
sequence of primitives, and a new leg may start in one plane while the
other is still finishing the previous leg (``overlap``), so the robot
rounds a corner without stopping at it.
"""

import dataclasses
import hashlib
import json
import time

import numpy as np

from pydrake.trajectories import PiecewisePolynomial

from ballbot_drake.model import BallbotParameters, PLANES, dynamics, read_text
from ballbot_drake.model.files import write_file
from ballbot_drake.planning.ball import solve_ball_trajectory
from ballbot_drake.planning.body import FreeformBodyTrajectory
from ballbot_drake.planning.checks import PlanningError
from ballbot_drake.planning.freeform import plan_freeform_move
from ballbot_drake.planning.plans import (
    PlaneState, PlaneTrajectories, make_planar_plan)

FORMAT = "ballbot_drake.primitives/1"


KINDS = ("static", "accelerate", "decelerate")


@dataclasses.dataclass(frozen=True)
class Primitive:
    """A move of ``distance`` (m, > 0, in the direction of motion) under
    ``max_lean`` (rad): phi'' knot values (rad/s^2) over ``duration`` (s),
    upright at both ends.  kind "static": rest to rest; "accelerate": rest
    to ``speed`` (m/s); "decelerate": ``speed`` to rest (the non-static
    "through" primitives)."""
    distance: float
    max_lean: float
    duration: float
    accelerations: tuple
    kind: str = "static"
    speed: float = 0.0

    @property
    def start_speed(self):
        return self.speed if self.kind == "decelerate" else 0.0

    @property
    def end_speed(self):
        return self.speed if self.kind == "accelerate" else 0.0

    def body(self, t0=0.0, sign=1.0):
        return FreeformBodyTrajectory(sign * np.asarray(self.accelerations),
                                      t0 + self.duration, t0=t0)


def _describe(job):
    distance, max_lean, _, kind, speed = job
    through = f" at {speed:g} m/s" if kind != "static" else ""
    return (f"the {kind} primitive of {distance:g} m under "
            f"{np.degrees(max_lean):g} deg{through}")


def _plan_primitive(job):
    """The Primitive of one job (distance, max_lean, parameter vector,
    kind, speed); PlanningError naming the job if it cannot be planned."""
    distance, max_lean, values, kind, speed = job
    p = BallbotParameters.from_vector(values)
    try:
        if kind == "decelerate":
            plan = plan_freeform_move(
                p, start=PlaneState(thetadot=speed / p.r),
                theta_target=distance / p.r, max_lean=max_lean)
        else:
            plan = plan_freeform_move(
                p, 0.0, distance / p.r, max_lean=max_lean,
                thetadot_target=speed / p.r if kind == "accelerate"
                else 0.0)
    except (PlanningError, ValueError) as e:
        raise PlanningError(f"{_describe(job)}: {e}") from e
    return Primitive(distance=distance, max_lean=max_lean,
                     duration=float(plan.tf - plan.t0),
                     accelerations=tuple(float(a) for a in
                                         plan.body.accelerations),
                     kind=kind, speed=float(speed))


@dataclasses.dataclass(frozen=True)
class PrimitiveLibrary:
    parameters: BallbotParameters
    primitives: tuple

    def lookup(self, distance, max_lean, kind="static", speed=0.0):
        """The primitive for |distance| (m) under max_lean (rad) (and, for
        the through kinds, speed m/s); raises KeyError naming what is
        available."""
        for primitive in self.primitives:
            if primitive.kind == kind and np.isclose(
                    primitive.speed, speed, atol=1e-12) and np.isclose(
                    primitive.distance, abs(distance), atol=1e-9) and \
                    np.isclose(primitive.max_lean, max_lean, atol=1e-12):
                return primitive
        available = sorted({(pr.distance, round(np.degrees(pr.max_lean), 6))
                            for pr in self.primitives})
        raise KeyError(f"no primitive for {abs(distance):g} m at "
                       f"{np.degrees(max_lean):g} deg; the library has "
                       f"(m, deg) {available}")

    def _payload(self):
        return {
            "format": FORMAT,
            "parameters": dataclasses.asdict(self.parameters),
            "primitives": [dataclasses.asdict(p) for p in self.primitives],
        }

    def save(self, filename):
        payload = self._payload()
        text = json.dumps(payload, sort_keys=True)
        payload["sha256"] = hashlib.sha256(text.encode()).hexdigest()
        write_file(filename, json.dumps(payload, indent=1, sort_keys=True))

    @classmethod
    def load(cls, filename, parameters=None):
        """Loads and checks a library file: a corrupted file (bad JSON,
        wrong format, checksum mismatch) or one planned for other
        parameters than ``parameters`` (default Table I) raises
        ValueError."""
        expected = parameters or BallbotParameters()
        try:
            payload = json.loads(read_text(filename))
        except (OSError, ValueError) as e:
            raise ValueError(f"cannot read the primitive library "
                             f"{filename}: {e}") from e
        if not isinstance(payload, dict):
            raise ValueError(f"the primitive library {filename} must be a "
                             f"JSON object, got a {type(payload).__name__}")
        unknown = sorted(set(payload) - set(_ROOT_KEYS))
        missing = sorted(set(_ROOT_KEYS) - set(payload))
        if unknown or missing:
            raise ValueError(f"the primitive library {filename}: unknown "
                             f"keys {unknown}, missing keys {missing}; "
                             f"expected {list(_ROOT_KEYS)}")
        checksum = payload.pop("sha256")
        text = json.dumps(payload, sort_keys=True)
        if hashlib.sha256(text.encode()).hexdigest() != checksum:
            raise ValueError(f"the primitive library {filename} is "
                             f"corrupted (checksum mismatch)")
        if payload.get("format") != FORMAT:
            raise ValueError(f"{filename} is not a {FORMAT} file")
        if not isinstance(payload["parameters"], dict):
            raise ValueError(f"{filename}: 'parameters' must be an object")
        try:
            stored = BallbotParameters(**payload["parameters"])
        except TypeError as e:
            raise ValueError(f"{filename}: bad 'parameters': {e}") from e
        if stored != expected:
            changed = [name for name in dataclasses.asdict(stored)
                       if getattr(stored, name) != getattr(expected, name)]
            raise ValueError(
                f"the primitive library {filename} is stale: planned for "
                f"other parameters ({', '.join(changed)} differ); "
                f"regenerate it")
        if not isinstance(payload.get("primitives"), list):
            raise ValueError(f"{filename}: 'primitives' must be a list")
        primitives = tuple(
            _primitive_from_record(filename, i, record)
            for i, record in enumerate(payload["primitives"]))
        for i, primitive in enumerate(primitives):
            check_primitive_terminal(stored, primitive,
                                     f"{filename}: primitive {i}")
        return cls(parameters=stored, primitives=primitives)


#: The largest terminal errors (rad, rad/s) a stored primitive's replayed
#: ball trajectory and body angle may have on load: 10 x the free-form
#: planner's terminal tolerance (1e-6).
LOAD_TOLERANCE = 1e-5

_ROOT_KEYS = ("format", "parameters", "primitives", "sha256")

_FIELDS = ("distance", "max_lean", "duration", "accelerations", "kind",
           "speed")


def _number(where, name, value, positive):
    """A stored number, finite and > 0 (``positive``) or >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: {name} must be a number, got "
                         f"{value!r:.60}")
    if not np.isfinite(value) or not (value > 0 if positive
                                      else value >= 0):
        relation = "> 0" if positive else ">= 0"
        raise ValueError(f"{where}: {name} must be finite and {relation}, "
                         f"got {value!r}")
    return float(value)


def _primitive_from_record(filename, index, record):
    """A Primitive from one stored record, its schema checked: known
    fields only, kind in KINDS, finite numbers, positive durations,
    distances and leans; ValueError naming the primitive and field."""
    where = f"{filename}: primitive {index}"
    if not isinstance(record, dict):
        raise ValueError(f"{where} must be an object, got "
                         f"{type(record).__name__}")
    unknown = sorted(set(record) - set(_FIELDS))
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown}; expected "
                         f"{sorted(_FIELDS)}")
    missing = sorted(set(_FIELDS) - {"kind", "speed"} - set(record))
    if missing:
        raise ValueError(f"{where}: missing field(s) {missing}")
    kind = record.get("kind", "static")
    if kind not in KINDS:
        raise ValueError(f"{where}: kind must be one of {KINDS}, got "
                         f"{kind!r:.60}")
    values = {name: _number(where, name, record[name], True)
              for name in ("distance", "max_lean", "duration")}
    speed = _number(where, "speed", record.get("speed", 0.0),
                    kind != "static")
    accelerations = record["accelerations"]
    if not isinstance(accelerations, list) or len(accelerations) < 2:
        raise ValueError(f"{where}: accelerations must be a list of >= 2 "
                         f"numbers")
    accelerations = tuple(_signed(where, j, a)
                          for j, a in enumerate(accelerations))
    return Primitive(accelerations=accelerations, kind=kind, speed=speed,
                     **values)


def _signed(where, j, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not np.isfinite(value):
        raise ValueError(f"{where}: accelerations[{j}] must be a finite "
                         f"number, got {value!r:.60}")
    return float(value)


def check_primitive_terminal(parameters, primitive, where,
                             tolerance=LOAD_TOLERANCE):
    """Replays a primitive's ball trajectory (solve_ball_trajectory,
    Eq. 8 by quadrature) from its body-angle knots and raises ValueError
    naming ``where`` if it does not end at its distance and end speed,
    upright and at rest in lean, within ``tolerance`` (rad, rad/s)."""
    p = parameters
    body = primitive.body()
    ball = solve_ball_trajectory(p, body, 0.0, primitive.start_speed / p.r)
    theta, thetadot = ball.value(body.tf).ravel()
    phi, phidot, _ = body.evaluate(np.array([body.tf]))
    errors = {"ball angle (rad)": theta - primitive.distance / p.r,
              "ball rate (rad/s)": thetadot - primitive.end_speed / p.r,
              "lean (rad)": phi[0], "lean rate (rad/s)": phidot[0]}
    bad = {name: float(e) for name, e in errors.items()
           if not abs(e) <= tolerance}
    if bad:
        text = ", ".join(f"{name} off by {e:.3g}" for name, e in bad.items())
        raise ValueError(
            f"{where} ({primitive.kind}, {primitive.distance:g} m) does not "
            f"reach its end state: {text} (tolerance {tolerance:g}); the "
            f"file was edited or is corrupted; regenerate it")


def generate_library(*, distances=(0.5, 1.0, 2.0, 3.0, 4.0),
                     leans_deg=(0.5, 1.0, 2.0), through_distances=(),
                     through_speeds=(), parameters=None, map=map):
    """Plans every static (distance, lean limit) primitive and every
    through (accelerate and decelerate) primitive over through_distances x
    through_speeds (m/s) x lean limits, as ``map(function, jobs)`` (the
    builtin map: in this process; e.g. a partial of
    ballbot_drake.parallel.ordered_map: on processes or a Dask cluster).
    Returns (PrimitiveLibrary, seconds).  A primitive that cannot be
    planned raises PlanningError naming it (with the builtin map its
    exception is the cause); a map that returns something else than a
    Primitive in a job's place (a failure record) raises PlanningError
    naming every failed job and what the map returned for it."""
    p = parameters or BallbotParameters()
    values = tuple(p.to_vector())
    jobs = [(float(d), float(np.radians(lean)), values, "static", 0.0)
            for d in distances for lean in leans_deg]
    jobs += [(float(d), float(np.radians(lean)), values, kind, float(v))
             for kind in ("accelerate", "decelerate")
             for d in through_distances for v in through_speeds
             for lean in leans_deg]
    for job in jobs:
        d, lean = job[0], job[1]
        if job[3] != "static" and not (np.isfinite(job[4]) and job[4] > 0):
            raise ValueError(f"through speeds must be > 0, got {job[4]!r}")
        if not (np.isfinite(d) and d > 0 and np.isfinite(lean) and
                lean > 0):
            raise ValueError(f"distances and leans must be > 0, got "
                             f"{d!r} m, {np.degrees(lean)!r} deg")
    start = time.perf_counter()
    results = list(map(_plan_primitive, jobs))
    failed = [f"{_describe(job)}: {getattr(result, 'reason', result)}"
              for job, result in zip(jobs, results)
              if not isinstance(result, Primitive)]
    if failed:
        raise PlanningError(f"{len(failed)} of {len(jobs)} primitives "
                            f"failed: " + "; ".join(failed))
    return (PrimitiveLibrary(parameters=p, primitives=tuple(results)),
            time.perf_counter() - start)


@dataclasses.dataclass
class ComposedPath:
    """Per-plane sequences of primitives with start times: playable by the
    closed loop (planes() gives PlanarPlans per plane and leg)."""
    legs: list           # [(plane, t0, PlanarPlan)]
    waypoints: list
    tf: float

    def plane_plan(self, plane):
        return [leg for leg in self.legs if leg[0] == plane]


def _leg_plan(p, body, theta0, thetadot0, distance, thetadot_end):
    return make_planar_plan(p, body, theta0, thetadot0,
                            theta0 + distance / p.r, thetadot_end)


def compose(library, waypoints, *, max_lean=np.radians(1.0), overlap=1.0,
            start=(0.0, 0.0), through_speed=None):
    """Follows floor waypoints [(x, y), ...] with library primitives.

    A leg along an axis moves one plane with the primitive for its length;
    a diagonal leg plays the rotated primitive for its length in both
    planes.  With ``through_speed`` (m/s), consecutive legs along the same
    axis in the same direction are one run that passes its inner waypoints
    without stopping: an "accelerate" primitive, a cruise at the speed
    (upright, constant ball rate) and a "decelerate" primitive, the
    longest ones in the library that fit.  With ``overlap`` in (0, 1], a
    run starts, in the other plane, when the previous run's last (braking)
    primitive is (1 - overlap) done, so corners are rounded without
    stopping; overlap = 0 stops at every corner.  A plane plays one leg at
    a time.  Returns a ComposedPath.
    """
    if not 0.0 <= overlap <= 1.0:
        raise ValueError(f"overlap must be in [0, 1], got {overlap!r}")
    if through_speed is not None and not (np.isfinite(through_speed)
                                          and through_speed > 0):
        raise ValueError(f"through_speed must be > 0, got "
                         f"{through_speed!r}")
    p = library.parameters
    points = [np.asarray(start, dtype=float)]
    for i, waypoint in enumerate(waypoints):
        target = np.asarray(waypoint, dtype=float)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise ValueError(f"waypoint {i} must be a finite (x, y), got "
                             f"{waypoint!r}")
        if np.allclose(target, points[-1], atol=1e-12):
            raise ValueError(f"waypoint {i} repeats the previous one")
        points.append(target)
    deltas = [b - a for a, b in zip(points[:-1], points[1:])]
    # Runs of collinear axis-aligned legs (only with through_speed).
    runs = []
    for delta in deltas:
        axis = [j for j in range(2) if abs(delta[j]) >= 1e-12]
        key = (axis[0], np.sign(delta[axis[0]])) if len(axis) == 1 else None
        if through_speed is not None and key is not None and runs and \
                runs[-1][0] == key:
            runs[-1][1].append(delta)
        else:
            runs.append((key, [delta]))
    legs = []
    position = points[0].copy()
    t = 0.0
    end = 0.0
    busy = {0: 0.0, 1: 0.0}  # when each plane finishes its last leg
    for key, run in runs:
        total = np.sum(run, axis=0)
        planes_used = [j for j in range(2) if abs(total[j]) >= 1e-12]
        # A plane plays one leg at a time: overlap only across planes.
        run_start = max([t] + [busy[j] for j in planes_used])
        if key is not None and len(run) > 1:
            legs_run, duration = _through_run(
                library, p, key, total, position, run_start, max_lean,
                through_speed)
            legs += legs_run
            run_end = run_start + duration
        else:
            moving = [j for j in range(2) if abs(total[j]) >= 1e-12]
            if len(moving) == 2:
                length = float(np.hypot(*total))
                primitive = library.lookup(length, max_lean)
                factors = total / length
            else:
                primitive = library.lookup(total[moving[0]], max_lean)
                factors = np.sign(total)
            for j in moving:
                body = primitive.body(t0=run_start, sign=factors[j])
                legs.append((PLANES[j], run_start, _leg_plan(
                    p, body, position[j] / p.r, 0.0, total[j], 0.0)))
            run_end = run_start + primitive.duration
        end = max(end, run_end)
        for j in planes_used:
            busy[j] = run_end
        # The next run may start once the last (braking) primitive of
        # this one is (1 - overlap) done.
        last_start = max(leg[1] for leg in legs)
        t = last_start + (1.0 - overlap) * (run_end - last_start)
        position = position + total
    return ComposedPath(legs=legs, waypoints=list(waypoints), tf=end)


def _through_run(library, p, key, total, position, t0, max_lean, speed):
    """accelerate + cruise + decelerate along one axis for a run."""
    j, sign = key
    length = abs(total[j])
    fits = sorted({pr.distance for pr in library.primitives
                   if pr.kind == "accelerate" and np.isclose(pr.speed, speed)
                   and np.isclose(pr.max_lean, max_lean)
                   and 2 * pr.distance <= length + 1e-12})
    if not fits:
        raise KeyError(f"no through primitives at {speed:g} m/s and "
                       f"{np.degrees(max_lean):g} deg short enough for a "
                       f"{length:g} m run")
    d = fits[-1]
    accelerate = library.lookup(d, max_lean, "accelerate", speed)
    decelerate = library.lookup(d, max_lean, "decelerate", speed)
    plane = PLANES[j]
    r = p.r
    rate = sign * speed / r
    theta = position[j] / r
    legs = []
    t = t0
    body = accelerate.body(t0=t, sign=sign)
    legs.append((plane, t, _leg_plan(p, body, theta, 0.0, sign * d, rate)))
    t += accelerate.duration
    theta += sign * d / r
    cruise = length - 2 * d
    if cruise > 1e-9:
        duration = cruise / speed
        body = FreeformBodyTrajectory(np.zeros(4), t + duration, t0=t)
        legs.append((plane, t, _leg_plan(p, body, theta, rate,
                                         sign * cruise, rate)))
        t += duration
        theta += sign * cruise / r
    body = decelerate.body(t0=t, sign=sign)
    legs.append((plane, t, _leg_plan(p, body, theta, rate, sign * d, 0.0)))
    t += decelerate.duration
    return legs, t - t0


def composed_plane_trajectories(path, parameters=None, rate_hz=100.0):
    """{plane: PlaneTrajectories} for simulation.build_closed_loop: each
    plane's legs in time order, at rest between them, sampled at rate_hz
    into C1 cubic Hermite trajectories (phi with its exact rate; theta with its
    exact rate and the Eq. 8 acceleration).  Legs of one plane must not
    overlap in time."""
    p = parameters or BallbotParameters()
    times = np.linspace(0.0, path.tf, int(np.ceil(path.tf * rate_hz)) + 1)
    out = {}
    for plane in PLANES:
        legs = sorted((leg[2] for leg in path.plane_plan(plane)),
                      key=lambda plan: plan.t0)
        for a, b in zip(legs[:-1], legs[1:]):
            if b.t0 < a.tf - 1e-9:
                raise ValueError(f"legs of plane {plane} overlap in time "
                                 f"({a.t0:g}-{a.tf:g} s and {b.t0:g}-"
                                 f"{b.tf:g} s)")
        phi = np.zeros_like(times)
        phidot = np.zeros_like(times)
        phiddot = np.zeros_like(times)
        theta = np.full_like(times, legs[0].theta_start if legs else 0.0)
        thetadot = np.zeros_like(times)
        tau = np.zeros_like(times)
        for plan in legs:
            inside = (times >= plan.t0) & (times <= plan.tf)
            phi[inside], phidot[inside], phiddot[inside] = \
                plan.body.evaluate(times[inside])
            ball = plan.ball.vector_values(times[inside])
            theta[inside], thetadot[inside] = ball[0], ball[1]
            theta[times > plan.tf] = plan.theta_target
            thetadot[times > plan.tf] = plan.thetadot_target
            tau[inside] = plan.torque(times[inside])
        thetaddot = dynamics.ball_acceleration(p, phi, phidot, phiddot)
        body = PiecewisePolynomial.CubicHermite(times, phi[None],
                                                phidot[None])
        ball = PiecewisePolynomial.CubicHermite(
            times, np.vstack([theta, thetadot]),
            np.vstack([thetadot, thetaddot]))
        torque = PiecewisePolynomial.FirstOrderHold(times, tau[None])
        out[plane] = PlaneTrajectories(body=body, ball=ball, torque=torque)
    return out


__all__ = ["Primitive", "PrimitiveLibrary", "generate_library", "compose",
           "ComposedPath", "composed_plane_trajectories"]
