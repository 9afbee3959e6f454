"""Maps of the free floor: a union of convex polygons (m) and a clearance.

A map file is YAML read with the strict reader (model.yaml_io)::

    free:                 # convex polygons, vertices counter-clockwise
      - [[-0.5, -0.5], [3.5, -0.5], [3.5, 0.5], [-0.5, 0.5]]
      - [[2.5, -0.5], [3.5, -0.5], [3.5, 2.5], [2.5, 2.5]]
    clearance: 0.25       # footprint radius plus margin (m)

The ball centre must stay ``clearance`` inside the free space.  Each
polygon is shrunk by the clearance (every edge moved inwards), so a point
of a shrunken polygon has a disc of radius ``clearance`` inside the
polygon, hence inside the free space.  Polygons the robot passes between
must overlap by more than twice the clearance for their shrunken versions
to meet.  Walls are the parts of the polygons' edges with no free space
just outside them.

A map has at most MAX_POLYGONS polygons and MAX_VERTICES vertices in all,
its file at most MAX_MAP_BYTES; every coordinate lies in the range
table's ``map coordinate`` entry.  Loading is linear in the vertices
plus the pairs of polygons whose bounding boxes overlap along x.
"""

import dataclasses
import numbers
from pathlib import Path

import numpy as np

from pydrake.geometry.optimization import HPolyhedron

from ballbot_drake.model import read_text, strict_yaml_load
from ballbot_drake.model.ranges import check

BUNDLED_MAPS = Path(__file__).parent.parent / "data" / "maps"

# Relative tolerance of the geometric tests (convexity, containment).
_TOLERANCE = 1e-9
#: The most polygons, and vertices in all polygons, a map may have.
MAX_POLYGONS = 1000
MAX_VERTICES = 10_000
#: The largest map file (bytes).
MAX_MAP_BYTES = 1 << 18


class MapError(ValueError):
    """A map file or a start/goal that cannot be used."""


@dataclasses.dataclass
class MapFile:
    """The YAML schema of a map."""
    free: list[list[list[float]]] = dataclasses.field(
        default_factory=list)
    clearance: float = 0.25


@dataclasses.dataclass(frozen=True)
class Region:
    """One shrunken polygon: A p <= b (unit-norm rows), its ccw vertices
    (m) and the index of the map polygon it came from."""
    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray
    source: int

    def hpolyhedron(self):
        return HPolyhedron(self.A, self.b)

    def depth(self, points):
        """min_i (b_i - A_i p) for points (n, 2): > 0 inside."""
        return np.min(self.b[None, :] - np.asarray(points) @ self.A.T,
                      axis=1)


def halfspaces(vertices):
    """(A, b) with unit outward normals of a ccw convex polygon."""
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return normals, np.einsum("ij,ij->i", normals, vertices)


def _polygon_vertices(A, b, start=None):
    """The ccw vertices of {A p <= b} (bounded, nonempty) inside the
    convex polygon ``start`` (default a large box), by clipping it with
    each half-plane."""
    poly = np.array([[-1e6, -1e6], [1e6, -1e6], [1e6, 1e6], [-1e6, 1e6]]) \
        if start is None else np.asarray(start, dtype=float)
    for a, beta in zip(A, b):
        value = poly @ a - beta
        if np.all(value <= 0):
            continue
        nxt, vnext = np.roll(poly, -1, axis=0), np.roll(value, -1)
        crosses = value * vnext < 0
        t = np.where(crosses, value / np.where(crosses, value - vnext, 1.0),
                     0.0)
        points = np.stack([poly, poly + t[:, None] * (nxt - poly)], axis=1)
        keep = np.stack([value <= 0, crosses], axis=1)
        poly = points[keep]
        if poly.shape[0] == 0:
            break
    return poly


def _shrunk_vertices(A, b, V):
    """The ccw vertices of {A p <= b}, the half-planes of the ccw convex
    polygon V moved inwards: where every edge survives, the consecutive
    lines' intersections; else V clipped by each half-plane."""
    A0, b0 = np.roll(A, 1, axis=0), np.roll(b, 1)
    det = A0[:, 0] * A[:, 1] - A0[:, 1] * A[:, 0]
    if np.all(np.abs(det) > 1e-9):
        W = np.stack([b0 * A[:, 1] - A0[:, 1] * b,
                      A0[:, 0] * b - b0 * A[:, 0]], axis=1) / det[:, None]
        along = np.einsum("ij,ij->i", np.roll(W, -1, axis=0) - W,
                          np.stack([-A[:, 1], A[:, 0]], axis=1))
        if np.all(along > 0):
            return W
    return _polygon_vertices(A, b, start=V)


def _show(V, limit=8):
    """The vertices as a short text (the first ``limit``)."""
    text = ", ".join(f"({x:g}, {y:g})" for x, y in np.asarray(V)[:limit])
    return text + (f", ... ({len(V)} vertices)" if len(V) > limit else "")


def _check_polygon(index, vertices):
    name = f"free polygon {index}"
    try:
        V = np.array(vertices)
    except (TypeError, ValueError):  # ragged
        V = None
    if V is None or V.ndim != 2 or V.shape[1] != 2 or V.dtype.kind not in (
            "i", "u", "f"):
        if not isinstance(vertices, (list, tuple, np.ndarray)):
            raise MapError(f"{name} must be a list of >= 3 [x, y] vertices "
                           f"(m), got {vertices!r:.80}")
        for k, p in enumerate(vertices):
            if not (isinstance(p, (list, tuple, np.ndarray)) and len(p) == 2
                    and all(isinstance(c, numbers.Real)
                            and not isinstance(c, bool) for c in p)):
                raise MapError(f"{name} vertex {k} must be [x, y], two "
                               f"numbers (m), got {p!r:.80}")
        try:  # integers too large for an int64
            V = np.array(vertices, dtype=float)
        except OverflowError:
            raise MapError(f"{name} has a coordinate past a float's range"
                           ) from None
    if V.shape[0] < 3:
        raise MapError(f"{name} must have >= 3 [x, y] vertices, got "
                       f"{V.tolist()!r}")
    V = V.astype(float)
    worst = np.unravel_index(np.argmax(np.abs(V)), V.shape)
    try:
        check("map coordinate", V[worst],
              f"{name} vertex {worst[0]} {'xy'[worst[1]]}")
    except ValueError as e:
        raise MapError(str(e)) from e
    edges = np.roll(V, -1, axis=0) - V
    lengths = np.linalg.norm(edges, axis=1)
    scale = float(np.max(lengths))
    if np.any(lengths <= _TOLERANCE * scale):
        k = int(np.argmax(lengths <= _TOLERANCE * scale))
        raise MapError(f"{name} repeats a vertex: vertex {k} "
                       f"({V[k, 0]:g}, {V[k, 1]:g})")
    following = np.roll(edges, -1, axis=0)
    cross = edges[:, 0] * following[:, 1] - edges[:, 1] * following[:, 0]
    # The boundary's total turn: 2 pi for a simple ccw convex polygon.
    turns = np.sum(np.arctan2(cross, np.einsum("ij,ij->i", edges,
                                               following))) / (2 * np.pi)
    tol = _TOLERANCE * scale**2
    sign = 1.0 if turns > 0 else -1.0
    reflex = np.flatnonzero(sign * cross < -tol)
    if reflex.size:
        k = (int(reflex[0]) + 1) % V.shape[0]
        raise MapError(f"{name} is not convex at vertex {k} "
                       f"({V[k, 0]:g}, {V[k, 1]:g}): {_show(V)}")
    if abs(abs(turns) - 1.0) > 1e-6:
        raise MapError(f"{name} crosses itself (its boundary winds "
                       f"{abs(turns):.0f} times round): {_show(V)}")
    if turns < 0:
        raise MapError(f"{name} is clockwise; list its vertices "
                       f"counter-clockwise: {_show(V)}")
    return V


def touching_pairs(polygons):
    """The pairs (i, j), i < j, of closed convex polygons (ccw vertex
    arrays) that share a point (no edge normal of either separates them),
    tested only where their bounding boxes overlap (a sweep along x)."""
    halves = [halfspaces(V) for V in polygons]
    low = np.array([np.min(V, axis=0) for V in polygons]).reshape(-1, 2)
    high = np.array([np.max(V, axis=0) for V in polygons]).reshape(-1, 2)
    slack = _TOLERANCE * (1.0 + np.max(np.abs(np.concatenate([low, high])),
                                       initial=0.0))

    def separated(i, j):
        A, b = halves[i]
        return np.any(np.min(polygons[j] @ A.T, axis=0) > b + slack)

    order = np.argsort(low[:, 0], kind="stable")
    ends = np.searchsorted(low[order, 0], high[order, 0] + slack,
                           side="right")
    pairs = []
    for rank, i in enumerate(order):
        near = order[rank + 1:ends[rank]]
        near = near[(low[near, 1] <= high[i, 1] + slack)
                    & (low[i, 1] <= high[near, 1] + slack)]
        pairs += [(int(min(i, j)), int(max(i, j))) for j in near
                  if not separated(i, j) and not separated(j, i)]
    return pairs


def connected_components(n, pairs):
    """The groups of range(n) joined by the pairs (i, j)."""
    label = list(range(n))

    def find(i):
        while label[i] != i:
            label[i] = label[label[i]]
            i = label[i]
        return i

    for i, j in pairs:
        label[find(i)] = find(j)
    groups = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


@dataclasses.dataclass(frozen=True)
class FreeSpaceMap:
    """A validated map: polygons (list of (n_i, 2) ccw arrays, m), the
    clearance (m), the shrunken regions (empty ones dropped) and the wall
    segments ((k, 2, 2), m)."""
    polygons: tuple
    clearance: float
    regions: tuple
    walls: np.ndarray
    name: str = "map"

    def contains(self, points):
        """Which points (n, 2) are in the free space (closed)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.zeros(points.shape[0], dtype=bool)
        for V in self.polygons:
            A, b = halfspaces(V)
            tol = _TOLERANCE * (1.0 + np.max(np.abs(b)))
            inside |= np.all(points @ A.T <= b + tol, axis=1)
        return inside

    def wall_clearance(self, points):
        """Signed distance (m) from each point (n, 2) to the nearest wall:
        positive in the free space, negative outside."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        p0, p1 = self.walls[:, 0], self.walls[:, 1]
        d = p1 - p0
        rel = points[:, None, :] - p0[None]
        t = np.clip(np.einsum("nkj,kj->nk", rel, d)
                    / np.einsum("kj,kj->k", d, d), 0.0, 1.0)
        nearest = p0[None] + t[..., None] * d[None]
        distance = np.min(np.linalg.norm(points[:, None] - nearest, axis=2),
                          axis=1)
        return np.where(self.contains(points), distance, -distance)

    def region_containing(self, point):
        """Indices of the regions whose closure holds point (x, y)."""
        point = np.asarray(point, dtype=float)
        return [i for i, region in enumerate(self.regions)
                if region.depth(point[None])[0] >= -_TOLERANCE]

    def check_point(self, name, point):
        """Raises MapError unless point (x, y) is in a shrunken region."""
        point = np.asarray(point, dtype=float)
        if point.shape != (2,) or not np.all(np.isfinite(point)):
            raise MapError(f"{name} must be two finite numbers x, y (m), "
                           f"got {point.tolist()!r}")
        if not self.contains(point)[0]:
            raise MapError(f"{name} ({point[0]:g}, {point[1]:g}) m is "
                           f"outside the free space of {self.name}")
        if not self.region_containing(point):
            raise MapError(
                f"{name} ({point[0]:g}, {point[1]:g}) m is "
                f"{self.wall_clearance(point)[0]:.3g} m from a wall, "
                f"closer than the clearance {self.clearance:g} m")


def _wall_segments(polygons, pairs):
    """The parts of the polygons' edges with no free space just outside:
    each edge is cut where the edges of the polygons touching its own
    (``pairs``) cross it, and a piece is a wall when a point just outside
    its midpoint is in none of them."""
    halves = [halfspaces(V) for V in polygons]
    scale = max(float(np.max(np.abs(V))) for V in polygons) + 1.0
    neighbours = [[] for _ in polygons]
    for i, j in pairs:
        neighbours[i].append(j)
        neighbours[j].append(i)
    walls = []
    for i, V in enumerate(polygons):
        P, Q = V, np.roll(V, -1, axis=0)
        if not neighbours[i]:
            walls.append(np.stack([P, Q], axis=1))
            continue
        A = np.concatenate([halves[j][0] for j in neighbours[i]])
        b = np.concatenate([halves[j][1] for j in neighbours[i]])
        starts = np.cumsum([0] + [len(polygons[j])
                                  for j in neighbours[i][:-1]])
        vp, vq = P @ A.T - b, Q @ A.T - b
        with np.errstate(divide="ignore", invalid="ignore"):
            cuts = np.where(vp * vq < 0, vp / (vp - vq), np.nan)
        ends = np.zeros((len(V), 1))
        t = np.sort(np.concatenate([ends, cuts, ends + 1.0], axis=1), axis=1)
        t0, t1 = t[:, :-1], t[:, 1:]
        edge, piece = np.nonzero(t1 - t0 > 1e-12)  # NaN compares False
        t0, t1, d = t0[edge, piece], t1[edge, piece], (Q - P)[edge]
        outside = P[edge] + 0.5 * (t0 + t1)[:, None] * d \
            + 1e-7 * scale * halves[i][0][edge]
        depth = np.maximum.reduceat(outside @ A.T - b, starts, axis=1)
        wall = ~np.any(depth <= 1e-12 * scale, axis=1)
        walls.append(np.stack([P[edge] + t0[:, None] * d,
                               P[edge] + t1[:, None] * d], axis=1)[wall])
    return np.concatenate(walls).reshape(-1, 2, 2)


def make_map(polygons, clearance, name="map"):
    """A FreeSpaceMap from polygons (lists of [x, y] vertices, m) and the
    clearance (m).  Raises MapError naming the bad polygon or value."""
    try:
        check("map clearance", clearance, "clearance")
    except ValueError as e:
        raise MapError(str(e)) from e
    if not isinstance(polygons, (list, tuple, np.ndarray)) or len(
            polygons) == 0:
        raise MapError(f"{name} has no free polygons (a list of polygons, "
                       f"got {polygons!r:.80})")
    if len(polygons) > MAX_POLYGONS:
        raise MapError(f"{name} has {len(polygons)} free polygons, more than "
                       f"MAX_POLYGONS = {MAX_POLYGONS}")
    count = sum(len(V) if hasattr(V, "__len__") else 0 for V in polygons)
    if count > MAX_VERTICES:
        raise MapError(f"{name} has {count} vertices, more than "
                       f"MAX_VERTICES = {MAX_VERTICES}")
    checked = tuple(_check_polygon(i, V) for i, V in enumerate(polygons))
    pairs = touching_pairs(checked)
    groups = connected_components(len(checked), pairs)
    if len(groups) > 1:
        raise MapError(f"{name}: the free polygons are disconnected; the "
                       f"groups {groups} share no point")
    regions = []
    for i, V in enumerate(checked):
        A, b = halfspaces(V)
        shrunk = b - clearance
        vertices = _shrunk_vertices(A, shrunk, V)
        if vertices.shape[0] >= 3 and _area(vertices) > 1e-12:
            regions.append(Region(A=A, b=shrunk, vertices=vertices,
                                  source=i))
    if not regions:
        raise MapError(f"{name}: every free polygon is narrower than twice "
                       f"the clearance {clearance:g} m")
    return FreeSpaceMap(polygons=checked, clearance=float(clearance),
                        regions=tuple(regions),
                        walls=_wall_segments(checked, pairs), name=name)


def _area(V):
    return 0.5 * float(np.sum(V[:, 0] * np.roll(V[:, 1], -1)
                              - V[:, 1] * np.roll(V[:, 0], -1)))


def load_map(path):
    """Reads a map YAML file (a path, or the name of a bundled map such as
    "hallway") into a FreeSpaceMap; raises MapError."""
    if not str(path).strip():
        raise MapError(f"the map file name is empty (bundled maps: "
                       f"{', '.join(bundled_maps())})")
    path = Path(path)
    if not path.exists() and (BUNDLED_MAPS / f"{path}.yaml").exists():
        path = BUNDLED_MAPS / f"{path}.yaml"
    if not path.is_file():
        raise MapError(f"no map file {str(path)!r} (bundled maps: "
                       f"{', '.join(bundled_maps())})")
    try:
        data = strict_yaml_load(MapFile, data=read_text(path, MAX_MAP_BYTES),
                                source=str(path), what="not a map file")
    except ValueError as e:
        raise MapError(str(e)) from e
    return make_map(data.free, data.clearance, name=path.stem)


def bundled_maps():
    """Names of the maps shipped in ballbot_drake/data/maps."""
    return sorted(p.stem for p in BUNDLED_MAPS.glob("*.yaml"))


def annular_corridor(centre=(1.0, 0.0), radius=1.0, half_width=0.01,
                     start_angle=np.pi, end_angle=np.pi / 2, pieces=8,
                     overlap=0.1):
    """A thin annulus around an arc as convex pieces, for path following:
    piece k spans the angles of the k-th of ``pieces`` equal parts of
    [start_angle, end_angle] (rad, about ``centre``), widened by
    ``overlap`` of a part on each side so neighbours overlap; it is the
    wedge cut by the inner circle's tangent at its middle angle and the
    outer circle's chord, so it lies inside radius +- half_width (m).
    Returns (regions, waypoints): the Region list and the (pieces + 1, 2)
    points of the arc at the parts' ends."""
    c = np.asarray(centre, dtype=float)
    if not (0 < half_width < radius) or pieces < 1:
        raise ValueError(f"need 0 < half_width < radius and pieces >= 1, "
                         f"got {half_width!r}, {radius!r}, {pieces!r}")
    angles = np.linspace(start_angle, end_angle, pieces + 1)
    step = abs(angles[1] - angles[0])
    half = step / 2 * (1 + 2 * overlap)
    if (radius + half_width) * np.cos(half) <= radius * 1.0 \
            or radius * np.cos(half) <= radius - half_width:
        raise ValueError(f"{pieces} pieces are too few for half_width "
                         f"{half_width:g} m: the arc leaves its pieces")
    regions = []
    for k in range(pieces):
        mid = 0.5 * (angles[k] + angles[k + 1])
        lo, hi = mid - half, mid + half
        n = np.array([np.cos(mid), np.sin(mid)])
        A = np.array([-n, n, [np.sin(lo), -np.cos(lo)],
                      [-np.sin(hi), np.cos(hi)]])
        offsets = np.array([-(radius - half_width),
                            (radius + half_width) * np.cos(half), 0.0, 0.0])
        b = offsets + A @ c
        regions.append(Region(A=A, b=b, vertices=_polygon_vertices(A, b),
                              source=k))
    waypoints = c + radius * np.stack([np.cos(angles), np.sin(angles)], 1)
    return regions, waypoints
