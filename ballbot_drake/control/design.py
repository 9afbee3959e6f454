"""Gain design from the model: the upright linearization (written once;
the analysis imports it), the PID cascade's closed-loop matrix (Drake's
Linearize of the plant and pid.PidCascade wired), and pole placement
for the paper's two PIDs (Sec. VI).

State x = [theta, phi, thetadot, phidot] (rad, rad/s), input u = tau
(N m); poles in 1/s, given as the positive w of each factor (s + w).
"""

import numpy as np

from pydrake.systems.framework import (
    DiagramBuilder, InputPortSelection, OutputPortSelection)
from pydrake.systems.primitives import Linearize

from ballbot_drake.control.gains import ControllerGains
from ballbot_drake.control.pid import PidCascade
from ballbot_drake.model import (
    BallbotParameters, BallbotPlant)

# The design poles (1/s) of the balancing and tracking loops, chosen on
# the 1 m move with Coulomb friction (docs/control.md gives the stick-slip
# cycle they leave at the goal against slower designs).
DEFAULT_BALANCE_POLES = (3.0, 10.0, 40.0)
DEFAULT_TRACK_POLES = (0.8, 0.8, 0.8)

# The starting point of design_gains' fit (see there).
_START_BALANCE_POLES = (40.0, 2.0, 2.0)
_START_TRACK_POLE = 0.3


def upright_linearization(parameters=None, friction="viscous"):
    """(A, B) of the planar plant at upright rest, xdot = A x + B tau:
    Drake's Linearize of BallbotPlant (torque and body force zero).

    friction="viscous" keeps D_v; "none" drops it.  The linearization of
    the smoothed Coulomb term (slope D_c / v_s at rest) is a different
    matter, see ballbot_drake.analysis.  A is 4 x 4, B is 4 x 1.
    """
    p = BallbotParameters() if parameters is None else parameters
    plant = BallbotPlant(parameters=p, friction=friction)
    context = plant.CreateDefaultContext()
    plant.get_torque_input_port().FixValue(context, [0.0])
    plant.get_body_force_input_port().FixValue(context, [0.0])
    linear = Linearize(
        plant, context,
        input_port_index=plant.get_torque_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index())
    return linear.A(), linear.B()


def closed_loop(controller, parameters=None, friction="viscous"):
    """The planar plant (BallbotPlant) in closed loop with ``controller``
    (a System with the input "state" and the output "torque") as a
    Diagram, and its default context (upright rest) with the
    controller's other inputs (the plan) and the plant's body force held
    at zero.  Its continuous state is the plant's x (4), then the
    controller's."""
    p = BallbotParameters() if parameters is None else parameters
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", BallbotPlant(
        parameters=p, friction=friction))
    controller = builder.AddNamedSystem("controller", controller)
    builder.Connect(plant.GetOutputPort("state"),
                    controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("torque"),
                    plant.GetInputPort("torque"))
    held = [plant.GetInputPort("body_force")] + [
        controller.get_input_port(i)
        for i in range(controller.num_input_ports())
        if controller.get_input_port(i).get_name() != "state"]
    for i, port in enumerate(held):
        builder.ExportInput(port, f"held_{i}")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    for i, port in enumerate(held):
        diagram.get_input_port(i).FixValue(context, np.zeros(port.size()))
    return diagram, context


def closed_loop_matrix(controller, parameters=None, friction="viscous"):
    """The A of closed_loop(controller, parameters, friction) at upright
    rest: Drake's Linearize of the wired Diagram."""
    diagram, context = closed_loop(controller, parameters, friction)
    return Linearize(diagram, context,
                     input_port_index=InputPortSelection.kNoInput,
                     output_port_index=OutputPortSelection.kNoOutput).A()


def pid_closed_loop_matrix(gains, parameters=None, tracking=True,
                           friction="viscous"):
    """closed_loop_matrix of the PidCascade (the paper's cascade, Sec.
    VI, Figs. 4 and 5; tracking or the balancing PID alone) with the plan
    at rest, where the compensation limit is inactive: the state [x,
    z_b = int(phi_d - phi)(, z_t = int(theta_p - theta))]."""
    return closed_loop_matrix(PidCascade(gains, tracking), parameters,
                              friction)


def inner_loop_gains(parameters, poles):
    """[Kp, Ki, Kd] of the balancing PID placing `poles` exactly for the
    body angle alone, phi'' = lambda^2 phi - b tau, the phi row of the
    frictionless upright linearization (lambda^2 = A[3, 1], b = -B[3]):
        s^3 + b Kd s^2 + (b Kp - lambda^2) s + b Ki = prod (s + pole).
    Without friction the phi row has no coupling to theta, so the
    placement is exact on the full five-state balancing loop (tested).
    """
    A, B = upright_linearization(parameters, "none")
    b, lam2 = -B[3, 0], A[3, 1]
    c = np.poly([-w for w in poles])
    return np.array([(c[2] + lam2) / b, c[3] / b, c[1] / b])


def _outer_gains(p, inner, pole):
    """Tracking PID placing a triple pole at -pole of the full six-state
    loop with the balancing gains fixed: the characteristic polynomial is
    affine in the tracking gains, so this is a 3x3 linear solve."""
    def closed(k):
        return pid_closed_loop_matrix(ControllerGains(
            balance_kp=inner[0], balance_ki=inner[1], balance_kd=inner[2],
            track_kp=k[0], track_ki=k[1], track_kd=k[2]), p)
    p0 = np.poly(closed(np.zeros(3)))
    Q = [np.poly(closed(e)) - p0 for e in np.eye(3)]

    def at(c, d):
        return np.polyval(np.polyder(c, d) if d else c, -pole)
    M = np.array([[at(Q[i], d) for i in range(3)] for d in range(3)])
    return np.linalg.solve(M, -np.array([at(p0, d) for d in range(3)]))


def _fit_poles(p, x0, poles, compensation_limit_deg):
    """Least squares on the log-gains log(k / x0) matching the six-state
    characteristic polynomial to prod(s + pole), coefficient by
    coefficient relative to the target's; the fitted ControllerGains."""
    from scipy.optimize import least_squares
    target = np.poly([-w for w in poles]).real

    def make(x):
        k = x0 * np.exp(x)
        return ControllerGains(
            balance_kp=k[0], balance_ki=k[1], balance_kd=k[2],
            track_kp=k[3], track_ki=k[4], track_kd=k[5],
            compensation_limit_deg=compensation_limit_deg)

    def residual(x):
        c = np.poly(pid_closed_loop_matrix(make(x), p)).real
        return (c[1:] - target[1:]) / target[1:]

    solution = least_squares(residual, np.zeros(6), xtol=1e-15, ftol=1e-15,
                             gtol=1e-15, max_nfev=5000)
    return make(solution.x)


def design_gains(parameters=None, *, balance_poles=DEFAULT_BALANCE_POLES,
                 track_poles=DEFAULT_TRACK_POLES,
                 compensation_limit_deg=2.0):
    """PID gains for the paper's cascade from the upright linearization
    (viscous friction D_v; the Coulomb torque is a bias that the
    integrators remove), by pole placement.

    The cascade couples the loops: the tracking D term acts on the
    relative ball rate thetadot, which the unactuated dynamics tie to the
    body rate, (alpha + beta) thetadot'' ~ beta g / r phi - (alpha + gamma
    + 2 beta) phidot', so it feeds a multiple of phidot back into phi_d.
    With a triple pole for each loop designed separately the loop is
    unstable (tests/test_controllers.py); the design is therefore made on
    the full six-state loop:

    1. a starting point: balancing gains for poles (-40, -2, -2) of the
       inner loop alone (inner_loop_gains), then the tracking gains that
       put a triple pole at -0.3 on the full loop (an exact 3x3 linear
       solve);
    2. least squares on the log-gains matching the full characteristic
       polynomial to prod(s + pole) over balance_poles + track_poles
       (1/s units).  The PID structure cannot reach every pole set
       exactly; the result is returned with its achieved poles in
       ``closed_loop_poles(gains)``.  A reachable set is reached.

    Returns ControllerGains; a ValueError for poles that are not three
    and three positive numbers, or when the fit does not stabilize.
    """
    p = BallbotParameters() if parameters is None else parameters
    poles = tuple(balance_poles) + tuple(track_poles)
    if len(poles) != 6 or not all(np.isfinite(w) and w > 0 for w in poles):
        raise ValueError(f"need three balance and three track poles > 0, "
                         f"got {balance_poles!r}, {track_poles!r}")
    inner = inner_loop_gains(p, _START_BALANCE_POLES)
    outer = _outer_gains(p, inner, _START_TRACK_POLE)
    x0 = np.concatenate([inner, outer])
    if np.any(x0 <= 0):
        raise ValueError(f"the starting design has a non-positive gain: "
                         f"{x0!r}")
    gains = _fit_poles(p, x0, poles, compensation_limit_deg)
    if np.max(np.linalg.eigvals(pid_closed_loop_matrix(gains, p)).real) \
            >= 0:
        raise ValueError(f"no stabilizing PID gains near the poles "
                         f"{poles!r}")
    return gains


def closed_loop_poles(gains, parameters=None, tracking=True):
    """Eigenvalues of the linearized PID cascade at upright (viscous),
    sorted (numpy.sort_complex); 1/s."""
    return np.sort_complex(np.linalg.eigvals(
        pid_closed_loop_matrix(gains, parameters, tracking)))
