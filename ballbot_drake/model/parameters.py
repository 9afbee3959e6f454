"""Physical parameters of the planar ballbot (paper Table I).

All quantities are SI: kg, m, kg m^2, N m, N m s/rad, m/s^2.
"""

import dataclasses
import math
from typing import Any, NamedTuple

from pydrake.common.yaml import yaml_dump_typed

from ballbot_drake.model.files import write_file
from ballbot_drake.model.ranges import check, real
from ballbot_drake.model.yaml_io import strict_yaml_load

#: Plane names of the 3D robot, in order: "x" (sagittal, x-z) and "y"
#: (coronal, y-z); see ballbot_drake.model.plant3d.build_ballbot_3d.
PLANES = ("x", "y")

#: The paper's peak body lean for its moves (Sec. VII-A): 0.41 deg, in rad.
PAPER_MAX_LEAN = math.radians(0.41)

#: The order of the fields in the plant's numeric-parameter vector.
PARAMETER_NAMES = (
    "m_body", "m_ball", "r", "l", "I_body", "I_ball", "D_c", "D_v", "g")

#: I_ball <= BALL_INERTIA_FACTOR m_ball r^2 and I_body <= m_body
#: BODY_RADIUS_OF_GYRATION^2: loose consistency bounds (a solid ball has
#: 0.4 m r^2, a thin shell 0.67 m r^2; the margin admits a ball with
#: inner structure), which still refuse an inertia unrelated to the
#: masses and lengths.
BALL_INERTIA_FACTOR = 4.0
BODY_RADIUS_OF_GYRATION = 10.0


def _check_consistency(p):
    ball = BALL_INERTIA_FACTOR * p.m_ball * p.r**2
    if p.I_ball > ball:
        raise ValueError(
            f"BallbotParameters.I_ball must be <= {BALL_INERTIA_FACTOR:g} "
            f"m_ball r^2 = {ball:g} kg m^2 (a solid ball has 0.4 m_ball "
            f"r^2), got {p.I_ball!r}")
    body = p.m_body * BODY_RADIUS_OF_GYRATION**2
    if p.I_body > body:
        raise ValueError(
            f"BallbotParameters.I_body must be <= m_body "
            f"({BODY_RADIUS_OF_GYRATION:g} m)^2 = {body:g} kg m^2, got "
            f"{p.I_body:g}")


def inertia_coefficients(p):
    """Returns (alpha, beta, gamma) of Eq. 2 for any object with the fields
    of BallbotParameters (floats, AutoDiffXd or symbolic Expressions).

    alpha = I_ball + (m_ball + m_body) r^2,  beta = m_body r l,
    gamma = I_body + m_body l^2   (all kg m^2).
    """
    if isinstance(p, ModelCoefficients):
        return p.alpha, p.beta, p.gamma
    alpha = p.I_ball + (p.m_ball + p.m_body) * p.r**2
    beta = p.m_body * p.r * p.l
    gamma = p.I_body + p.m_body * p.l**2
    return alpha, beta, gamma


class ModelCoefficients(NamedTuple):
    """The combinations of Table I that Eq. 1-5 depend on: (alpha, beta,
    gamma) of Eq. 2 and g, r, l, D_c, D_v.  Every function of
    ballbot_drake.model.dynamics accepts one in place of BallbotParameters (any
    scalar type); the symbolic plant is built on these, so its expressions
    carry 8 symbols instead of the 9 raw parameters and their products."""
    alpha: Any
    beta: Any
    gamma: Any
    g: Any
    r: Any
    l: Any
    D_c: Any
    D_v: Any

    @classmethod
    def of(cls, p):
        """The coefficients of BallbotParameters (or any object with its
        fields)."""
        return cls(*inertia_coefficients(p), p.g, p.r, p.l, p.D_c, p.D_v)


#: The order of ModelCoefficients' fields.
COEFFICIENT_NAMES = ModelCoefficients._fields


@dataclasses.dataclass(frozen=True, kw_only=True)
class BallbotParameters:
    """The robot of Table I of Nagarajan, Kantor and Hollis (2009).

    Fields: m_body, m_ball [kg]; r (ball radius), l (height of the body's
    centre of mass above the ball centre) [m]; I_body, I_ball [kg m^2]
    (about the body's centre of mass and the ball's centre); D_c (Coulomb
    friction torque) [N m]; D_v (viscous friction) [N m s/rad]; g [m/s^2].

    Each field must lie in its range of model.ranges.RANGES
    (docs/refusals.md), with I_ball <= 4 m_ball r^2 and I_body <= m_body
    (10 m)^2.  Any Python or numpy real number is accepted (stored as
    float).

    Raises:
        ValueError: naming the field and the value, for a value that is
            not a real number, not finite or outside its range, or
            inconsistent inertias.
    """

    m_body: float = 51.663
    m_ball: float = 2.437
    r: float = 0.1058
    l: float = 0.69
    I_body: float = 37.1873
    I_ball: float = 0.0174
    D_c: float = 4.39
    D_v: float = 0.1772
    g: float = 9.81

    def __post_init__(self):
        for name in PARAMETER_NAMES:
            object.__setattr__(self, name, check(
                f"BallbotParameters.{name}", getattr(self, name)))
        _check_consistency(self)

    @property
    def alpha(self) -> float:
        """I_ball + (m_ball + m_body) r^2 [kg m^2]."""
        return inertia_coefficients(self)[0]

    @property
    def beta(self) -> float:
        """m_body r l [kg m^2]."""
        return inertia_coefficients(self)[1]

    @property
    def gamma(self) -> float:
        """I_body + m_body l^2 [kg m^2]."""
        return inertia_coefficients(self)[2]

    def to_vector(self) -> list[float]:
        """The values in PARAMETER_NAMES order."""
        return [getattr(self, name) for name in PARAMETER_NAMES]

    @classmethod
    def from_vector(cls, values) -> "BallbotParameters":
        """The inverse of to_vector(); validates like the constructor."""
        values = list(values)
        if len(values) != len(PARAMETER_NAMES):
            raise ValueError(
                f"expected {len(PARAMETER_NAMES)} parameter values "
                f"{PARAMETER_NAMES}, got {len(values)}")
        return cls(**dict(zip(PARAMETER_NAMES, values)))

    def replace(self, **changes) -> "BallbotParameters":
        """A copy with some fields changed (validated); an unknown field
        is a ValueError naming it."""
        _check_names(changes)
        return dataclasses.replace(self, **changes)

    def scaled(self, **factors) -> "BallbotParameters":
        """A copy with fields multiplied, e.g. scaled(m_body=1.2); an
        unknown field or a non-finite factor is a ValueError naming it."""
        _check_names(factors)
        return self.replace(**{
            name: getattr(self, name) * real(
                f"BallbotParameters.scaled.{name}", factor)
            for name, factor in factors.items()})

    def save_yaml(self, filename) -> None:
        write_file(filename, yaml_dump_typed(self))

    @classmethod
    def load_yaml(cls, filename=None, *, data=None) -> "BallbotParameters":
        """Loads from a YAML file (or string `data`) with the strict reader
        (model.yaml_io); missing keys keep the Table I defaults; unknown
        keys and values out of range raise ValueError."""
        return strict_yaml_load(cls, filename=filename, data=data)


def _check_names(fields):
    unknown = sorted(set(fields) - set(PARAMETER_NAMES))
    if unknown:
        raise ValueError(
            f"unknown BallbotParameters field(s) {', '.join(unknown)}; "
            f"expected some of {', '.join(PARAMETER_NAMES)}")
