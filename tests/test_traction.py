"""The default drive is traction-feasible: ClosedLoopConfig.torque_limit_Nm
(25 N m) keeps the 2 deg balance recovery within a floor friction of
mu = 0.5 on the planar and the 3D model; torque_limit None is the paper's
unlimited drive; the CLI's --torque-limit reads a limit or "none"."""

import argparse

import numpy as np
import pytest

from pydrake.systems.analysis import SimulatorConfig

from ballbot_drake.cli import build_parser
from ballbot_drake.cli_checks import UNLIMITED_TORQUE, torque_limit
from ballbot_drake.model import BallbotParameters, planar_friction_demand
from ballbot_drake.simulation import (
    ClosedLoopConfig, Scenario, build_closed_loop, simulate)

P = BallbotParameters()
TWO_DEG = {"x": [0.0, np.radians(2.0), 0.0, 0.0]}


def _planar_recovery(**options):
    """The 2 deg recovery on the planar model (10 s): its result and the
    floor friction it needs per sample."""
    result = simulate(build_closed_loop(None, **options), t_final=10.0,
                      initial_states=TWO_DEG)
    demand = planar_friction_demand(P, result.states["x"],
                                    result.torques["x"])
    return result, demand


def test_the_default_limit_is_below_what_half_friction_carries():
    """25 N m over r asks 0.445 of the weight: below mu = 0.5 (28.1 N m)
    before the body's reaction helps."""
    limit = ClosedLoopConfig().torque_limit_Nm
    assert limit == 25.0 and Scenario().torque_limit_Nm == limit
    weight = (P.m_ball + P.m_body) * P.g
    assert limit / P.r / weight == pytest.approx(0.4452, abs=1e-4)
    assert limit < 0.5 * weight * P.r


def test_the_default_planar_recovery_keeps_the_torque_and_the_demand():
    """The default loop's torque never exceeds the limit; the recovery
    needs a friction of 0.40 to 0.5 and ends within 1 cm of home,
    upright."""
    result, demand = _planar_recovery()
    torque = np.abs(result.torques["x"])
    assert np.max(torque) <= 25.0
    assert np.max(torque) == pytest.approx(25.0)  # the limit acted
    assert 0.40 < np.max(demand) <= 0.5
    assert abs(result.metrics["final_position_m"][0]) < 0.01
    assert abs(result.metrics["final_lean_deg"][0]) < 0.1


def test_the_unlimited_drive_needs_four_times_a_rubber_balls_friction():
    """torque_limit None, the paper's unlimited drive: Kp x 2 deg =
    288 N m and a friction demand of 4.36."""
    result, demand = _planar_recovery(torque_limit_Nm=None)
    assert result.metrics["peak_torque_Nm"] == pytest.approx(288.17, abs=0.01)
    assert np.max(demand) == pytest.approx(4.362, abs=1e-3)


def test_the_default_3d_recovery_holds_on_half_friction():
    """The 3D robot (plant "multibody") on mu = 0.5 with the default
    config: a friction demand of 0.424 +- 0.01, no slip, back near home
    in 3 s."""
    loop = build_closed_loop(None, plant="multibody", floor_friction=0.5)
    metrics = simulate(loop, t_final=3.0,
                       simulator_config=SimulatorConfig(accuracy=1e-3),
                       initial_states=TWO_DEG).metrics
    assert not metrics["fell"] and metrics["peak_torque_Nm"] <= 25.0
    assert metrics["peak_friction_demand"] <= 0.5
    assert metrics["peak_friction_demand"] == pytest.approx(0.424,
                                                            abs=0.01)
    assert not metrics["slipped"]
    assert abs(metrics["final_position_m"][0]) < 0.05
    assert abs(metrics["final_lean_deg"][0]) < 0.1


@pytest.mark.parametrize("text, expected", [
    ("none", UNLIMITED_TORQUE), ("None", UNLIMITED_TORQUE),
    ("100", 100.0), ("2.5", 2.5)])
def test_the_torque_limit_flag_reads_a_limit_or_none(text, expected):
    args = build_parser().parse_args(["simulate", "--torque-limit", text])
    assert args.torque_limit == expected


@pytest.mark.parametrize("text, message", [
    ("bogus", r"not a number: 'bogus' \(or 'none'\)"),
    ("0", r"must be in \(0, 100000\], got '0' \(or 'none'\)"),
    ("inf", r"must be finite")])
def test_a_bad_torque_limit_names_the_value(text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        torque_limit(text)


def test_the_torque_limit_help_names_the_default_and_none(capsys):
    with pytest.raises(SystemExit, match="0"):
        build_parser().parse_args(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "or none (the paper's unlimited drive" in text
    assert "(default 25 N m)" in text


@pytest.mark.parametrize("flags, expected", [
    ([], 25.0), (["--torque-limit", "none"], None),
    (["--torque-limit", "40"], 40.0)])
def test_simulate_runs_the_torque_limit_it_is_given(capsys, flags,
                                                    expected):
    from ballbot_drake.cli import main
    import json
    code = main(["simulate", "--x", "0.3", "--settle", "1", "--json",
                 *flags])
    config = json.loads(capsys.readouterr().out)["config"]
    assert code == 0 and config["torque_limit_Nm"] == expected
