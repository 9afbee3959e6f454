import functools
import json

import numpy as np
import pytest

from ballbot_drake import BallbotParameters
from ballbot_drake.parallel import Failed, ordered_map
from ballbot_drake.simulation import build_loop, simulate
from ballbot_drake.model import PLANES
from ballbot_drake.planning import (
    PlanningError, PrimitiveLibrary, compose, composed_plane_trajectories,
    generate_library, solve_ball_trajectory)

DEG = np.pi / 180


@pytest.fixture(scope="module")
def library():
    lib, _ = generate_library(distances=(2.0, 3.0), leans_deg=(1.0,))
    return lib


def test_library_round_trip(library, tmp_path):
    filename = tmp_path / "library.json"
    library.save(filename)
    loaded = PrimitiveLibrary.load(filename)
    assert loaded == library
    primitive = loaded.lookup(-3.0, 1.0 * DEG)
    assert primitive.distance == 3.0
    # The stored knot accelerations, replayed, move 3 m and stop upright.
    p = BallbotParameters()
    body = primitive.body()
    end = solve_ball_trajectory(p, body).value(body.tf).ravel()
    np.testing.assert_allclose(p.r * end, [3.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(body.evaluate(np.array(body.tf))[:2], 0.0,
                               atol=1e-12)
    with pytest.raises(KeyError, match="no primitive for 5 m"):
        loaded.lookup(5.0, 1.0 * DEG)


def test_stale_and_corrupted_libraries_are_rejected(library, tmp_path):
    filename = tmp_path / "library.json"
    library.save(filename)
    with pytest.raises(ValueError, match="stale.*m_body"):
        PrimitiveLibrary.load(filename, BallbotParameters(m_body=60.0))
    payload = json.loads(filename.read_text())
    payload["primitives"][0]["duration"] *= 0.9
    filename.write_text(json.dumps(payload))
    with pytest.raises(ValueError, match="corrupted"):
        PrimitiveLibrary.load(filename)
    filename.write_text("{not json")
    with pytest.raises(ValueError, match="cannot read"):
        PrimitiveLibrary.load(filename)


@pytest.fixture(scope="module")
def short_jobs():
    """(generate_library's job set of two short moves, so two different
    primitives, its library planned in this process)."""
    jobs = dict(distances=(0.05, 0.1), leans_deg=(1.0,))
    return jobs, generate_library(**jobs)[0]


def test_parallel_generation_matches_serial(short_jobs):
    jobs, serial = short_jobs
    parallel, _ = generate_library(
        **jobs, map=functools.partial(ordered_map, workers=2))
    assert parallel == serial


def test_a_failed_primitive_is_an_error_never_a_primitive(library):
    """A map that gives a failure record (parallel.Failed) in a job's place:
    generate_library raises naming the job and the failure, no library
    holding a Failed is built (lookup never meets one)."""
    def second_fails(function, jobs):
        # The first job's primitive as the module library planned it.
        return [library.primitives[0]] + [Failed("timed out")] * (
            len(jobs) - 1)
    with pytest.raises(PlanningError, match=r"1 of 2 primitives failed: "
                       r"the static primitive of 3 m under 1 deg: timed "
                       r"out"):
        generate_library(distances=(2.0, 3.0), leans_deg=(1.0,),
                         map=second_fails)
    # With the builtin map a primitive that cannot be planned raises,
    # naming it, its planner's error the cause.
    with pytest.raises(PlanningError, match=r"the static primitive of "
                       r"2 m under 95 deg: max_lean must be < 90 deg") \
            as error:
        generate_library(distances=(2.0,), leans_deg=(95.0,))
    assert isinstance(error.value.__cause__, ValueError)


def test_hallway_with_a_corner_without_stopping(library):
    """(0, 0) -> (3, 0) -> (3, 2): the y leg starts while the x leg is
    still braking, so the robot rounds the corner without stopping."""
    stop = compose(library, [(3.0, 0.0), (3.0, 2.0)], max_lean=1.0 * DEG,
                   overlap=0.0)
    through = compose(library, [(3.0, 0.0), (3.0, 2.0)], max_lean=1.0 * DEG,
                      overlap=0.5)
    assert through.tf < stop.tf - 3.0
    plans = composed_plane_trajectories(through)
    # Each plane's body angle and rate are continuous (C1 Hermite through
    # exact samples) and the composed plan ends at the goal.
    for plane, goal in (("x", 3.0), ("y", 2.0)):
        ball = plans[plane].ball
        np.testing.assert_allclose(
            BallbotParameters().r * ball.value(through.tf)[0, 0], goal,
            atol=1e-9)
        body = plans[plane].body
        t = np.array(body.get_segment_times()[1:-1])
        left = body.MakeDerivative(1).vector_values(t - 1e-9)[0]
        right = body.MakeDerivative(1).vector_values(t + 1e-9)[0]
        np.testing.assert_allclose(left, right, atol=1e-8)
    m = simulate(build_loop(plans)).metrics
    assert not m["fell"]
    np.testing.assert_allclose(m["final_position_m"], [3.0, 2.0], atol=0.01)


def test_diagonal_leg_uses_the_rotated_primitive(library):
    # A 3-4-5 triangle: a 5 m leg is not in this library, a (1.2, 1.6) m
    # leg of length 2 m is.
    path = compose(library, [(1.2, 1.6)], max_lean=1.0 * DEG)
    planes = {leg[0]: leg[2] for leg in path.legs}
    assert set(planes) == set(PLANES)
    r = BallbotParameters().r
    for plane, goal in (("x", 1.2), ("y", 1.6)):
        np.testing.assert_allclose(r * planes[plane].theta_target, goal,
                                   rtol=1e-12)
        assert abs(r * planes[plane].terminal_position_error) < 1e-4
        np.testing.assert_allclose(planes[plane].tf,
                                   library.lookup(2.0, 1.0 * DEG).duration)


def test_dask_generation_matches_serial(short_jobs):
    jobs, serial = short_jobs
    distributed = pytest.importorskip("distributed")
    # One worker process: the jobs cross a process boundary as on a
    # cluster, at the cost of one spawned interpreter.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1,
                                  processes=True, dashboard_address=":0"
                                  ) as cluster:
        with distributed.Client(cluster) as client:
            remote, _ = generate_library(
                **jobs, map=functools.partial(ordered_map, scheduler=client))
    assert remote == serial


def test_through_primitives_pass_a_waypoint_without_stopping(library):
    # Only the through primitives are planned here; the static ones are
    # the module library's.
    through, _ = generate_library(distances=(), leans_deg=(1.0,),
                                  through_distances=(1.0,),
                                  through_speeds=(0.2,))
    lib = PrimitiveLibrary(parameters=library.parameters,
                           primitives=library.primitives + through.primitives)
    kinds = sorted({pr.kind for pr in lib.primitives})
    assert kinds == ["accelerate", "decelerate", "static"]
    path = compose(lib, [(1.5, 0.0), (3.0, 0.0), (3.0, 2.0)],
                   max_lean=1.0 * DEG, overlap=0.5, through_speed=0.2)
    x_legs = sorted((leg for leg in path.legs if leg[0] == "x"),
                    key=lambda leg: leg[1])
    # accelerate 1 m, cruise 1 m at 0.2 m/s through (1.5, 0), decelerate.
    assert len(x_legs) == 3
    r = BallbotParameters().r
    for a, b in zip(x_legs[:-1], x_legs[1:]):
        np.testing.assert_allclose(a[2].tf, b[2].t0)
        end = a[2].ball.value(a[2].tf).ravel()
        begin = b[2].ball.value(b[2].t0).ravel()
        np.testing.assert_allclose(end, begin, atol=1e-9)
        phi_a = a[2].body.evaluate(np.array(a[2].tf))[:2]
        phi_b = b[2].body.evaluate(np.array(b[2].t0))[:2]
        np.testing.assert_allclose(phi_a, phi_b, atol=1e-12)
    cruise = x_legs[1][2]
    np.testing.assert_allclose(r * cruise.thetadot_start, 0.2, rtol=1e-12)
    middle = cruise.t0 + (cruise.tf - cruise.t0) / 4
    assert r * cruise.ball.value(middle)[1, 0] > 0.19  # moving at (1.5, 0)
    m = simulate(build_loop(composed_plane_trajectories(path))
                 ).metrics
    assert not m["fell"]
    np.testing.assert_allclose(m["final_position_m"], [3.0, 2.0], atol=0.01)
    with pytest.raises(KeyError, match="no through primitives"):
        compose(lib, [(0.5, 0.0), (0.8, 0.0)], max_lean=1.0 * DEG,
                through_speed=0.2)


def test_compose_bad_input(library):
    with pytest.raises(ValueError, match="overlap"):
        compose(library, [(3.0, 0.0)], overlap=1.5)
    with pytest.raises(ValueError, match="waypoint 0"):
        compose(library, [(np.nan, 0.0)])
    with pytest.raises(ValueError, match="repeats"):
        compose(library, [(0.0, 0.0)])


def _write_with_checksum(filename, payload):
    """A hand edit with the checksum recomputed (as save() does)."""
    import hashlib
    payload = {k: v for k, v in payload.items() if k != "sha256"}
    text = json.dumps(payload, sort_keys=True)
    payload["sha256"] = hashlib.sha256(text.encode()).hexdigest()
    filename.write_text(json.dumps(payload))


def test_hand_edited_library_with_recomputed_checksum_is_rejected(
        library, tmp_path):
    filename = tmp_path / "library.json"
    library.save(filename)
    assert PrimitiveLibrary.load(filename) == library
    payload = json.loads(filename.read_text())
    payload["primitives"][1]["duration"] *= 1.01
    _write_with_checksum(filename, payload)
    with pytest.raises(ValueError, match=r"primitive 1 \(static, 3 m\) "
                       r"does not reach its end state: ball angle \(rad\) "
                       r"off by .*tolerance 1e-05"):
        PrimitiveLibrary.load(filename)


@pytest.mark.parametrize("edit, message", [
    (lambda pl: pl["primitives"][0].update(duration=-1.0),
     r"primitive 0: duration must be finite and > 0, got -1.0"),
    (lambda pl: pl["primitives"][0].update(kind="bogus"),
     r"primitive 0: kind must be one of .*got 'bogus'"),
    (lambda pl: pl["primitives"][1].update(colour="red"),
     r"primitive 1: unknown field\(s\) \['colour'\]"),
    (lambda pl: pl["primitives"][0].update(distance="2.0"),
     r"primitive 0: distance must be a number, got '2.0'"),
    (lambda pl: pl["primitives"][0].update(accelerations=[0.0, "x"]),
     r"primitive 0: accelerations\[1\] must be a finite number"),
    (lambda pl: pl["primitives"][0].pop("duration"),
     r"primitive 0: missing field\(s\) \['duration'\]"),
    (lambda pl: pl.update(extra=1), r"unknown keys \['extra'\]"),
])
def test_library_schema_errors_name_the_primitive_and_field(
        library, tmp_path, edit, message):
    filename = tmp_path / "library.json"
    library.save(filename)
    payload = json.loads(filename.read_text())
    edit(payload)
    _write_with_checksum(filename, payload)
    with pytest.raises(ValueError, match=message):
        PrimitiveLibrary.load(filename)


def test_library_with_a_list_root_is_rejected(tmp_path):
    filename = tmp_path / "library.json"
    filename.write_text(json.dumps(["format", "primitives"]))
    with pytest.raises(ValueError, match="must be a JSON object, got a "
                       "list"):
        PrimitiveLibrary.load(filename)
