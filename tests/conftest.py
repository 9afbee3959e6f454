"""Session fixtures: the independent Euler-Lagrange model and the plans
that several test files use (each planned once per run; plans are
frozen dataclasses, so sharing them cannot couple tests)."""

import numpy as np
import pytest

from pydrake.symbolic import Jacobian, Variable, cos, sin

from ballbot_drake import PAPER_MAX_LEAN, BallbotParameters


@pytest.fixture(scope="session")
def euler_lagrange():
    """M, C, G from the Cartesian kinematics (not from Eq. 2) by symbolic
    differentiation of the Lagrangian, for the default parameters:
    (parameters, (theta, phi, thetadot, phidot) variables, M, C, G)."""
    p = BallbotParameters()
    th, ph, thd, phd = (Variable(n) for n in ("th", "ph", "thd", "phd"))
    q = np.array([th, ph])
    v = np.array([thd, phd])
    # Ball centre x_b = r (theta + phi) (absolute ball rotation theta + phi,
    # rolling without slip); body centre of mass l above it, leaning phi.
    xb_dot = p.r * (thd + phd)
    xc_dot = xb_dot + p.l * cos(ph) * phd
    zc_dot = -p.l * sin(ph) * phd
    T = (0.5 * p.m_ball * xb_dot**2 + 0.5 * p.I_ball * (thd + phd)**2
         + 0.5 * p.m_body * (xc_dot**2 + zc_dot**2)
         + 0.5 * p.I_body * phd**2)
    V = p.m_body * p.g * (p.r + p.l * cos(ph))
    dT_dv = Jacobian([T], v)[0]
    M = Jacobian(dT_dv, v)
    # d/dt dT/dv = M vdot + (d(dT/dv)/dq) v;  C = that second part - dT/dq.
    # (Sums written out: numpy's object-dtype matmul can raise a spurious
    # floating-point-status warning on Drake's symbolic scalars.)
    dTv_dq = Jacobian(dT_dv, q)
    dT_dq = Jacobian([T], q)[0]
    C = np.array([dTv_dq[i, 0] * v[0] + dTv_dq[i, 1] * v[1] - dT_dq[i]
                  for i in range(2)])
    G = Jacobian([V], q)[0]
    return p, (th, ph, thd, phd), M, C, G


@pytest.fixture(scope="session")
def one_metre_plan():
    """The paper's move: 1 m in x under its 0.41 deg lean limit."""
    from ballbot_drake.planning import plan_static_move
    p = BallbotParameters()
    return plan_static_move(p, 0.0, 1.0 / p.r, max_lean=PAPER_MAX_LEAN)


@pytest.fixture(scope="session")
def one_one_plan_3d():
    """The (1, 1) m 3D move from the origin, default limits."""
    from ballbot_drake.planning import plan_static_move_3d
    return plan_static_move_3d(BallbotParameters(), (0.0, 0.0), (1.0, 1.0))


@pytest.fixture(scope="session")
def plan_command():
    """run(*argv) -> (exit code, stdout) of ``ballbot-drake plan *argv``
    (cli.main), each distinct command line run once per session: a plan
    prints the same text every time."""
    import contextlib
    import io
    from ballbot_drake.cli import main
    outputs = {}

    def run(*argv):
        if argv not in outputs:
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                code = main(["plan", *argv])
            outputs[argv] = code, out.getvalue()
        return outputs[argv]
    return run
