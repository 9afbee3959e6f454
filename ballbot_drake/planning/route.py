"""The route through a map: which shrunken regions the ball centre visits,
in order, and the shortest polygonal path through them.

Drake's GcsTrajectoryOptimization (a Graph of Convex Sets) solves it: one
vertex per shrunken polygon (an HPolyhedron), a straight segment (a
first-order Bezier curve) inside each visited region, edges wherever two
regions meet, and the sum of segment lengths as the cost.  Within a fixed
region sequence the shortest path in a union of convex sets is straight
inside each set, so this is the shortest path subject to visiting
each region once; GCS chooses the sequence as well (its convex relaxation
and rounding), which is what picks one corridor over another on a map
with several.  A graph search over region centroids would choose the
sequence by a surrogate length and need a second step for the path.
"""

import dataclasses
import time

import numpy as np

from pydrake.geometry.optimization import GraphOfConvexSetsOptions, Point
from pydrake.planning import GcsTrajectoryOptimization
from pydrake.solvers import ClarabelSolver

from ballbot_drake.planning.checks import PlanningError
from ballbot_drake.planning.corridor import (
    MAX_ITERATIONS, CorridorPlan, plan_corridor_move)
from ballbot_drake.planning.maps import (
    MapError, connected_components, touching_pairs)
from ballbot_drake.planning.toolkit import (
    DEFAULT_SOLVE_TIME_S, SolveBudget, quiet)

# Legs shorter than this (m) are dropped from the route.
_MIN_LEG = 1e-9

# A leg of a GCS route shorter than this (m) is dropped with its region
# where the neighbouring regions meet at its start: GCS's path can pass
# through a region at a point (a leg of its solver's round-off length),
# and a phase of nearly zero duration makes the convex stage
# ill-conditioned.
_ROUND_OFF_LEG = 1e-6


@dataclasses.dataclass(frozen=True)
class Route:
    """regions: the visited maps.Region, in order; waypoints: (M + 1, 2)
    the start, the M - 1 points where the path passes from one region to
    the next, and the goal (m); leg j runs inside regions[j]."""
    regions: tuple
    waypoints: np.ndarray
    solve_time_s: float

    @property
    def length(self):
        return float(np.sum(np.linalg.norm(np.diff(self.waypoints, axis=0),
                                           axis=1)))

    @property
    def sources(self):
        """The map polygon index of each visited region."""
        return [region.source for region in self.regions]


def _check_reachable(free_map, start, goal):
    """Raises MapError when no chain of overlapping shrunken regions joins
    start and goal (a passage narrower than twice the clearance)."""
    regions = free_map.regions
    groups = connected_components(len(regions), touching_pairs(
        [region.vertices for region in regions]))
    first = set(free_map.region_containing(start))
    last = set(free_map.region_containing(goal))
    if not any(first & set(g) and last & set(g) for g in groups):
        group = {regions[k].source: n for n, g in enumerate(groups)
                 for k in g}
        narrow = [pair for pair in touching_pairs(free_map.polygons)
                  if group.get(pair[0], -1) != group.get(pair[1], -2)]
        raise MapError(
            f"no route from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, "
            f"{goal[1]:g}) m on {free_map.name}: every way between them "
            f"passes a gap narrower than twice the clearance "
            f"{free_map.clearance:g} m" + (
                f"; polygons {' '.join(map(str, narrow[:5]))} touch but "
                f"overlap by less than that: overlap them by more than "
                f"{2 * free_map.clearance:g} m" if narrow else ""))


def _straight_route(free_map, start, goal):
    """The segment start -> goal as a route if the shrunken regions cover
    it (the shortest path of all), else None: along it, each next region
    the one containing the current point that reaches furthest."""
    step = goal - start
    spans = []
    for region in free_map.regions:
        rate, slack = region.A @ step, region.b - region.A @ start
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = slack / rate
        low = np.max(bound[rate < 0], initial=0.0)
        high = np.min(bound[rate > 0], initial=1.0)
        inside = np.all(slack[rate == 0] >= -_MIN_LEG)
        spans.append((low, high) if inside and low <= high else None)
    regions, points, t = [], [start], 0.0
    while t < 1.0:
        reach = [(span[1], i) for i, span in enumerate(spans)
                 if span and span[0] <= t + _MIN_LEG and span[1] > t]
        if not reach:
            return None
        t, i = max(reach)
        regions.append(free_map.regions[i])
        points.append(start + min(t, 1.0) * step)
    points[-1] = goal
    return regions, points


def plan_route(free_map, start, goal, *,
               max_solve_time_s=DEFAULT_SOLVE_TIME_S,
               max_iterations=MAX_ITERATIONS):
    """The shortest route from start to goal (x, y in m) through the
    shrunken regions of ``free_map`` (a maps.FreeSpaceMap): the straight
    segment where the regions cover it, else GCS's (its convex relaxation
    and rounding: the shortest of the rounded paths, not proven the
    shortest of all).  The GCS solves stop after ``max_iterations``
    (Clarabel's) and ``max_solve_time_s`` (s, wall clock).  Raises
    MapError for an unusable start, goal or map, PlanningError if the
    solver fails or the budget is spent."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    free_map.check_point("start", start)
    free_map.check_point("goal", goal)
    budget = SolveBudget(max_solve_time_s, max_iterations,
                         what="the route (GCS)")
    began = time.perf_counter()
    straight = _straight_route(free_map, start, goal)
    if straight is not None:
        return Route(regions=tuple(straight[0]),
                     waypoints=np.array(straight[1]),
                     solve_time_s=time.perf_counter() - began)
    _check_reachable(free_map, start, goal)
    gcs = GcsTrajectoryOptimization(2)
    free = gcs.AddRegions([r.hpolyhedron() for r in free_map.regions],
                          order=1, name="free")
    source = gcs.AddRegions([Point(start)], order=0, name="start")
    target = gcs.AddRegions([Point(goal)], order=0, name="goal")
    gcs.AddEdges(source, free)
    gcs.AddEdges(free, target)
    gcs.AddPathLengthCost()
    # GCS's preprocessing (dropping edges no path can use) costs more than
    # it saves on these maps.
    options = GraphOfConvexSetsOptions()
    options.preprocessing = False
    options.solver = ClarabelSolver()
    options.solver_options.SetOption(ClarabelSolver.id(), "time_limit",
                                     float(budget.remaining()))
    options.solver_options.SetOption(ClarabelSolver.id(), "max_iter",
                                     int(budget.max_iterations))
    messages = []  # Drake's log of the rounding, folded into the error
    with quiet(messages):
        trajectory, result = gcs.SolvePath(source, target, options)
    budget.check(f"{len(free_map.regions)} regions")
    if not result.is_success():
        raise PlanningError(
            f"GCS found no route on {free_map.name}: "
            f"{result.get_solution_result()} {' '.join(messages)}")
    index = {v.id(): i for i, v in enumerate(free.Vertices())}
    edges = gcs.graph_of_convex_sets().GetSolutionPath(
        source.Vertices()[0], target.Vertices()[0], result)
    visited = [index[e.v().id()] for e in edges if e.v().id() in index]
    # Segments 1..M of the composite trajectory are the visited regions'.
    points = [start]
    regions = []
    for k, i in enumerate(visited):
        end = trajectory.segment(k + 1).control_points()[:, -1]
        if np.linalg.norm(end - points[-1]) > _MIN_LEG:
            points.append(end)
            regions.append(free_map.regions[i])
    if not regions:  # start == goal
        regions.append(free_map.regions[visited[0]])
        points.append(goal)
    points[-1] = goal
    regions, points = _without_round_off_legs(regions, points)
    return Route(regions=tuple(regions), waypoints=np.array(points),
                 solve_time_s=time.perf_counter() - began)


@dataclasses.dataclass(frozen=True)
class NavigationPlan:
    """A move on a map: the route (route.Route), the corridor plan, its
    minimum distance from the ball centre to a wall on the dense grid
    (m) and the planning time (route and plan, s)."""
    free_map: object
    route: object
    plan: CorridorPlan
    min_wall_clearance_m: float
    planning_time_s: float

    @property
    def t0(self):
        return self.plan.t0

    @property
    def tf(self):
        return self.plan.tf

    def floor_path(self, times):
        return self.plan.floor_path(times)

    def plane_trajectories(self):
        return self.plan.plane_trajectories()

    def to_dict(self):
        return {"map": self.free_map.name,
                "clearance_m": self.free_map.clearance,
                "route_regions": self.route.sources,
                "route_length_m": self.route.length,
                "planned_min_wall_clearance_m": self.min_wall_clearance_m,
                "planning_time_s": self.planning_time_s,
                **self.plan.to_dict()}


def _without_round_off_legs(regions, points):
    """The route (regions, points: one more point) without its inner legs
    shorter than _ROUND_OFF_LEG whose start lies in the next region too
    (it ends the previous leg, so it lies in the previous region): such a
    region is passed at a point, and its neighbours meet there."""
    regions, points = list(regions), list(points)
    j = 1
    while j < len(regions) - 1:
        short = np.linalg.norm(points[j + 1] - points[j]) < _ROUND_OFF_LEG
        if short and regions[j + 1].depth(points[j][None])[0] >= -_MIN_LEG:
            del regions[j], points[j + 1]
        else:
            j += 1
    return regions, points


def _min_wall_clearance(free_map, path):
    """min of free_map.wall_clearance over the points of ``path`` (n, 2),
    a short piece at a time against only the walls whose bounding boxes
    come nearer the piece's than the least clearance found so far."""
    best = float(np.min(free_map.wall_clearance(path[::100])))
    low = np.min(free_map.walls, axis=1)
    high = np.max(free_map.walls, axis=1)
    for piece in np.array_split(path, 1 + len(path) // 256):
        gap = np.maximum(0.0, np.maximum(low - piece.max(axis=0),
                                         piece.min(axis=0) - high))
        near = np.hypot(gap[:, 0], gap[:, 1]) <= best
        if near.any():
            best = min(best, float(np.min(dataclasses.replace(
                free_map, walls=free_map.walls[near]).wall_clearance(
                    piece))))
    return best


def plan_navigation(free_map, start, goal, *, limits=None,
                    friction="coulomb", parameters=None,
                    max_solve_time_s=DEFAULT_SOLVE_TIME_S, progress=None):
    """Route (plan_route over the map's shrunken regions) and minimum-time
    corridor plan from start to goal (x, y in m) on ``free_map`` (a
    maps.FreeSpaceMap), each within ``max_solve_time_s`` (s, wall clock).
    ``progress``: called with a line of text as each stage ends.  Raises
    maps.MapError for an unusable map, start or goal, PlanningError when
    no plan is found or the budget is spent."""
    began = time.perf_counter()
    route = plan_route(free_map, start, goal,
                       max_solve_time_s=max_solve_time_s)
    if progress:
        progress(f"route through {len(route.regions)} regions "
                 f"({route.length:.2f} m) in {route.solve_time_s:.2f} s")
    plan = plan_corridor_move(
        parameters, route.regions, route.waypoints, limits=limits,
        friction=friction, progress=progress,
        max_solve_time_s=max_solve_time_s)
    elapsed = time.perf_counter() - began
    clearance = _min_wall_clearance(free_map,
                                    plan.floor_path(plan.dense_times()).T)
    return NavigationPlan(free_map=free_map, route=route, plan=plan,
                          min_wall_clearance_m=clearance,
                          planning_time_s=elapsed)
