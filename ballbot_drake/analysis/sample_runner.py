"""One sample of a study (a Monte Carlo sample, a sweep's row):
simulate() on a worker's loop, built once per Study (the generated path,
or the separate systems as the reference), with the sample's plant
parameters written into the context."""

import dataclasses
import json
import threading

import numpy as np

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake.control import ControllerGains
from ballbot_drake.model import BallbotParameters
from ballbot_drake.simulation import (
    MAX_WALL_S, Scenario, build_loop, goal_verdict, plane_trajectories,
    settling_metrics, simulate)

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


@dataclasses.dataclass(frozen=True)
class Study:
    """What every sample of a study shares: the move and the loop (a
    Scenario; its plant_scale is not applied: the samples bring their
    plant parameters), the gains, the model the planner and controllers
    use, the integration (None: the MonteCarloSpec's, sample_settings),
    the fall limit (deg) and build_closed_loop's allow_unstable.  Held as
    JSON text so that it hashes and pickles by value (a worker's loops
    are kept per Study); make one with Study.of."""
    text: str

    @classmethod
    def of(cls, scenario=None, *, gains=None, parameters=None,
           simulator_config=None, fall_limit_deg=30.0,
           allow_unstable=False):
        scenario = Scenario() if scenario is None else scenario
        config = None if simulator_config is None else {
            "integration_scheme": simulator_config.integration_scheme,
            "accuracy": simulator_config.accuracy,
            "max_step_size": simulator_config.max_step_size}
        return cls(json.dumps({
            "scenario": dataclasses.asdict(scenario),
            "gains": dataclasses.asdict(gains or ControllerGains()),
            "parameters": dataclasses.asdict(
                parameters or BallbotParameters()),
            "simulator_config": config,
            "fall_limit_deg": float(fall_limit_deg),
            "allow_unstable": bool(allow_unstable)}, sort_keys=True))

    def parts(self):
        """{"scenario", "gains", "parameters", "simulator_config",
        "fall_limit_deg", "allow_unstable"} as objects."""
        parts = json.loads(self.text)
        parts["scenario"] = Scenario(**parts["scenario"])
        parts["gains"] = ControllerGains(**parts["gains"])
        parts["parameters"] = BallbotParameters(**parts["parameters"])
        if parts["simulator_config"] is not None:
            parts["simulator_config"] = SimulatorConfig(
                **parts["simulator_config"])
        return parts


class SampleRunner:
    """A worker's loop for MonteCarloSpec ``spec`` (sensor noise, path)
    and ``study`` (a Study, or a target (x, y) m: the default Study of
    that move), built once on spec.path: every sample is simulate() on it
    with its own plant parameters, initial leans and noise seed."""

    def __init__(self, spec, study):
        if not isinstance(study, Study):
            x, y = study
            study = Study.of(Scenario(target_x_m=x, target_y_m=y))
        parts = study.parts()
        noise = (spec.sigma_theta, np.radians(spec.sigma_phi_deg)) \
            if spec.sensor_noise else None
        self.spec, self.scenario = spec, parts["scenario"]
        self.target = self.scenario.target
        self.settings = parts["simulator_config"] or sample_settings(spec)
        self.fall_limit_deg = parts["fall_limit_deg"]
        self.loop = build_loop(
            nominal_plan(study), path=spec.path,
            config=self.scenario.loop_config(), sensor_noise_rad=noise,
            gains=parts["gains"], controller_parameters=parts["parameters"],
            plant_parameters=parts["parameters"],
            allow_unstable=parts["allow_unstable"])

    def simulate(self, plant, leans, seed, budget_s=None, stop=None):
        """The SimulationResult of one sample; past ``budget_s`` s of
        wall time a TimeoutError; once ``stop`` (a threading.Event) is
        set, a RuntimeError within a few steps."""
        initial = {"x": [0.0, leans[0], 0.0, 0.0],
                   "y": [0.0, leans[1], 0.0, 0.0]}
        wall = MAX_WALL_S if budget_s is None else budget_s
        try:
            return simulate(self.loop, plant_parameters=plant, seed=seed,
                            initial_states=initial, max_wall_s=wall,
                            settle_time=self.scenario.settle_s,
                            fall_limit_deg=self.fall_limit_deg,
                            simulator_config=self.settings, stop=stop)
        except RuntimeError as e:
            if "max_wall_s" in str(e):
                raise TimeoutError(f"timed out after {wall:g} s") from e
            raise

    def run(self, plant, leans, seed, budget_s=None, stop=None):
        """(final position error (m), fell) of one sample (simulate's
        budget_s and stop)."""
        m = self.simulate(plant, leans, seed, budget_s, stop).metrics
        return goal_verdict(m, self.target)["goal_error_m"], bool(m["fell"])


_PLANS, _PLAN_LOCK = {}, threading.Lock()


def nominal_plan(study):
    """{plane: PlaneTrajectories} of a Study's move (Scenario.plan on its
    parameters), planned once per process (under a lock: the planner
    silences file descriptor 1 while it solves, which concurrent threads
    would leave silenced; montecarlo and sweep plan before they start
    their threads)."""
    parts = study.parts()
    scenario = parts["scenario"]
    key = json.dumps([scenario.target, scenario.profile,
                      scenario.max_lean_deg,
                      dataclasses.asdict(parts["parameters"])])
    with _PLAN_LOCK:
        if key not in _PLANS:
            _PLANS[key] = plane_trajectories(
                scenario.plan(parts["parameters"]))
        return _PLANS[key]


_RUNNERS, _RUNNERS_LOCK = {}, threading.Lock()


def _on_runner(key, work):
    """work(runner) on a SampleRunner of key[:2] = (spec, study) not in
    use by another thread (built when there is none: as many per process
    as samples ran at once)."""
    with _RUNNERS_LOCK:
        free = _RUNNERS.setdefault(key[:2], [])
        runner = free.pop() if free else None
    if runner is None:
        runner = SampleRunner(*key[:2])
    try:
        return work(runner)
    finally:
        with _RUNNERS_LOCK:
            _RUNNERS[key[:2]].append(runner)


def prepare(key):
    """Builds a SampleRunner of key = (spec, study, ...) in this thread,
    for the workers to reuse: the gains' stability is checked and the
    move planned before any worker starts."""
    runner = SampleRunner(*key[:2])
    with _RUNNERS_LOCK:
        _RUNNERS.setdefault(key[:2], []).append(runner)


def run_sample(args, stop=None):
    """montecarlo's sample function: (plant BallbotParameters, leans,
    seed, key = (spec, study, budget_s)) -> (error m, fell); ``stop``:
    SampleRunner.simulate's."""
    plant, leans, seed, key = args
    return _on_runner(key, lambda runner: runner.run(plant, leans, seed,
                                                     key[2], stop))


def run_metrics(args, stop=None):
    """sweep's sample function: as run_sample, but the run's metrics with
    goal_verdict's and the settling metrics (simulation.
    settling_metrics, at the goal tolerance)."""
    plant, leans, seed, key = args

    def work(runner):
        result = runner.simulate(plant, leans, seed, key[2], stop)
        return {**result.metrics, **goal_verdict(
            result.metrics, runner.target, *key[3:]),
            **settling_metrics(result, key[3])}
    return _on_runner(key, work)
