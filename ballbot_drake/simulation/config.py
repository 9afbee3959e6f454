"""ClosedLoopConfig: what build_closed_loop wires, as data (loadable from
YAML with the strict reader, like Drake's SimulatorConfig)."""

import dataclasses
import typing

from ballbot_drake.model import (
    PLANES, MultibodyParameters, dynamics, strict_yaml_load)
from ballbot_drake.model.ranges import check
from ballbot_drake.model.yaml_io import error_location, renamed_key

#: The controllers build_closed_loop wires ("custom": make_controller's).
CONTROLLERS = ("pid", "lqr", "dp", "none", "custom")
#: The plant models (see ClosedLoopConfig.plant).
PLANT_MODELS = ("planar", "stick_slip", "multibody")
#: Where break_loop can cut the loop ("": closed).
LOOP_BREAKS = ("", "torque", "phi_compensation")
#: The keys of each of ClosedLoopConfig.push's pushes.
PUSH_KEYS = ("start_s", "duration_s", "force_N")


@dataclasses.dataclass
class ClosedLoopConfig:
    """The closed loop of the paper's Fig. 5, per plane.

    controller: "pid" (the paper's cascade), "lqr" (Drake's
        LinearQuadraticRegulator with an integral of the ball error, on
        the upright linearization), "dp" (the dynamic-programming
        policy, control.DpController, of the bundled policy), "none"
        (the plan's Eq. 14 torque
        alone, open loop) or "custom" (build_closed_loop's
        make_controller).
    tracking: with "pid", close the tracking loop (False: the paper's
        feedforward tracking, phi_d = phi_p).
    feedforward: add the plan's Eq. 14 torque to the controller's.
    plant: "planar" (the BallbotPlant LeafSystem, Eq. 1-5 with the
        smoothed sgn; its generated path evaluates them in C++, see
        simulation/generated.py); or "stick_slip" (BallbotPlantStickSlip: exact
        Coulomb friction with stiction, hybrid; friction "coulomb");
        or "multibody" (BallbotMultibody: the 3D rigid body on a ball
        rolling with floor friction, both planes in one discrete plant).
    floor_friction: the multibody plant's ball-floor Coulomb coefficient
        (default 0.5, MultibodyParameters' default: a rubber-coated ball
        on a hard floor).
    multibody: the multibody plant's other MultibodyParameters fields by
        name, e.g. {time_step_s: 5e-4, body_yaw_inertia_kg_m2: 2.0} (the
        rest keep their defaults; floor_friction is the field above).  See
        multibody_parameters().  With plant "multibody" the PID cascade
        is digital: discrete-time at the plant's time_step_s
        (simulation/digital.py), a modelling change from the planar
        loops' continuous PIDs (a 1 kHz controller at the default 1 ms).
    friction, friction_velocity_scale_rad_per_s: the friction model and
        the v_s (rad/s) of its smoothed sgn.
    torque_limit_Nm: saturate the motor torque at +-torque_limit_Nm (N m).
        Default 25 N m, the traction-feasible drive: 25 N m / r is 0.445
        of the weight, below the mu = 0.5 of a rubber-coated ball on a
        hard floor (mu m g r = 28.1 N m).  None: the paper's unlimited
        drive (docs/control.md: the friction demand it asks).
    control_period_s: the controllers see the state through a zero-order
        hold at this period (s) and their torque is held likewise.
    sensor_noise_rad: [sigma_theta, sigma_phi] (rad) of white Gaussian noise,
        resampled every 10 ms, added to the measured theta and phi (drawn
        from the context's random state).
    push: {plane: {start_s, duration_s, force_N}} (PUSH_KEYS), a
        horizontal push on the body's centre of mass.
    log_period_s: the logger's period (s); 0 logs every integrator step.
    break_loop: "" (closed), "torque" (the plant's torque is the diagram
        input break_in_<plane>; the controller's torque command is the
        output break_out_<plane>) or "phi_compensation" (the tracking
        PID's phi_c is break_out_<plane>; the balancing PID gets phi_d =
        phi_p + [break_in_<plane>, 0]): the loop opened for analysis.
    disturbance_input: add the diagram input torque_disturbance_<plane>
        to the torque the plant receives.

    A field with a unit ends in it; RENAMED_KEYS maps the earlier names
    to the fields (readers refuse an earlier name, naming the field).
    """
    RENAMED_KEYS: typing.ClassVar[dict] = {
        "friction_velocity_scale": "friction_velocity_scale_rad_per_s",
        "torque_limit": "torque_limit_Nm", "control_period":
        "control_period_s", "sensor_noise": "sensor_noise_rad",
        "log_period": "log_period_s"}

    controller: str = "pid"
    tracking: bool = True
    feedforward: bool = False
    plant: str = "planar"
    friction: str = "coulomb"
    friction_velocity_scale_rad_per_s: float = \
        dynamics.DEFAULT_FRICTION_VELOCITY_SCALE
    floor_friction: float = 0.5
    multibody: dict[str, float] = dataclasses.field(default_factory=dict)
    torque_limit_Nm: typing.Optional[float] = 25.0
    control_period_s: typing.Optional[float] = None
    sensor_noise_rad: typing.Optional[list[float]] = None
    push: dict[str, dict[str, float]] = dataclasses.field(
        default_factory=dict)
    log_period_s: float = 0.0
    break_loop: str = ""
    disturbance_input: bool = False

    def multibody_parameters(self) -> MultibodyParameters:
        """The MultibodyParameters of the multibody plant: ``multibody``
        and floor_friction.  ValueError naming a bad or unknown field."""
        fields = {f.name for f in dataclasses.fields(MultibodyParameters)}
        if not isinstance(self.multibody, dict):
            raise ValueError(f"multibody must map MultibodyParameters field "
                             f"names to values, got {self.multibody!r}")
        unknown = sorted(set(self.multibody) - (fields - {"floor_friction"}))
        if renamed_key(MultibodyParameters, unknown):
            raise ValueError(f"multibody parameter "
                             f"{renamed_key(MultibodyParameters, unknown)}")
        if unknown:
            raise ValueError(
                f"unknown multibody parameter(s) {unknown}; expected "
                f"MultibodyParameters fields "
                f"{sorted(fields - {'floor_friction'})} (floor_friction "
                f"is ClosedLoopConfig.floor_friction)")
        return MultibodyParameters(floor_friction=self.floor_friction,
                                   **self.multibody)

    @classmethod
    def load_yaml(cls, filename, child_name=None):
        """A ClosedLoopConfig from a YAML file (a mapping of its fields,
        or the mapping under child_name) read with the strict reader
        (model.yaml_io), validated (a ValueError naming the file, and
        the line and column of the field at fault where the message names
        one)."""
        config = strict_yaml_load(cls, filename=filename,
                                  child_name=child_name)
        try:
            return config.validate()
        except ValueError as e:
            where = error_location(filename, e, cls,
                                   *([child_name] if child_name else []))
            raise ValueError(f"{where}: {e}") from e

    def replace(self, **overrides):
        """A copy with fields replaced; TypeError naming an unknown one."""
        known = {f.name for f in dataclasses.fields(ClosedLoopConfig)}
        unknown = sorted(set(overrides) - known)
        if renamed_key(ClosedLoopConfig, unknown):
            raise TypeError(f"closed-loop option "
                            f"{renamed_key(ClosedLoopConfig, unknown)}")
        if unknown:
            raise TypeError(f"unknown closed-loop option(s) {unknown}; "
                            f"expected ClosedLoopConfig fields "
                            f"{sorted(known)}")
        if "push" in overrides and overrides["push"] is None:
            overrides["push"] = {}  # push=None: no push, as the default
        return dataclasses.replace(self, **overrides)

    def validate(self, planes=PLANES, has_plan=True):
        """Checks every field (and, for the built planes and whether there
        is a plan, push and controller "none"); ValueError naming the bad
        value.  Returns self."""
        _choice("controller", self.controller, CONTROLLERS)
        _choice("plant", self.plant, PLANT_MODELS)
        _choice("break_loop", self.break_loop, LOOP_BREAKS)
        dynamics.check_friction_model(self.friction)
        if self.controller in ("lqr", "dp", "custom") and not self.tracking:
            raise ValueError(f"the {self.controller} controller feeds back "
                             f"the ball angle; tracking=False applies to "
                             f"the pid controller")
        if self.break_loop == "phi_compensation" and not (
                self.controller == "pid" and self.tracking):
            raise ValueError("break_loop='phi_compensation' needs the pid "
                             "controller with tracking")
        if self.plant == "stick_slip" and self.friction != "coulomb":
            raise ValueError("plant='stick_slip' models Coulomb friction; "
                             f"got friction={self.friction!r}")
        if self.controller == "none" and not has_plan:
            raise ValueError("controller='none' plays the plan's "
                             "feedforward torque and needs a plan")
        self.multibody_parameters()
        for name in ("friction_velocity_scale_rad_per_s", "torque_limit_Nm",
                     "control_period_s", "log_period_s"):
            if getattr(self, name) is not None:
                check(f"ClosedLoopConfig.{name}", getattr(self, name), name)
        noise = self.sensor_noise_rad
        if noise is not None:
            if len(noise) != 2:
                raise ValueError(f"sensor_noise_rad must be (sigma_theta, "
                                 f"sigma_phi), got {noise!r}")
            for value in noise:
                check("ClosedLoopConfig.sensor_noise_rad", value,
                      "sensor_noise_rad")
        for plane, value in self.push.items():
            if plane not in planes or not isinstance(value, dict) or set(
                    value) != set(PUSH_KEYS):
                raise ValueError(f"push must be {{plane: {{start_s, "
                                 f"duration_s > 0, force_N}}}} for a built "
                                 f"plane, got {self.push!r}")
            for key in PUSH_KEYS:
                check(f"ClosedLoopConfig.push.{key}", value[key],
                      f"push {key}")
        return self


def _choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; expected one of "
                         f"{choices}")
