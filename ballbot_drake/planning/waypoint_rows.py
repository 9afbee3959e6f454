"""The waypoint program's function F(Z) (planning.waypoints): where each
segment's variables sit in z, and both planes' terminal residuals, cost and
peak rows for a complex-step batch, each plane evaluated only on the batch
rows that perturb its own variables."""

import numpy as np

from ballbot_drake.model import PLANES
from ballbot_drake.planning.ball import as_row
from ballbot_drake.planning.toolkit import (
    PEAKS, PlaneModel, lean_grid, peak_rows, sparse_peak_rows)

_DEG = np.pi / 180.0


class Layout:
    """Where each segment's variables sit in z: per segment, per plane,
    a1, a2 (deg) (and phi_f (deg), phidot_f (deg/s) for a moving waypoint),
    then the duration (s) unless tf is fixed."""

    def __init__(self, waypoints, tf):
        self.tf = tf
        self.fixed_tf = tf is not None
        self.segments = []  # per segment: (offset, per_plane)
        offset = 0
        for waypoint in waypoints:
            per_plane = 2 if waypoint.static else 4
            self.segments.append((offset, per_plane))
            offset += 2 * per_plane + (0 if self.fixed_tf else 1)
        self.n = offset
        # plane_columns[j][i]: the columns of z that plane j's motion up to
        # the end of segment i depends on (its own variables and the
        # durations).
        self.plane_columns = ([], [])
        own = ([], [])
        for o, per_plane in self.segments:
            for j in range(2):
                own[j].extend(range(o + j * per_plane,
                                    o + (j + 1) * per_plane))
                if not self.fixed_tf:
                    own[j].append(o + 2 * per_plane)
                self.plane_columns[j].append(np.array(own[j]))

    def duration_columns(self):
        return [o + 2 * per_plane for o, per_plane in self.segments]

    def unpack(self, Z, i):
        """Segment i of the batch Z: ([(a1, a2, phif, phidotf) per plane]
        (rad, (m, 1) columns), T)."""
        o, per_plane = self.segments[i]
        T = self.tf if self.fixed_tf else \
            Z[:, o + 2 * per_plane:o + 2 * per_plane + 1]
        planes = []
        for j in range(2):
            zi = Z[:, o + j * per_plane:o + (j + 1) * per_plane]
            a1, a2 = zi[:, 0:1] * _DEG, zi[:, 1:2] * _DEG
            phif, phidotf = ((0.0, 0.0) if per_plane == 2 else
                             (zi[:, 2:3] * _DEG, zi[:, 3:4] * _DEG))
            planes.append((a1, a2, phif, phidotf))
        return planes, T


def _stack_planes(x, y, sizes):
    """Plane x's and plane y's columns (sizes[0] and sizes[1] rows, or
    scalars) as one column; two equal scalars stay a scalar."""
    x_column, y_column = isinstance(x, np.ndarray) and x.ndim == 2, \
        isinstance(y, np.ndarray) and y.ndim == 2
    if x_column and y_column:
        return np.concatenate([x, y])
    if not (x_column or y_column) and np.ndim(x) == 0 and x == y:
        return x
    return np.concatenate([np.broadcast_to(x, (sizes[0], 1)),
                           np.broadcast_to(y, (sizes[1], 1))])


def _stack_rows(x, y, sizes):
    """Plane x's and plane y's start values (scalars or rows of sizes[0]
    and sizes[1]) as one row."""
    out = np.empty(sizes[0] + sizes[1], dtype=np.result_type(x, y))
    out[:sizes[0]], out[sizes[0]:] = x, y
    return out


def _pick_rows(x, rows):
    """Rows ``rows`` of an (m,) row or (m, 1) column; scalars unchanged."""
    return x[rows] if isinstance(x, np.ndarray) and x.ndim > 0 else x


def _spread(values, half, rows, m):
    """One plane's active rows' values (rows ``half`` of ``values``) on
    all m rows of the batch (the inactive rows equal row 0)."""
    values = values[half]
    full = np.empty((m,) + values.shape[1:], dtype=values.dtype)
    full[...] = values[0]
    full[rows] = values
    return full


class WaypointRows:
    """F(Z) of the waypoint program on a quadrature grid: per batch row
    the terminal residuals (4 per segment), the cost, and the lean^2 and
    tau^2 peak rows (PEAKS per segment, and per plane for tau)."""

    def __init__(self, p, grid, settings, layout, start, waypoints):
        s = settings
        self.p, self.s, self.layout = p, s, layout
        self.start, self.waypoints = start, waypoints
        self.model = PlaneModel(
            p, grid, s.friction, 0.0, 0.0, s.k, spline=s.body == "spline",
            velocity_scale=s.friction_velocity_scale)
        self.lean_grid = lean_grid(s.k) if s.max_lean is not None else None

    def _both_planes(self, Z, i, states):
        """Segment i of both planes in one batch (plane x on top), each on
        the rows of Z that differ from row 0 in the variables it depends
        on (row 0 first): the other rows are exact copies of row 0 for that
        plane (half of a complex-step batch perturbs the other plane).
        Returns (the model's output, the active rows per plane, sizes)."""
        active = []
        for j in range(2):
            cols = self.layout.plane_columns[j][i]
            differs = np.any(Z[1:, cols] != Z[:1, cols], axis=1)
            active.append(np.concatenate([[0], np.flatnonzero(differs) + 1]))
        pick = []
        for j in range(2):
            planes_j, T_j = self.layout.unpack(Z[active[j]], i)
            pick.append(planes_j[j] + (T_j,))
        sizes = (active[0].size, active[1].size)
        a1, a2, phif, phidotf, Ts = (_stack_planes(
            pick[0][q], pick[1][q], sizes) for q in range(5))
        both = tuple(_stack_rows(
            _pick_rows(states[0][q], active[0]),
            _pick_rows(states[1][q], active[1]), sizes) for q in range(4))
        out = self.model.evaluate(a1, a2, Ts, phif, phidotf,
                                  torque=self.s.needs_torque, start=both)
        return out, active, sizes

    def _segment(self, Z, i, states, rows):
        """Appends segment i's rows to ``rows``; returns its end states."""
        m = Z.shape[0]
        s, waypoint, r = self.s, self.waypoints[i], self.p.r
        planes, T = self.layout.unpack(Z, i)
        out, active, sizes = self._both_planes(Z, i, states)
        phis, new_states = [], []
        effort = 0.0
        for j in range(2):
            half = slice(j * sizes[0], sizes[0] + j * sizes[1])
            theta_f = _spread(out["theta_f"], half, active[j], m)
            thetadot_f = _spread(out["thetadot_f"], half, active[j], m)
            phif_j, phidotf_j = as_row(planes[j][2]), as_row(planes[j][3])
            rows["terminal"] += [
                theta_f + phif_j - waypoint.position[j] / r,
                thetadot_f + phidotf_j - waypoint.velocity[j] / r]
            new_states.append((theta_f, thetadot_f, phif_j, phidotf_j))
            if self.lean_grid is not None:
                a1_j, a2_j, phif_c, phidotf_c = planes[j]
                phis.append(self.model.angle(
                    a1_j, a2_j, T, phif_c, phidotf_c,
                    basis=self.lean_grid.basis, start=states[j]))
            if s.needs_torque:
                effort = effort + _spread(out["effort"], half, active[j], m)
                if s.max_torque is not None:
                    rows["torque"].append(peak_rows(_spread(
                        out["tau"], half, active[j], m)**2, PEAKS))
        rows["cost"].append(self._segment_cost(as_row(T), effort))
        if self.lean_grid is not None:
            rows["lean"].append(_lean_peaks(phis))
        return new_states

    def _segment_cost(self, Tr, effort):
        """Eq. 13's time and effort terms of one segment,
        int_0^T (w3 t + W4 tau^2) dt, or its duration for min_time."""
        if self.s.objective == "eq13":
            w = self.s.w
            return w["w3"] * Tr**2 / 2 + w["W4"] * effort
        return Tr + 0.0 * effort

    def __call__(self, Z):
        m = Z.shape[0]
        states = [(self.start[pl].theta, self.start[pl].thetadot,
                   self.start[pl].phi, self.start[pl].phidot)
                  for pl in PLANES]
        rows = {"terminal": [], "cost": [], "lean": [], "torque": []}
        for i in range(len(self.waypoints)):
            states = self._segment(Z, i, states, rows)
        cost = np.broadcast_to(sum(rows["cost"]), (m,))[:, None]
        out = [np.stack(rows["terminal"], axis=1), cost] + rows["lean"] \
            + rows["torque"]
        return np.concatenate(out, axis=1)


def _lean_peaks(phis):
    """lean^2 = phi_x^2 + phi_y^2 (deg^2) at its largest local maxima; the
    batch only where the peaks are (phis: ShapeBasis.angle per plane)."""
    (x0, x_at), (y0, y_at) = phis
    return sparse_peak_rows(
        (x0**2 + y0**2) / _DEG**2,
        lambda cols: (x_at(cols)**2 + y_at(cols)**2) / _DEG**2, PEAKS)
