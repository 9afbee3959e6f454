"""Region of attraction of balancing with the torque saturated: a
simulated grid of starts, and the LQR cost-to-go sublevel set certified
by dense sampling."""

import dataclasses

import numpy as np

from pydrake.common import Parallelism
from pydrake.systems.analysis import (
    BatchEvalTimeDerivatives, SimulatorConfig)
from pydrake.systems.framework import InputPortSelection

from ballbot_drake.control import LqrController, closed_loop, lqr_gain
from ballbot_drake.model import BallbotParameters
from ballbot_drake.simulation import ClosedLoopConfig, build_loop, simulate


def roa_grid(phi_deg, phidot_deg_s, *, controller="pid",
             torque_limit=ClosedLoopConfig.torque_limit_Nm,
             t_final=6.0, gains=None, parameters=None, friction="coulomb",
             success_lean_deg=0.5):
    """Simulates pure balancing from every (phi0, phidot0) of the grid
    (deg, deg/s) with the torque saturated at +-torque_limit (N m;
    default simulate's,
    ClosedLoopConfig.torque_limit_Nm).
    Returns a boolean array [i_phi, i_phidot]: recovered (never fell,
    |phi| < success_lean_deg at t_final).  One Diagram is built; each
    start is a fresh context."""
    loop = build_loop(None, controller=controller, gains=gains,
                      plant_parameters=parameters,
                      controller_parameters=parameters,
                      friction=friction, torque_limit_Nm=torque_limit)
    ok = np.zeros((len(phi_deg), len(phidot_deg_s)), dtype=bool)
    for i, phi in enumerate(phi_deg):
        for j, rate in enumerate(phidot_deg_s):
            result = simulate(loop, t_final=t_final, initial_states={
                "x": [0.0, np.radians(phi), 0.0, np.radians(rate)]},
                fall_limit_deg=60.0, simulator_config=SimulatorConfig(
                    integration_scheme="runge_kutta3", accuracy=1e-4))
            m = result.metrics
            ok[i, j] = (not m["fell"]) and abs(
                m["final_lean_deg"][0]) < success_lean_deg
    return ok


@dataclasses.dataclass
class LyapunovCertificate:
    """V(x) = x^T S x on x = [theta, phi, thetadot, phidot, z] of the LQR
    loop; every sampled state with V <= rho had Vdot <= -margin * V."""
    S: np.ndarray
    rho: float
    samples_checked: int
    margin: float

    def contains(self, x):
        x = np.asarray(x)
        return float(x @ self.S @ x) <= self.rho


def _largest_level(ok):
    """The largest rho with ok(rho) (ok monotone, true near 0): decades
    up from 1, then geometric bisection to 1 %."""
    lo, hi = 0.0, 1.0
    while ok(hi) and hi < 1e12:
        lo, hi = hi, hi * 10
    for _ in range(30):
        mid = np.sqrt(lo * hi) if lo > 0 else hi / 10
        if ok(mid):
            lo = mid
        else:
            hi = mid
        if lo > 0 and hi / lo < 1.01:
            break
    return lo


def lqr_lyapunov_certificate(*, parameters=None, gains=None,
                             torque_limit=ClosedLoopConfig.torque_limit_Nm,
                             samples=20000, margin=0.01, seed=0,
                             friction="viscous"):
    """An inner estimate of the LQR balancing loop's region of attraction:
    the LQR cost-to-go V = x^T S x (lqr_gain, the LqrController's design)
    and the largest sublevel set {V <= rho} on which every one of
    ``samples`` states (drawn uniformly on ellipsoid shells) satisfies
    Vdot <= -margin V, Vdot the time derivatives of the plant and the
    LqrController saturated at torque_limit with its anti-windup (default
    simulate's, ClosedLoopConfig.torque_limit_Nm; control.closed_loop, state
    [x, z]; Drake's BatchEvalTimeDerivatives).  Sampled, not proved: a
    dense-sampling certificate with a margin."""
    p = BallbotParameters() if parameters is None else parameters
    _, S = lqr_gain(p, gains)
    loop, context = closed_loop(LqrController(p, gains, torque_limit), p,
                                friction)

    def f(X):
        return BatchEvalTimeDerivatives(
            loop, context, np.zeros((1, len(X))), np.asfortranarray(X.T),
            np.zeros((0, len(X)), order="F"),
            input_port_index=InputPortSelection.kNoInput,
            parallelize=Parallelism(False)).T
    rng = np.random.default_rng(seed)
    # Directions on the unit V-ellipsoid: x = L^-T u / |u|, S = L L^T.
    L = np.linalg.cholesky(S)
    u = rng.normal(size=(samples, 5))
    u /= np.linalg.norm(u, axis=1)[:, None]
    directions = np.linalg.solve(L.T, u.T).T   # V(direction) = 1
    radii = rng.uniform(0.0, 1.0, samples)**(1 / 5)
    inside = radii > 0

    def ok(rho):
        X = directions[inside] * (np.sqrt(rho) * radii[inside])[:, None]
        vdot = 2 * np.einsum("ij,jk,ik->i", X, S, f(X))
        return bool(np.all(vdot <= -margin * rho * radii[inside]**2))

    return LyapunovCertificate(S=S, rho=float(_largest_level(ok)),
                               samples_checked=samples, margin=margin)
