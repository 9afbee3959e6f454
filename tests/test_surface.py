"""One surface for every command: progress on stderr (a bar on a
terminal, plain periodic lines elsewhere, nothing when quiet); the same
run options for simulate and montecarlo; a run's config given back
reproduces it; units in every key; gains refused by the library as by
the CLI."""

import importlib.util
import inspect
import io
import json
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ballbot_drake import (
    BallbotParameters, build_closed_loop, load_run, progress, simulate)
from ballbot_drake.analysis import montecarlo
from ballbot_drake.cli import main
from ballbot_drake.control import ControllerGains, UnstableGainsError
from ballbot_drake.simulation import Scenario
from ballbot_drake.simulation.runs import run_arrays


class _Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self._tty = tty

    def isatty(self):
        return self._tty


def test_status_prints_periodic_plain_lines_off_a_terminal():
    stream = _Stream(False)
    with progress.status("planning", stream=stream, period_s=0.04):
        time.sleep(0.2)
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 3 and set(lines) == {"planning: 00:00 elapsed"}
    assert "\r" not in stream.getvalue()
    length = len(stream.getvalue())
    time.sleep(0.1)
    assert len(stream.getvalue()) == length  # the thread has stopped


def test_status_on_a_terminal_is_one_redrawn_line():
    stream = _Stream(True)
    with progress.status("planning", stream=stream):
        time.sleep(0.05)
    assert "\rplanning: 00:00 elapsed" in stream.getvalue()
    assert "\n" not in stream.getvalue()


def test_bar_off_a_terminal_is_plain_lines_and_quiet_is_nothing():
    stream = _Stream(False)
    with progress.bar(4, "samples", stream=stream, period_s=0.01) as bar:
        update = progress.counted(bar)
        for done in range(1, 5):
            time.sleep(0.02)
            update(done, 4)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("samples:  25%") and "4/4" in lines[-1]
    assert "\r" not in stream.getvalue()
    stream = _Stream(False)
    with progress.quiet():
        with progress.status("planning", stream=stream) as line:
            line.counter("simulating", unit="s")(1.0, 2.0)
        with progress.bar(4, "samples", stream=stream) as bar:
            bar.update(4)
    assert stream.getvalue() == ""


def test_status_turns_into_a_bar_once_the_length_is_known():
    stream = _Stream(False)
    with progress.status("planning", stream=stream, period_s=0.01) as line:
        time.sleep(0.03)
        update = line.counter("simulating", unit="s")
        for t in (0.5, 1.0, 2.0):
            time.sleep(0.02)
            update(t, 2.0)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "planning: 00:00 elapsed"
    assert lines[-1].startswith("simulating: 100%")


@pytest.mark.parametrize("quiet", [False, True])
def test_plan_command_progress_off_a_terminal(capsys, monkeypatch, quiet):
    monkeypatch.setattr(progress, "PERIOD_S", 1e-3)
    code = main(["plan", "--x", "0.5"] + (["--quiet"] if quiet else []))
    err = capsys.readouterr().err
    assert code == 0
    assert ("planning (snopt): " in err) != quiet
    assert "\r" not in err


#: A short simulate run: a fraction of a second.
SHORT = ["--x", "0.3", "--settle", "2", "--fast"]


def _json_run(capsys, *argv):
    code = main(list(argv))
    return code, json.loads(capsys.readouterr().out)


def _without_wall_time(metrics):
    return {k: v for k, v in metrics.items()
            if k not in ("wall_time_s", "files")}


def test_config_given_back_reproduces_the_run_to_the_bit(tmp_path, capsys):
    gains = tmp_path / "gains.yaml"
    gains.write_text("compensation_limit_deg: 1.5\ntrack_kp: 0.025\n")
    code, first = _json_run(capsys, "simulate", *SHORT, "--gains",
                            str(gains), "--initial-lean-deg", "0.5", "--json")
    assert code == 0
    assert first["config"]["gains"]["compensation_limit_deg"] == \
        pytest.approx(1.5, rel=1e-15)
    whole, config = tmp_path / "run.json", tmp_path / "config.yaml"
    whole.write_text(json.dumps(first))
    config.write_text(yaml.safe_dump(first["config"]))
    gains.unlink()  # the config holds the gains' values
    for given in (whole, config):
        code, again = _json_run(capsys, "simulate", "--config", str(given),
                                "--json")
        assert code == 0
        assert _without_wall_time(again) == _without_wall_time(first)
    _, changed = _json_run(capsys, "simulate", "--config", str(config),
                           "--settle", "1", "--json")
    assert changed["config"]["settle_s"] == 1.0
    assert changed["sim_time_s"] < first["sim_time_s"]


def test_a_config_without_braking_share_re_runs_the_linear_law(tmp_path,
                                                               capsys):
    """A config written before the tracking loop had its braking curve
    (its gains without braking_share) re-runs the law it ran: the
    paper's linear tracking law, braking_share 0."""
    _, first = _json_run(capsys, "simulate", *SHORT, "--initial-lean-deg",
                         "3", "--json")
    old = dict(first["config"])
    old["gains"] = {k: v for k, v in old["gains"].items()
                    if k != "braking_share"}
    config = tmp_path / "old.json"
    config.write_text(json.dumps(old))
    _, again = _json_run(capsys, "simulate", "--config", str(config),
                         "--json")
    assert again["config"]["gains"]["braking_share"] == 0.0
    linear = tmp_path / "linear.yaml"
    linear.write_text("braking_share: 0.0\n")
    _, by_flag = _json_run(capsys, "simulate", *SHORT, "--initial-lean-deg",
                           "3", "--gains", str(linear), "--json")
    assert again["final_position_m"] == by_flag["final_position_m"]
    assert again["final_position_m"] != first["final_position_m"]


def test_params_with_a_config_change_the_simulated_robot(tmp_path, capsys):
    """--params is the design and the default simulated robot: given with
    --config it changes both, as without it; a --plant-params robot of
    the config stays."""
    _, first = _json_run(capsys, "simulate", *SHORT, "--json")
    config = tmp_path / "config.json"
    config.write_text(json.dumps(first["config"]))
    heavy = tmp_path / "heavy.yaml"
    BallbotParameters(m_body=60.0).save_yaml(heavy)
    _, again = _json_run(capsys, "simulate", "--config", str(config),
                         "--params", str(heavy), "--json")
    for key in ("parameters", "plant_parameters"):
        assert again["config"][key]["m_body"] == 60.0
    assert again["final_position_m"] != first["final_position_m"]
    _, plant_given = _json_run(capsys, "simulate", *SHORT, "--plant-params",
                               str(heavy), "--json")
    config.write_text(json.dumps(plant_given["config"]))
    light = tmp_path / "light.yaml"
    BallbotParameters(m_body=55.0).save_yaml(light)
    _, kept = _json_run(capsys, "simulate", "--config", str(config),
                        "--params", str(light), "--json")
    assert kept["config"]["parameters"]["m_body"] == 55.0
    assert kept["config"]["plant_parameters"]["m_body"] == 60.0


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_a_saved_run_given_as_config_re_runs_to_the_bit(tmp_path, capsys,
                                                        suffix):
    files = {"params": "r: 0.11\n", "plant_params": "m_body: 55.0\n",
             "gains": "track_kp: 0.025\n"}
    flags = []
    for dest, text in files.items():
        (tmp_path / f"{dest}.yaml").write_text(text)
        flags += [f"--{dest.replace('_', '-')}",
                  str(tmp_path / f"{dest}.yaml")]
    first, again = tmp_path / f"a{suffix}", tmp_path / "b.npz"
    assert main(["simulate", *SHORT, *flags, "--save", str(first)]) == 0
    for dest in files:  # the saved config holds their values
        (tmp_path / f"{dest}.yaml").unlink()
    assert main(["simulate", "--config", str(first), "--save",
                 str(again)]) == 0
    capsys.readouterr()
    a, b = load_run(first), load_run(again)
    assert a.config == b.config and a.config["params"].endswith(
        "params.yaml")
    # The planner's model and the simulated robot, as the files said.
    assert a.config["parameters"]["r"] == 0.11
    assert a.parameters.m_body == 55.0 and a.parameters.r != 0.11
    assert a.config["gains"]["track_kp"] == 0.025
    assert _without_wall_time(a.metrics) == _without_wall_time(b.metrics)
    arrays = run_arrays(a)
    assert arrays.keys() == run_arrays(b).keys()
    for name, values in run_arrays(b).items():
        np.testing.assert_array_equal(values, arrays[name], err_msg=name)


def test_a_run_not_saved_by_simulate_is_refused_as_config(tmp_path,
                                                          capsys):
    run = simulate(build_closed_loop(), t_final=0.2)
    run.save(tmp_path / "library.npz")
    assert main(["simulate", "--config", str(tmp_path / "library.npz")]) == 2
    assert "not a run saved by simulate" in capsys.readouterr().err


def test_a_bad_config_is_refused_naming_the_key(tmp_path, capsys):
    config = tmp_path / "c.json"
    config.write_text(json.dumps({"target_x_m": 0.3, "gain": 1}))
    assert main(["simulate", "--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert "--config" in err and "'gain'" in err
    config.write_text(json.dumps({"torque_limit": 20.0}))
    assert main(["simulate", "--config", str(config)]) == 2
    assert "'torque_limit' is now 'torque_limit_Nm'" in \
        capsys.readouterr().err


def test_montecarlo_takes_simulate_options(tmp_path, capsys):
    gains = tmp_path / "gains.yaml"
    gains.write_text("track_kp: 0.025\n")
    code, summary = _json_run(
        capsys, "montecarlo", "--samples", "1", "--x", "0.3", "--settle",
        "2", "--no-sensor-noise", "--gains", str(gains), "--controller",
        "pid", "--json")
    assert code == 0 and summary["target_m"] == [0.3, 0.0]
    assert summary["config"]["gains"]["track_kp"] == 0.025
    assert summary["config"]["gains_file"] == str(gains)
    gains.write_text("balance_kp: 10.0\n")
    assert main(["montecarlo", "--samples", "1", "--gains", str(gains)]) == 2
    err = capsys.readouterr().err
    assert "do not stabilize" in err and "--allow-unstable" in err


def test_montecarlo_library_and_cli_default_to_one_move():
    parameters = inspect.signature(montecarlo).parameters
    assert parameters["target"].default is None  # the scenario's
    assert Scenario().target == (1.0, 0.0)


def test_the_library_refuses_unstable_gains_unless_allowed():
    gains = ControllerGains(balance_kp=10.0)
    with pytest.raises(UnstableGainsError,
                       match=r"balance_kp = 10, .*do not stabilize.*"
                       r"eigenvalue 1\.0"):
        build_closed_loop(gains=gains)
    loop = build_closed_loop(gains=gains, allow_unstable=True)
    result = simulate(loop, t_final=20.0, initial_states={
        "x": [0.0, np.radians(1.0), 0.0, 0.0]})
    lean = np.abs(result.states["x"][1])
    assert result.metrics["fell"] or np.max(lean) > 5 * lean[0]


def test_json_keys_with_units_carry_them(capsys):
    code, plan = _json_run(capsys, "plan", "--x", "0.3", "--json")
    assert {"target_m", "peak_torque_Nm", "peak_lean_deg", "tf_s",
            "a1_deg"} <= set(plan)
    code, run = _json_run(capsys, "simulate", *SHORT, "--json")
    assert {"target_m", "peak_torque_Nm", "peak_lean_deg", "goal_error_m",
            "final_position_m", "final_velocity_m_per_s"} <= set(run)
    assert not {"peak_torque", "target_position", "final_position"} & set(
        run)
    assert run["config"]["gains"]["compensation_limit_deg"] == \
        pytest.approx(2.0)


def test_decisions_hold_radians_and_print_degrees():
    from ballbot_drake.planning import plan_static_move_3d
    plan = plan_static_move_3d(target=(0.3, 0.3))
    assert {"a1_rad", "a2_rad", "direction_rad"} == set(plan.decision)
    assert plan.to_dict()["direction_deg"] == pytest.approx(45.0)
    assert plan.to_dict()["a1_deg"] == pytest.approx(
        np.degrees(plan.decision["a1_rad"]))


def test_floor_position_is_named():
    result = simulate(build_closed_loop(), t_final=0.5)
    motion = result.floor_position("x")
    assert motion.position.shape == motion.velocity.shape == \
        result.times["x"].shape


def test_montecarlo_refuses_the_multibody_plant(capsys):
    assert main(["montecarlo", "--samples", "1", "--plant",
                 "multibody"]) == 2
    assert "multibody plant is built for its parameters" in \
        capsys.readouterr().err


def test_analysis_eigenvalues_are_numbers(monkeypatch):
    diagrams = Path(__file__).resolve().parent.parent / "diagrams"
    monkeypatch.syspath_prepend(str(diagrams))
    spec = importlib.util.spec_from_file_location(
        "analysis_script", diagrams / "analysis.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    summary = json.loads(json.dumps(script.plant_summary()))
    eigenvalues = np.array(summary["plant_eigenvalues_per_s"])
    assert eigenvalues.shape == (4, 2) and summary["plant_controllable"]
    assert np.max(eigenvalues[:, 0]) > 0  # the upright is unstable


def test_simulate_reports_its_simulated_time():
    calls = []
    simulate(build_closed_loop(), t_final=0.5,
             progress=lambda t, end: calls.append((t, end)))
    times = [t for t, _ in calls]
    assert len(calls) > 1 and times == sorted(times)
    assert times[-1] == pytest.approx(0.5) and {e for _, e in calls} == {0.5}
