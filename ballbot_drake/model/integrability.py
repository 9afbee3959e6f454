"""Integrability of the unactuated dynamics (paper Sec. III, after Oriolo
and Nakamura 1991), decided symbolically from M(q) and G(q)."""

import dataclasses
import itertools

import numpy as np

from pydrake.symbolic import Expression, Variable, Variables

from ballbot_drake.model import dynamics
from ballbot_drake.model.parameters import BallbotParameters


def _expr(value) -> Expression:
    return value if isinstance(value, Expression) else Expression(value)


@dataclasses.dataclass(frozen=True)
class IntegrabilityReport:
    """The verdict on the constraint M_u(q) qddot + C_u + G_u = 0.

    ``classification`` is "nonholonomic dynamic constraint" (not partially
    integrable), "partially integrable (first-order nonholonomic)" or
    "completely integrable (holonomic)".
    """
    gravity_torque_constant: bool
    unactuated_absent_from_inertia: bool
    partially_integrable: bool
    involutive: bool
    completely_integrable: bool
    classification: str
    reasons: tuple[str, ...]


def classify_unactuated_constraint(M, G, q, unactuated) -> IntegrabilityReport:
    """Applies the conditions of Sec. III to a symbolic model.

    Args:
        M: n x n symbolic inertia matrix M(q).
        G: length-n symbolic gravity vector G(q).
        q: the n generalized coordinates (symbolic Variables).
        unactuated: index of the (single) unactuated coordinate in q.

    The constraint of row ``unactuated`` is partially integrable iff (a)
    its gravity torque G_u is constant and (b) no unactuated coordinate
    appears in M(q); it is completely integrable iff, moreover, the
    distribution M_u(q) qdot = 0 is involutive (for one Pfaffian form w,
    Frobenius: w ^ dw = 0, which always holds for n = 2).
    """
    M = np.asarray(M, dtype=object)
    G = np.asarray(G, dtype=object)
    q = list(q)
    n = len(q)
    q_u = Variables([q[unactuated]])
    reasons = []

    G_u = _expr(G[unactuated])
    g_constant = not any(G_u.GetVariables().include(v) for v in q)
    reasons.append(
        "the gravitational torque G_u = {} is {}".format(
            G_u, "constant" if g_constant else "not constant"))

    in_M = sorted({str(v) for i in range(n) for j in range(n)
                   for v in _expr(M[i, j]).GetVariables()
                   if q_u.include(v)})
    absent = not in_M
    reasons.append(
        "the unactuated coordinate does not appear in M(q)" if absent else
        f"the unactuated coordinate {', '.join(in_M)} appears in M(q)")
    partial = g_constant and absent

    # Frobenius condition for w = sum_i M_u,i dq_i.
    w = [_expr(M[unactuated, i]) for i in range(n)]
    involutive = True
    for i, j, k in itertools.combinations(range(n), 3):
        term = (w[i] * (w[k].Differentiate(q[j]) - w[j].Differentiate(q[k]))
                + w[j] * (w[i].Differentiate(q[k])
                          - w[k].Differentiate(q[i]))
                + w[k] * (w[j].Differentiate(q[i])
                          - w[i].Differentiate(q[j])))
        if not term.Expand().EqualTo(Expression(0.0)):
            involutive = False
    complete = partial and involutive
    if not partial:
        classification = "nonholonomic dynamic constraint"
    elif complete:
        classification = "completely integrable (holonomic)"
    else:
        classification = "partially integrable (first-order nonholonomic)"
    return IntegrabilityReport(
        gravity_torque_constant=g_constant,
        unactuated_absent_from_inertia=absent,
        partially_integrable=partial, involutive=involutive,
        completely_integrable=complete, classification=classification,
        reasons=tuple(reasons))


def classify_ballbot(parameters=None) -> IntegrabilityReport:
    """Sec. III for the ballbot: builds M(q) and G(q) symbolically from
    ballbot_drake.model.dynamics and classifies the phi row."""
    p = BallbotParameters() if parameters is None else parameters
    theta, phi = Variable("theta"), Variable("phi")
    M = dynamics.mass_matrix(p, Expression(phi))
    G = dynamics.gravity_vector(p, Expression(phi))
    return classify_unactuated_constraint(M, G, [theta, phi], unactuated=1)
