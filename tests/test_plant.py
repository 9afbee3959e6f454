import numpy as np
import pytest

from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Evaluate, Expression, Variable
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.primitives import (
    IsControllable, Linearize)

from ballbot_drake import (
    BallbotParameters, BallbotPlant, BallbotPlant3D, BallbotPlant_)
from ballbot_drake.model import dynamics
from ballbot_drake.model import ModelCoefficients, inertia_coefficients
from ballbot_drake.model import (
    BallbotPlantStickSlip, PlantInterface)

STATES = np.random.default_rng(7).uniform(
    [-5, -1.2, -3, -3], [5, 1.2, 3, 3], size=(10, 4))


def _derivatives(plant, x, tau):
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_torque_input_port().FixValue(context, [tau])
    return plant.EvalTimeDerivatives(context).CopyToVector()


def _lagrange_residual(euler_lagrange, x, qdd, generalized_force):
    """M qdd + C + G - Q of conftest.py's Euler-Lagrange model, which is
    derived from the Cartesian kinematics (not from the plant's Eq. 2-4);
    that model has the default parameters."""
    _, variables, M, C, G = euler_lagrange
    env = dict(zip(variables, x))
    return (Evaluate(M, env) @ qdd + Evaluate(C, env).ravel()
            + Evaluate(G, env).ravel() - generalized_force)


@pytest.mark.parametrize("friction", ["none", "viscous", "coulomb"])
@pytest.mark.parametrize("x", STATES)
def test_derivatives_match_equation_one(euler_lagrange, friction, x):
    p = euler_lagrange[0]
    plant = BallbotPlant(parameters=p, friction=friction)
    tau = 1.3
    xdot = _derivatives(plant, x, tau)
    np.testing.assert_allclose(xdot[:2], x[2:], rtol=0, atol=0)
    # Eq. 1 with the friction torque of Eq. 5 written out.
    d = {"none": 0.0, "viscous": p.D_v * x[2],
         "coulomb": p.D_c * np.tanh(x[2] / 0.01) + p.D_v * x[2]}[friction]
    np.testing.assert_allclose(
        _lagrange_residual(euler_lagrange, x, xdot[2:], [tau - d, 0.0]),
        0.0, atol=1e-9)


def test_body_force_is_a_horizontal_push_at_the_centre_of_mass(
        euler_lagrange):
    """Virtual work: the push's generalized force is J^T F with J the
    Jacobian of the body COM's x = r (theta + phi) + l sin(phi)."""
    p = euler_lagrange[0]
    plant = BallbotPlant(parameters=p, friction="none")
    x = STATES[5]
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_torque_input_port().FixValue(context, [0.0])
    plant.get_body_force_input_port().FixValue(context, [12.0])
    qdd = plant.EvalTimeDerivatives(context).CopyToVector()[2:]
    J = np.array([p.r, p.r + p.l * np.cos(x[1])])
    np.testing.assert_allclose(
        _lagrange_residual(euler_lagrange, x, qdd, J * 12.0), 0.0,
        atol=1e-9)


def test_unconnected_torque_is_zero():
    plant = BallbotPlant()
    context = plant.CreateDefaultContext()
    x = STATES[0]
    context.SetContinuousState(x)
    np.testing.assert_allclose(
        plant.EvalTimeDerivatives(context).CopyToVector(),
        _derivatives(plant, x, 0.0), rtol=1e-15)


def test_ports_and_state_structure():
    plant = BallbotPlant()
    assert plant.get_input_port(0).get_name() == "torque"
    assert plant.get_input_port(1).get_name() == "body_force"
    assert plant.GetOutputPort("state").size() == 4
    assert plant.GetOutputPort("position").size() == 2
    context = plant.CreateDefaultContext()
    xc = context.get_continuous_state()
    assert (xc.num_q(), xc.num_v(), xc.num_z()) == (2, 2, 0)


@pytest.mark.parametrize("x", STATES[:4])
def test_position_port(x):
    p = BallbotParameters(r=0.2)
    plant = BallbotPlant(parameters=p)
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    np.testing.assert_allclose(
        plant.get_position_output_port().Eval(context),
        [0.2 * (x[0] + x[1]), 0.2 * (x[2] + x[3])], rtol=1e-15)
    np.testing.assert_array_equal(
        plant.get_state_output_port().Eval(context), x)


def test_parameters_live_in_the_context():
    plant = BallbotPlant()
    context = plant.CreateDefaultContext()
    x = STATES[1]
    context.SetContinuousState(x)
    heavy = BallbotParameters(m_body=70.0, l=0.5)
    plant.set_ballbot_parameters(context, heavy)
    assert plant.get_coefficients(context) == ModelCoefficients.of(heavy)
    np.testing.assert_allclose(
        plant.EvalTimeDerivatives(context).CopyToVector(),
        _derivatives(BallbotPlant(parameters=heavy), x, 0.0), rtol=1e-14)
    with pytest.raises(TypeError, match="BallbotParameters"):
        plant.set_ballbot_parameters(context, [1.0] * 9)


def test_upright_is_an_equilibrium():
    for friction in ("none", "viscous", "coulomb"):
        np.testing.assert_array_equal(
            _derivatives(BallbotPlant(friction=friction),
                         [3.0, 0.0, 0.0, 0.0], 0.0), 0.0)


def test_linearization_at_upright(euler_lagrange):
    p, variables, M, _, _ = euler_lagrange
    plant = BallbotPlant(parameters=p, friction="none")
    context = plant.CreateDefaultContext()
    plant.get_torque_input_port().FixValue(context, [0.0])
    linear = Linearize(
        plant, context,
        input_port_index=plant.get_torque_input_port().get_index(),
        output_port_index=plant.get_state_output_port().get_index())
    eig = np.sort_complex(np.linalg.eigvals(linear.A()))
    # Linearized Eq. 1: M(0) qdd = [tau, 0] + [0, beta g / r phi], so
    # phidd = alpha beta g / (r det M(0)) phi + ..., lambda^2 that factor.
    det = p.alpha * p.gamma - p.beta**2
    lam = np.sqrt(p.alpha * p.beta * p.g / (p.r * det))
    np.testing.assert_allclose(lam, 2.9963, atol=5e-5)
    np.testing.assert_allclose(eig, [-lam, 0.0, 0.0, lam], atol=1e-9)
    assert IsControllable(linear)
    # B: M(0)^-1 [1, 0], M of the Euler-Lagrange model.
    M0 = Evaluate(M, dict(zip(variables, np.zeros(4))))
    np.testing.assert_allclose(linear.B()[2:, 0],
                               np.linalg.solve(M0, [1.0, 0.0]), rtol=1e-12)


@pytest.mark.parametrize("friction", ["none", "coulomb"])
def test_scalar_conversion_agrees(friction):
    plant = BallbotPlant(parameters=BallbotParameters(m_body=45.0),
                         friction=friction, friction_velocity_scale=0.03)
    x = STATES[2]
    expected = _derivatives(plant, x, 0.7)

    ad = plant.ToAutoDiffXd()
    assert ad.default_parameters == plant.default_parameters
    assert ad.friction_velocity_scale == 0.03
    ad_context = ad.CreateDefaultContext()
    ad_context.SetContinuousState([AutoDiffXd(xi) for xi in x])
    ad.get_torque_input_port().FixValue(ad_context, [AutoDiffXd(0.7)])
    ad_xdot = ad.EvalTimeDerivatives(ad_context).CopyToVector()
    np.testing.assert_allclose([v.value() for v in ad_xdot], expected,
                               rtol=1e-14)

    sym = plant.ToSymbolic()
    assert sym.friction == friction
    sym_context = sym.CreateDefaultContext()
    xs = [Variable(f"x{i}") for i in range(4)]
    sym_context.SetContinuousState([Expression(v) for v in xs])
    sym.get_torque_input_port().FixValue(sym_context, [Expression(0.7)])
    sym_xdot = sym.EvalTimeDerivatives(sym_context).CopyToVector()
    np.testing.assert_allclose(
        Evaluate(sym_xdot, dict(zip(xs, x))).ravel(), expected, rtol=1e-12)


def test_autodiff_jacobian_matches_finite_differences():
    plant = BallbotPlant(friction="coulomb")
    ad = plant.ToAutoDiffXd()
    x = np.array([0.3, 0.1, 0.05, -0.2])
    context = ad.CreateDefaultContext()
    context.SetContinuousState(
        [AutoDiffXd(xi, np.eye(4)[i]) for i, xi in enumerate(x)])
    J = np.array([v.derivatives() for v in
                  ad.EvalTimeDerivatives(context).CopyToVector()])
    h = 1e-6
    J_fd = np.column_stack([
        (_derivatives(plant, x + h * e, 0.0)
         - _derivatives(plant, x - h * e, 0.0)) / (2 * h)
        for e in np.eye(4)])
    np.testing.assert_allclose(J, J_fd, rtol=1e-6, atol=1e-6)


def _simulate(plant, x0, t_final, accuracy=1e-10):
    """Energies and leans every 0.1 s (error-controlled fifth-order
    Runge-Kutta: the fall is smooth)."""
    simulator = Simulator(plant)
    context = simulator.get_mutable_context()
    context.SetContinuousState(x0)
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 0.1)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    energies = [plant.total_energy(context)]
    leans = [x0[1]]
    t = 0.0
    while t < t_final:
        t += 0.1
        simulator.AdvanceTo(t)
        energies.append(plant.total_energy(context))
        leans.append(context.get_continuous_state_vector()[1])
    return np.array(energies), np.array(leans)


def test_energy_conserved_without_friction():
    plant = BallbotPlant(friction="none")
    # A tilted start: the unstable upright falls through a full swing.
    energies, leans = _simulate(plant, [0.0, 0.3, 0.0, 0.0], 5.0)
    assert np.max(np.abs(leans)) > 3.0  # it swung through the bottom
    drift = np.max(np.abs(energies - energies[0])) / abs(energies[0])
    assert drift < 1e-6


@pytest.mark.parametrize("friction", ["viscous", "coulomb"])
def test_energy_non_increasing_with_friction(friction):
    plant = BallbotPlant(friction=friction)
    energies, _ = _simulate(plant, [0.0, 0.3, 2.0, 0.0], 4.0, accuracy=1e-8)
    assert np.all(np.diff(energies) <= 1e-7 * abs(energies[0]))
    assert energies[-1] < energies[0] - 1e-3  # friction dissipated


def test_constructor_rejects_bad_arguments():
    with pytest.raises(ValueError, match="'dry'"):
        BallbotPlant(friction="dry")
    with pytest.raises(ValueError, match="friction_velocity_scale.*-0.1"):
        BallbotPlant(friction_velocity_scale=-0.1)
    with pytest.raises(ValueError, match="friction_velocity_scale.*nan"):
        BallbotPlant(friction_velocity_scale=float("nan"))
    with pytest.raises(TypeError, match="BallbotParameters"):
        BallbotPlant(parameters={"m_body": 3.0})
    with pytest.raises(ValueError, match="shape"):
        plant = BallbotPlant()
        plant.set_state(plant.CreateDefaultContext(), [0.0, 1.0])


def test_3d_plant_is_two_decoupled_planes():
    diagram = BallbotPlant3D(friction="viscous")
    assert diagram.get_name() == "ballbot_3d"
    context = diagram.CreateDefaultContext()
    plant_x = diagram.GetSubsystemByName("plant_x")
    plant_y = diagram.GetSubsystemByName("plant_y")
    xx, xy = STATES[3], STATES[4]
    plant_x.set_state(plant_x.GetMyMutableContextFromRoot(context), xx)
    plant_y.set_state(plant_y.GetMyMutableContextFromRoot(context), xy)
    diagram.GetInputPort("torque_x").FixValue(context, [0.4])
    diagram.GetInputPort("torque_y").FixValue(context, [-1.1])
    np.testing.assert_array_equal(
        diagram.GetOutputPort("state_x").Eval(context), xx)
    np.testing.assert_array_equal(
        diagram.GetOutputPort("state_y").Eval(context), xy)
    r = BallbotParameters().r
    np.testing.assert_allclose(
        diagram.GetOutputPort("position").Eval(context),
        [r * (xx[0] + xx[1]), r * (xy[0] + xy[1]),
         r * (xx[2] + xx[3]), r * (xy[2] + xy[3])], rtol=1e-15)
    xdot = diagram.EvalTimeDerivatives(context)
    np.testing.assert_allclose(
        xdot.get_vector().CopyToVector()[:4],
        _derivatives(BallbotPlant(friction="viscous"), xx, 0.4), rtol=1e-14)
    # Torque in y does not move the x plane.
    np.testing.assert_allclose(
        xdot.get_vector().CopyToVector()[4:],
        _derivatives(BallbotPlant(friction="viscous"), xy, -1.1), rtol=1e-14)


def test_3d_plant_converts_to_autodiff():
    diagram = BallbotPlant3D(friction="coulomb")
    ad = diagram.ToAutoDiffXd()
    x = np.concatenate([STATES[3], STATES[4]])
    context = diagram.CreateDefaultContext()
    context.SetContinuousState(x)
    ad_context = ad.CreateDefaultContext()
    ad_context.SetContinuousState([AutoDiffXd(v) for v in x])
    for name, tau in (("torque_x", 0.4), ("torque_y", -1.1)):
        diagram.GetInputPort(name).FixValue(context, [tau])
        ad.GetInputPort(name).FixValue(ad_context, [AutoDiffXd(tau)])
    expected = diagram.EvalTimeDerivatives(context).CopyToVector()
    actual = [v.value() for v in
              ad.EvalTimeDerivatives(ad_context).CopyToVector()]
    np.testing.assert_allclose(actual, expected, rtol=1e-14)


def test_template_instantiations():
    assert BallbotPlant_[float] is BallbotPlant
    assert BallbotPlant_[AutoDiffXd]().friction == "coulomb"


def test_model_coefficients_stand_in_for_the_parameters():
    p = BallbotParameters(m_body=60.0, I_ball=0.1)
    c = ModelCoefficients.of(p)
    assert inertia_coefficients(c) == (p.alpha, p.beta, p.gamma)
    for x in STATES:
        for friction in ("none", "coulomb"):
            np.testing.assert_allclose(
                dynamics.state_derivative(c, x, 2.0, friction,
                                          body_force=5.0),
                dynamics.state_derivative(p, x, 2.0, friction,
                                          body_force=5.0), rtol=1e-13)


PLANTS = {
    "leaf": lambda p: BallbotPlant(parameters=p),
    "stick_slip": lambda p: BallbotPlantStickSlip(parameters=p),
}


@pytest.mark.parametrize("kind", PLANTS)
def test_every_plant_has_the_same_interface(kind):
    """Ports by name, parameters in the context, the state read back and
    the energies: the same calls on each of the plants."""
    default = BallbotParameters(m_body=45.0)
    plant = PLANTS[kind](default)
    assert isinstance(plant, PlantInterface)
    assert plant.default_parameters == default
    assert plant.friction == "coulomb"
    assert plant.friction_velocity_scale == (
        None if kind == "stick_slip" else 0.01)
    for getter, name, size in (
            (plant.get_torque_input_port, "torque", 1),
            (plant.get_body_force_input_port, "body_force", 1),
            (plant.get_state_output_port, "state", 4),
            (plant.get_position_output_port, "position", 2)):
        port = getter()
        assert (port.get_name(), port.size()) == (name, size)
        assert port.get_system() is plant
    context = plant.CreateDefaultContext()
    x = STATES[6]
    plant.set_state(context, x)
    np.testing.assert_allclose(
        plant.total_energy(context),
        dynamics.kinetic_energy(default, x[:2], x[2:])
        + dynamics.potential_energy(default, x[:2]), rtol=1e-14)
    heavy = BallbotParameters(m_body=70.0, l=0.5, D_c=9.0)
    plant.set_ballbot_parameters(context, heavy)
    with pytest.raises(TypeError, match="BallbotParameters"):
        plant.set_ballbot_parameters(context, heavy.to_vector())
    np.testing.assert_array_equal(plant.get_state(context)[:], x)
    assert plant.get_state(context).phi == x[1]
    np.testing.assert_array_equal(
        plant.get_state_output_port().Eval(context), x)
    np.testing.assert_allclose(
        plant.get_position_output_port().Eval(context),
        [heavy.r * (x[0] + x[1]), heavy.r * (x[2] + x[3])], rtol=1e-15)
    np.testing.assert_allclose(
        [plant.kinetic_energy(context), plant.potential_energy(context)],
        [dynamics.kinetic_energy(heavy, x[:2], x[2:]),
         dynamics.potential_energy(heavy, x[:2])], rtol=1e-14)
    with pytest.raises(ValueError, match="shape"):
        plant.set_state(context, x[:3])
