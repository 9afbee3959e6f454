"""Navigation among walls: maps, the GCS route, the corridor plan and one
closed-loop run on the hallway map (the slow test, marked below)."""

import argparse
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from ballbot_drake.cli_navigate import add_navigate_parser, run_navigate
from ballbot_drake.model import PLANES, dynamics
from ballbot_drake.planning import PlanningError
from ballbot_drake.planning.corridor import (
    CorridorLimits, plan_corridor_move)
from ballbot_drake.planning.maps import (
    MapError, annular_corridor, bundled_maps, load_map, make_map)
from ballbot_drake.planning.route import plan_navigation, plan_route

HALLWAY = [[[-0.5, -0.5], [3.5, -0.5], [3.5, 0.5], [-0.5, 0.5]],
           [[2.5, -0.5], [3.5, -0.5], [3.5, 2.5], [2.5, 2.5]]]


# Half a metre into the hallway: the same two-region route, riding the
# clearance and hugging the inner corner, with a shorter first leg to plan.
HALLWAY_START = (0.5, 0.0)


@pytest.fixture(scope="module")
def hallway_plan():
    return plan_navigation(load_map("hallway"), HALLWAY_START, (3.0, 2.0))


def test_bundled_maps_load():
    assert set(bundled_maps()) >= {"hallway", "room_with_box", "two_routes"}
    for name in bundled_maps():
        free_map = load_map(name)
        assert free_map.regions and free_map.walls.shape[1:] == (2, 2)


def test_wall_clearance_sees_the_inner_corner():
    free_map = make_map(HALLWAY, 0.25)
    # (2.6, 0.4) is 0.1 m from two edges but sqrt(0.02) m from the
    # inner corner (2.5, 0.5); the shared edges are not walls.
    assert_allclose(free_map.wall_clearance([[2.6, 0.4], [0.0, 0.0],
                                             [3.0, 2.0], [5.0, 0.0]]),
                    [np.sqrt(0.02), 0.5, 0.5, -1.5], atol=1e-12)


@pytest.mark.parametrize("polygons, match", [
    ([[[0, 0], [1, 0], [1, 1], [0.9, 0.2], [0, 1]]], "not convex"),
    ([[[0, 0], [0, 1], [1, 1], [1, 0]]], "clockwise"),
    ([[[0, 0], [1, 0], [1, 1], [0, 1]], [[2, 0], [3, 0], [3, 1], [2, 1]]],
     "disconnected"),
    ([[[0, 0], [1, 0]]], ">= 3"),
    ([[[0, 0], [1, 0], [1, 0], [0, 1]]], "repeats a vertex"),
    ([[[0, 0], [0.4, 0], [0.4, 4], [0, 4]]], "narrower than twice"),
])
def test_bad_maps_are_refused(polygons, match):
    with pytest.raises(MapError, match=match):
        make_map(polygons, 0.25)


def test_map_file_errors(tmp_path):
    with pytest.raises(MapError, match="no map file"):
        load_map(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("free: 3\nclearance: 0.25\n")
    with pytest.raises(MapError, match="not a map file"):
        load_map(bad)


@pytest.mark.parametrize("start, match", [
    ((5.0, 0.0), "outside the free space"),
    ((0.0, 0.4), "closer than the clearance"),
])
def test_start_must_be_clear_of_walls(start, match):
    with pytest.raises(MapError, match=match):
        plan_route(make_map(HALLWAY, 0.25), start, (3.0, 2.0))


def test_two_route_map_takes_the_shorter_route():
    free_map = load_map("two_routes")
    route = plan_route(free_map, (0.5, 1.6), (4.5, 1.6))
    assert route.sources == [0, 2, 1]          # west, south, east
    north_only = make_map([free_map.polygons[i] for i in (0, 1, 3)], 0.25)
    longer = plan_route(north_only, (0.5, 1.6), (4.5, 1.6))
    assert longer.sources == [0, 2, 1]        # its north corridor
    assert route.length < longer.length - 1.0
    # The shortest path through the south corridor, by hand.
    corner = np.hypot(0.25, 0.85)
    assert_allclose(route.length, 2 * corner + 3.5, rtol=1e-6)


def test_a_gap_narrower_than_the_clearance_is_an_error():
    rooms = [[[0, 0], [2, 0], [2, 2], [0, 2]],
             [[1.9, 0.9], [2.6, 0.9], [2.6, 1.1], [1.9, 1.1]],  # 0.2 m gap
             [[2.5, 0], [4.5, 0], [4.5, 2], [2.5, 2]]]
    free_map = make_map(rooms, 0.25)
    with pytest.raises(MapError, match="gap narrower than twice the "
                       "clearance 0.25 m"):
        plan_navigation(free_map, (1.0, 1.0), (3.5, 1.0))


def test_annular_corridor_pieces_lie_in_the_annulus():
    regions, waypoints = annular_corridor(pieces=8, half_width=0.01)
    u = np.linspace(0.0, 1.0, 201)[:, None]
    for region in regions:
        V = region.vertices
        # Dense points on its boundary (a convex polygon: the boundary
        # holds its extreme distances from the centre).
        edges = [(1 - u) * V[i] + u * V[(i + 1) % len(V)]
                 for i in range(len(V))]
        rho = np.linalg.norm(np.vstack(edges) - [1.0, 0.0], axis=1)
        assert rho.max() <= 1.01 + 1e-9 and rho.min() >= 0.99 - 1e-9
    for k, region in enumerate(regions):
        assert np.all(region.depth(waypoints[k:k + 2]) > 0)
    assert_allclose(waypoints[[0, -1]], [[0, 0], [1, 1]], atol=1e-12)


def test_arc_corridor_plan_stays_within_1_cm_of_the_circle():
    # A short arc (0.25 rad of the paper's circle, two pieces) through
    # its middle point: the full arc (plan_arc_corridor, eight pieces)
    # runs in diagrams/arc_corridor.py.
    regions, waypoints = annular_corridor(pieces=2, start_angle=np.pi,
                                          end_angle=np.pi - 0.25)
    plan = plan_corridor_move(None, regions, waypoints,
                              via=[(0, waypoints[1])])
    t = np.linspace(0.0, plan.tf, 50001)
    path = plan.floor_path(t).T
    distance = np.abs(np.linalg.norm(path - [1.0, 0.0], axis=1) - 1.0)
    assert distance.max() <= 0.01 + 1e-9
    assert_allclose(plan.floor_path([plan.phase_breaks[0]])[:, 0],
                    waypoints[1], atol=1e-9)
    assert_allclose(path[-1], waypoints[-1], atol=1e-9)


def test_hallway_plan_samples_stay_in_their_regions(hallway_plan):
    plan = hallway_plan.plan
    t = np.linspace(0.0, plan.tf, 50001)
    path = plan.floor_path(t).T
    phase = np.searchsorted(plan.phase_breaks, t, side="left")
    for j, region in enumerate(plan.regions):
        assert region.depth(path[phase == j]).min() >= -1e-9
    assert hallway_plan.route.sources == [0, 1]


def test_hallway_plan_clears_the_corner(hallway_plan):
    free_map = hallway_plan.free_map
    path = hallway_plan.floor_path(np.linspace(0, hallway_plan.tf,
                                               50001)).T
    clearance = free_map.wall_clearance(path)
    assert clearance.min() >= free_map.clearance - 1e-9
    assert_allclose(hallway_plan.min_wall_clearance_m, clearance.min(),
                    atol=1e-4)
    # The minimum-time plan hugs the inner corner (2.5, 0.5): the
    # shrunken regions' corner (2.75, 0.25) is sqrt(0.125) = 0.354 m away.
    assert np.min(np.hypot(path[:, 0] - 2.5, path[:, 1] - 0.5)) < 0.36
    assert_allclose(path[-1], [3.0, 2.0], atol=1e-9)


def test_hallway_plan_obeys_the_dynamics_and_limits(hallway_plan):
    plan = hallway_plan.plan
    p = plan.parameters
    assert plan.peaks["lean_deg"] <= 1.0 + 1e-6
    assert plan.peaks["rate_deg_per_s"] <= 2.0 + 1e-6
    for plane, x0 in zip(PLANES, HALLWAY_START):
        body = plan.bodies[plane]

        def rhs(t, y, body=body):
            phi, phidot, phiddot = body.evaluate(np.array([t]))
            return [y[1], dynamics.ball_acceleration(p, phi, phidot,
                                                     phiddot)[0]]

        # Eq. 8 integrated independently along the body trajectory, knot
        # to knot (phi'' has a kink at each knot).
        state, times, states = [x0 / p.r, 0.0], [], []
        for t0, t1 in zip(body.breaks[:-1], body.breaks[1:]):
            ivp = solve_ivp(rhs, (t0, t1), state, method="DOP853",
                            rtol=1e-12, atol=1e-13)
            state = ivp.y[:, -1]
            times.append(0.5 * (t0 + t1))
            states.append(solve_ivp(rhs, (t0, 0.5 * (t0 + t1)), ivp.y[:, 0],
                                    method="DOP853", rtol=1e-12,
                                    atol=1e-13).y[:, -1])
        times.append(plan.tf)
        states.append(state)
        planned = plan.balls[plane].vector_values(times)
        assert_allclose(planned, np.array(states).T, atol=1e-9)
        phi, phidot, _ = body.evaluate(np.array([plan.tf]))
        assert_allclose([phi[0], phidot[0], planned[1, -1]], 0.0,
                        atol=1e-9)


def test_bad_limits_are_refused():
    free_map = make_map(HALLWAY, 0.25)
    route = plan_route(free_map, (0.0, 0.0), (1.0, 0.0))
    with pytest.raises(ValueError, match="max_torque must be > 0"):
        plan_corridor_move(None, route.regions, route.waypoints,
                           limits=CorridorLimits(max_torque=-1.0))


def test_a_torque_bound_holds_on_the_dense_grid():
    """A torque bound below the unbounded plan's peak holds at every time
    of the dense grid (its rows join the polish only where the start comes
    near the bound) and lengthens the move."""
    route = plan_route(make_map(HALLWAY, 0.25), (0.0, 0.0), (1.0, 0.0))
    free = plan_corridor_move(None, route.regions, route.waypoints)
    bound = 0.8 * free.peaks["torque_Nm"]
    plan = plan_corridor_move(None, route.regions, route.waypoints,
                              limits=CorridorLimits(max_torque=bound))
    t = plan.dense_times()
    assert max(np.abs(plan.torque(q, t)).max() for q in PLANES) \
        <= bound * (1 + 1e-6)
    assert plan.tf > free.tf
    assert_allclose(plan.floor_path([plan.tf])[:, 0], route.waypoints[-1],
                    atol=1e-6)


def test_a_tiny_time_budget_stops_the_corridor_plan_naming_it():
    """The corridor plan's solves share one wall-time budget; spent, the
    plan stops with a PlanningError naming it."""
    import time
    free_map = make_map(HALLWAY, 0.25)
    route = plan_route(free_map, (0.0, 0.0), (3.0, 2.0))
    start = time.perf_counter()
    with pytest.raises(PlanningError, match=r"the corridor plan \(.*\) "
                       r"exceeded its time budget max_solve_time_s = "
                       r"0.01 s"):
        plan_corridor_move(None, route.regions, route.waypoints,
                           max_solve_time_s=0.01)
    assert time.perf_counter() - start < 10.0
    with pytest.raises(ValueError, match="max_solve_time_s must be > 0"):
        plan_corridor_move(None, route.regions, route.waypoints,
                           max_solve_time_s=0.0)


def _navigate(argv):
    parser = argparse.ArgumentParser()
    add_navigate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["navigate", *argv])
    return run_navigate(args)


@pytest.mark.parametrize("argv, match", [
    (["--map", "no_such_map", "--start", "0,0", "--goal", "3,2"],
     "no map file"),
    (["--map", "hallway", "--start", "9,9", "--goal", "3,2"],
     "outside the free space"),
])
def test_navigate_errors_are_one_line(capsys, argv, match):
    assert _navigate(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err


def test_navigate_map_path_relative_to_tests(capsys, tmp_path):
    narrow = tmp_path / "narrow.yaml"
    narrow.write_text(Path(__file__).parent.parent.joinpath(
        "ballbot_drake", "data", "maps", "hallway.yaml").read_text()
        .replace("clearance: 0.25", "clearance: 0.6"))
    assert _navigate(["--map", str(narrow), "--start", "0,0",
                      "--goal", "3,2"]) == 2
    assert "narrower than twice the clearance" in capsys.readouterr().err


# The one closed-loop run (about 3 s of simulation after the plan).
def test_hallway_closed_loop_keeps_clear_of_the_walls(hallway_plan):
    from ballbot_drake.simulation.navigation import run_navigation
    metrics, _ = run_navigation(hallway_plan)
    assert not metrics["fell"]
    assert metrics["min_wall_clearance_m"] > 0.24
    assert metrics["reached_goal"] and metrics["goal_error_m"] < 0.01
    assert metrics["max_path_deviation_m"] < 0.01


def test_the_convex_stage_linearizes_eq8_as_the_plant_does():
    from ballbot_drake.control import upright_linearization
    from ballbot_drake.model import BallbotParameters
    from ballbot_drake.planning.flat import linear_ball_acceleration
    p = BallbotParameters()
    A, B = upright_linearization(p, "none")
    # tau eliminated from the two rows: thetaddot = gain phi + coupling
    # phiddot.
    coupling = B[2, 0] / B[3, 0]
    assert_allclose(linear_ball_acceleration(p),
                    (A[2, 1] - coupling * A[3, 1], coupling), rtol=1e-12)


@pytest.mark.parametrize("length", [50.0, 1e4])
def test_a_short_move_in_a_long_room_plans(length):
    """The corridor program is scaled by the move, not the room."""
    room = make_map([[[0, 0], [length, 0], [length, 2], [0, 2]]], 0.25)
    lines = []
    plan = plan_navigation(room, (1.0, 1.0), (2.0, 1.0),
                           progress=lines.append)
    assert_allclose(plan.floor_path([0.0, plan.tf]).T,
                    [[1.0, 1.0], [2.0, 1.0]], atol=1e-9)
    assert plan.min_wall_clearance_m >= 0.25 - 1e-9
    assert plan.plan.peaks["lean_deg"] <= 1.0 + 1e-6
    assert any(line.startswith("route") for line in lines)
    assert any(line.startswith("polish") for line in lines)


def test_a_straight_segment_inside_the_regions_is_the_route():
    # A 10 x 6 grid of 1 m squares 0.5 m apart: the straight segment lies
    # in the shrunken squares' union (GCS's rounding need not find it).
    squares = [[[x, y], [x + 1, y], [x + 1, y + 1], [x, y + 1]]
               for x in np.arange(10) * 0.5 for y in np.arange(6) * 0.5]
    free_map = make_map(squares, 0.1)
    route = plan_route(free_map, (0.5, 0.5), (4.5, 2.5))
    assert_allclose(route.length, np.hypot(4.0, 2.0), rtol=1e-12)
    for k, region in enumerate(route.regions):
        assert region.depth(route.waypoints[k:k + 2]).min() >= -1e-9


def test_a_thousand_vertex_circle_plans_like_a_square():
    angles = np.linspace(0.0, 2 * np.pi, 1000, endpoint=False)
    circle = make_map([np.stack([2 + 2 * np.cos(angles),
                                 2 + 2 * np.sin(angles)], 1)], 0.25)
    square = make_map([[[0, 0], [4, 0], [4, 4], [0, 4]]], 0.25)
    plans = [plan_navigation(m, (1.0, 2.0), (3.0, 2.0))
             for m in (square, circle)]
    # The same straight move: the circle's faces are far from it.
    assert_allclose(plans[1].tf, plans[0].tf, rtol=1e-6)
    assert plans[1].planning_time_s < 10.0


def test_the_convex_stages_least_bound_factor_is_the_tightest_feasible():
    """The convex program at fixed durations with ``least`` returns the
    smallest common factor of the lean, rate and lean-acceleration bounds
    for which it is feasible: its solution reaches that factor on one of
    them, and the plain program is feasible with the bounds times 1.001 of
    it, not with 0.999 of it."""
    import dataclasses
    from ballbot_drake.model import BallbotParameters
    from ballbot_drake.planning.flat import (
        CorridorLayout, FlatMaps, Rows, linear_ball_acceleration)
    from ballbot_drake.planning.toolkit import SolveBudget
    p = BallbotParameters()
    route = plan_route(make_map(HALLWAY, 0.25), (0.0, 0.0), (3.0, 2.0))
    layout = CorridorLayout([8, 6])
    # 11 s in all, shorter than the 14 s move under the bounds.
    h = np.repeat(np.array([6.0, 5.0]) / layout.counts, layout.counts)
    samples = (np.repeat(np.arange(layout.K), 2), np.tile([0.0, 0.5],
                                                          layout.K))
    maps = FlatMaps(p, linear_ball_acceleration(p),
                    np.r_[0.0, np.cumsum(h)], (samples,) * 3)
    faces = [np.arange(region.b.size) for region in route.regions]
    limits = CorridorLimits()
    budget = SolveBudget(60.0)

    def rows(factor):
        return Rows(maps, layout, route.regions, faces, route.waypoints[0],
                    route.waypoints[-1], [], dataclasses.replace(
                        limits, max_lean=factor * limits.max_lean,
                        max_lean_rate=factor * limits.max_lean_rate,
                        max_lean_accel=factor * limits.max_lean_accel))

    unit = rows(1.0)
    Y, factor = unit.solve(budget, least=True)
    assert factor > 1.0
    y = Y.ravel()
    reached = max(np.linalg.norm(unit.C @ y, axis=1).max(),
                  (unit.G @ y)[unit.bounded].max() / limits.max_lean_accel)
    assert_allclose(reached, factor, rtol=1e-5)
    assert rows(1.001 * factor).solve(budget) is not None
    assert rows(0.999 * factor).solve(budget) is None


@pytest.mark.parametrize("name, start, goal", [
    ("room_with_box", (0.5, 2.0), (3.5, 1.6)),
    ("two_routes", (0.5, 1.6), (4.5, 1.6))])
def test_the_convex_stage_ends_holding_its_bounds_at_its_own_peaks(
        name, start, goal):
    """The convex stage moves its rows to the peaks of its plan until the
    plan needs a stretch of at most flat.PEAK_STRETCH to hold the lean and
    rate bounds there (lean falls as the stretch squared, rate as its
    cube), so the polish starts next to the exact program's feasible set:
    on a dense grid its lean and rate exceed their bounds by at most that
    (a single round leaves both routes further over the lean bound)."""
    from ballbot_drake.model import BallbotParameters
    from ballbot_drake.planning import flat
    from ballbot_drake.planning.body import FreeformBodyTrajectory
    from ballbot_drake.planning.corridor import SAMPLES
    from ballbot_drake.planning.toolkit import SolveBudget
    route = plan_route(load_map(name), start, goal)
    lengths = np.linalg.norm(np.diff(route.waypoints, axis=0), axis=1)
    layout = flat.CorridorLayout(np.clip(np.ceil(4 * lengths), 4, 16))
    limits = CorridorLimits()
    z, _ = flat.flat_plan(BallbotParameters(), layout, route.regions,
                          route.waypoints, [], limits, SAMPLES,
                          SolveBudget(60.0), (0.1, 300.0))
    ax, ay, _, h = layout.unpack(z[None])
    breaks = np.r_[0.0, np.cumsum(h[0])]
    t = np.linspace(0.0, breaks[-1], 20001)
    lean, rate = (np.hypot(*q) for q in zip(*(
        FreeformBodyTrajectory(a[0], breaks[-1], breaks=breaks).evaluate(t)
        [:2] for a in (ax, ay))))
    # 1e-4: the peaks are the largest of toolkit.PEAK_POINTS points, not
    # of the 20 001 here.
    assert lean.max() / limits.max_lean <= (1 + flat.PEAK_STRETCH)**2 + 1e-4
    assert rate.max() / limits.max_lean_rate <= (
        1 + flat.PEAK_STRETCH)**3 + 1e-4


def test_a_route_through_a_region_at_a_point_drops_that_region():
    """GCS's path on a grid of pillars passes some regions at a single
    point (a leg of round-off length): the route keeps no leg shorter than
    a micrometre, and each waypoint between two phases lies in both of
    their regions (to the route's 1e-9 m), so consecutive regions still
    meet."""
    def box(x0, y0, x1, y1):
        return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    pillars = ([box(2 * i, 2 * j, 2 * i + 3, 2 * j + 1)
                for j in range(6) for i in range(5)]
               + [box(2 * i, 2 * j, 2 * i + 1, 2 * j + 3)
                  for i in range(6) for j in range(5)])
    route = plan_route(make_map(pillars, 0.25), (0.5, 0.5), (10.5, 10.5))
    legs = np.linalg.norm(np.diff(route.waypoints, axis=0), axis=1)
    assert legs.min() >= 1e-6
    for k in range(1, len(route.regions)):
        point = route.waypoints[k][None]
        assert route.regions[k - 1].depth(point)[0] >= -1e-9
        assert route.regions[k].depth(point)[0] >= -1e-9
