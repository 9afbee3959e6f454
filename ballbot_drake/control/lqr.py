"""An LQR alternative to the paper's PID cascade, from Drake's
LinearQuadraticRegulator on the upright linearization augmented with the
integral of the ball-angle error (for the Coulomb bias).

Augmented state [x - x_p, z] with x = [theta, phi, thetadot, phidot]
(rad, rad/s) and z = int(theta_p - theta) dt (rad s); input tau (N m).
"""

import numpy as np

from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder

from ballbot_drake.control.antiwindup import add_integral_law, tracking_time
from ballbot_drake.control.base import ControllerDiagram
from ballbot_drake.control.design import upright_linearization
from ballbot_drake.control.gains import as_gains
from ballbot_drake.model import BallbotParameters


#: z' = theta_p - theta = INTEGRAND (x - x_p): the integral's law, of the
#: design (augmented_system) and of the controller.
INTEGRAND = -np.eye(4)[:1]


def augmented_system(A, B):
    """(A_a, B_a) of the LQR's state [x - x_p, z], z' = INTEGRAND (x - x_p)."""
    Aa = np.block([[A, np.zeros((4, 1))], [INTEGRAND, np.zeros((1, 1))]])
    return Aa, np.vstack([B, [[0.0]]])


def lqr_gain(parameters=None, gains=None):
    """(K, S): the LQR gain K (1 x 5) on [x - x_p, z] and the Riccati
    solution S (5 x 5) from Drake's LinearQuadraticRegulator, minimizing
    int (xa' Q xa + R tau^2) dt with Q = diag(gains.lqr_q), R =
    gains.lqr_r, for the upright linearization (viscous friction)
    augmented with z' = theta_p - theta = -(x - x_p)[0].

    The result is checked: a K that is not finite, or whose closed loop
    A_a - B_a K is not asymptotically stable (a Riccati solve that lost
    its accuracy, e.g. lqr_r = 1e-16 gives K = 0), is a ValueError naming
    lqr_r and lqr_q."""
    p = BallbotParameters() if parameters is None else parameters
    g = as_gains(gains)
    Aa, Ba = augmented_system(*upright_linearization(p, "viscous"))
    weights = (f"lqr_r = {g.lqr_r:g}, lqr_q = "
               f"[{', '.join(f'{q:g}' for q in g.lqr_q)}]")
    try:
        K, S = LinearQuadraticRegulator(Aa, Ba, np.diag(g.lqr_q),
                                        np.array([[g.lqr_r]]))
    except RuntimeError as e:
        raise ValueError(f"no LQR gain for {weights}: {e}") from e
    eigenvalues = np.linalg.eigvals(Aa - Ba @ K) if np.all(
        np.isfinite(K)) else np.array([np.nan])
    if not np.all(eigenvalues.real < 0):
        worst = eigenvalues[np.argmax(np.nan_to_num(eigenvalues.real,
                                                    nan=np.inf))]
        raise ValueError(
            f"the LQR design with {weights} gives K = "
            f"[{', '.join(f'{k:.4g}' for k in np.ravel(K))}], whose "
            f"linearized closed loop is not stable (eigenvalue "
            f"{complex(worst):.4g} 1/s): choose weights with a smaller "
            f"ratio max(lqr_q) / lqr_r")
    return K, S


class LqrController(ControllerDiagram):
    """The LQR controller, a Diagram named "lqr_controller":

        tau = -K [x - x_p, z],   z = int (theta_p - theta) dt,

    with K from lqr_gain(parameters, gains), saturated at +-torque_limit
    (N m; None: not) with z back-calculated from the saturation
    (antiwindup.py; T_t = tracking_time of the gains on the ball angle,
    its integral and its rate).  Under a torque_limit the law is
    saturation-aware: the ball's terms (theta, thetadot, z) are summed
    and saturated first, at +-position_limit (N m; default |K_phi|
    gains.compensation_limit, what a lean of the cascade's compensation
    limit asks of the lean's term), then the lean's terms added, as the
    cascade's compensation limit bounds what the ball's error may ask of
    the balance; position_limit=False drops it (the plain LQR).  Inside
    the limits the law is the plain LQR.

    .. pydrake_system::

        name: lqr_controller
        input_ports:
        - plan_state
        - state
        output_ports:
        - torque

    plan_state: the planned x_p = [theta_p, phi_p, thetadot_p, phidot_p];
    state: the plant's x; torque: [tau] (N m).  z is the one continuous
    state (of the Integrator "lqr_integral").
    """

    def __init__(self, parameters=None, gains=None, torque_limit=None,
                 position_limit=None):
        super().__init__()
        if position_limit is not None and position_limit is not False \
                and not position_limit > 0:
            raise ValueError(f"position_limit must be > 0 (N m), None or "
                             f"False, got {position_limit!r}")
        K, _ = lqr_gain(parameters, gains)
        self._K = K
        builder = DiagramBuilder()
        # On [x_p, x]: x - x_p, and the law z' = INTEGRAND (x - x_p),
        # tau = -K [x - x_p, z].
        k = -K[0]
        if position_limit is None and torque_limit is not None:
            position_limit = abs(k[1]) * as_gains(gains).compensation_limit
        plain = position_limit is None or position_limit is False
        (plan, state), torque = add_integral_law(
            builder, "lqr", input_sizes=(4, 4),
            error=np.hstack([-np.eye(4), np.eye(4)]), gain=k[:4],
            integral_gain=k[4], integrand=INTEGRAND, limit=torque_limit,
            saturation_name="torque_limit",
            time_constant=tracking_time(k[0], k[4], k[2]),
            inner=None if plain else (
                [True, False, True, False], position_limit))
        builder.ExportInput(plan, "plan_state")
        builder.ExportInput(state, "state")
        builder.ExportOutput(torque, "torque")
        self.finish(builder, "lqr_controller", gains)

    @property
    def K(self) -> np.ndarray:
        """The gain (1 x 5) on [x - x_p, z]."""
        return self._K.copy()

    def get_plan_state_input_port(self):
        return self.GetInputPort("plan_state")

    def get_torque_output_port(self):
        return self.GetOutputPort("torque")
