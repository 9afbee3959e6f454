"""Scalar-generic elementary functions for the model's equations.

``sin``, ``cos`` and ``tanh`` take floats, numpy float or complex arrays,
AutoDiffXd and symbolic Expression (scalars or object arrays): numbers go to
numpy, Drake scalars to pydrake.math.  For the planners' complex-step
batches (complex arrays whose rows come in blocks sharing their real part,
one block per plane) the transcendental function is evaluated on one row
per block only, which is what makes the planners' Jacobians cheap.
"""

import numpy as np

import pydrake.math as drake_math


def _batch_blocks(x):
    """For a complex array whose imaginary parts are complex-step sized
    (|y| < 1e-20, where f(x + i y) = f(x) + i y f'(x) to double precision)
    and whose rows come in blocks of consecutive rows sharing their real
    part, as in the planners' batches (one block per plane): the rows that
    start the blocks.  None when x is not such a batch (fewer than two rows
    a block on average)."""
    if x.ndim != 2 or x.shape[0] < 2:
        return None
    real = x.real
    if np.abs(x.imag).max() >= 1e-20:
        return None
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


def _complex_step(numpy_function, x):
    """f(x + i y) for a complex-step batch (_batch_blocks): the
    transcendental function is evaluated on one row per block only.
    Returns None when x is not such a batch."""
    starts = _batch_blocks(x)
    if starts is None:
        return None
    x0 = x.real[starts]
    if numpy_function is np.sin:
        value, slope = np.sin(x0), np.cos(x0)
    elif numpy_function is np.cos:
        value, slope = np.cos(x0), -np.sin(x0)
    else:  # tanh; sech^2 without cancellation or overflow
        value = np.tanh(x0)
        e = np.exp(-2.0 * np.abs(x0))
        slope = 4.0 * e / (1.0 + e)**2
    return _from_blocks(x, starts, value, slope)


def sin_cos(x):
    """(sin(x), cos(x)) for every type sin and cos take; a complex-step
    batch is inspected once for both."""
    if isinstance(x, np.ndarray) and np.iscomplexobj(x):
        starts = _batch_blocks(x)
        if starts is not None:
            x0 = x.real[starts]
            s0, c0 = np.sin(x0), np.cos(x0)
            return (_from_blocks(x, starts, s0, c0),
                    _from_blocks(x, starts, c0, -s0))
    return sin(x), cos(x)


def _elementwise(numpy_function, drake_function):
    # numpy's ufuncs on Drake's object scalars work but can raise spurious
    # floating-point-status warnings; pydrake.math has the scalar overloads.
    def function(x):
        if isinstance(x, np.ndarray):
            if x.dtype == object:
                return np.array([drake_function(e) for e in x.flat],
                                dtype=object).reshape(x.shape)
            if np.iscomplexobj(x):
                fast = _complex_step(numpy_function, x)
                if fast is not None:
                    return fast
            return numpy_function(x)
        if isinstance(x, (float, int, complex, np.number)):
            return numpy_function(x)
        return drake_function(x)
    function.__name__ = numpy_function.__name__
    return function


sin = _elementwise(np.sin, drake_math.sin)
cos = _elementwise(np.cos, drake_math.cos)
tanh = _elementwise(np.tanh, drake_math.tanh)
