"""Linear models at upright rest: the planar plant (the control layer's
upright linearization), the closed-loop Diagram, and their
controllability and observability.

Every closed-loop linear model comes from Drake's Linearize of the same
Diagrams that are simulated (build_closed_loop), at upright rest.
Frequencies in rad/s, angles in rad unless a name says deg.
"""

import dataclasses

import numpy as np

from pydrake.systems.framework import (
    InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import Linearize

from ballbot_drake.control import upright_linearization


@dataclasses.dataclass
class LinearModel:
    """x' = A x + B u, y = C x + D u."""
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def eigenvalues(self):
        return np.sort_complex(np.linalg.eigvals(self.A))

    def frequency_response(self, omega):
        """G(j omega) for each omega, shape (len(omega), outputs, inputs)."""
        w = np.atleast_1d(omega)[:, None, None]
        resolvent = 1j * w * np.eye(self.A.shape[0]) - self.A
        return self.C @ np.linalg.solve(
            resolvent, np.broadcast_to(self.B, (w.size, *self.B.shape))
        ) + self.D


def linearize(system, context, **ports):
    """Drake's Linearize of ``system`` at ``context`` as a LinearModel
    (``ports``: Linearize's input_port_index / output_port_index)."""
    linear = Linearize(system, context, **ports)
    return LinearModel(linear.A(), linear.B(), linear.C(), linear.D())


def controllability_matrix(A, B):
    n = A.shape[0]
    return np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])


def observability_matrix(A, C):
    n = A.shape[0]
    return np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])


def unobservable_directions(A, C, tol=1e-9):
    """An orthonormal basis (columns) of the unobservable subspace."""
    O = observability_matrix(A, C)
    _, s, vt = np.linalg.svd(O)
    rank = int(np.sum(s > tol * max(s.max(), 1.0)))
    return vt[rank:].T


def plant_linearization(parameters=None, friction="viscous"):
    """The planar plant at upright rest, x = [theta, phi, thetadot,
    phidot], u = tau, y = x (the control layer's upright_linearization);
    with eigenvalues, controllability and what the balancing PID alone
    (which measures [phi, phidot]) cannot observe."""
    A, B = upright_linearization(parameters, friction)
    model = LinearModel(A, B, np.eye(4), np.zeros((4, 1)))
    C_balance = np.array([[0.0, 1, 0, 0], [0, 0, 0, 1]])
    return {
        "model": model,
        "eigenvalues": model.eigenvalues,
        "controllable": bool(np.linalg.matrix_rank(
            controllability_matrix(model.A, model.B)) == 4),
        "unobservable_by_balancing_pid": unobservable_directions(
            model.A, C_balance),
    }


def _rest_context(diagram):
    """The Diagram's default context (upright rest for a loop built
    without a plan) with every exported input fixed at zero."""
    context = diagram.CreateDefaultContext()
    for i in range(diagram.num_input_ports()):
        port = diagram.get_input_port(i)
        port.FixValue(context, np.zeros(port.size()))
    return context


def closed_loop_linearization(loop):
    """Drake's Linearize of a ClosedLoop's Diagram at its default context
    (any exported inputs held at zero, no inputs or outputs kept): its A
    and eigenvalues."""
    return linearize(loop.diagram, _rest_context(loop.diagram),
                     input_port_index=InputPortSelection.kNoInput,
                     output_port_index=OutputPortSelection.kNoOutput)


def port_linearization(loop, input_name, output_name):
    """Drake's Linearize of a ClosedLoop's Diagram at its default context
    from the exported input ``input_name`` to the exported output
    ``output_name`` (other exported inputs held at zero)."""
    diagram = loop.diagram
    return linearize(
        diagram, _rest_context(diagram),
        input_port_index=diagram.GetInputPort(input_name).get_index(),
        output_port_index=diagram.GetOutputPort(output_name).get_index())
