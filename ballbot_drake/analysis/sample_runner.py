"""One Monte Carlo sample, run lean: the fused closed loop (generated
once per worker, each sample's plant parameters baked in by
substitution, its system outputting and logging only the plant state),
advanced as simulate() advances it (simulation.advance: chunks, no
Python per step, the fall and the budget checked between chunks), no
metrics, and only the final ball position read back.  A sample that
falls is run again with simulate(), whose interpolated fall is the
reported result; the "separate" path is simulate() on the
separate-systems Diagram (the reference).  Either way the run is
simulate()'s integration: the same integrator, settings, seed and
initial state, so the lean run's final position is simulate()'s to the
bit (tests/test_monte_carlo.py)."""

import contextlib
import threading
import time

import numpy as np

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from ballbot_drake.control import ControllerGains
from ballbot_drake.model import BallbotParameters
from ballbot_drake.planning import plan_static_move_3d
from ballbot_drake.simulation import (
    MAX_STEPS, ClosedLoopConfig, advance, build_closed_loop,
    build_fused_closed_loop, plane_trajectories, simulate)
from ballbot_drake.simulation.fused import FusedTemplate

#: The integrator of a sample with sensor noise: runge_kutta3 1e-3 (the
#: 10 ms noise events bound the step, and Radau3's Jacobian is redone
#: after each): the final position within 0.008 mm of runge_kutta3 1e-7
#: (max step 0.01) over 6 samples; 3e-3 is 0.10 mm off.
NOISE_SETTINGS = dict(integrator="runge_kutta3", accuracy=1e-3,
                      max_step=0.1)
#: Without sensor noise: runge_kutta3 1e-4: within 0.0016 mm of
#: runge_kutta3 1e-8 (max step 0.01) over 12 samples with 14,151
#: derivative evaluations per sample, where radau3 1e-3 (simulate's
#: default; ~30 evaluations per step for its finite-difference
#: Jacobians) is 0.034 mm off with 22,149 and runge_kutta3 1e-3 0.038 mm.
QUIET_SETTINGS = dict(integrator="runge_kutta3", accuracy=1e-4,
                      max_step=0.1)
#: simulate()'s defaults the sample runs with.
SETTLE_TIME_S, FALL_LIMIT_DEG = 8.0, 30.0


def sample_settings(spec):
    """The integrator settings of a sample of ``spec`` (both paths)."""
    return dict(NOISE_SETTINGS if spec.sensor_noise else QUIET_SETTINGS)


class SampleRunner:
    """A worker's loop for MonteCarloSpec ``spec`` and the move to
    ``target``, built once: the plan's trajectories and (path "fused")
    the FusedTemplate, or (path "separate") the separate Diagram with the
    parameters in the context."""

    def __init__(self, spec, target):
        self._plan = nominal_plan(target)
        self._noise = (spec.sigma_theta, np.radians(spec.sigma_phi_deg)) \
            if spec.sensor_noise else None
        self.spec, self.target = spec, tuple(target)
        self.settings = sample_settings(spec)
        if spec.path != "fused":
            self.loop = build_closed_loop(
                self._plan, sensor_noise=self._noise, bake_parameters=False)
            return
        self._template = FusedTemplate(
            ClosedLoopConfig(sensor_noise=self._noise, log_signals=False),
            ControllerGains(), tuple(self._plan))
        self.loop = build_fused_closed_loop(
            self._plan, sensor_noise=self._noise, template=self._template,
            log_signals=False, state_only=True)
        self._rows = _state_rows(self.loop)

    def run(self, plant, leans, seed, budget_s=None):
        """(final position error (m), fell) of one sample; past
        ``budget_s`` s of wall time a TimeoutError."""
        initial = {"x": [0.0, leans[0], 0.0, 0.0],
                   "y": [0.0, leans[1], 0.0, 0.0]}
        deadline = np.inf if budget_s is None else \
            time.perf_counter() + budget_s
        if self.spec.path == "fused":
            position = self._advance(plant, initial, seed, deadline)
            if position is not None:
                return self._error(position), False
            # Fell: simulate() gives the interpolated fall.
            loop = self.simulated_loop(plant)
        else:
            loop = self.loop
        limit = 600.0 if budget_s is None else budget_s
        wall = limit if budget_s is None else max(
            1e-3, deadline - time.perf_counter())
        with _budget(f"timed out after {limit:g} s"):
            m = simulate(loop, plant_parameters=plant, seed=seed,
                         initial_states=initial, max_wall_s=wall,
                         settle_time=SETTLE_TIME_S,
                         fall_limit_deg=FALL_LIMIT_DEG,
                         **self.settings).metrics
        return self._error(m["final_position"]), bool(m["fell"])

    def simulated_loop(self, plant):
        """The fused loop of ``plant`` that simulate() runs: the sample's
        own (the same template, so the same numbers) with every signal
        output and logged (the fused path logs them whatever
        log_signals, which here only matches the template's config)."""
        return build_fused_closed_loop(
            self._plan, sensor_noise=self._noise, plant_parameters=plant,
            template=self._template, log_signals=False)

    def _error(self, position):
        return float(np.hypot(position[0] - self.target[0],
                              position[1] - self.target[1]))

    def _advance(self, plant, initial, seed, deadline):
        """simulate()'s run of the fused loop baked for ``plant``
        (simulation.advance, the same chunks and steps), without its
        metrics: the final [x, y] ball position, or None if it fell
        (|phi| past the limit or NaN)."""
        loop = self.loop.rebuild(plant)
        context, simulator = self.start_simulator(
            loop, RandomGenerator(int(seed)), initial)
        with _budget("timed out (over the sample's wall-time budget)"):
            run = advance(simulator, loop, loop.end_time + SETTLE_TIME_S,
                          FALL_LIMIT_DEG, MAX_STEPS, deadline)
        if run["fell_at"] is not None:
            return None
        x = context.get_continuous_state_vector().CopyToVector()
        return [loop.parameters.r * (x[theta] + x[phi])
                for theta, phi in (self._rows[p] for p in ("x", "y"))]

    def start_simulator(self, loop, generator, initial):
        """A Simulator of ``loop`` set up as simulate() does."""
        simulator = Simulator(loop.diagram)
        context = simulator.get_mutable_context()
        integrator = ResetIntegratorFromFlags(
            simulator, self.settings["integrator"],
            self.settings["max_step"])
        integrator.set_target_accuracy(self.settings["accuracy"])
        context.SetAccuracy(self.settings["accuracy"])
        loop.diagram.SetRandomContext(context, generator)
        for plane in loop.planes:
            plant = loop.planes[plane]["plant"]
            plant.set_planar_states(
                plant.GetMyMutableContextFromRoot(context),
                {plane: initial[plane]})
        return context, simulator


@contextlib.contextmanager
def _budget(message):
    """simulate()'s and advance()'s stop over max_wall_s as a
    TimeoutError(message); any other RuntimeError as it is."""
    try:
        yield
    except RuntimeError as e:
        if "max_wall_s" in str(e):
            raise TimeoutError(message) from e
        raise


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


def _state_rows(loop):
    """{plane: rows (theta, phi) in the diagram's continuous state} of a
    fused loop (its state outputs evaluated on the row numbers)."""
    context = loop.diagram.CreateDefaultContext()
    n = context.num_continuous_states()
    context.SetContinuousState(np.arange(n, dtype=float))
    return {plane: tuple(int(v) for v in loop.diagram.GetOutputPort(
        f"state_{plane}").Eval(context)[:2]) for plane in loop.planes}


_RUNNERS, _RUNNERS_LOCK = {}, threading.Lock()


def run_sample(args):
    """montecarlo's sample function: (plant BallbotParameters, leans,
    seed, key = (spec, target, budget_s)) -> (error m, fell), on a
    SampleRunner of that (spec, target) not in use by another thread
    (built when there is none: as many per process as samples ran at
    once)."""
    plant, leans, seed, key = args
    with _RUNNERS_LOCK:
        free = _RUNNERS.setdefault(key[:2], [])
        runner = free.pop() if free else None
    if runner is None:
        runner = SampleRunner(*key[:2])
    try:
        return runner.run(plant, leans, seed, key[2])
    finally:
        with _RUNNERS_LOCK:
            _RUNNERS[key[:2]].append(runner)
