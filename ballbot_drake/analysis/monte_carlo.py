"""Monte Carlo over plant parameters, initial lean and sensor noise: the
3D move under sampled conditions, on local processes or a Dask cluster
(ballbot_drake.parallel.ordered_map).  The planner and controllers use the
nominal BallbotParameters; each sample's plant parameters are set in a
fresh context of a Diagram built once per worker."""

import dataclasses
import time

import numpy as np

from ballbot_drake.model import BallbotParameters
from ballbot_drake.parallel import ordered_map
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import (
    DEFAULT_SETTINGS, build_closed_loop, build_fused_closed_loop, simulate)

#: The integrator of a sample: with sensor noise runge_kutta3 1e-3 (the
#: 10 ms noise events bound the step, and Radau3's Jacobian is redone
#: after each); without, DEFAULT_SETTINGS (radau3 1e-3: a few hundred
#: steps, the final position within 0.005 mm of runge_kutta3 1e-5,
#: where runge_kutta3 1e-3 is 0.007 mm off).
NOISE_SETTINGS = dict(integrator="runge_kutta3", accuracy=1e-3)


@dataclasses.dataclass(frozen=True)
class MonteCarloSpec:
    """The sampled distributions (relative factors on the nominal plant;
    angles in deg):  m_body, l ~ N(1, 0.05); I_body ~ N(1, 0.1);
    D_c, D_v ~ U(0.5, 1.5); initial lean in each plane ~ N(0, 0.5 deg);
    sensor noise sigma_theta = 0.001 rad (encoder), sigma_phi = 0.005 deg
    (IMU), resampled every 10 ms."""
    mass_sigma: float = 0.05
    com_sigma: float = 0.05
    inertia_sigma: float = 0.1
    friction_range: tuple = (0.5, 1.5)
    lean_sigma_deg: float = 0.5
    sigma_theta: float = 1e-3
    sigma_phi_deg: float = 0.005
    success_radius_m: float = 0.02
    #: False: no sensor noise (model mismatch, initial leans, pushes).
    sensor_noise: bool = True
    #: "fused" (build_fused_closed_loop, each sample's parameters
    #: substituted into expressions generated once per worker) or
    #: "separate" (build_closed_loop, the parameters in the context).
    path: str = "fused"


def sample_inputs(spec, rng, nominal):
    """One sample: (plant BallbotParameters, initial leans (x, y) rad,
    noise seed)."""
    lo, hi = spec.friction_range
    factors = {
        "m_body": max(0.2, 1 + spec.mass_sigma * rng.standard_normal()),
        "l": max(0.2, 1 + spec.com_sigma * rng.standard_normal()),
        "I_body": max(0.2, 1 + spec.inertia_sigma * rng.standard_normal()),
        "D_c": rng.uniform(lo, hi),
        "D_v": rng.uniform(lo, hi),
    }
    leans = np.radians(spec.lean_sigma_deg) * rng.standard_normal(2)
    return nominal.scaled(**factors), leans, int(rng.integers(2**31))


_WORKER = {}


def _init_worker(spec, target):
    """Builds the worker's loop once: fused (a FusedTemplate: each
    sample's loop is baked by substitution, the same numbers in every
    process) or separate (bake_parameters False: the parameters are set
    in the context), with or without sensor noise."""
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), target)
    noise = (spec.sigma_theta, np.radians(spec.sigma_phi_deg)) \
        if spec.sensor_noise else None
    if spec.path == "fused":
        _WORKER["loop"] = build_fused_closed_loop(
            plan, sensor_noise=noise, template=True)
    else:
        _WORKER["loop"] = build_closed_loop(
            plan, sensor_noise=noise, bake_parameters=False)
    _WORKER["spec"], _WORKER["target"] = spec, target


def _run_sample(args):
    plant, leans, seed, key = args
    if _WORKER.get("key") != key:
        # Once per worker process (or in this one): build the Diagram.
        _init_worker(*key)
        _WORKER["key"] = key
    loop = _WORKER["loop"]
    settings = NOISE_SETTINGS if _WORKER["spec"].sensor_noise \
        else DEFAULT_SETTINGS
    m = simulate(loop, plant_parameters=plant, seed=seed, **settings,
                 initial_states={
                     "x": [0.0, leans[0], 0.0, 0.0],
                     "y": [0.0, leans[1], 0.0, 0.0]}).metrics
    target = _WORKER["target"]
    error = float(np.hypot(m["final_position"][0] - target[0],
                           m["final_position"][1] - target[1]))
    return error, bool(m["fell"])


def montecarlo(*, samples, seed=0, workers=1, target=(1.0, 1.0),
               spec=None, progress=None, scheduler=None):
    """The 3D move to ``target`` under sampled plant parameters, initial
    leans and sensor noise (MonteCarloSpec), on ``workers`` local
    processes, or on a Dask cluster when ``scheduler`` is given (an
    address "tcp://..." or a distributed.Client); each worker builds the
    Diagram once and runs every sample in a fresh context.  The same seed
    gives the same numbers.  Returns {"errors": array (m), "fell": array,
    "success_rate", "samples", "wall_time_s"}."""
    if samples < 1 or workers < 1:
        raise ValueError(f"need samples >= 1 and workers >= 1, got "
                         f"{samples}, {workers}")
    spec = spec or MonteCarloSpec()
    rng = np.random.default_rng(seed)
    nominal = BallbotParameters()
    inputs = [sample_inputs(spec, rng, nominal) for _ in range(samples)]
    start = time.perf_counter()
    key = (spec, tuple(target))
    results = ordered_map(_run_sample, [item + (key,) for item in inputs],
                          workers=workers, scheduler=scheduler,
                          progress=progress)
    wall = time.perf_counter() - start
    errors = np.array([r[0] for r in results])
    fell = np.array([r[1] for r in results])
    success = (~fell) & (errors < spec.success_radius_m)
    return {"errors": errors, "fell": fell,
            "success_rate": float(success.mean()), "samples": samples,
            "wall_time_s": wall}
