"""The controllers' gains in one dataclass, and their YAML file.

Units: gains in rad, rad/s and N m (each field says its own); the one
angle, compensation_limit_deg, in degrees as in the YAML file (its
radians: the compensation_limit property).
"""

import dataclasses

import numpy as np

from pydrake.common.yaml import yaml_dump_typed

from ballbot_drake.model import strict_yaml_load
from ballbot_drake.model.files import write_file
from ballbot_drake.model.ranges import check


@dataclasses.dataclass(kw_only=True)
class ControllerGains:
    """All controller gains in one place (loadable from YAML).

    Balancing PID on phi (Kp N m/rad, Ki N m/(rad s), Kd N m s/rad), in the
    sign convention tau = Kp (phi - phi_d) + ...; tracking PID on theta
    (Kp_t rad/rad, Ki_t rad/(rad s), Kd_t rad s/rad) with output saturation
    compensation_limit_deg (deg; compensation_limit in rad) and its
    braking curve's braking_share (pid.TrackingController; 0, or a
    tracking PID without its P or D gain, which has no braking curve:
    the paper's linear law); LQR weights
    (diagonal Q on [theta, phi, thetadot, phidot, int(theta_p - theta)],
    scalar R).

    The defaults are design_gains(BallbotParameters()) with the default
    poles, rounded to six digits (see design_gains; tests check they
    agree).  Achieved closed-loop poles (1/s): -40.0, -9.87, -3.29,
    -0.869 +- 0.488j, -0.473.  The LQR weights favour a stiff ball
    position: with Coulomb friction the stick-slip cycle around the goal
    has an amplitude ~ D_c over the position stiffness.  The balancing
    gains are stiff (a 2 deg lean asks Kp x 2 deg = 288 N m, ~4x what a
    rubber ball's floor friction carries); the closed loop's default
    torque limit (ClosedLoopConfig.torque_limit_Nm, 25 N m) keeps them
    traction-feasible (docs/control.md).
    """
    balance_kp: float = 8255.56
    balance_ki: float = 4689.44
    balance_kd: float = 2856.21
    track_kp: float = 0.0228911
    track_ki: float = 0.00903725
    track_kd: float = 0.0194287
    compensation_limit_deg: float = 2.0
    braking_share: float = 0.5
    lqr_q: tuple = (1000.0, 1000.0, 1.0, 10.0, 10.0)
    lqr_r: float = 1e-2

    def __post_init__(self):
        self.lqr_q = tuple(check("ControllerGains.lqr_q", v)
                           for v in self.lqr_q)
        if len(self.lqr_q) != 5:
            raise ValueError(f"ControllerGains.lqr_q must be 5 numbers >= 0, "
                             f"got {self.lqr_q!r}")
        for field in dataclasses.fields(self):
            if field.name != "lqr_q":
                setattr(self, field.name, check(
                    f"ControllerGains.{field.name}",
                    getattr(self, field.name)))

    @property
    def compensation_limit(self):
        """The tracking loop's output saturation, rad."""
        return float(np.radians(self.compensation_limit_deg))

    def to_yaml_fields(self):
        """The YAML file's (and the JSON config's) fields: the
        dataclass's, lqr_q a list."""
        return {**dataclasses.asdict(self), "lqr_q": list(self.lqr_q)}

    def save_yaml(self, filename):
        """Writes these gains to the YAML file filename (every field;
        angles in degrees)."""
        mirror = _GainsYaml(**self.to_yaml_fields())
        write_file(filename, yaml_dump_typed(mirror))

    @classmethod
    def load_yaml(cls, filename=None, *, data=None):
        """Loads with the strict reader (model.yaml_io: errors with file,
        line and column; missing keys keep the defaults) and validates."""
        source = "<string>" if data is not None else filename
        loaded = strict_yaml_load(_GainsYaml, filename=filename, data=data,
                                  what="cannot read ControllerGains")
        try:
            return cls(**dataclasses.asdict(loaded))
        except ValueError as e:
            raise ValueError(f"{source}: {e}") from e


@dataclasses.dataclass
class _GainsYaml:
    """The YAML schema of ControllerGains (lists instead of tuples; loaded
    field by field, then validated by ControllerGains)."""
    balance_kp: float = ControllerGains.balance_kp
    balance_ki: float = ControllerGains.balance_ki
    balance_kd: float = ControllerGains.balance_kd
    track_kp: float = ControllerGains.track_kp
    track_ki: float = ControllerGains.track_ki
    track_kd: float = ControllerGains.track_kd
    compensation_limit_deg: float = ControllerGains.compensation_limit_deg
    braking_share: float = ControllerGains.braking_share
    lqr_q: list[float] = dataclasses.field(
        default_factory=lambda: list(ControllerGains.lqr_q))
    lqr_r: float = ControllerGains.lqr_r


def as_gains(gains):
    """gains, or the default ControllerGains() for None; a TypeError
    naming the type for anything else."""
    if gains is None:
        return ControllerGains()
    if not isinstance(gains, ControllerGains):
        raise TypeError(f"gains must be ControllerGains, got "
                        f"{type(gains).__name__}")
    return gains
