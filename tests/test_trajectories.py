import numpy as np
import pytest

from pydrake.systems.primitives import TrajectorySource

from ballbot_drake.planning.body import (
    SechBodyTrajectory, SplineSechBodyTrajectory, quintic_hermite,
    spline_sech_basis, spline_sech_shape)

DEG = np.pi / 180


def _numeric_derivative(function, t, h=1e-5):
    return (function(t + h) - function(t - h)) / (2 * h)


def test_sech_matches_equation_nine():
    a1, a2, t0, tf, k = 0.4 * DEG, -0.41 * DEG, 1.0, 21.0, 9.0
    trajectory = SechBodyTrajectory(a1, a2, tf, t0=t0, k=k)
    t = np.linspace(t0, tf, 57)
    tm = (t0 + tf) / 2
    printed = (a1 / np.cosh(k * (2 * t - tm - t0) / (tm - t0))
               + a2 / np.cosh(k * (2 * t - tf - tm) / (tf - tm)))
    np.testing.assert_allclose(trajectory.value(t), printed, rtol=1e-13,
                               atol=1e-18)
    # Peaks a quarter and three quarters of the way.
    np.testing.assert_allclose(trajectory.value(t0 + 5.0),
                               a1 + a2 / np.cosh(2 * k), rtol=1e-14)


@pytest.mark.parametrize("trajectory", [
    SechBodyTrajectory(0.4 * DEG, -0.41 * DEG, 19.54),
    SplineSechBodyTrajectory(0.3 * DEG, -0.2 * DEG, 12.0, t0=2.0,
                             phi0=0.1 * DEG, phidot0=0.05 * DEG,
                             phif=-0.2 * DEG, phidotf=0.1 * DEG),
])
def test_analytic_derivatives(trajectory):
    for t in np.linspace(trajectory.t0 + 0.01, trajectory.tf - 0.01, 23):
        np.testing.assert_allclose(
            trajectory.derivative(t, 1),
            _numeric_derivative(trajectory.value, t), rtol=1e-6,
            atol=1e-11)
        np.testing.assert_allclose(
            trajectory.derivative(t, 2),
            _numeric_derivative(lambda u: trajectory.derivative(u, 1), t),
            rtol=1e-6, atol=1e-10)


def test_spline_sech_hits_boundary_conditions_exactly():
    trajectory = SplineSechBodyTrajectory(
        0.3 * DEG, -0.2 * DEG, 12.0, t0=2.0, phi0=0.1 * DEG,
        phidot0=0.05 * DEG, phif=-0.2 * DEG, phidotf=0.1 * DEG)
    phi, phidot, _ = trajectory.evaluate(np.array([2.0, 12.0]))
    np.testing.assert_allclose(phi, [0.1 * DEG, -0.2 * DEG], atol=1e-17)
    np.testing.assert_allclose(phidot, [0.05 * DEG, 0.1 * DEG], atol=1e-17)
    # Eq. 12 is Eq. 9 plus a cubic a0 + a1 t + a2 t^2 + a3 t^3: the
    # difference is fitted by a cubic to round-off, not by a quadratic.
    sech = SechBodyTrajectory(0.3 * DEG, -0.2 * DEG, 12.0, t0=2.0)
    t = np.linspace(2.0, 12.0, 31)
    difference = trajectory.value(t) - sech.value(t)
    u = (t - 7.0) / 5.0
    cubic = np.polynomial.Polynomial.fit(u, difference, 3)
    np.testing.assert_allclose(cubic(u), difference, rtol=0, atol=1e-17)
    quadratic = np.polynomial.Polynomial.fit(u, difference, 2)
    assert np.max(np.abs(quadratic(u) - difference)) > 1e-6


def test_planner_basis_is_equation_twelve_to_the_bit():
    """The planners' matrix form of Eq. 12 equals spline_sech_shape."""
    s = np.linspace(0.0, 1.0, 97)
    basis = spline_sech_basis(s, 7.0)
    c = np.array([0.3, -0.2, 0.1, 0.05 * 12.0, -0.2, 0.1 * 12.0]) * DEG
    shape = spline_sech_shape(s, c[0], c[1], 12.0, c[2], c[3] / 12.0, c[4],
                              c[5] / 12.0, 7.0)
    for d in range(3):
        np.testing.assert_allclose(c @ basis[d], shape[d], rtol=1e-13,
                                   atol=1e-13 * np.max(np.abs(shape[d])))


def test_sech_is_not_exactly_zero_at_the_ends():
    trajectory = SechBodyTrajectory(1.0, -1.0, 10.0)
    np.testing.assert_allclose(trajectory.value(0.0),
                               1 / np.cosh(9) - 1 / np.cosh(27), rtol=1e-12)


def test_piecewise_polynomial_conversion_and_trajectory_source():
    trajectory = SechBodyTrajectory(0.4062 * DEG, -0.4087 * DEG, 19.54)
    pp = trajectory.to_piecewise_polynomial()
    t = np.linspace(0, 19.54, 3001)
    np.testing.assert_allclose(pp.vector_values(t)[0], trajectory.value(t),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(pp.MakeDerivative(1).vector_values(t)[0],
                               trajectory.derivative(t, 1), atol=1e-10)
    source = TrajectorySource(pp, output_derivative_order=1)
    context = source.CreateDefaultContext()
    context.SetTime(4.9)
    np.testing.assert_allclose(
        source.get_output_port().Eval(context),
        [trajectory.value(4.9), trajectory.derivative(4.9, 1)], atol=1e-11)


def test_outside_the_move_it_holds_with_zero_rates():
    trajectory = SechBodyTrajectory(0.01, -0.01, 10.0, t0=1.0)
    phi, phidot, phiddot = trajectory.evaluate(np.array([0.0, 12.0]))
    np.testing.assert_allclose(phi, trajectory.value(np.array([1.0, 10.0])))
    np.testing.assert_array_equal(phidot, 0.0)
    np.testing.assert_array_equal(phiddot, 0.0)


def test_quintic_hermite_interpolates():
    breaks = np.array([0.0, 0.5, 1.3])
    f = np.array([[1.0, 2.0, -1.0]])
    d = np.array([[0.5, -1.0, 2.0]])
    s = np.array([[3.0, 0.0, -2.0]])
    pp = quintic_hermite(breaks, f, d, s)
    for i, t in enumerate(breaks):
        np.testing.assert_allclose(pp.value(t)[0, 0], f[0, i], atol=1e-12)
        np.testing.assert_allclose(pp.EvalDerivative(t, 1)[0, 0], d[0, i],
                                   atol=1e-11)
        np.testing.assert_allclose(pp.EvalDerivative(t, 2)[0, 0], s[0, i],
                                   atol=1e-10)


@pytest.mark.parametrize("kwargs, match", [
    (dict(a1=np.nan, a2=0.0, tf=1.0), "a1 must be finite"),
    (dict(a1=0.0, a2=0.0, tf=0.0), "tf > t0"),
    (dict(a1=0.0, a2=0.0, tf=-3.0), "tf > t0"),
    (dict(a1=0.0, a2=0.0, tf=np.inf), "tf must be finite"),
    (dict(a1=0.0, a2=0.0, tf=1.0, k=-1.0), "k must be > 0"),
])
def test_bad_trajectory_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SechBodyTrajectory(**kwargs)


def test_bad_derivative_order():
    with pytest.raises(ValueError, match="order must be 0, 1 or 2, got 3"):
        SechBodyTrajectory(0.0, 0.0, 1.0).derivative(0.5, 3)
