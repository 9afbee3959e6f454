"""The named closed-loop runs (paper Sec. VI-VII and beyond).

A Scenario is a ClosedLoopConfig plus the move of the 3D robot from
(0, 0): data read from YAML with the strict reader, model.yaml_io (the
bundled ones in ballbot_drake/data/scenarios.yaml).  run_scenario runs one (the
CLI's simulate command is a Scenario too); run_plan is the one run
function every move shares.  The verified runs of the paper (run_balance,
run_move_1m, ...) are keyword-only functions returning (metrics dict,
SimulationResult, plan); the scripts in diagrams/ and the tests call
these.
"""

import dataclasses
import math
import typing
from pathlib import Path

import numpy as np

from ballbot_drake.control import ControllerGains
from ballbot_drake.model import (
    PAPER_MAX_LEAN, PARAMETER_NAMES, BallbotParameters, error_location,
    strict_yaml_load)
from ballbot_drake.model.ranges import check
from ballbot_drake.planning import (
    circular_arc_waypoints, plan_freeform_move_3d, plan_static_move,
    plan_static_move_3d, plan_waypoints)
from ballbot_drake.simulation.config import PUSH_KEYS, ClosedLoopConfig
from ballbot_drake.simulation.generated import build_loop
from ballbot_drake.simulation.simulator import simulate

BUNDLED = Path(__file__).parent.parent / "data" / "scenarios.yaml"

#: The profiles a Scenario's move can be planned with.
PROFILES = ("sech", "free")
#: A run reaches its goal ending within GOAL_TOLERANCE (m) of it, slower
#: than SPEED_TOLERANCE (m/s), without falling.  Under Coulomb friction
#: a run ends in a small stick-slip cycle of the ball; SPEED_TOLERANCE
#: accepts that cycle and nothing faster.
GOAL_TOLERANCE = 0.02
SPEED_TOLERANCE = 0.02


@dataclasses.dataclass
class Scenario(ClosedLoopConfig):
    """One closed-loop move of the 3D robot from (0, 0) to (target_x_m,
    target_y_m): the ClosedLoopConfig fields, the plan (profile "sech",
    Eq. 9, or "free"; lean limit max_lean_deg), the settle_s simulated
    after the plan, and the simulated robot's and the gains' changes
    (plant_scale: factors on BallbotParameters fields; gains:
    ControllerGains fields overriding the defaults).  The field defaults
    are the one default move everywhere (the CLI's too): the paper's 1 m
    move (Sec. VII-A) to (1, 0) under its 0.41 deg lean, 8 s settling.
    model.ranges.RANGES bounds every number a user gives (m, deg, s)."""
    RENAMED_KEYS: typing.ClassVar[dict] = {
        **ClosedLoopConfig.RENAMED_KEYS, "target_x": "target_x_m",
        "target_y": "target_y_m"}
    target_x_m: float = 1.0
    target_y_m: float = 0.0
    profile: str = "sech"
    max_lean_deg: float = math.degrees(PAPER_MAX_LEAN)
    settle_s: float = 8.0
    plant_scale: typing.Dict[str, float] = dataclasses.field(
        default_factory=dict)
    gains: typing.Dict[str, float] = dataclasses.field(default_factory=dict)

    def check(self, name="scenario"):
        """Validates the move and (ClosedLoopConfig.validate) the loop;
        ValueError naming the scenario and the bad value.  Returns
        self."""
        try:
            for field in ("target_x_m", "target_y_m", "max_lean_deg",
                          "settle_s"):
                check(f"Scenario.{field}", getattr(self, field), field)
        except ValueError as e:
            raise ValueError(f"{name}: {e}") from e
        if self.controller not in ("pid", "lqr", "dp"):
            raise ValueError(f"{name}: unknown controller "
                             f"{self.controller!r}; expected 'pid', 'lqr' "
                             f"or 'dp'")
        if self.profile not in PROFILES:
            raise ValueError(f"{name}: unknown profile {self.profile!r}; "
                             f"expected one of {PROFILES}")
        unknown = set(self.plant_scale) - set(PARAMETER_NAMES)
        if unknown:
            raise ValueError(f"{name}: unknown plant parameters "
                             f"{sorted(unknown)}")
        known = set(ControllerGains().to_yaml_fields())
        unknown = set(self.gains) - known
        if unknown:
            raise ValueError(f"{name}: unknown gains {sorted(unknown)}")
        try:
            self.validate()
            self.controller_gains()
        except ValueError as e:
            raise ValueError(f"{name}: {e}") from e
        try:
            self.plant_parameters()
        except ValueError as e:
            raise ValueError(f"{name}: plant_scale {self.plant_scale}: "
                             f"{e}") from e
        return self

    @property
    def target(self):
        return (self.target_x_m, self.target_y_m)

    def loop_config(self):
        """The ClosedLoopConfig part."""
        return ClosedLoopConfig(**{
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(ClosedLoopConfig)})

    def plant_parameters(self, nominal=None):
        return (nominal or BallbotParameters()).scaled(**self.plant_scale)

    def controller_gains(self):
        """The default gains with this scenario's changes (ControllerGains
        fields; angles in degrees with a _deg suffix, as in gains.yaml)."""
        return dataclasses.replace(ControllerGains(), **self.gains)

    def describe(self):
        """One line: the move, the controller, the plan and the changes."""
        loop = self.controller + ("" if self.tracking else
                                  " (no tracking)") + (
            " + feedforward" if self.feedforward else "")
        changes = "".join(
            f", {label} {mapping}" for label, mapping in (
                ("plant_scale", self.plant_scale), ("gains", self.gains))
            if mapping)
        return (f"(0, 0) -> ({self.target_x_m:g}, {self.target_y_m:g}) m, "
                f"{loop}, {self.profile} plan under "
                f"{self.max_lean_deg:.3g} deg, settle {self.settle_s:g} s"
                f"{changes}")

    def plan(self, parameters=None):
        """The planned move on ``parameters`` (default Table I)."""
        planner = plan_freeform_move_3d if self.profile == "free" else \
            plan_static_move_3d
        return planner(parameters or BallbotParameters(), (0.0, 0.0),
                       self.target, max_lean=np.radians(self.max_lean_deg))


def load_scenarios(filename=None):
    """{name: Scenario} from a YAML mapping (default: the bundled file);
    every scenario validated.  Read with the strict reader
    (model.yaml_io); malformed YAML or bad values raise ValueError naming
    the file, the line and column (of the field at fault where the
    message names one, else of the scenario), the scenario and the
    value."""
    filename = BUNDLED if filename is None else Path(filename)
    loaded = strict_yaml_load(typing.Dict[str, Scenario], filename=filename,
                              what="cannot read scenarios")
    if not loaded:
        raise ValueError(f"{filename}: no scenarios in the file")
    scenarios = {}
    for name, scenario in loaded.items():
        try:
            scenarios[name] = scenario.check(name)
        except ValueError as e:  # at the field it names, where it can
            where = error_location(filename, e, Scenario, name)
            raise ValueError(f"{where}: {e}") from e
    return scenarios


def find_scenario(name_or_file):
    """A bundled scenario by name, or the only/first scenario of a YAML
    file ("file.yaml" or "file.yaml:name")."""
    text = str(name_or_file)
    path, name = text, ""
    for suffix in (".yaml:", ".yml:"):
        if suffix in text:
            path, name = text.rsplit(":", 1)
    if not text.strip():
        raise ValueError("the scenario name is empty; give a bundled name "
                         "or FILE.yaml[:NAME]")
    if Path(path).suffix in (".yaml", ".yml"):
        if name:
            names = scenario_names(path)
            if name not in names:
                raise ValueError(f"no scenario {name!r} in {path}; it has "
                                 f"{names}")
        scenarios = load_scenarios(path)
        if name:
            return name, scenarios[name]
        first = next(iter(scenarios))
        return first, scenarios[first]
    scenarios = load_scenarios()
    if text not in scenarios:
        raise ValueError(f"unknown scenario {text!r}; bundled: "
                         f"{sorted(scenarios)}")
    return text, scenarios[text]


def scenario_names(filename):
    """The names in a scenario file, in file order, before any is
    validated (so a missing name is reported as such)."""
    return list(strict_yaml_load(dict, filename=filename,
                                 what="cannot read scenarios"))


def run_plan(plan, target, *, config=None, gains=None, parameters=None,
             plant_parameters=None, settle=8.0, details=None, path="auto",
             allow_unstable=False, **simulate_options):
    """Simulates ``plan`` in the closed loop of ``config`` (controllers on
    ``parameters``, the robot ``plant_parameters``, default the same)
    for the plan and ``settle`` s more, built on ``path`` (one of PATHS;
    build_loop; ``allow_unstable``: build_closed_loop's).  The metrics
    add target_m, ``details`` (a dict) and final_error_m (m, to
    the target).  Returns (metrics, SimulationResult, plan)."""
    p = parameters or BallbotParameters()
    loop = build_loop(plan, path=path, config=config or ClosedLoopConfig(),
                      gains=gains, plant_parameters=plant_parameters or p,
                      controller_parameters=p, allow_unstable=allow_unstable)
    result = simulate(loop, settle_time=settle, **simulate_options)
    metrics = dict(result.metrics)
    metrics["target_m"] = list(target)
    metrics.update(details or {})
    metrics["final_error_m"] = float(np.hypot(
        metrics["final_position_m"][0] - target[0],
        metrics["final_position_m"][1] - target[1]))
    return metrics, result, plan


def goal_verdict(metrics, target, goal_tolerance=GOAL_TOLERANCE,
                 speed_tolerance=SPEED_TOLERANCE):
    """{"reached_goal", "goal_error_m", "final_speed_m_per_s"} of a
    run's metrics against ``target`` (m)."""
    position = metrics["final_position_m"]
    velocity = metrics["final_velocity_m_per_s"]
    error = float(np.hypot(position[0] - target[0],
                           position[1] - target[1]))
    speed = float(np.hypot(*velocity))
    return {"reached_goal": bool(not metrics["fell"]
                                 and error <= goal_tolerance
                                 and speed <= speed_tolerance),
            "goal_error_m": error, "final_speed_m_per_s": speed}


def run_scenario(scenario, *, parameters=None, plant_parameters=None,
                 gains=None, details=None, **simulate_options):
    """Plans and runs a Scenario: the plan on ``parameters`` (default
    Table I), the robot ``plant_parameters`` (default: the scenario's
    plant_scale on ``parameters``), ``gains`` (default: the scenario's);
    simulate_options may hold run_plan's path and allow_unstable.  The
    metrics add plan_tf_s, profile and ``details``."""
    p = parameters or BallbotParameters()
    plan = scenario.plan(p)
    return run_plan(
        plan, scenario.target, config=scenario.loop_config(),
        gains=gains or scenario.controller_gains(), parameters=p,
        plant_parameters=plant_parameters or scenario.plant_parameters(p),
        settle=scenario.settle_s, details={
            "plan_tf_s": plan.tf, "profile": scenario.profile,
            **(details or {})}, **simulate_options)


def settle_time(times, phi, band_deg=0.1):
    """The last time |phi| was outside band_deg (s); 0 if never."""
    outside = np.abs(np.degrees(phi)) > band_deg
    return float(times[outside][-1]) if np.any(outside) else 0.0


def run_balance(*, initial_lean_deg=2.0, push=None, t_final=10.0,
                controller="pid", gains=None, parameters=None,
                plant_parameters=None,
                torque_limit=ClosedLoopConfig.torque_limit_Nm):
    """Pure balancing (phi_d = 0, station keeping at theta = 0) from an
    initial lean, optionally with a push (start_s, duration_s, force_N) on
    the body.  Adds settle_time_s (|phi| last above 0.1 deg).
    torque_limit (here and in run_move_1m, run_move_3d): the drive's
    saturation, N m, default the config's 25 N m; None: the paper's
    unlimited drive."""
    p = parameters or BallbotParameters()
    config = ClosedLoopConfig(
        controller=controller, torque_limit_Nm=torque_limit,
        push={} if push is None else {"x": dict(zip(PUSH_KEYS, push))})
    loop = build_loop(None, config=config, gains=gains,
                      plant_parameters=plant_parameters or p,
                      controller_parameters=p)
    result = simulate(loop, t_final=t_final, initial_states={
        "x": [0.0, np.radians(initial_lean_deg), 0.0, 0.0]})
    metrics = dict(result.metrics)
    metrics["settle_time_s"] = settle_time(result.times["x"],
                                           result.states["x"][1])
    return metrics, result, None


def run_move_1m(*, tracking=True, feedforward=False, controller="pid",
                gains=None, parameters=None, plant_parameters=None,
                distance=1.0, max_lean=PAPER_MAX_LEAN, settle=8.0,
                torque_limit=ClosedLoopConfig.torque_limit_Nm):
    """The 1 m move of Sec. VII-A in one plane (shortest sech plan under
    the paper's 0.41 deg lean), planned on ``parameters`` and simulated on
    ``plant_parameters`` (default: the same)."""
    p = parameters or BallbotParameters()
    plan = plan_static_move(p, 0.0, distance / p.r, max_lean=max_lean)
    config = ClosedLoopConfig(controller=controller, tracking=tracking,
                              feedforward=feedforward,
                              torque_limit_Nm=torque_limit)
    return run_plan(plan, (distance, 0.0), config=config, gains=gains,
                    parameters=p, plant_parameters=plant_parameters,
                    settle=settle)


def run_move_3d(*, target=(1.0, 1.0), controller="pid", tracking=True,
                feedforward=False, gains=None, parameters=None,
                plant_parameters=None, max_lean=PAPER_MAX_LEAN, settle=8.0,
                approach="rotate",
                torque_limit=ClosedLoopConfig.torque_limit_Nm):
    """The (0, 0) -> target move of the 3D robot (Fig. 7-10): both planes,
    one tf."""
    p = parameters or BallbotParameters()
    plan = plan_static_move_3d(p, (0.0, 0.0), tuple(target),
                               approach=approach, max_lean=max_lean)
    config = ClosedLoopConfig(controller=controller, tracking=tracking,
                              feedforward=feedforward,
                              torque_limit_Nm=torque_limit)
    return run_plan(plan, tuple(target), config=config, gains=gains,
                    parameters=p, plant_parameters=plant_parameters,
                    settle=settle)


def run_arc(*, controller="pid", gains=None, parameters=None,
            plant_parameters=None, max_lean=np.radians(1.0), speed=0.1,
            settle=8.0):
    """The circular arc of Fig. 11-12 in closed loop: the deviation of the
    floor path from the planned one and the final error."""
    p = parameters or BallbotParameters()
    plan = plan_waypoints(p, circular_arc_waypoints(speed=speed),
                          max_lean=max_lean)
    metrics, result, _ = run_plan(
        plan, (1.0, 1.0), config=ClosedLoopConfig(controller=controller),
        gains=gains, parameters=p, plant_parameters=plant_parameters,
        settle=settle)
    t = result.times["x"]
    x, _ = result.floor_position("x")
    y, _ = result.floor_position("y")
    planned = plan.floor_path(np.clip(t, plan.t0, plan.tf))
    error = metrics.pop("final_error_m")
    metrics["max_path_deviation_m"] = float(np.max(np.hypot(
        x - planned[0], y - planned[1])))
    metrics["final_error_m"] = error
    return metrics, result, plan


def run_open_loop(*, parameters=None, t_final=None):
    """The Eq. 14 feedforward torque of the 1 m plan alone, no feedback:
    the upright is unstable, so the robot falls (the run stops at the
    fall limit)."""
    p = parameters or BallbotParameters()
    plan = plan_static_move(p, 0.0, 1.0 / p.r, max_lean=PAPER_MAX_LEAN)
    loop = build_loop(plan, controller="none")
    result = simulate(loop, t_final=t_final or plan.tf)
    return dict(result.metrics), result, plan
