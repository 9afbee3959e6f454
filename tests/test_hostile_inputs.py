"""Hostile input (issue 27): each attack gives one error naming the value
(or the documented verdict), never a crash, a silent wrong answer or a
partial or redirected write."""

import contextlib
import errno
import io
import json
import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ballbot_drake import BallbotParameters
from ballbot_drake.analysis import montecarlo
from ballbot_drake.cli import main
from ballbot_drake.model.files import write_file
from ballbot_drake.planning import MapError, load_map, plan_static_move
from ballbot_drake.planning.maps import (
    MAX_POLYGONS, MAX_VERTICES, make_map)
from ballbot_drake.planning.route import plan_route
from ballbot_drake.simulation import (
    build_closed_loop, load_scenarios, simulate)

ROOT = Path(__file__).resolve().parent.parent
SQUARE = [[0, 0], [2, 0], [2, 2], [0, 2]]
STAR = [[0, 3], [-1.76, -2.43], [2.85, 0.93], [-2.85, 0.93], [1.76, -2.43]]

NAN_CONTROLLER = """
import sys
import numpy as np
from pydrake.systems.framework import LeafSystem
from ballbot_drake.simulation import build_closed_loop, simulate

class C(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorInputPort("plan_state", 4)
        self.DeclareVectorOutputPort("torque", 1, self.calc)

    def calc(self, context, out):
        out.SetFromVector([np.nan if context.get_time() >= 0.25 else 0.0])

simulate(build_closed_loop(None, plant=sys.argv[1],
                          make_controller=lambda plane: C()), t_final=1.0)
"""


@pytest.mark.parametrize("plant", ["planar", "stick_slip"])
def test_a_controller_that_outputs_nan_is_named_not_a_segfault(plant):
    run = subprocess.run([sys.executable, "-c", NAN_CONTROLLER, plant],
                         capture_output=True, text=True, timeout=120,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert run.returncode == 1, run.stderr[-2000:]
    last = run.stderr.strip().splitlines()[-1]
    found = re.fullmatch(r"ValueError: controller_x's torque output is "
                         r"\[nan\] at t = (\S+) s; a controller must "
                         r"output finite torques", last)
    assert found, last
    # The first evaluation past 0.25 s, within the integrator's step.
    assert 0.25 <= float(found[1]) <= 0.5


@pytest.mark.parametrize("polygons, match", [
    ([STAR], r"polygon 0 crosses itself \(its boundary winds 2 times"),
    ([[[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]],
     r"polygon 0 is not convex at vertex 2 \(1, 0.5\)"),
    ([SQUARE, [[0, 0], [2, 0, 5], [2, 2], [0, 2]]],
     r"polygon 1 vertex 1 must be \[x, y\], two numbers \(m\), got "
     r"\[2, 0, 5\]"),
    ([[[0, 0], ["1", 0], [1, 1]]], r"polygon 0 vertex 1 must be \[x, y\]"),
    ([[[0, 0], [1e9, 0], [1e9, 1e9], [0, 1e9]]],
     r"polygon 0 vertex 1 x must be in \[-10000, 10000\] m, got "
     r"1000000000.0"),
    ([[[0, 0], [1e300, 0], [1e300, 1e300], [0, 1e300]]],
     r"vertex 1 x must be in \[-10000, 10000\] m, got 1e\+300"),
    ([[[0, 0], [1, 0], [np.nan, 1]]], r"vertex 2 x must be finite"),
    ([SQUARE] * (MAX_POLYGONS + 1),
     rf"{MAX_POLYGONS + 1} free polygons, more than MAX_POLYGONS"),
    ([SQUARE * (MAX_VERTICES // 4 + 1)],
     rf"{MAX_VERTICES + 4} vertices, more than MAX_VERTICES"),
    ("square", r"no free polygons \(a list of polygons, got 'square'\)"),
])
def test_bad_polygons_are_named(polygons, match):
    with pytest.raises(MapError, match=match):
        make_map(polygons, 0.25)


def test_map_messages():
    with pytest.raises(MapError, match=r"clearance must be a real number, "
                       r"got '0.25'"):
        make_map([SQUARE], clearance="0.25")
    with pytest.raises(MapError, match="the map file name is empty"):
        load_map("")
    shared = make_map([SQUARE, [[2, 0], [4, 0], [4, 2], [2, 2]]], 0.25)
    with pytest.raises(MapError, match=r"polygons \(0, 1\) touch but overlap"
                       r" by less than that: overlap them by more than 0.5 m"):
        plan_route(shared, (1.0, 1.0), (3.0, 1.0))


def _convex(centre, radius, gaps):
    """The vertices at angles with these (relative) gaps on a circle."""
    angles = 2 * np.pi * np.cumsum(gaps) / np.sum(gaps)
    return (np.asarray(centre) + radius * np.stack(
        [np.cos(angles), np.sin(angles)], axis=1)).tolist()


angles = st.lists(st.floats(0.2, 1.0), min_size=3, max_size=12)
QUICK = settings(max_examples=25, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow])


@QUICK
@given(angles, st.floats(1.0, 50.0), st.floats(-100, 100),
       st.floats(-100, 100))
def test_convex_polygons_load_and_hold_their_centroid(a, radius, x, y):
    V = np.array(_convex((x, y), radius, a))
    clearance = 0.01 * radius  # below the thinnest polygon's inradius
    free_map = make_map([V.tolist()], clearance)
    centroid = V.mean(axis=0)
    assert free_map.contains(centroid)[0]
    # The centroid's distance to each edge's line, from the cross product.
    edges = np.roll(V, -1, axis=0) - V
    to = centroid - V
    depth = np.min((edges[:, 0] * to[:, 1] - edges[:, 1] * to[:, 0])
                   / np.linalg.norm(edges, axis=1))
    assert depth > clearance
    assert free_map.region_containing(centroid) == [0]
    assert np.all(free_map.regions[0].depth(free_map.regions[0].vertices)
                  > -1e-9)


@QUICK
@given(angles, st.permutations(range(12)))
def test_reordered_vertices_are_refused_unless_a_rotation(a, order):
    V = _convex((0.0, 0.0), 5.0, a)
    order = [i for i in order if i < len(V)]
    shift = order.index(0)
    if order[shift:] + order[:shift] == list(range(len(V))):
        make_map([[V[i] for i in order]], 0.25)  # the same polygon
        return
    with pytest.raises(MapError, match="polygon 0 (is not convex|crosses "
                       "itself|is clockwise)"):
        make_map([[V[i] for i in order]], 0.25)


junk = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers(
        -10**30, 10**30) | st.text(max_size=3),
    lambda inner: st.lists(inner, max_size=5), max_leaves=20)


@QUICK
@given(junk, junk)
def test_any_polygon_list_is_a_map_or_a_map_error(polygons, clearance):
    try:
        make_map(polygons, clearance)
    except MapError:
        pass


yaml_text = st.text(alphabet="free:clearnc -[],0123456789.e\n#!&*'\"{}",
                    max_size=120)


@QUICK
@given(yaml_text)
def test_any_map_file_is_a_map_or_a_map_error(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("map") / "m.yaml"
    path.write_text(text)
    try:
        load_map(path)
    except MapError as e:
        assert "\n" not in str(e)


def test_api_messages_name_the_value():
    loop = build_closed_loop(None)
    below = r"seed must be an integer below 2\^64 \(Drake's generator\)"
    for kwargs, match in (({"seed": -1}, r"seed must be >= 0, got -1"),
                          ({"seed": 1.5}, rf"{below}, got 1.5"),
                          ({"seed": 2**64}, rf"{below}, got {2**64}"),
                          ({"seed": "3"}, r"seed must be a real number")):
        with pytest.raises(ValueError, match=match):
            simulate(loop, t_final=0.1, **kwargs)
    with pytest.raises(TypeError, match=r"simulate needs a ClosedLoop "
                       r"\(build_closed_loop\), got None"):
        simulate(None)
    with pytest.raises(TypeError, match=r"make_controller\('x'\) must return "
                       r"a Drake System, got None"):
        build_closed_loop(None, make_controller=lambda plane: None)
    for args, name in ((("0", "9"), "theta_start"), ((0.0, "9"),
                                                     "theta_target"),
                       ((0.0, True), "theta_target")):
        with pytest.raises(ValueError, match=rf"{name} must be a real "
                           r"number, got"):
            plan_static_move(BallbotParameters(), *args, max_lean=0.01)


def test_a_scenario_plant_scale_names_the_file_and_scenario(tmp_path):
    path = tmp_path / "scenarios.yaml"
    path.write_text("heavy:\n  target_x_m: 1.0\n  plant_scale: {m_body: -1}\n")
    with pytest.raises(ValueError, match=rf"^{path}:3:3: heavy: "
                       r"plant_scale \{'m_body': -1.0\}: BallbotParameters."
                       r"m_body must be > 0"):
        load_scenarios(path)
    path.write_text("a:\n  target_x_m: 1.0\nb:\n  target_x_m: 1.0e6\n")
    with pytest.raises(ValueError, match=rf"^{path}:4:3: b: .*target_x_m"):
        load_scenarios(path)


def _cli(*argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(
            io.StringIO()):
        code = main(list(argv))
    return code, err.getvalue().strip()


def test_a_negative_start_is_read_as_a_point():
    code, err = _cli("navigate", "--map", "hallway", "--start", "-0.5,-0.5",
                     "--goal", "2,2")
    assert code == 2
    assert err.startswith("ballbot-drake navigate: error: start (-0.5, -0.5) "
                          "m is")


def test_the_multibody_divergence_is_a_fall():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["simulate", "--plant", "multibody", "--controller",
                     "lqr", "--torque-limit", "none", "--initial-lean-deg",
                     "1"])
    assert code == 1
    assert out.getvalue().startswith("FELL at t = 0.0")


def _record(args):
    return 0.01, False


def test_results_in_a_new_directory_are_written(tmp_path):
    path = tmp_path / "new dir" / "ü" / "r.jsonl"
    montecarlo(samples=1, results_file=path, sample_function=_record)
    run, row = (json.loads(line) for line in path.read_text().splitlines())
    assert set(run) == {"run"} and row["index"] == 0


def test_a_planted_link_is_not_followed(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("secret")
    for name in ("out.html.partial", ".out.html.partial"):
        (tmp_path / name).symlink_to(victim)
    write_file(tmp_path / "out.html", "<html>")
    assert victim.read_text() == "secret"
    assert (tmp_path / "out.html").read_text() == "<html>"
    assert (tmp_path / "out.html").stat().st_mode & 0o777 == 0o666 & ~(
        _umask())


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path):
    target = tmp_path / "deep" / "fig.png"
    write_file(target, b"old")
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (1000, hard))
    try:
        with pytest.raises(OSError, match=rf"cannot write {target}: File too"
                           r" large") as caught:
            write_file(target, b"x" * 100_000)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert caught.value.errno == errno.EFBIG
    with pytest.raises(ZeroDivisionError):
        write_file(target, lambda f: f.write(b"partial") and 1 / 0)
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in target.parent.iterdir()) == ["fig.png"]
