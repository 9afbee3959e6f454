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
import multiprocessing
import time
from pathlib import Path

import numpy as np

from ballbot_drake.freeform import FreeformBodyTrajectory, plan_freeform_move
from ballbot_drake.parameters import BallbotParameters
from ballbot_drake.planning import make_planar_plan

FORMAT = "ballbot_drake.primitives/1"


@dataclasses.dataclass(frozen=True)
class Primitive:
    """A static-to-static move of ``distance`` (m, >= 0, in the direction
    of motion) under ``max_lean`` (rad): phi'' knot values (rad/s^2) over
    ``duration`` (s)."""
    distance: float
    max_lean: float
    duration: float
    accelerations: tuple

    def body(self, t0=0.0, sign=1.0):
        return FreeformBodyTrajectory(sign * np.asarray(self.accelerations),
                                      t0 + self.duration, t0=t0)


def _plan_primitive(args):
    distance, max_lean, values = args
    p = BallbotParameters.from_vector(values)
    plan = plan_freeform_move(p, 0.0, distance / p.r, max_lean=max_lean)
    return Primitive(distance=distance, max_lean=max_lean,
                     duration=float(plan.tf - plan.t0),
                     accelerations=tuple(float(a) for a in
                                         plan.body.accelerations))


@dataclasses.dataclass(frozen=True)
class PrimitiveLibrary:
    parameters: BallbotParameters
    primitives: tuple

    def lookup(self, distance, max_lean):
        """The primitive for |distance| (m) under max_lean (rad); raises
        KeyError naming what is available."""
        for primitive in self.primitives:
            if np.isclose(primitive.distance, abs(distance), atol=1e-9) and \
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
        Path(filename).write_text(json.dumps(payload, indent=1,
                                             sort_keys=True))

    @classmethod
    def load(cls, filename, parameters=None):
        """Loads and checks a library file: a corrupted file (bad JSON,
        wrong format, checksum mismatch) or one planned for other
        parameters than ``parameters`` (default Table I) raises
        ValueError."""
        expected = parameters or BallbotParameters()
        try:
            payload = json.loads(Path(filename).read_text())
            checksum = payload.pop("sha256")
            text = json.dumps(payload, sort_keys=True)
        except (OSError, ValueError, KeyError, AttributeError) as e:
            raise ValueError(f"cannot read the primitive library "
                             f"{filename}: {e}") from e
        if hashlib.sha256(text.encode()).hexdigest() != checksum:
            raise ValueError(f"the primitive library {filename} is "
                             f"corrupted (checksum mismatch)")
        if payload.get("format") != FORMAT:
            raise ValueError(f"{filename} is not a {FORMAT} file")
        stored = BallbotParameters(**payload["parameters"])
        if stored != expected:
            changed = [name for name in dataclasses.asdict(stored)
                       if getattr(stored, name) != getattr(expected, name)]
            raise ValueError(
                f"the primitive library {filename} is stale: planned for "
                f"other parameters ({', '.join(changed)} differ); "
                f"regenerate it")
        primitives = tuple(Primitive(**{**p, "accelerations": tuple(
            p["accelerations"])}) for p in payload["primitives"])
        return cls(parameters=stored, primitives=primitives)


def generate_library(*, distances=(0.5, 1.0, 2.0, 3.0, 4.0),
                     leans_deg=(0.5, 1.0, 2.0), parameters=None, workers=1,
                     scheduler=None, progress=None):
    """Plans every (distance, lean limit) primitive, on ``workers`` local
    processes or a Dask cluster (``scheduler``: address or Client).
    Returns (PrimitiveLibrary, seconds)."""
    p = parameters or BallbotParameters()
    jobs = [(float(d), float(np.radians(lean)), tuple(p.to_vector()))
            for d in distances for lean in leans_deg]
    for d, lean, _ in jobs:
        if not (np.isfinite(d) and d > 0 and np.isfinite(lean) and lean > 0):
            raise ValueError(f"distances and leans must be > 0, got "
                             f"{d!r} m, {np.degrees(lean)!r} deg")
    start = time.perf_counter()
    results = []
    if scheduler is not None:
        from distributed import Client, as_completed
        client = scheduler if isinstance(scheduler, Client) else \
            Client(scheduler)
        try:
            futures = client.map(_plan_primitive, jobs, pure=False)
            order = {f.key: i for i, f in enumerate(futures)}
            results = [None] * len(jobs)
            for n, future in enumerate(as_completed(futures), start=1):
                results[order[future.key]] = future.result()
                if progress:
                    progress(n, len(jobs))
        finally:
            if client is not scheduler:
                client.close()
    elif workers == 1:
        for n, job in enumerate(jobs, start=1):
            results.append(_plan_primitive(job))
            if progress:
                progress(n, len(jobs))
    else:
        context = multiprocessing.get_context("spawn")
        with context.Pool(workers) as pool:
            for n, result in enumerate(pool.imap(_plan_primitive, jobs),
                                       start=1):
                results.append(result)
                if progress:
                    progress(n, len(jobs))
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


def compose(library, waypoints, *, max_lean=np.radians(1.0), overlap=1.0,
            start=(0.0, 0.0)):
    """Follows floor waypoints [(x, y), ...] leg by leg with library
    primitives: a leg along an axis moves one plane with the primitive for
    its length; a diagonal leg plays the primitive for its length rotated
    into both planes.  With overlap
    in (0, 1], a leg starts when the previous one is (1 - overlap) done in
    its plane; overlap = 0 stops at every waypoint.  Returns a
    ComposedPath."""
    if not 0.0 <= overlap <= 1.0:
        raise ValueError(f"overlap must be in [0, 1], got {overlap!r}")
    p = library.parameters
    legs = []
    position = np.array(start, dtype=float)
    t = 0.0
    previous_end = 0.0
    for i, waypoint in enumerate(waypoints):
        target = np.asarray(waypoint, dtype=float)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise ValueError(f"waypoint {i} must be a finite (x, y), got "
                             f"{waypoint!r}")
        delta = target - position
        leg_start = t
        leg_end = t
        moving = [j for j in range(2) if abs(delta[j]) >= 1e-12]
        if len(moving) == 2:
            # A diagonal leg: the primitive for its length, rotated into
            # the planes (phi_j = (delta_j / |delta|) phi; exact for small
            # angles, each plane's miss is in its PlanarPlan).
            length = float(np.hypot(*delta))
            primitive = library.lookup(length, max_lean)
            factors = delta / length
        elif moving:
            primitive = library.lookup(delta[moving[0]], max_lean)
            factors = np.sign(delta)
        for j in moving:
            plane = ("x", "y")[j]
            body = primitive.body(t0=leg_start, sign=factors[j])
            theta0 = position[j] / p.r
            plan = make_planar_plan(p, body, theta0, 0.0, theta0 +
                                    delta[j] / p.r, 0.0)
            legs.append((plane, leg_start, plan))
            leg_end = max(leg_end, leg_start + primitive.duration)
        if leg_end == leg_start:
            raise ValueError(f"waypoint {i} repeats the previous one")
        previous_end = leg_end
        t = leg_start + (1.0 - overlap) * (leg_end - leg_start) \
            if overlap > 0 else leg_end
        position = target
    return ComposedPath(legs=legs, waypoints=list(waypoints),
                        tf=previous_end)


def composed_plane_trajectories(path, parameters=None, rate_hz=100.0):
    """{plane: PlanePlan} for closed_loop.build_closed_loop: each plane's
    legs in time order, at rest between them, sampled at rate_hz into C1
    cubic Hermite trajectories (phi with its exact rate; theta with its
    exact rate and the Eq. 8 acceleration).  Legs of one plane must not
    overlap in time."""
    from pydrake.trajectories import PiecewisePolynomial
    from ballbot_drake import dynamics
    from ballbot_drake.closed_loop import PlanePlan
    p = parameters or BallbotParameters()
    times = np.linspace(0.0, path.tf, int(np.ceil(path.tf * rate_hz)) + 1)
    out = {}
    for plane in ("x", "y"):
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
            thetadot[times > plan.tf] = 0.0
            tau[inside] = plan.torque(times[inside])
        thetaddot = dynamics.ball_acceleration(p, phi, phidot, phiddot)
        body = PiecewisePolynomial.CubicHermite(times, phi[None],
                                                phidot[None])
        ball = PiecewisePolynomial.CubicHermite(
            times, np.vstack([theta, thetadot]),
            np.vstack([thetadot, thetaddot]))
        torque = PiecewisePolynomial.FirstOrderHold(times, tau[None])
        out[plane] = PlanePlan(body=body, ball=ball, torque=torque)
    return out


__all__ = ["Primitive", "PrimitiveLibrary", "generate_library", "compose",
           "ComposedPath", "composed_plane_trajectories"]
