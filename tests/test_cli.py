import json

import numpy as np
import pytest

from ballbot_drake.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json(capsys):
    code, out, err = _run(capsys, "plan", "--x", "1.0", "--json")
    assert code == 0
    result = json.loads(out)
    np.testing.assert_allclose(result["tf_s"], 19.50, atol=0.01)
    np.testing.assert_allclose(result["a1_deg"], 0.41, atol=1e-6)
    assert abs(result["terminal_position_error_m"]) < 1e-9
    for key in ("a2_deg", "peak_lean_deg", "peak_torque_Nm",
                "solve_time_s", "terminal_velocity_error_m_per_s"):
        assert key in result


def test_plan_free_profile_json(plan_command):
    # The default move is 1 m in x (test_cli_surface plans the same).
    code, out = plan_command("--profile", "free", "--json")
    assert code == 0
    result = json.loads(out)
    assert result["profile"] == "free"
    assert result["tf_s"] < 10.0  # the sech plan needs 19.5 s
    assert result["peak_lean_deg"] <= 0.41 * (1 + 1e-6)
    assert abs(result["terminal_position_error_m"]) < 1e-9


def test_plan_fixed_tf_text(capsys):
    code, out, _ = _run(capsys, "plan", "--x", "1", "--tf", "19.54",
                        "--method", "ipopt")
    assert code == 0
    assert "a1 = 0.4085 deg" in out


def test_simulate_json_with_plots_and_html(capsys, tmp_path):
    html = tmp_path / "ballbot.html"
    code, out, _ = _run(capsys, "simulate", "--x", "0.5", "--y", "0.3",
                        "--settle", "2", "--json",
                        "--plots", str(tmp_path / "plots"),
                        "--html", str(html))
    assert code == 0
    metrics = json.loads(out)
    assert not metrics["fell"]
    assert metrics["goal_error_m"] < 0.01
    for name in ("fig6_plan", "fig7_compensation", "fig8_body_tracking",
                 "fig9_ball_tracking", "fig10_floor_path"):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 1000
    text = html.read_text()
    assert "<html" in text and len(text) > 100_000  # meshcat inlined


def test_simulate_integration_flags_default_to_simulate_defaults():
    """The CLI's --integrator, --accuracy and --max-step defaults are
    simulate()'s, so the README's main job runs what the library runs."""
    import inspect
    from ballbot_drake.cli import build_parser
    from ballbot_drake.simulation import simulate
    config = inspect.signature(simulate).parameters[
        "simulator_config"].default
    from ballbot_drake.cli_run import resolve_run
    run = resolve_run(build_parser().parse_args(["simulate"])).options
    assert (run["integrator"], run["accuracy"], run["max_step"]) == (
        config.integration_scheme, config.accuracy, config.max_step_size)


def test_simulate_with_a_fast_integrator(capsys):
    """A coarse implicit Euler run still meets the 1 m move's 1 cm
    tolerance, and the integrator's step count shows it was used (the
    default takes hundreds of steps)."""
    code, out, _ = _run(capsys, "simulate", "--x", "1", "--y", "0",
                        "--integrator", "implicit_euler", "--accuracy",
                        "1e-2", "--max-step", "1", "--json")
    assert code == 0
    metrics = json.loads(out)
    assert metrics["goal_error_m"] < 0.01
    assert metrics["integrator_steps"] < 100
    assert metrics["max_sample_interval_s"] > 0.5


@pytest.mark.parametrize("fast, noted", [(True, True), (False, False)])
def test_simulate_text_notes_coarse_samples(capsys, fast, noted):
    """The text summary says when the peaks come from samples far apart
    (a long-step integrator), and stays quiet at the defaults."""
    flags = ["--integrator", "implicit_euler", "--accuracy", "1e-2",
             "--max-step", "1"] if fast else []
    code, out, _ = _run(capsys, "simulate", "--x", "0.5", "--y", "0",
                        *flags)
    assert code == 0
    assert ("note: logged at the integrator's steps" in out) == noted


@pytest.mark.parametrize("argv, message", [
    (["plan", "--x", "nan"], "must be finite"),
    (["plan", "--x", "1", "--tf", "-3"], "--tf: must be in (0, 1000]"),
    (["plan", "--x", "1", "--max-lean-deg", "0.001"], "likely infeasible"),
    (["plan", "--x", "0", "--y", "0"], "nothing to plan"),
    (["simulate", "--controller", "mpc"], "invalid choice: 'mpc'"),
    (["simulate", "--params", "/no/such/file.yaml"], "cannot read"),
    (["simulate", "--controller", "lqr", "--no-tracking"], "--no-tracking"),
    (["simulate", "--accuracy", "0"], "must be in (0, 1], got '0'"),
    (["simulate", "--accuracy", "3"], "must be in (0, 1], got '3'"),
    (["simulate", "--max-step", "-1"], "must be in [1e-06, 10], got '-1'"),
    (["simulate", "--integrator", "rk4"], "invalid choice: 'rk4'"),
])
def test_bad_input_is_one_line_on_stderr(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        code = main(argv)
        raise SystemExit(code)
    assert exit_info.value.code == 2
    out, err = capsys.readouterr()
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_bad_yaml_parameters(capsys, tmp_path):
    bad = tmp_path / "robot.yaml"
    bad.write_text("m_body: -3\n")
    code, _, err = _run(capsys, "plan", "--params", str(bad))
    assert code == 2
    assert "m_body must be > 0, got -3.0" in err
