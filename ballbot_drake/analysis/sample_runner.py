"""One Monte Carlo sample: simulate() on a worker's loop, built once
(the generated path, or the separate systems as the reference), with
the sample's plant parameters written into the context."""

import threading

import numpy as np

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import (
    MAX_WALL_S, build_loop, plane_trajectories, simulate)

#: The integration of a sample with sensor noise: runge_kutta3 at 1e-3
#: (the 10 ms noise events bound the step, and Radau3's Jacobian would
#: be redone after each); docs/analysis.md gives its error.
NOISE_SETTINGS = SimulatorConfig(integration_scheme="runge_kutta3",
                                 accuracy=1e-3, max_step_size=0.1)
#: Without sensor noise: runge_kutta3 at 1e-4.
QUIET_SETTINGS = SimulatorConfig(integration_scheme="runge_kutta3",
                                 accuracy=1e-4, max_step_size=0.1)


def sample_settings(spec):
    """The SimulatorConfig of a sample of ``spec``."""
    return NOISE_SETTINGS if spec.sensor_noise else QUIET_SETTINGS


class SampleRunner:
    """A worker's loop for MonteCarloSpec ``spec`` and the move to
    ``target``, built once on spec.path ("generated" or "separate"):
    every sample is simulate() on it with its own plant parameters,
    initial leans and noise seed."""

    def __init__(self, spec, target):
        noise = (spec.sigma_theta, np.radians(spec.sigma_phi_deg)) \
            if spec.sensor_noise else None
        self.spec, self.target = spec, tuple(target)
        self.settings = sample_settings(spec)
        self.loop = build_loop(nominal_plan(target), path=spec.path,
                               sensor_noise=noise)

    def run(self, plant, leans, seed, budget_s=None, stop=None):
        """(final position error (m), fell) of one sample; past
        ``budget_s`` s of wall time a TimeoutError; once ``stop`` (a
        threading.Event) is set, a RuntimeError within a few steps."""
        initial = {"x": [0.0, leans[0], 0.0, 0.0],
                   "y": [0.0, leans[1], 0.0, 0.0]}
        wall = MAX_WALL_S if budget_s is None else budget_s
        try:
            m = simulate(self.loop, plant_parameters=plant, seed=seed,
                         initial_states=initial, max_wall_s=wall,
                         simulator_config=self.settings, stop=stop).metrics
        except RuntimeError as e:
            if "max_wall_s" in str(e):
                raise TimeoutError(f"timed out after {wall:g} s") from e
            raise
        position = m["final_position"]
        return float(np.hypot(position[0] - self.target[0],
                              position[1] - self.target[1])), \
            bool(m["fell"])


_PLANS, _PLAN_LOCK = {}, threading.Lock()


def nominal_plan(target):
    """{plane: PlaneTrajectories} of the nominal move (0, 0) -> target,
    planned once per process (under a lock: the planner silences file
    descriptor 1 while it solves, which concurrent threads would leave
    silenced; montecarlo plans before it starts its threads)."""
    target = tuple(float(v) for v in target)
    with _PLAN_LOCK:
        if target not in _PLANS:
            _PLANS[target] = plane_trajectories(plan_static_move_3d(
                BallbotParameters(), (0.0, 0.0), target))
        return _PLANS[target]


_RUNNERS, _RUNNERS_LOCK = {}, threading.Lock()


def run_sample(args, stop=None):
    """montecarlo's sample function: (plant BallbotParameters, leans,
    seed, key = (spec, target, budget_s)) -> (error m, fell), on a
    SampleRunner of that (spec, target) not in use by another thread
    (built when there is none: as many per process as samples ran at
    once); ``stop``: SampleRunner.run's."""
    plant, leans, seed, key = args
    with _RUNNERS_LOCK:
        free = _RUNNERS.setdefault(key[:2], [])
        runner = free.pop() if free else None
    if runner is None:
        runner = SampleRunner(*key[:2])
    try:
        return runner.run(plant, leans, seed, key[2], stop)
    finally:
        with _RUNNERS_LOCK:
            _RUNNERS[key[:2]].append(runner)
