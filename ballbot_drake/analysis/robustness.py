"""Robustness studies: model mismatch, the largest survivable push, the
sample-and-hold rate, and Monte Carlo over plant parameters, initial lean
and sensor noise.  The planner and controllers always use the nominal
BallbotParameters; the simulated plant's parameters are set per run in its
context (the diagram is built once)."""

import dataclasses
import time

import numpy as np

from ballbot_drake.analysis.linear import broken_loop, margins
from ballbot_drake.simulation import build_closed_loop, simulate
from ballbot_drake.parallel import ordered_map, terminal_progress
from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import plan_static_move, plan_static_move_3d
from ballbot_drake.model import PAPER_MAX_LEAN

MISMATCH_FIELDS = ("m_body", "I_body", "l", "D_c")


def mismatch_study(*, fractions=(-0.2, 0.2), fields=MISMATCH_FIELDS,
                   parameters=None):
    """The 1 m and the (1, 1) m runs with each of ``fields`` of the
    simulated plant off by each fraction (planner and controllers keep the
    nominal model).  Returns rows (field, fraction, run, final error m,
    fell, peak lean deg)."""
    p = parameters or BallbotParameters()
    plans = {
        "1 m": plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN),
        "(1, 1) m": plan_static_move_3d(p, (0, 0), (1, 1)),
    }
    targets = {"1 m": (1.0, 0.0), "(1, 1) m": (1.0, 1.0)}
    loops = {name: build_closed_loop(plan, plant_parameters=p,
                                     controller_parameters=p)
             for name, plan in plans.items()}
    rows = []
    for field in fields:
        for fraction in fractions:
            plant = p.scaled(**{field: 1.0 + fraction})
            for name, loop in loops.items():
                m = simulate(loop, plant_parameters=plant).metrics
                goal = targets[name]
                error = float(np.hypot(m["final_position"][0] - goal[0],
                                       m["final_position"][1] - goal[1]))
                rows.append((field, fraction, name, error, m["fell"],
                             m["peak_lean_deg"]))
    return rows


def max_push(*, during_move=False, duration=0.1, upper=2000.0,
             tolerance=1.0, controller="pid", parameters=None,
             torque_limit=None):
    """The largest push (N, held for ``duration`` s, so impulse = F
    duration N s) on the body that the loop survives, by bisection on the
    force: at rest (push at t = 1 s) or mid-move (the 1 m move, pushed
    forward at the plan's peak speed, t = tf / 2).  "Survives": never past
    30 deg and back within 0.5 deg of the plan's lean at the end."""
    p = parameters or BallbotParameters()
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN) \
        if during_move else None
    t_push = plan.tf / 2 if during_move else 1.0
    t_final = (plan.tf + 8.0) if during_move else 10.0

    def survives(force):
        loop = build_closed_loop(plan, controller=controller,
                                 torque_limit=torque_limit,
                                 push={"x": (t_push, duration, force)})
        m = simulate(loop, t_final=t_final, integrator="runge_kutta3",
                     accuracy=1e-4).metrics
        return (not m["fell"]) and abs(m["final_lean_deg"][0]) < 0.5

    lo, hi = 0.0, upper
    if survives(hi):
        return hi * duration
    while hi - lo > tolerance:
        mid = (lo + hi) / 2
        if survives(mid):
            lo = mid
        else:
            hi = mid
    return lo * duration


def sample_rate_study(rates_hz=(1000.0, 200.0, 100.0, 66.7, 50.0),
                      parameters=None):
    """For each controller rate: the balancing loop's delay margin minus
    the sample-and-hold's effective delay (1.5 periods: half a period of
    hold plus a period of sampling latency) and whether the 1 m move still
    succeeds (within 1 cm, not fallen)."""
    p = parameters or BallbotParameters()
    delay_margin = margins(broken_loop(loop="balancing")).delay_margin_s
    plan = plan_static_move(p, 0.0, 1 / p.r, max_lean=PAPER_MAX_LEAN)
    rows = []
    for rate in rates_hz:
        period = 1.0 / rate
        m = simulate(build_closed_loop(plan, control_period=period),
                     integrator="runge_kutta3", accuracy=1e-4).metrics
        rows.append({"rate_hz": rate,
                     "remaining_delay_margin_s": delay_margin - 1.5 * period,
                     "fell": m["fell"],
                     "final_error_m": abs(m["final_position"][0] - 1.0)})
    return rows


# ---------------------------------------------------------------------------
# Monte Carlo.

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
    p = BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), target)
    _WORKER["loop"] = build_closed_loop(
        plan, sensor_noise=(spec.sigma_theta, np.radians(spec.sigma_phi_deg)))
    _WORKER["spec"], _WORKER["target"] = spec, target


def _run_sample(args):
    plant, leans, seed, key = args
    if _WORKER.get("key") != key:
        # Once per worker process (or in this one): build the Diagram.
        _init_worker(*key)
        _WORKER["key"] = key
    loop = _WORKER["loop"]
    m = simulate(loop, plant_parameters=plant, seed=seed,
                 integrator="runge_kutta3", accuracy=1e-3, initial_states={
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


__all__ = ["MonteCarloSpec", "max_push", "mismatch_study", "montecarlo",
           "sample_inputs", "sample_rate_study", "terminal_progress"]
