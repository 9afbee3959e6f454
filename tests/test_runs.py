"""Runs as data: save -> load -> compare (.npz and .csv), the saved
arrays' names, lengths and units, the metadata, the settling metrics on a
constructed run, --log-period and the compare command."""

import contextlib
import importlib.metadata
import io
import json
import re

import numpy as np
import pytest

from ballbot_drake import (
    BallbotParameters, build_closed_loop, load_run, simulate)
from ballbot_drake.cli import main
from ballbot_drake.control import ControllerGains
from ballbot_drake.simulation import SimulationResult, settling_metrics
from ballbot_drake.model.files import write_file
from ballbot_drake.simulation.runs import LOGGED_ROWS, run_labels
from ballbot_drake.views import plot_ball_tracking, plot_floor_path

UNITS = ("_m", "_rad", "_deg", "_rad_per_s", "_m_per_s", "_Nm", "_N", "_s")
#: The short move both saved runs make (the fast integrator preset).
MOVE = ["simulate", "--x", "0.3", "--settle", "1", "--fast", "--json"]


def _cli(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(list(argv))
    return code, out.getvalue()


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """Two runs of MOVE saved by the CLI: {"npz": (path, JSON)} logged at
    the integrator's steps, {"csv": ...} every 0.05 s."""
    out = tmp_path_factory.mktemp("runs")
    runs = {}
    for suffix, extra in (("npz", []), ("csv", ["--log-period", "0.05"])):
        path = out / f"move.{suffix}"
        code, text = _cli(*MOVE, *extra, "--save", str(path))
        assert code == 0
        runs[suffix] = path, json.loads(text)
    return runs


def test_saved_arrays_are_named_by_unit_and_as_long_as_t(saved):
    path, printed = saved["npz"]
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    metadata = json.loads(str(arrays.pop("metadata")))
    n = arrays["t_s"].size
    assert n > 10
    for name, values in arrays.items():
        assert name.endswith(UNITS), name
        assert values.shape == (n,), name
    expected = {f"{plane}_{row}_{unit}" for plane in "xy"
                for signal in metadata["signals"][plane]
                for row, unit in LOGGED_ROWS[signal]}
    assert set(arrays) == expected | {"t_s"}
    assert {"x_phi_rad", "y_torque_Nm", "x_thetadot_rad_per_s"} <= expected
    # The metadata is the run's JSON: config, metrics, versions.
    assert metadata["config"] == printed["config"]
    assert metadata["config"]["gains"]["balance_kp"] > 0
    for key in ("goal_error_m", "settle_rms_error_m", "settled_at_s",
                "reached_goal"):
        assert metadata["metrics"][key] == printed[key]
    assert metadata["versions"] == {
        "ballbot_drake": importlib.metadata.version("ballbot_drake"),
        "drake": importlib.metadata.version("drake")}


@pytest.mark.parametrize("suffix", ["npz", "csv"])
def test_round_trip_gives_back_the_run(saved, suffix, tmp_path):
    path, printed = saved[suffix]
    run = load_run(path)
    again = tmp_path / f"again.{suffix}"
    run.save(again)
    reloaded = load_run(again)
    for plane in "xy":
        np.testing.assert_array_equal(reloaded.states[plane],
                                      run.states[plane])
        for signal, (t, data) in run.logs[plane].items():
            np.testing.assert_array_equal(reloaded.logs[plane][signal][0], t)
            np.testing.assert_array_equal(reloaded.logs[plane][signal][1],
                                          data)
    assert reloaded.config == run.config == printed["config"]
    assert reloaded.metrics == run.metrics
    assert reloaded.parameters == BallbotParameters()
    # The final position printed equals the loaded states' last sample.
    np.testing.assert_allclose(
        [run.floor_position(p)[0][-1] for p in "xy"],
        printed["final_position_m"], atol=1e-12)
    text = repr(run)
    assert len(text) < 200 and "array" not in text, text


def test_settling_metrics_of_the_saved_run_are_recomputed(saved):
    for path, printed in saved.values():
        assert settling_metrics(load_run(path), 0.02) == {
            "settle_rms_error_m": printed["settle_rms_error_m"],
            "settled_at_s": printed["settled_at_s"]}


def test_log_period_sets_the_sample_spacing(saved):
    stepped = load_run(saved["npz"][0]).times["x"]
    periodic = load_run(saved["csv"][0]).times["x"]
    assert saved["csv"][1]["config"]["log_period_s"] == 0.05
    # Every 0.05 s, and the run's last instant.
    np.testing.assert_allclose(np.diff(periodic)[:-1], 0.05, atol=1e-9)
    assert 0 < periodic[-1] - periodic[-2] <= 0.05 + 1e-9
    assert np.ptp(np.diff(stepped)) > 1e-3  # the integrator's own steps


def test_loaded_run_replots_like_the_fresh_one(saved):
    path, printed = saved["npz"]
    run = load_run(path)
    fig = plot_floor_path(run)
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    np.testing.assert_array_equal(lines["actual"].get_xdata(),
                                  run.floor_position("x")[0])
    assert any(f"{1e3 * printed['goal_error_m']:.1f} mm from the goal"
               in label for label in lines), list(lines)
    assert "planar plant, PID cascade" in fig.axes[0].get_title()


def test_compare_overlays_and_tabulates(saved, tmp_path):
    files = [str(saved[s][0]) for s in ("npz", "csv")]
    code, text = _cli("compare", *files, "--plots", str(tmp_path))
    assert code == 0
    lines = text.splitlines()
    assert lines[0].split()[:2] == ["run", "reached"]
    # Each run is labelled by what differs: the log period.
    assert lines[1].startswith("log_period_s=0 ")
    assert lines[2].startswith("log_period_s=0.05 ")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["fig10_floor_path.png", "fig8_body_tracking.png",
                     "fig9_ball_tracking.png", "torque.png"]
    code, text = _cli("compare", *files, "--labels", "A", "B", "--json")
    rows = json.loads(text)["runs"]
    assert [row["label"] for row in rows] == ["A", "B"]
    assert rows[0]["goal_error_m"] == saved["npz"][1]["goal_error_m"]
    assert _cli("compare", *files, "--labels", "A")[0] == 2


def test_compare_figures_title_the_plant(saved):
    run = load_run(saved["npz"][0])
    other = load_run(saved["npz"][0])
    other.config = {**run.config, "plant": "multibody"}
    fig = plot_ball_tracking([run, other])
    assert "multibody plant, digital PID cascade" in fig.get_suptitle()
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "plant=planar" in labels and "plant=multibody" in labels


def _constructed(goal_x=1.0, tail=0.0, fell=False):
    """One plane at phi = 0 whose floor distance from goal_x is 0.1 m
    until t = 4 s, falls linearly to ``tail`` at t = 8 s and stays."""
    p = BallbotParameters()
    t = np.linspace(0.0, 10.0, 10001)
    d = np.interp(t, [0.0, 4.0, 8.0, 10.0], [0.1, 0.1, tail, tail])
    state = np.zeros((4, t.size))
    state[0] = (goal_x + d) / p.r
    logs = {"x": {"state": (t, state), "torque": (t, np.zeros((1, t.size)))}}
    return SimulationResult(
        times={"x": t}, states={"x": state}, torques={"x": state[0] * 0},
        logs=logs, metrics={"fell": fell}, parameters=p,
        goal_m=[goal_x, 0.0], plan_end_s=4.0)


def test_settling_metrics_of_a_constructed_run():
    metrics = settling_metrics(_constructed(), 0.02)
    # d = 0.1 (8 - t) / 4 on [4, 8] s, 0 to 10 s: the mean of d^2 over
    # the 6 s window is 0.01 * 4 / 3 / 6.
    np.testing.assert_allclose(metrics["settle_rms_error_m"],
                               np.sqrt(0.01 * 4 / 3 / 6), rtol=1e-6)
    # d <= 0.02 m from t = 7.2 s on (the first sample there).
    assert 7.2 - 1e-9 <= metrics["settled_at_s"] <= 7.2 + 1e-3 + 1e-9
    assert settling_metrics(_constructed(tail=0.03), 0.02)[
        "settled_at_s"] is None
    assert settling_metrics(_constructed(fell=True), 0.02)[
        "settled_at_s"] is None
    with pytest.raises(ValueError, match="tolerance_m must be > 0"):
        settling_metrics(_constructed(), 0.0)


def test_labels_name_what_differs():
    base = {"plant": "planar", "gains": {"balance_kp": 8255.56},
            "gain_changes": {}, "gains_file": None}
    halved = {"plant": "planar", "gains": {"balance_kp": 4127.78},
              "gain_changes": {"balance_kp": 4127.78},
              "gains_file": "halved.yaml"}
    assert run_labels([base, halved]) == ["balance_kp=8255.56",
                                          "balance_kp=4127.78"]
    assert run_labels([base, base], names=["a", "b"]) == ["a", "b"]


def test_library_runs_that_differ_in_gains_are_labelled_by_them():
    runs = [simulate(build_closed_loop(gains=ControllerGains(
        balance_kp=kp)), t_final=0.2) for kp in (8000.0, 8255.56)]
    assert runs[0].config["gains"]["balance_kp"] == 8000.0
    assert run_labels([run.config for run in runs]) == [
        "balance_kp=8000", "balance_kp=8255.56"]


def test_bad_files_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=re.escape("got '.txt'")):
        _constructed().save(tmp_path / "run.txt")
    np.savez(tmp_path / "other.npz", t_s=np.zeros(3))
    with pytest.raises(ValueError, match="other.npz: not a saved run: no "
                       "'metadata'"):
        load_run(tmp_path / "other.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="text.npz: not a saved run"):
        load_run(tmp_path / "text.npz")
    # A saved run whose metadata names no state signal.
    saved = _constructed().save(tmp_path / "run.npz")
    with np.load(saved) as data:
        arrays = dict(data)
    metadata = json.loads(str(arrays["metadata"]))
    metadata["signals"] = {plane: ["torque"] for plane in
                           metadata["signals"]}
    arrays["metadata"] = np.array(json.dumps(metadata))
    np.savez(tmp_path / "stateless.npz", **arrays)
    with pytest.raises(ValueError, match="stateless.npz: not a saved run: "
                       "missing 'state'"):
        load_run(tmp_path / "stateless.npz")
    code, _ = _cli(*MOVE, "--save", str(tmp_path / "run.txt"))
    assert code == 2


def test_a_failed_write_leaves_no_file(tmp_path):
    def fail(f):
        f.write(b"partial")
        raise RuntimeError("disk full")
    with pytest.raises(RuntimeError, match="disk full"):
        write_file(tmp_path / "run.npz", fail)
    assert list(tmp_path.iterdir()) == []


def test_a_multibody_run_saves_and_says_so(tmp_path):
    """The multibody plant's run is a SimulationResult too: it saves and
    loads, and its figures name the plant and its digital controller."""
    from pydrake.systems.analysis import SimulatorConfig
    from ballbot_drake import build_closed_loop, simulate
    result = simulate(build_closed_loop(None, plant="multibody"),
                      t_final=0.1, simulator_config=SimulatorConfig(
                          integration_scheme="runge_kutta3",
                          accuracy=1e-3),
                      initial_states={"x": [0.0, 0.01, 0.0, 0.0]})
    loaded = load_run(result.save(tmp_path / "multibody.npz"))
    np.testing.assert_array_equal(loaded.states["x"], result.states["x"])
    assert loaded.config["plant"] == "multibody"
    assert "multibody plant, digital PID cascade" in \
        plot_ball_tracking(loaded).get_suptitle()
