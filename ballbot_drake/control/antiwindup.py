"""A linear control law with one integral, its output saturated, and
anti-windup by back-calculation (Astrom and Hagglund), as Drake systems:
the one law of the PIDs (pid.py) and the LQR (lqr.py), continuous or
sampled.

On the law's input s (a vector of signals), e = E s and

    u = k e + k_z z,           v = sat(u) at +-limit,
    z' = c e + (v - u) / (k_z T_t).

Inside the limit v - u = 0: the plain law, whose linearization is
unchanged; outside, the integral term k_z z is driven towards the value
that brings u back to the limit at the rate (v - u) / T_t, so it does
not keep integrating an error that the saturated output cannot act on
(windup), and the loop comes out of saturation as soon as the error
allows.  Back-calculation rather than conditional integration (stopping
z' while saturated): it is linear in the saturation's excess v - u, so
the law stays Drake primitives (MatrixGain, Integrator, Saturation),
continuous in the state (no switching for an error-controlled
integrator to chase), symbolic-convertible for the generated path, and
its sampled form is the same systems with a DiscreteTimeIntegrator.
"""

import numpy as np

from pydrake.systems.primitives import (
    DiscreteTimeIntegrator, Integrator, MatrixGain, Multiplexer,
    Saturation)


def tracking_time(proportional, integral, derivative):
    """The back-calculation's tracking time constant T_t (s) for the
    gains on the integrated error e, its integral and its rate (either
    sign convention): sqrt(T_i T_d), T_i = proportional / integral, T_d
    = derivative / proportional, i.e. sqrt(derivative / integral) (Astrom
    and Hagglund's rule, between T_d and T_i); T_i for a PI (derivative
    0); 0 for a pure integral (no T_t: not back-calculated)."""
    if derivative:
        return float(np.sqrt(abs(derivative / integral)))
    return float(abs(proportional / integral))


def mux(builder, name, ports):
    """A Multiplexer named ``name`` of ``ports`` (one port: itself); its
    OutputPort."""
    if len(ports) == 1:
        return ports[0]
    system = builder.AddNamedSystem(name, Multiplexer(
        [port.size() for port in ports]))
    for i, port in enumerate(ports):
        builder.Connect(port, system.get_input_port(i))
    return system.get_output_port()


def add_integral_law(builder, name, *, input_sizes, error, gain,
                     integral_gain, integrand, time_period=None,
                     limit=None, saturation_name=None, time_constant=None,
                     inner=None, shape=None):
    """Adds the law of the module docstring as systems "<name>_*" (the
    Saturation named saturation_name): input pieces of input_sizes
    stacked into s, e = error @ s, u = gain @ e + integral_gain z, the
    integrand's c = integrand (a row on e), saturated at +-limit (None:
    v = u, no back-calculation) with T_t = time_constant (0 or None:
    not back-calculated).  inner = (mask, inner_limit): the terms of the
    masked rows of e and the integral are summed and saturated at
    +-inner_limit first ("<name>_inner_limit"), then the others added,
    z back-calculated from both saturations' excesses.  z is an
    Integrator's continuous state (time_period None) or a
    DiscreteTimeIntegrator's of period time_period, z[n+1] = z[n] + h
    z'[n] (the sampled law: the Euler sum, the output at t_n the
    continuous law's at the sampled input).  Returns the InputPorts of
    the pieces and the OutputPort of v; a ValueError for a time_period
    that is not > 0."""
    if time_period is not None and not time_period > 0:
        raise ValueError(f"time_period must be > 0 s (or None: "
                         f"continuous), got {time_period!r}")
    inputs = builder.AddNamedSystem(f"{name}_inputs",
                                    Multiplexer(list(input_sizes)))
    errors = builder.AddNamedSystem(f"{name}_error", MatrixGain(
        np.asarray(error, dtype=float)))
    integral = builder.AddNamedSystem(f"{name}_integral", Integrator(1) if (
        time_period is None) else DiscreteTimeIntegrator(1, time_period))
    builder.Connect(inputs.get_output_port(), errors.get_input_port())
    e = errors.get_output_port()
    if shape is not None:
        shaped = builder.AddNamedSystem(f"{name}_shape", shape)
        builder.Connect(e, shaped.get_input_port())
        e = shaped.get_output_port()
    back = 1.0 / (integral_gain * time_constant) if (
        integral_gain and time_constant) else 0.0
    rows, row = [e], list(np.ravel(integrand))
    gain = np.asarray(gain, dtype=float)
    integral_term = integral.get_output_port()
    if inner is not None:
        mask, inner_limit = np.asarray(inner[0], dtype=bool), inner[1]
        part, integral_term = _saturated_sum(
            builder, f"{name}_inner", e, integral_term,
            np.where(mask, gain, 0.0), integral_gain, inner_limit,
            f"{name}_inner_limit")
        gain, integral_gain = np.where(mask, 0.0, gain), 1.0
        rows += part
        row += [-back, back]
    output, saturated = _saturated_sum(
        builder, f"{name}_law", e, integral_term, gain, integral_gain,
        limit, saturation_name)
    if limit is not None:
        rows += output
        row += [-back, back]
    weights = builder.AddNamedSystem(f"{name}_integrand", MatrixGain(
        np.array([row], dtype=float)))
    builder.Connect(mux(builder, f"{name}_integrand_inputs", rows),
                    weights.get_input_port())
    builder.Connect(weights.get_output_port(), integral.get_input_port())
    return ([inputs.get_input_port(i) for i in range(len(input_sizes))],
            saturated)


def _saturated_sum(builder, name, e, term, gain, term_gain, limit,
                   saturation_name):
    """u = gain @ e + term_gain term (MatrixGain "<name>") and v = sat(u)
    at +-limit (None: v = u); returns ([u, v] OutputPorts, v)."""
    law = builder.AddNamedSystem(name, MatrixGain(
        np.append(gain, term_gain)[None, :]))
    builder.Connect(mux(builder, f"{name}_inputs", [e, term]),
                    law.get_input_port())
    u = law.get_output_port()
    if limit is None:
        return [u, u], u
    saturation = builder.AddNamedSystem(saturation_name, Saturation(
        [-limit], [limit]))
    builder.Connect(u, saturation.get_input_port())
    return [u, saturation.get_output_port()], saturation.get_output_port()
