"""Scalar-generic elementary functions for the model's equations.

``sin``, ``cos`` and ``tanh`` take floats, numpy float or complex arrays,
AutoDiffXd and symbolic Expression (scalars or object arrays): numbers go to
numpy, Drake scalars to pydrake.math.
"""

import numpy as np

import pydrake.math as drake_math


def _elementwise(numpy_function, drake_function):
    # numpy's ufuncs on Drake's object scalars work but can raise spurious
    # floating-point-status warnings; pydrake.math has the scalar overloads.
    def function(x):
        if isinstance(x, np.ndarray):
            if x.dtype == object:
                return np.array([drake_function(e) for e in x.flat],
                                dtype=object).reshape(x.shape)
            return numpy_function(x)
        if isinstance(x, (float, int, complex, np.number)):
            return numpy_function(x)
        return drake_function(x)
    function.__name__ = numpy_function.__name__
    return function


sin = _elementwise(np.sin, drake_math.sin)
cos = _elementwise(np.cos, drake_math.cos)
tanh = _elementwise(np.tanh, drake_math.tanh)


def sin_cos(x):
    """(sin(x), cos(x)) for every type sin and cos take."""
    return sin(x), cos(x)
