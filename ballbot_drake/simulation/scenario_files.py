"""Closed-loop scenarios as data: YAML read with Drake's yaml_load_typed
into the Scenario dataclass (bundled ones in ballbot_drake/data/
scenarios.yaml)."""

import dataclasses
import typing
from pathlib import Path

import numpy as np

from pydrake.common.yaml import yaml_load, yaml_load_typed

from ballbot_drake.control import ControllerGains
from ballbot_drake.model import PARAMETER_NAMES, BallbotParameters

BUNDLED = Path(__file__).parent.parent / "data" / "scenarios.yaml"


@dataclasses.dataclass
class Scenario:
    """One closed-loop run of the 3D robot from (0, 0)."""
    target_x: float = 1.0
    target_y: float = 1.0
    controller: str = "pid"
    tracking: bool = True
    feedforward: bool = False
    profile: str = "sech"
    max_lean_deg: float = 0.41
    settle_s: float = 8.0
    plant_scale: typing.Dict[str, float] = dataclasses.field(
        default_factory=dict)
    gains: typing.Dict[str, float] = dataclasses.field(default_factory=dict)

    def validate(self, name="scenario"):
        for field in ("target_x", "target_y", "max_lean_deg", "settle_s"):
            value = getattr(self, field)
            if not np.isfinite(value):
                raise ValueError(f"{name}: {field} must be finite, got "
                                 f"{value!r}")
        for field in ("max_lean_deg", "settle_s"):
            if getattr(self, field) <= 0:
                raise ValueError(f"{name}: {field} must be > 0, got "
                                 f"{getattr(self, field)!r}")
        if self.controller not in ("pid", "lqr"):
            raise ValueError(f"{name}: unknown controller "
                             f"{self.controller!r}; expected 'pid' or 'lqr'")
        if self.profile not in ("sech", "free"):
            raise ValueError(f"{name}: unknown profile {self.profile!r}; "
                             f"expected 'sech' or 'free'")
        unknown = set(self.plant_scale) - set(PARAMETER_NAMES)
        if unknown:
            raise ValueError(f"{name}: unknown plant parameters "
                             f"{sorted(unknown)}")
        known = {f.name for f in dataclasses.fields(ControllerGains)}
        unknown = set(self.gains) - known
        if unknown:
            raise ValueError(f"{name}: unknown gains {sorted(unknown)}")
        if self.target_x == 0.0 and self.target_y == 0.0:
            raise ValueError(f"{name}: the target is the start (0, 0)")
        self.plant_parameters()
        self.controller_gains()
        return self

    def plant_parameters(self, nominal=None):
        return (nominal or BallbotParameters()).scaled(**self.plant_scale)

    def controller_gains(self):
        return dataclasses.replace(ControllerGains(), **self.gains)


def load_scenarios(filename=None):
    """{name: Scenario} from a YAML mapping (default: the bundled file);
    every scenario validated.  Malformed YAML or bad values raise
    ValueError naming the file, the scenario and the value."""
    filename = BUNDLED if filename is None else Path(filename)
    try:
        names = yaml_load(filename=str(filename))
        if not isinstance(names, dict) or not names:
            raise ValueError("expected a mapping of scenario names")
        loaded = {name: yaml_load_typed(schema=Scenario,
                                        filename=str(filename),
                                        child_name=name)
                  for name in names}
    except Exception as e:
        raise ValueError(f"cannot read scenarios from {filename}: "
                         f"{e}") from e
    return {name: scenario.validate(f"{filename}: {name}")
            for name, scenario in loaded.items()}


def find_scenario(name_or_file):
    """A bundled scenario by name, or the only/first scenario of a YAML
    file ("file.yaml" or "file.yaml:name")."""
    text = str(name_or_file)
    path, name = text, ""
    for suffix in (".yaml:", ".yml:"):
        if suffix in text:
            head, name = text.rsplit(":", 1)
            path = head
    if Path(path).suffix in (".yaml", ".yml"):
        scenarios = load_scenarios(path)
        if name:
            if name not in scenarios:
                raise ValueError(f"no scenario {name!r} in {path}; it has "
                                 f"{sorted(scenarios)}")
            return name, scenarios[name]
        first = next(iter(scenarios))
        return first, scenarios[first]
    scenarios = load_scenarios()
    if text not in scenarios:
        raise ValueError(f"unknown scenario {text!r}; bundled: "
                         f"{sorted(scenarios)}")
    return text, scenarios[text]
