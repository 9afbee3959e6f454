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
"""

import dataclasses
from pathlib import Path

import numpy as np

from pydrake.geometry.optimization import HPolyhedron

from ballbot_drake.model import strict_yaml_load
from ballbot_drake.model.ranges import check

BUNDLED_MAPS = Path(__file__).parent.parent / "data" / "maps"

# Relative tolerance of the geometric tests (convexity, containment).
_TOLERANCE = 1e-9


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


def _polygon_vertices(A, b):
    """The ccw vertices of {A p <= b} (bounded, nonempty), by clipping a
    large box with each half-plane."""
    poly = np.array([[-1e6, -1e6], [1e6, -1e6], [1e6, 1e6], [-1e6, 1e6]])
    for a, beta in zip(A, b):
        if poly.shape[0] == 0:
            break
        value = poly @ a - beta
        out = []
        for i in range(poly.shape[0]):
            p, q = poly[i], poly[(i + 1) % poly.shape[0]]
            vp, vq = value[i], value[(i + 1) % poly.shape[0]]
            if vp <= 0:
                out.append(p)
            if vp * vq < 0:
                out.append(p + vp / (vp - vq) * (q - p))
        poly = np.array(out).reshape(-1, 2)
    return poly


def _check_polygon(index, vertices):
    name = f"free polygon {index}"
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 2 or V.shape[1] != 2 or V.shape[0] < 3:
        raise MapError(f"{name} must be a list of >= 3 [x, y] vertices, "
                       f"got {vertices!r}")
    if not np.all(np.isfinite(V)):
        raise MapError(f"{name} has a non-finite vertex: {vertices!r}")
    edges = np.roll(V, -1, axis=0) - V
    lengths = np.linalg.norm(edges, axis=1)
    scale = float(np.max(lengths))
    if np.any(lengths <= _TOLERANCE * scale):
        raise MapError(f"{name} repeats a vertex: {V.tolist()}")
    cross = edges[:, 0] * np.roll(edges[:, 1], -1) \
        - edges[:, 1] * np.roll(edges[:, 0], -1)
    area = 0.5 * float(np.sum(V[:, 0] * np.roll(V[:, 1], -1)
                              - V[:, 1] * np.roll(V[:, 0], -1)))
    if area < 0 and np.all(cross <= _TOLERANCE * scale**2):
        raise MapError(f"{name} is clockwise; list its vertices "
                       f"counter-clockwise: {V.tolist()}")
    if area <= 0 or np.any(cross < -_TOLERANCE * scale**2):
        raise MapError(f"{name} is not convex (or not a simple polygon): "
                       f"{V.tolist()}")
    return V


def polygons_intersect(P, Q):
    """Closed convex polygons P, Q (ccw vertices) share a point (no edge
    normal of either separates them)."""
    for V, W in ((P, Q), (Q, P)):
        A, b = halfspaces(V)
        tol = _TOLERANCE * (1.0 + np.max(np.abs(b)))
        if np.any(np.min(W @ A.T, axis=0) > b + tol):
            return False
    return True


def connected_components(n, adjacent):
    label = list(range(n))

    def find(i):
        while label[i] != i:
            label[i] = label[label[i]]
            i = label[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if adjacent(i, j):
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


def _wall_segments(polygons):
    """The parts of the polygons' edges with no free space just outside:
    each edge is cut where other polygons' edges cross it, and a piece is
    a wall when a point just outside its midpoint is in no polygon."""
    halves = [halfspaces(V) for V in polygons]
    scale = max(float(np.max(np.abs(V))) for V in polygons) + 1.0
    eps = 1e-7 * scale

    def free(point):
        return any(np.all(A @ point <= b + 1e-12 * scale)
                   for A, b in halves)

    walls = []
    for i, V in enumerate(polygons):
        A, _ = halves[i]
        for k in range(V.shape[0]):
            p, q = V[k], V[(k + 1) % V.shape[0]]
            cuts = [0.0, 1.0]
            for j, (Aj, bj) in enumerate(halves):
                if j == i:
                    continue
                vp, vq = Aj @ p - bj, Aj @ q - bj
                for a, c in zip(vp, vq):
                    if a * c < 0:
                        cuts.append(a / (a - c))
            cuts = np.unique(np.clip(cuts, 0.0, 1.0))
            for t0, t1 in zip(cuts[:-1], cuts[1:]):
                if t1 - t0 <= 1e-12:
                    continue
                mid = p + 0.5 * (t0 + t1) * (q - p)
                if not free(mid + eps * A[k]):
                    walls.append([p + t0 * (q - p), p + t1 * (q - p)])
    return np.array(walls).reshape(-1, 2, 2)


def make_map(polygons, clearance, name="map"):
    """A FreeSpaceMap from polygons (lists of [x, y] vertices, m) and the
    clearance (m).  Raises MapError naming the bad polygon or value."""
    try:
        check("map clearance", clearance, "clearance")
    except ValueError as e:
        raise MapError(str(e)) from e
    if len(polygons) == 0:
        raise MapError(f"{name} has no free polygons")
    checked = tuple(_check_polygon(i, V) for i, V in enumerate(polygons))
    groups = connected_components(len(checked), lambda i, j:
                                   polygons_intersect(checked[i], checked[j]))
    if len(groups) > 1:
        raise MapError(f"{name}: the free polygons are disconnected; the "
                       f"groups {groups} share no point")
    regions = []
    for i, V in enumerate(checked):
        A, b = halfspaces(V)
        shrunk = b - clearance
        vertices = _polygon_vertices(A, shrunk)
        if vertices.shape[0] >= 3 and _area(vertices) > 1e-12:
            regions.append(Region(A=A, b=shrunk, vertices=vertices,
                                  source=i))
    if not regions:
        raise MapError(f"{name}: every free polygon is narrower than twice "
                       f"the clearance {clearance:g} m")
    return FreeSpaceMap(polygons=checked, clearance=float(clearance),
                        regions=tuple(regions),
                        walls=_wall_segments(checked), name=name)


def _area(V):
    return 0.5 * float(np.sum(V[:, 0] * np.roll(V[:, 1], -1)
                              - V[:, 1] * np.roll(V[:, 0], -1)))


def load_map(path):
    """Reads a map YAML file (a path, or the name of a bundled map such as
    "hallway") into a FreeSpaceMap; raises MapError."""
    path = Path(path)
    if not path.exists() and (BUNDLED_MAPS / f"{path}.yaml").exists():
        path = BUNDLED_MAPS / f"{path}.yaml"
    if not path.is_file():
        raise MapError(f"no map file {str(path)!r} (bundled maps: "
                       f"{', '.join(bundled_maps())})")
    try:
        data = strict_yaml_load(MapFile, filename=path,
                                what="not a map file")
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
