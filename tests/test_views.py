"""The figures and the Meshcat animation: what they show and where they
write."""

import ast
import errno
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from ballbot_drake.simulation import run_balance, run_move_1m
from ballbot_drake.views import (
    local_meshcat, plot_ball_tracking, plot_compensation,
    plot_final_error_histogram, plot_floor_path, save_figure,
    write_html_animation)

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def balance_run():
    return run_balance(t_final=3.0)


def _listening(port):
    """(address, port) of the listening TCP sockets on ``port``."""
    found = []
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        path = pathlib.Path(name)
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if fields[3] == "0A" and int(hex_port, 16) == port:
                found.append(address)
    return found


def _is_loopback(hex_address):
    if len(hex_address) == 8:  # IPv4, little-endian
        return hex_address.endswith("7F")
    return hex_address in ("00000000000000000000000001000000",
                           "0000000000000000FFFF00000100007F")


def test_meshcat_listens_on_loopback_only():
    with local_meshcat() as meshcat:
        addresses = _listening(meshcat.port())
        assert addresses, "no listening socket found for Meshcat"
        assert all(_is_loopback(a) for a in addresses), addresses
        assert "localhost" in meshcat.web_url() or \
            "127.0.0.1" in meshcat.web_url()


def test_animation_is_written_whole(balance_run, tmp_path):
    _, result, _ = balance_run
    path = write_html_animation(result, tmp_path / "a" / "run.html")
    text = path.read_text()
    assert "<html" in text.lower() and len(text) > 10_000
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.html"]


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="Debian's chromium is not installed")
def test_animation_renders_the_robot(balance_run, tmp_path):
    """A headless-browser screenshot of the page shows the red body."""
    _, result, _ = balance_run
    page = write_html_animation(result, tmp_path / "run.html")
    shot = tmp_path / "shot.png"
    command = [
        "chromium", "--headless", "--no-sandbox", "--disable-gpu",
        "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}", "--window-size=800,600",
        "--virtual-time-budget=6000", f"--screenshot={shot}", page.as_uri()]
    for _ in range(2):  # headless Chromium now and then never exits
        try:
            subprocess.run(command, check=True, capture_output=True,
                           timeout=60, start_new_session=True)
            break
        except subprocess.TimeoutExpired:
            subprocess.run(["pkill", "-f", str(tmp_path / "profile")],
                           check=False)
    else:
        pytest.skip("headless Chromium did not finish twice in 60 s")
    from matplotlib.image import imread
    rgb = imread(shot)[..., :3]
    red = (rgb[..., 0] > 0.5) & (rgb[..., 1] < 0.3) & (rgb[..., 2] < 0.3)
    blue = (rgb[..., 2] > 0.5) & (rgb[..., 0] < 0.3)
    # The body (a red cylinder) and the ball (blue) fill a good part of
    # the view.
    assert red.mean() > 0.02, red.mean()
    assert blue.mean() > 0.002, blue.mean()


def test_titles_say_what_is_shown(balance_run):
    _, result, _ = balance_run
    fig = plot_compensation(result)
    assert "compensation" in fig.get_suptitle()
    _, lqr, _ = run_move_1m(controller="lqr", settle=0.5)
    fig = plot_compensation(lqr)
    assert "no phi_c" in fig.get_suptitle()


def test_ball_tracking_has_an_error_axis(balance_run):
    _, result, _ = balance_run
    fig = plot_ball_tracking(result)
    assert len(fig.axes) == 2
    error = fig.axes[1].lines[0].get_ydata()
    x = result.states["x"]
    expected = 1e3 * result.r * x[0]  # theta_p = 0 while balancing
    np.testing.assert_allclose(error, expected, atol=1e-9)


def test_floor_path_shows_plan_and_final_error():
    metrics, result, plan = run_move_1m(settle=1.0)
    fig = plot_floor_path(result)
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert "planned" in labels and "actual" in labels
    error_mm = 1e3 * abs(metrics["final_position_m"][0] - 1.0)
    assert any(f"{error_mm:.1f} mm from the goal" in label
               for label in labels), labels


def test_floor_path_of_a_fall_measures_to_the_goal():
    # A 1 N m drive cannot hold the 1 m move: the robot falls part way,
    # and the legend gives its distance to the plan's end, not to the
    # plan's value at the fall.
    metrics, result, plan = run_move_1m(settle=1.0, torque_limit=1.0)
    assert metrics["fell"]
    fig = plot_floor_path(result)
    labels = [line.get_label() for line in fig.axes[0].lines]
    error_mm = 1e3 * abs(metrics["final_position_m"][0] - 1.0)
    assert error_mm > 100
    assert any(f"{error_mm:.1f} mm from the goal (fell at t = "
               f"{metrics['fell_at_s']:.2f} s)" in label
               for label in labels), labels


def test_histogram_counts_are_integers():
    fig = plot_final_error_histogram([0.001, 0.002, 0.0021], "three")
    ticks = fig.axes[0].get_yticks()
    np.testing.assert_array_equal(ticks, np.round(ticks))


def test_a_failed_save_leaves_no_file(tmp_path):
    """A save whose last step fails (the name is taken by a folder) leaves
    neither a file nor its partial."""
    fig = plot_final_error_histogram([0.001], "one")
    (tmp_path / "h.png").mkdir()
    with pytest.raises(OSError, match="cannot write .*h.png") as e:
        save_figure(fig, tmp_path / "h.png")
    assert e.value.errno == errno.EISDIR
    assert [p.name for p in tmp_path.iterdir()] == ["h.png"]
    assert (tmp_path / "h.png").is_dir()


def test_diagram_scripts_write_under_out_by_default():
    """No diagrams/ script's default output is a tracked folder."""
    for script in sorted((ROOT / "diagrams").glob("*.py")):
        tree = ast.parse(script.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(
                    node.func, "attr", "") == "add_argument" and \
                    node.args and getattr(node.args[0], "value", "") in (
                        "--out", "--plots"):
                for keyword in node.keywords:
                    if keyword.arg == "default" and isinstance(
                            keyword.value, ast.Constant):
                        assert str(keyword.value.value).startswith("out"), \
                            (script.name, keyword.value.value)
