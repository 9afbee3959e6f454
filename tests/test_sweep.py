"""Sweeps: a gain or robot parameter over values, on the Monte Carlo's
sample runners; unstable gains are rows that say so; the CLI's table,
JSON rows and figure."""

import dataclasses
import json
import re

import numpy as np
import pytest

from ballbot_drake import sweep
from ballbot_drake.analysis import SWEEP_NAMES, parse_vary
from ballbot_drake.cli import main
from ballbot_drake.control import ControllerGains, UnstableGainsError
from ballbot_drake.simulation import (
    FAST_SIMULATOR_CONFIG, Scenario, build_closed_loop, run_scenario,
    settling_metrics)

#: A short move, fast integration: a row costs a fraction of a second.
MOVE = Scenario(target_x_m=0.3, settle_s=2.0)
SHORT = ["--x", "0.3", "--settle", "2", "--fast"]
DEFAULT_KP = ControllerGains().balance_kp


def test_a_sweep_row_is_the_simulate_run_and_unstable_gains_are_rows():
    rows = sweep({"balance_kp": [10.0, DEFAULT_KP]}, scenario=MOVE,
                 simulator_config=FAST_SIMULATOR_CONFIG)
    unstable, default = rows
    assert unstable["balance_kp"] == 10.0 and not unstable["stable"]
    assert "do not stabilize" in unstable["error"]
    assert unstable["goal_error_m"] is None  # not run
    metrics, result, _ = run_scenario(MOVE,
                                      simulator_config=FAST_SIMULATOR_CONFIG)
    assert default["stable"] and default["error"] is None
    assert default["reached_goal"]
    assert default["goal_error_m"] == pytest.approx(
        metrics["final_error_m"], abs=1e-6)
    # simulate's settling metrics, the one definition (a 2 cm tolerance).
    settling = settling_metrics(result, 0.02)
    assert default["settle_rms_error_m"] == pytest.approx(
        settling["settle_rms_error_m"], abs=1e-6)
    assert default["settled_at_s"] == pytest.approx(
        settling["settled_at_s"], abs=1e-6)
    assert 0 < default["settled_at_s"] < result.times["x"][-1]
    assert default["peak_torque_Nm"] == pytest.approx(
        metrics["peak_torque_Nm"], rel=1e-6)
    assert default["peak_lean_deg"] == pytest.approx(
        metrics["peak_lean_deg"], rel=1e-6)


def test_allow_unstable_runs_the_unstable_row_and_robot_parameters_vary():
    rows = sweep({"balance_kp": [10.0]}, scenario=MOVE,
                 simulator_config=FAST_SIMULATOR_CONFIG, allow_unstable=True)
    assert not rows[0]["stable"] and not rows[0]["reached_goal"]
    assert rows[0]["goal_error_m"] > 0.02  # run, and missed its 2 cm goal
    light, heavy = sweep({"m_body": [50.0, 80.0]}, scenario=MOVE,
                         simulator_config=FAST_SIMULATOR_CONFIG, workers=2)
    assert light["reached_goal"] and heavy["reached_goal"]
    assert light["peak_torque_Nm"] != heavy["peak_torque_Nm"]


def test_vary_is_parsed_and_unknown_names_are_refused_with_the_list():
    assert parse_vary("m_body=50:70:3") == ("m_body", [50.0, 60.0, 70.0])
    with pytest.raises(ValueError, match="balance_kp, .*m_body"):
        parse_vary("balance_gain=1:2:2")
    with pytest.raises(ValueError, match="NAME=START:STOP:N"):
        parse_vary("m_body=50:70")
    assert "compensation_limit_deg" in SWEEP_NAMES
    assert "lqr_q" not in SWEEP_NAMES


def test_cli_sweep_of_two_values(tmp_path, capsys):
    code = main(["sweep", "--vary", f"balance_kp=10:{DEFAULT_KP}:2",
                 *SHORT, "--json", "--plots", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert code == 1  # the unstable row did not reach its goal
    unstable, default = out["rows"]
    assert not unstable["stable"] and default["reached_goal"]
    assert set(default) >= {"balance_kp", "goal_error_m", "peak_lean_deg",
                            "peak_torque_Nm", "settle_rms_error_m",
                            "settled_at_s"}
    assert out["files"] == [str(tmp_path / "sweep.png")]
    assert (tmp_path / "sweep.png").stat().st_size > 10_000
    main(["sweep", "--vary", f"balance_kp=10:{DEFAULT_KP}:2", *SHORT])
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 3 and table[0].split()[:2] == ["balance_kp",
                                                         "reached"]
    assert table[1].split() == ["10", "UNSTABLE,", "not", "run"]
    assert np.array_equal(table[2].split()[:2], [f"{DEFAULT_KP:g}", "yes"])
    headings = re.split(r"\s{2,}", table[0].strip())
    cells = dict(zip(headings, table[2].split()))
    rms_mm = 1e3 * default["settle_rms_error_m"]
    assert cells["settle RMS mm"] == f"{rms_mm:.2f}"
    assert cells["settled at s"] == f"{default['settled_at_s']:.2f}"


def test_cli_sweep_refuses_an_unknown_name(capsys):
    assert main(["sweep", "--vary", "kp=1:2:2"]) == 2
    err = capsys.readouterr().err
    assert "cannot sweep 'kp'" in err and "balance_kp" in err
    assert len(err.splitlines()) == 1


def test_robot_parameters_of_the_multibody_plant_are_refused():
    with pytest.raises(ValueError, match="multibody plant is built"):
        sweep({"m_body": [50.0]}, scenario=Scenario(plant="multibody"))


def test_the_dp_controller_is_checked_as_its_cascade():
    """Near rest the DP controller is its PID cascade: a sweep's dp rows
    run where the cascade's gains are stable and are refused where not,
    as build_closed_loop refuses them."""
    stable, unstable = sweep({"balance_kp": [8255.56, 1.0]},
                             scenario=dataclasses.replace(
                                 MOVE, controller="dp", settle_s=1.0),
                             simulator_config=FAST_SIMULATOR_CONFIG)
    assert stable["stable"] and stable["error"] is None
    assert stable["goal_error_m"] is not None
    assert not unstable["stable"]
    with pytest.raises(UnstableGainsError):
        build_closed_loop(None, controller="dp",
                          gains=ControllerGains(balance_kp=1.0))


def test_a_name_varied_twice_is_refused(capsys):
    code = main(["sweep", "--vary", "balance_kp=8000:8000:1", "--vary",
                 "balance_kp=9000:9000:1", "--quiet"])
    assert code == 2
    assert "--vary: balance_kp is varied twice" in capsys.readouterr().err
