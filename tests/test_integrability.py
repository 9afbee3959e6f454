import numpy as np
import pytest

from pydrake.symbolic import Expression, Variable, cos

from ballbot_drake.model.integrability import (
    classify_ballbot, classify_unactuated_constraint)


def test_ballbot_constraint_is_nonholonomic_for_the_papers_reasons():
    report = classify_ballbot()
    assert report.classification == "nonholonomic dynamic constraint"
    assert not report.gravity_torque_constant
    assert not report.unactuated_absent_from_inertia
    assert not report.partially_integrable
    assert not report.completely_integrable
    assert any("not constant" in r for r in report.reasons)
    assert any("phi appears in M(q)" in r for r in report.reasons)


def _ballbot_like(with_gravity, with_coupling):
    theta, phi = Variable("theta"), Variable("phi")
    a, b, g = 0.62, 3.77, 61.8
    c = cos(phi) if with_coupling else Expression(1.0)
    M = np.array([[Expression(a), a + b * c], [a + b * c, a + g + 2 * b * c]])
    G = [Expression(0.0),
         -b * 9.81 / 0.1058 * (phi if with_gravity else 0.0) * 1.0]
    return M, G, [theta, phi]


def test_without_gravity_and_coupling_it_is_holonomic():
    M, G, q = _ballbot_like(with_gravity=False, with_coupling=False)
    report = classify_unactuated_constraint(M, G, q, unactuated=1)
    assert report.classification == "completely integrable (holonomic)"
    assert report.partially_integrable and report.completely_integrable


@pytest.mark.parametrize("with_gravity, with_coupling",
                         [(True, False), (False, True)])
def test_either_term_alone_breaks_integrability(with_gravity, with_coupling):
    M, G, q = _ballbot_like(with_gravity, with_coupling)
    report = classify_unactuated_constraint(M, G, q, unactuated=1)
    assert report.classification == "nonholonomic dynamic constraint"
    assert report.gravity_torque_constant == (not with_gravity)
    assert report.unactuated_absent_from_inertia == (not with_coupling)


def test_partially_but_not_completely_integrable():
    """Three coordinates, the unactuated row w = -y dx + dz: M free of z and
    G_u constant, but w ^ dw = dz ^ dx ^ dy != 0 (Frobenius fails)."""
    x, y, z = Variable("x"), Variable("y"), Variable("z")
    M = np.array([[Expression(2.0), Expression(0.0), -Expression(y)],
                  [Expression(0.0), Expression(1.0), Expression(0.0)],
                  [-Expression(y), Expression(0.0), Expression(1.0)]])
    report = classify_unactuated_constraint(M, [0.0, 0.0, 1.0], [x, y, z],
                                            unactuated=2)
    assert report.partially_integrable
    assert not report.involutive
    assert report.classification == (
        "partially integrable (first-order nonholonomic)")
