"""diagrams/custom_controller.py: a user's controller (a PD on the lean
and a PD on the ball error, from Drake's MatrixGain) plugged into
build_closed_loop balances the robot through the 1 m move."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from ballbot_drake.model import PAPER_MAX_LEAN
from ballbot_drake.simulation import build_closed_loop

SCRIPT = Path(__file__).parent.parent / "diagrams" / "custom_controller.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("custom_controller",
                                                  SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_documented_poles_are_the_wired_loops(script):
    """The eigenvalues the script documents are those of Drake's Linearize
    of the Diagram build_closed_loop wires around the controller."""
    np.testing.assert_allclose(script.closed_loop_poles(),
                               np.sort_complex(script.POLES), rtol=1e-3)


def test_user_controller_balances_and_moves_one_metre(script):
    metrics, result, plan = script.run(distance=1.0, settle=8.0)
    assert not metrics["fell"]
    assert metrics["controller"] == "custom"
    assert metrics["final_error_m"] < 0.005  # 5 mm, Coulomb friction on
    assert abs(metrics["final_velocity_m_per_s"][0]) < 0.005
    assert abs(metrics["final_lean_deg"][0]) < 0.1
    assert metrics["peak_lean_deg"] < 1.05 * np.degrees(PAPER_MAX_LEAN)
    # The plant received the user's torque K (x - x_p) at every logged
    # sample (the 25 N m drive limit never acts here), and no signal of
    # the PID cascade (its phi_desired) is logged.
    logs = result.logs["x"]
    _, x = logs["state"]
    _, theta_p = logs["theta_plan"]
    _, phi_p = logs["phi_plan"]
    plan_state = np.vstack([theta_p[0], phi_p[0], theta_p[1], phi_p[1]])
    gains = [script.BALL_KP, script.LEAN_KP, script.BALL_KD, script.LEAN_KD]
    np.testing.assert_allclose(logs["torque"][1][0],
                               gains @ (x - plan_state), rtol=0, atol=1e-9)
    assert "phi_desired" not in logs


@pytest.mark.parametrize("ports, match", [
    (("state", "plan", "torque"), "input port 'plan_state'"),
    (("state", "plan_state", "tau"), "output port 'torque'"),
])
def test_a_controller_without_the_ports_is_refused(script, ports, match):
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder

    def make(plane):
        builder = DiagramBuilder()
        adder = builder.AddNamedSystem("sum", Adder(2, 4))
        builder.ExportInput(adder.get_input_port(0), ports[0])
        builder.ExportInput(adder.get_input_port(1), ports[1])
        builder.ExportOutput(adder.get_output_port(), ports[2])
        return builder.Build()
    with pytest.raises(ValueError, match=match):
        build_closed_loop(None, make_controller=make)


def test_controller_keyword_takes_the_factory_too(script):
    loop = build_closed_loop(None, controller=lambda plane: script.PdPd())
    assert loop.controller == "custom"
    assert "controller" in loop.planes["x"]
    with pytest.raises(ValueError, match="make_controller replaces"):
        build_closed_loop(None, controller="lqr",
                          make_controller=lambda plane: script.PdPd())
