"""Complex-step derivatives for the planners' MathematicalPrograms.

A planner's function F(Z) is batched: row 0 of Z is the point z, rows
1..n are z + i h e_j (h = 1e-30), so one call gives F(z) and, from the
imaginary parts, its Jacobian exactly (SmoothFunction).  In such a batch
the rows come in blocks sharing their real part, and f(x + i y) =
f(x) + i y f'(x) to double precision; sin_cos and feedforward_torque use
that to evaluate the transcendental functions once per block, not once
per row.  The model's functions (ballbot_drake.model) know nothing of it:
they receive plain numbers.
"""

import numpy as np

from pydrake.autodiffutils import (
    ExtractGradient, ExtractValue, InitializeAutoDiff)

from ballbot_drake.model import dynamics, scalar
from ballbot_drake.planning.checks import PlanningError

#: The complex step (imaginary perturbations are at most this size).
STEP = 1e-30


def _block_starts(x):
    """The first row of each block of consecutive rows sharing their real
    part, for a complex 2-D array with complex-step sized imaginary parts
    (|y| < 1e-20) and at least two rows a block on average; else None."""
    if not (isinstance(x, np.ndarray) and np.iscomplexobj(x)
            and x.ndim == 2 and x.shape[0] >= 2 and x.shape[1] > 0):
        return None
    if np.abs(x.imag).max() >= 1e-20:
        return None
    real = x.real
    changes = np.flatnonzero((real[1:] != real[:-1]).any(axis=1)) + 1
    if 2 * (changes.size + 1) > x.shape[0]:
        return None
    return np.concatenate([[0], changes])


def _from_blocks(x, starts, value, slope):
    """value + i y slope per block (value, slope: one row per block)."""
    out = np.empty(x.shape, dtype=complex)
    out_real, out_imag, imag = out.real, out.imag, x.imag
    bounds = [*starts, x.shape[0]]
    for b in range(len(starts)):
        rows = slice(bounds[b], bounds[b + 1])
        out_real[rows] = value[b]
        np.multiply(imag[rows], slope[b], out=out_imag[rows])
    return out


def sin_cos(x):
    """(sin x, cos x) for every type model.scalar takes; a complex-step
    batch's (rows first, any trailing shape) are evaluated once per
    block."""
    if isinstance(x, np.ndarray) and x.ndim > 2:
        s, c = sin_cos(x.reshape(x.shape[0], -1))
        return s.reshape(x.shape), c.reshape(x.shape)
    starts = _block_starts(x)
    if starts is None:
        return scalar.sin_cos(x)
    x0 = x.real[starts]
    s0, c0 = np.sin(x0), np.cos(x0)
    return (_from_blocks(x, starts, s0, c0),
            _from_blocks(x, starts, c0, -s0))


def _tanh_value_slope(x0):
    """tanh and sech^2 (without cancellation or overflow)."""
    e = np.exp(-2.0 * np.abs(x0))
    return np.tanh(x0), 4.0 * e / (1.0 + e)**2


class _Batch(np.ndarray):
    """A complex-step batch whose np.tanh is evaluated once per block (the
    friction law's tanh, reached through dynamics); every other ufunc is
    numpy's, its result again a _Batch."""

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        def plain_of(values):
            return [x.view(np.ndarray) if isinstance(x, _Batch) else x
                    for x in values]
        plain = plain_of(inputs)
        if "out" in kwargs:
            kwargs["out"] = tuple(plain_of(kwargs["out"]))
        if ufunc is np.tanh and method == "__call__" and not kwargs:
            starts = _block_starts(plain[0])
            if starts is not None:
                value, slope = _tanh_value_slope(plain[0].real[starts])
                return _from_blocks(plain[0], starts, value,
                                    slope).view(_Batch)
        out = getattr(ufunc, method)(*plain, **kwargs)
        return out.view(_Batch) if isinstance(out, np.ndarray) else out


def feedforward_torque(p, phi, phidot, phiddot, thetadot, thetaddot,
                       friction, velocity_scale, trig):
    """dynamics.feedforward_torque (Eq. 14) on a complex-step batch, the
    friction's tanh once per block."""
    batch = np.asarray(thetadot).view(_Batch)
    return np.asarray(dynamics.feedforward_torque(
        p, phi, phidot, phiddot, batch, thetaddot, friction, velocity_scale,
        trig=trig)).view(np.ndarray)


class SmoothFunction:
    """y = F(z) with its Jacobian by the complex step, cached on z, wrapped
    for MathematicalProgram (float or AutoDiffXd arguments).

    F is batched: it takes Z of shape (m, n) (m parameter vectors, complex)
    and returns (m, rows); the n complex-step perturbations are one batch.
    ``budget`` (a toolkit.SolveBudget): once it is spent an evaluation
    raises PlanningError, which stops the solver.
    """

    def __init__(self, F, budget=None):
        self._F = F
        self._key = None
        self.evaluations = 0
        self.budget = budget

    def value_and_jacobian(self, z):
        z = np.asarray(z, dtype=float)
        key = z.tobytes()
        if key != self._key:
            if self.budget is not None and self.budget.is_spent():
                raise PlanningError("time budget spent")
            self.evaluations += 1
            Z = np.vstack([z[None, :], z[None, :]
                           + 1j * STEP * np.eye(z.size)])
            Y = np.asarray(self._F(Z))
            self._key = key
            self._y = Y[0].real.copy()
            self._J = (Y[1:].imag / STEP).T.copy()
        return self._y, self._J

    def view(self, rows):
        """A callable for prog.AddConstraint / AddCost on some rows."""
        def function(z):
            if z.dtype == object:
                y, J = self.value_and_jacobian(ExtractValue(z).ravel())
                return InitializeAutoDiff(y[rows],
                                          J[rows] @ ExtractGradient(z)
                                          ).ravel()
            return self.value_and_jacobian(z)[0][rows]
        return function
