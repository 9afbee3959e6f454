"""The command line tells the truth: one default move, defaults <
scenario < flags, success means the goal was reached, limits held or
refused, one peak-lean meaning, bounded options, outputs checked first."""

import json
import logging

import numpy as np
import pytest

from ballbot_drake import analysis, planning, simulation
from ballbot_drake.cli import build_parser, main
from ballbot_drake.cli_run import check_montecarlo, resolve_run
from ballbot_drake.planning import PlanningError
from ballbot_drake.simulation import Scenario, load_scenarios

def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _scenario_file(tmp_path, text):
    filename = tmp_path / "s.yaml"
    filename.write_text(text)
    return str(filename)


@pytest.mark.parametrize("command", ["plan", "simulate", "montecarlo"])
def test_one_default_target_shown_in_help(command):
    parser = build_parser()
    args = parser.parse_args([command])
    target = (args.x, args.y)
    if command != "plan":
        target = resolve_run(args).scenario.target
    assert target == Scenario().target == (1.0, 0.0)
    sub = parser._subparsers._group_actions[0].choices[command]
    for action in sub._actions:
        if action.dest in ("help", "json", "force") or action.const:
            continue
        assert action.help and "default" in action.help, action.dest


def test_scenario_file_default_target_is_the_1m_move(tmp_path):
    name = _scenario_file(tmp_path, "a:\n  target_x_m: 2.0\n")
    assert load_scenarios(name)["a"].target == (2.0, 0.0)


def test_explicit_flags_beat_the_scenario():
    args = build_parser().parse_args(
        ["simulate", "--scenario", "paper_1_1", "--x", "2",
         "--controller", "lqr", "--settle", "3"])
    scenario = resolve_run(args).scenario
    assert scenario.target == (2.0, 1.0)
    assert (scenario.controller, scenario.settle_s) == ("lqr", 3.0)
    args = build_parser().parse_args(["simulate", "--scenario",
                                      "paper_1_1_no_tracking"])
    assert not resolve_run(args).scenario.tracking


def test_gains_and_plant_params_apply_on_top_of_the_scenario(
        tmp_path, capsys):
    gains = tmp_path / "gains.yaml"
    gains.write_text("balance_ki: 4000.0\n")
    plant = tmp_path / "plant.yaml"
    plant.write_text("m_body: 40.0\n")
    name = _scenario_file(
        tmp_path, "s:\n  target_x_m: 0.3\n  settle_s: 3.0\n  plant_scale:\n"
        "    m_body: 1.2\n  gains:\n    balance_kp: 8000.0\n")
    code, out, _ = _run(capsys, "simulate", "--scenario", f"{name}:s",
                        "--gains", str(gains), "--plant-params",
                        str(plant), "--json")
    config = json.loads(out)["config"]
    assert config["gains"]["balance_kp"] == 8000.0
    assert config["gains"]["balance_ki"] == 4000.0
    assert config["plant_parameters"]["m_body"] == pytest.approx(48.0)
    assert (config["scenario"], config["target_x_m"]) == ("s", 0.3)
    assert code == 0  # stabilizing gains: the 0.3 m move reaches its goal


def test_scenarios_command_lists_every_name(capsys):
    code, out, _ = _run(capsys, "scenarios")
    lines = out.strip().splitlines()
    assert code == 0
    assert [line.split(":")[0] for line in lines] == list(load_scenarios())
    assert "paper_1m: (0, 0) -> (1, 0) m, pid" in lines[0]


def test_missing_scenario_named_before_the_others_are_checked(
        tmp_path, capsys):
    name = _scenario_file(tmp_path, "good:\n  target_x_m: 0.5\n"
                          "bad:\n  controller: mpc\n")
    code, _, err = _run(capsys, "simulate", "--scenario",
                        f"{name}:nosuchname")
    assert code == 2
    assert "no scenario 'nosuchname'" in err and "['good', 'bad']" in err


@pytest.mark.parametrize("argv, first, code", [
    ([], r"REACHED the goal \(\d+\.\d mm off\)", 0),
    (["--no-tracking"], r"MISSED the goal by 18\.2 cm", 1),
    (["--fall-limit-deg", "0.05"], r"FELL at t = \d+\.\d\d s", 1),
])
def test_first_line_and_exit_code_say_whether_the_goal_was_reached(
        capsys, argv, first, code):
    got, out, _ = _run(capsys, "simulate", *argv)
    assert got == code
    assert __import__("re").fullmatch(first, out.splitlines()[0])


def test_json_reports_the_goal(capsys):
    code, out, _ = _run(capsys, "simulate", "--no-tracking", "--json")
    metrics = json.loads(out)
    assert code == 1 and metrics["reached_goal"] is False
    np.testing.assert_allclose(metrics["goal_error_m"], 0.182, atol=1e-3)
    assert "final_error_m" not in metrics
    assert metrics["config"]["tracking"] is False


def test_goal_tolerance_decides(capsys):
    code, out, _ = _run(capsys, "simulate", "--no-tracking",
                        "--goal-tolerance", "0.2", "--json")
    assert code == 0 and json.loads(out)["reached_goal"] is True


@pytest.mark.parametrize("argv", [
    ["--tf", "5", "--max-lean-deg", "0.1"],
    ["--tf", "5", "--max-torque", "0.1"],
])
def test_a_limit_is_held_or_refused(capsys, argv):
    code, out, err = _run(capsys, "plan", *argv)
    assert code == 2 and out == ""
    assert "likely infeasible" in err and len(err.splitlines()) == 1


def test_a_torque_limit_keeps_the_default_lean_limit(capsys):
    code, out, _ = _run(capsys, "plan", "--max-torque", "50", "--json")
    result = json.loads(out)
    assert code == 0
    assert result["peak_lean_deg"] <= 0.41 * (1 + 1e-6)
    assert result["limits"] == {"max_lean_deg": 0.41, "max_torque_Nm": 50.0,
                                "tf_s": None}


def test_one_meaning_of_peak_lean(capsys):
    _, out, _ = _run(capsys, "plan", "--x", "1", "--y", "1", "--json")
    plan = json.loads(out)
    np.testing.assert_allclose(plan["peak_lean_deg"], 0.41, rtol=1e-5)
    np.testing.assert_allclose(plan["peak_plane_lean_deg"],
                               [0.41 / np.sqrt(2)] * 2, rtol=1e-5)
    _, out, _ = _run(capsys, "simulate", "--x", "1", "--y", "1", "--json")
    run = json.loads(out)
    x, y = np.radians(run["peak_plane_lean_deg"])
    assert max(run["peak_plane_lean_deg"]) <= run["peak_lean_deg"] <= \
        np.degrees(np.arccos(np.cos(x) * np.cos(y))) + 1e-12
    np.testing.assert_allclose(run["peak_lean_deg"], plan["peak_lean_deg"],
                               rtol=0.1)


def _numbers_are_numbers(value):
    if isinstance(value, dict):
        return all(_numbers_are_numbers(v) for v in value.values())
    if isinstance(value, list):
        return all(_numbers_are_numbers(v) for v in value)
    if isinstance(value, str):
        try:
            complex(value)
        except ValueError:
            return True
        return False
    return True


@pytest.mark.parametrize("profile", ["sech", "free"])
def test_plan_json_and_text_share_one_format(plan_command, profile):
    _, out = plan_command("--profile", profile, "--json")
    result = json.loads(out)
    for duplicate in ("tf", "a1_x_deg", "a1_y_deg",
                      "terminal_position_error_rad"):
        assert duplicate not in result
    assert _numbers_are_numbers(result)
    _, text = plan_command("--profile", profile)
    lines = text.splitlines()
    assert lines[0].startswith(f"{profile} move of 1.000 m towards 0.0 deg:"
                               f" tf = ")
    assert lines[1].startswith("terminal errors ")


def test_bare_command_prints_the_usage(capsys):
    code, out, err = _run(capsys)
    assert code == 2
    assert "{plan,simulate,montecarlo,sweep,navigate,compare,scenarios}" in err


def test_drake_warnings_do_not_precede_the_error(capsys, monkeypatch):
    def noisy(*args, **kwargs):
        logging.getLogger("drake").warning("IPOPT terminated ...")
        raise PlanningError("no plan: the request is likely infeasible")
    monkeypatch.setattr(planning, "plan_static_move", noisy)
    code, _, err = _run(capsys, "plan")
    assert code == 2
    assert err.splitlines() == [
        "ballbot-drake plan: error: no plan: the request is likely "
        "infeasible"]


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--max-step", "1e-300"], "argument --max-step: must be in"),
    (["simulate", "--settle", "1e9"], "argument --settle: must be in"),
    (["plan", "--tf", "1e200"], "argument --tf: must be in (0, 1000]"),
    (["plan", "--max-torque", "1e300"], "argument --max-torque: must be"),
    (["plan", "--x", "1e308"], "argument --x: must be in [-1000, 1000]"),
    (["plan", "--x", "nan"], "argument --x: must be finite"),
    (["plan", "--max-lean-deg", "90"], "argument --max-lean-deg: must be "
     "in (0, 90), got '90'"),
    (["montecarlo", "--seed", "-1"], "argument --seed: must be >= 0"),
    (["montecarlo", "--samples", "0"], "argument --samples: must be in [1, "
     "100000], got '0'"),
    (["simulate", "--scenario", ""], "--scenario: the scenario name is "
     "empty"),
    (["montecarlo", "--samples", "100", "--workers", "1000"],
     "pass --force"),
    (["montecarlo", "--resume", "/no/such/results.jsonl"],
     "--resume: no results file"),
    (["simulate", "--settle", "3", "--html", "/proc/x.html"],
     "--html: cannot write in /proc"),
    (["montecarlo", "--histogram", "/proc/x.png"],
     "--histogram: cannot write in /proc"),
    (["montecarlo", "--histogram", "/tmp"], "--histogram: /tmp is a "
     "directory"),
    (["montecarlo", "--histogram", "out/noext"], "must end in .png"),
])
def test_bad_input_names_the_flag(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        raise SystemExit(main(argv))
    _, err = capsys.readouterr()
    assert exit_info.value.code == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_outputs_checked_before_any_work(tmp_path, capsys, monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("ran before the outputs were checked")
    monkeypatch.setattr(simulation, "run_scenario", never)
    code, _, err = _run(capsys, "simulate", "--plots", str(tmp_path / "p"),
                        "--html", "/proc/x.html")
    assert code == 2 and "--html" in err
    assert not (tmp_path / "p").exists()
    code, _, err = _run(capsys, "simulate", "--html", str(tmp_path))
    assert code == 2 and "is a directory" in err


def test_montecarlo_workers_never_exceed_samples():
    args = build_parser().parse_args(["montecarlo", "--samples", "2",
                                      "--workers", "1000"])
    assert check_montecarlo(args) == (2, None)


def _fake_montecarlo(calls, lines=0, error=None):
    def fake(**kwargs):
        calls.append(kwargs)
        if kwargs["results_file"]:
            with open(kwargs["results_file"], "a") as f:
                for i in range(lines):
                    f.write(json.dumps({"index": i, "error_m": 0.01,
                                        "fell": False}) + "\n")
        if error is not None:
            raise error
        return {"errors": np.array([0.01, np.nan]),
                "fell": np.array([False, False]), "failed": {1: "timed out"},
                "success_rate": 0.5, "samples": 2, "wall_time_s": 1.0}
    return fake


def test_montecarlo_flags_pass_through(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(analysis, "montecarlo", _fake_montecarlo(calls))
    results = tmp_path / "r.jsonl"
    code, out, _ = _run(capsys, "montecarlo", "--samples", "2",
                        "--results", str(results), "--json")
    assert calls[-1]["sample_timeout"] == 120.0
    assert calls[-1]["connect_timeout"] == 5.0
    assert calls[-1]["results_file"] == str(results)
    assert calls[-1]["resume"] is False and callable(calls[-1]["progress"])
    assert calls[-1]["scenario"].target == (1.0, 0.0)
    summary = json.loads(out)
    assert code == 1 and summary["failed"] == 1  # a failed sample
    assert summary["final_error_m"]["max"] == 0.01
    _run(capsys, "montecarlo", "--samples", "2", "--resume", str(results),
         "--sample-timeout", "7", "--connect-timeout", "1", "--force")
    assert calls[-1]["resume"] is True
    assert (calls[-1]["sample_timeout"], calls[-1]["connect_timeout"],
            calls[-1]["force_workers"]) == (7.0, 1.0, True)


def test_interrupt_is_one_line_with_what_was_saved(
        tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(analysis, "montecarlo", _fake_montecarlo(
        [], lines=3, error=KeyboardInterrupt()))
    results = tmp_path / "r.jsonl"
    code, _, err = _run(capsys, "montecarlo", "--results", str(results))
    assert code == 130
    assert err.splitlines() == [f"ballbot-drake montecarlo: interrupted; 3 "
                                f"samples saved in {results}"]

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(simulation, "run_scenario", interrupted)
    code, _, err = _run(capsys, "simulate")
    assert code == 130
    assert err.splitlines() == [
        "ballbot-drake simulate: interrupted; nothing saved"]


def test_lost_cluster_is_one_line(tmp_path, capsys, monkeypatch):
    class Lost(RuntimeError):  # ClusterLostError's shape
        completed = {0: None}
    monkeypatch.setattr(analysis, "montecarlo", _fake_montecarlo(
        [], lines=1, error=Lost("the Dask scheduler was lost")))
    results = tmp_path / "r.jsonl"
    code, _, err = _run(capsys, "montecarlo", "--results", str(results))
    assert code == 1
    assert err.splitlines() == [
        f"ballbot-drake montecarlo: the Dask scheduler was lost; 1 samples "
        f"saved in {results}"]


def test_montecarlo_results_and_resume(tmp_path, capsys):
    results = tmp_path / "r.jsonl"
    histogram = tmp_path / "h.png"
    code, out, _ = _run(capsys, "montecarlo", "--samples", "2", "--results",
                        str(results), "--histogram", str(histogram),
                        "--json")
    summary = json.loads(out)
    assert code == 0 and summary["histogram"] == str(histogram)
    assert histogram.stat().st_size > 1000
    assert len(results.read_text().splitlines()) == 3  # run record + 2
    code, out, _ = _run(capsys, "montecarlo", "--samples", "2", "--resume",
                        str(results), "--json")
    assert code == 0 and json.loads(out)["samples"] == 2


def test_montecarlo_without_sensor_noise(capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(analysis, "montecarlo", _fake_montecarlo(calls))
    _run(capsys, "montecarlo", "--samples", "2", "--json")
    assert calls[-1]["spec"].sensor_noise is True
    _run(capsys, "montecarlo", "--samples", "2", "--no-sensor-noise",
         "--json")
    assert calls[-1]["spec"].sensor_noise is False


def test_fast_preset_is_run_and_reported(capsys):
    code, out, _ = _run(capsys, "simulate", "--x", "0.3", "--fast",
                        "--settle", "4", "--json")
    config = json.loads(out)["config"]
    assert (config["integrator"], config["accuracy"], config["max_step_s"]) \
        == (simulation.FAST_SIMULATOR_CONFIG.integration_scheme,
            simulation.FAST_SIMULATOR_CONFIG.accuracy,
            simulation.FAST_SIMULATOR_CONFIG.max_step_size)
    assert code == 0


def test_unstable_gains_are_refused_before_simulating(tmp_path, capsys):
    gains = tmp_path / "gains.yaml"
    gains.write_text("balance_kp: 10.0\n")
    code, out, err = _run(capsys, "simulate", "--gains", str(gains))
    assert code == 2 and out == ""
    assert str(gains) in err and "balance_kp = 10," in err
    assert "do not stabilize" in err and len(err.strip().splitlines()) == 1
    gains.write_text("lqr_r: 1.0e-16\n")
    code, _, err = _run(capsys, "simulate", "--controller", "lqr",
                        "--gains", str(gains))
    assert code == 2 and "lqr_r" in err


def test_navigate_errors_name_the_flag_before_any_planning(capsys):
    for argv, expected in (
            (["--map", "nosuch"], "--map: no map file 'nosuch'"),
            (["--map", "hallway", "--max-lean-deg", "95"], "--max-lean-deg"),
            (["--map", "hallway", "--html", "/proc/x.html"], "--html")):
        try:
            code, out, err = _run(capsys, "navigate", "--start", "0,0",
                                  "--goal", "3,2", *argv)
        except SystemExit as e:  # argparse's usage errors
            code = e.code
            out, err = capsys.readouterr()
        assert code == 2 and out == "", argv
        assert expected in err and len(err.strip().splitlines()) == 1, err


def test_floor_friction_is_refused_on_a_planar_plant(capsys):
    from ballbot_drake.cli import main
    code = main(["simulate", "--x", "0.3", "--floor-friction", "0.1"])
    err = capsys.readouterr().err
    assert code == 2 and "--floor-friction applies to --plant multibody" \
        in err and len(err.strip().splitlines()) == 1


def test_a_closed_pipe_is_not_reported_as_bad_input():
    import subprocess
    import sys
    with subprocess.Popen(
            [sys.executable, "-m", "ballbot_drake.cli", "plan", "--x",
             "0.3"], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE) as process:
        process.stdout.close()  # the reader is gone before the output
        err = process.stderr.read().decode()
        code = process.wait(timeout=120)
    assert code == 141, err
    assert "error" not in err
