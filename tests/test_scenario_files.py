import json

import pytest

from ballbot_drake.cli import main
from ballbot_drake.simulation import (
    find_scenario, load_scenarios)


def test_bundled_scenarios_load_and_validate():
    scenarios = load_scenarios()
    assert {"paper_1m", "paper_1_1", "lqr_1_1", "heavy_body_1_1"} <= set(
        scenarios)
    heavy = scenarios["heavy_body_1_1"]
    assert heavy.plant_parameters().m_body == pytest.approx(51.663 * 1.2)
    assert scenarios["softer_balancing_1m"].controller_gains().balance_kp \
        == 4000.0


@pytest.mark.parametrize("text, match", [
    ("a:\n  target_x_m: [\n", "cannot read scenarios"),
    ("a:\n  target_z: 1.0\n", "target_z"),
    ("a:\n  controller: mpc\n", "'mpc'"),
    ("a:\n  plant_scale:\n    mass: 2.0\n", "mass"),
    ("a:\n  plant_scale:\n    m_body: -1.0\n", "m_body must be > 0"),
    ("a:\n  gains:\n    kp: 2.0\n", "unknown gains"),
    ("a:\n  max_lean_deg: 0.0\n", "max_lean_deg must be > 0"),
])
def test_bad_scenario_files(tmp_path, text, match):
    filename = tmp_path / "s.yaml"
    filename.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_scenarios(filename)


def test_find_by_name_and_file(tmp_path):
    assert find_scenario("lqr_1_1")[1].controller == "lqr"
    filename = tmp_path / "mine.yaml"
    filename.write_text("one:\n  target_x_m: 0.3\n  target_y_m: 0.0\n"
                        "two:\n  target_x_m: 0.4\n  target_y_m: 0.0\n")
    assert find_scenario(str(filename))[0] == "one"
    assert find_scenario(f"{filename}:two")[1].target_x_m == 0.4
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        find_scenario("nope")
    with pytest.raises(ValueError, match="no scenario 'three'"):
        find_scenario(f"{filename}:three")


def test_cli_runs_a_scenario_file(tmp_path, capsys):
    filename = tmp_path / "mine.yaml"
    filename.write_text("short:\n  target_x_m: 0.3\n  target_y_m: 0.0\n"
                        "  settle_s: 3.0\n  plant_scale:\n    D_c: 0.5\n")
    assert main(["simulate", "--scenario", f"{filename}:short",
                 "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["target_m"] == [0.3, 0.0]
    assert metrics["goal_error_m"] < 0.01
