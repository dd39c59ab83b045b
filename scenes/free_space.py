"""The free-space map of a scene: a 2-D occupancy grid on the floor plane, pure numpy and scipy.

Cells are squares of `resolution_m` (5 cm); rows run along world y, columns along world x; cell (0, 0)
has its centre at `origin_xy`. A cell is free when the robot's body band (floor to head height) is clear
of every static geom over the whole cell: footprints are rasterized conservatively, so a cell that a
wall merely touches is not free. Outside the building everything is not free.

Clearance is measured from a cell centre to the nearest not-free cell's boundary, so it never
overstates the true distance to an obstacle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse import csgraph, csr_matrix

_SQRT2 = float(np.sqrt(2.0))
# 8-connected moves (drow, dcol, length in cells).
_MOVES = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
          (-1, -1, _SQRT2), (-1, 1, _SQRT2), (1, -1, _SQRT2), (1, 1, _SQRT2)]


@dataclass
class FreeSpaceMap:
    """Occupancy grid: free (H, W) bool, rows = y, cols = x; resolution_m metres per cell."""

    resolution_m: float
    origin_xy: np.ndarray
    free: np.ndarray
    _clearance: np.ndarray | None = field(default=None, repr=False, compare=False)
    _graphs: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.origin_xy = np.asarray(self.origin_xy, dtype=np.float64).reshape(2)
        self.free = np.asarray(self.free, dtype=bool)
        if self.free.ndim != 2:
            raise ValueError(f"free map must be 2-D (rows = y, cols = x), got shape {self.free.shape}")
        if not self.resolution_m > 0:
            raise ValueError(f"resolution_m must be positive, got {self.resolution_m}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    # -- coordinates --------------------------------------------------------------------------
    def world_to_cell(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """World xy (..., 2) metres -> (row, col) integer arrays of the cells holding them (may be
        outside the grid; check with `in_bounds`)."""
        xy = np.asarray(xy, dtype=np.float64)
        rc = np.rint((xy - self.origin_xy) / self.resolution_m).astype(np.int64)
        return rc[..., 1], rc[..., 0]

    def cell_to_world(self, rc) -> np.ndarray:
        """(row, col) pairs (..., 2) -> world xy (..., 2) of the cell centres, metres."""
        rc = np.asarray(rc, dtype=np.float64)
        return np.stack([rc[..., 1], rc[..., 0]], axis=-1) * self.resolution_m + self.origin_xy

    def in_bounds(self, rows, cols) -> np.ndarray:
        h, w = self.free.shape
        rows, cols = np.asarray(rows), np.asarray(cols)
        return (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)

    # -- clearance ----------------------------------------------------------------------------
    def clearance_map(self) -> np.ndarray:
        """(H, W) metres from each cell centre to the nearest not-free cell's boundary (0 where not
        free); the grid border counts as an obstacle. Computed once and cached."""
        if self._clearance is None:
            padded = np.pad(self.free, 1, constant_values=False)
            d = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
            # EDT is centre-to-centre; an obstacle cell's boundary is half a cell nearer.
            self._clearance = np.where(self.free, (d - 0.5) * self.resolution_m, 0.0)
        return self._clearance

    def is_free(self, xy, clearance_m: float = 0.0):
        """True where the point's cell is free with at least clearance_m metres to any obstacle.
        xy: (2,) -> bool; (..., 2) -> bool array. Points off the grid are not free."""
        xy = np.asarray(xy, dtype=np.float64)
        rows, cols = self.world_to_cell(xy)
        ok = self.in_bounds(rows, cols)
        out = np.zeros(np.shape(rows), dtype=bool)
        clr = self.clearance_map()
        r, c = np.clip(rows, 0, self.free.shape[0] - 1), np.clip(cols, 0, self.free.shape[1] - 1)
        out = ok & self.free[r, c] & (clr[r, c] >= clearance_m)
        return bool(out) if out.ndim == 0 else out

    def traversable(self, clearance_m: float) -> np.ndarray:
        """(H, W) bool: free cells with at least clearance_m to any obstacle."""
        return self.free & (self.clearance_map() >= clearance_m)

    # -- geodesics ----------------------------------------------------------------------------
    def distance_field(self, a_xy, clearance_m: float) -> np.ndarray:
        """(H, W) geodesic distance in metres from a_xy over 8-connected traversable cells (inf where
        unreachable or not traversable). Diagonal moves need both side cells traversable, so paths
        never squeeze between two obstacles touching at a corner."""
        dist, _ = self._dijkstra(a_xy, clearance_m, target=None)
        return dist

    def shortest_path(self, a_xy, b_xy, clearance_m: float) -> np.ndarray | None:
        """Shortest (8-connected) path: (M, 2) world path of cell centres from a to b (both ends included as given), or None when
        either end is not traversable at clearance_m or b is unreachable from a."""
        trav = self.traversable(clearance_m)
        for p in (a_xy, b_xy):
            r, c = self.world_to_cell(p)
            if not (self.in_bounds(r, c) and trav[r, c]):
                return None
        dist, pred = self._dijkstra(a_xy, clearance_m, target=b_xy)
        br, bc = self.world_to_cell(b_xy)
        if not np.isfinite(dist[br, bc]):
            return None
        return self.trace(pred, a_xy, b_xy)

    def trace(self, pred: np.ndarray, a_xy, b_xy) -> np.ndarray:
        """World path a -> b from a predecessor grid of a Dijkstra run rooted at a (b must be reached)."""
        br, bc = self.world_to_cell(b_xy)
        w = self.free.shape[1]
        idx = int(br) * w + int(bc)
        cells = []
        while idx >= 0:  # scipy marks 'no predecessor' with -9999
            cells.append((idx // w, idx % w))
            idx = int(pred.flat[idx])
        cells.reverse()
        path = self.cell_to_world(np.array(cells))
        path[0] = np.asarray(a_xy, dtype=np.float64)
        path[-1] = np.asarray(b_xy, dtype=np.float64)
        return path

    def geodesic_distance(self, a_xy, b_xy, clearance_m: float) -> float:
        """Shortest 8-connected path length a -> b in metres at clearance_m; inf if unreachable."""
        trav = self.traversable(clearance_m)
        for p in (a_xy, b_xy):
            r, c = self.world_to_cell(p)
            if not (self.in_bounds(r, c) and trav[r, c]):
                return float("inf")
        dist, _ = self._dijkstra(a_xy, clearance_m, target=b_xy)
        br, bc = self.world_to_cell(b_xy)
        return float(dist[br, bc])

    def _graph(self, clearance_m: float, prefer_clearance_m: float = 0.0, cell_cost: np.ndarray | None = None):
        """CSR graph of 8-connected moves between traversable cells (cached per clearance).

        prefer_clearance_m > 0 makes moves through cells nearer than that to an obstacle cost up to 3x
        their length, so routes keep to the middle of doors and aisles (used for tours; geodesic
        distances use the plain graph)."""
        key = (round(float(clearance_m), 6), round(float(prefer_clearance_m), 6))
        extra = cell_cost
        if extra is not None or key not in self._graphs:
            trav = self.traversable(clearance_m)
            if prefer_clearance_m > 0:
                shortfall = np.clip(1.0 - self.clearance_map() / prefer_clearance_m, 0.0, 1.0)
                cell_cost = 1.0 + 2.0 * shortfall
            else:
                cell_cost = np.ones(trav.shape)
            if extra is not None:
                cell_cost = cell_cost * extra
            h, w = trav.shape
            idx = np.arange(h * w).reshape(h, w)
            rows, cols, wts = [], [], []
            for dr, dc, step in _MOVES:
                # Source window and destination window of this move, both inside the grid.
                sr = slice(max(0, -dr), h - max(0, dr))
                sc = slice(max(0, -dc), w - max(0, dc))
                dr_ = slice(max(0, dr), h - max(0, -dr))
                dc_ = slice(max(0, dc), w - max(0, -dc))
                ok = trav[sr, sc] & trav[dr_, dc_]
                if dr and dc:
                    # No corner cutting: both side cells of a diagonal move must be traversable.
                    ok &= trav[sr, dc_] & trav[dr_, sc]
                rows.append(idx[sr, sc][ok])
                cols.append(idx[dr_, dc_][ok])
                wts.append(step * self.resolution_m * 0.5 * (cell_cost[sr, sc][ok] + cell_cost[dr_, dc_][ok]))
            graph = csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w))
            if extra is not None:
                return graph  # one-off costs are not cached
            self._graphs[key] = graph
        return self._graphs[key]

    def _dijkstra(self, a_xy, clearance_m: float, target, prefer_clearance_m: float = 0.0,
                  cell_cost: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from a_xy on the traversable grid; returns (dist (H, W) m, predecessor flat index
        (H, W), negative at the source and at unreached cells). `target` is unused by the C solver
        (it finishes the whole field, which is fast enough here) and kept for clarity of callers."""
        h, w = self.free.shape
        ar, ac = self.world_to_cell(a_xy)
        if not (self.in_bounds(ar, ac) and self.traversable(clearance_m)[ar, ac]):
            return np.full((h, w), np.inf), np.full((h, w), -1, dtype=np.int64)
        dist, pred = csgraph.dijkstra(self._graph(clearance_m, prefer_clearance_m, cell_cost), directed=True, indices=int(ar) * w + int(ac),
                                      return_predecessors=True)
        return dist.reshape(h, w), pred.astype(np.int64).reshape(h, w)

    def reachable_mask(self, a_xy, clearance_m: float) -> np.ndarray:
        """(H, W) bool: traversable cells 8-connected to a_xy at clearance_m (fast, by labelling)."""
        trav = self.traversable(clearance_m)
        labels, _ = ndimage.label(trav, structure=np.ones((3, 3), bool))
        r, c = self.world_to_cell(a_xy)
        if not (self.in_bounds(r, c) and trav[r, c]):
            return np.zeros_like(trav)
        return labels == labels[r, c]


def rasterize_boxes(origin_xy: np.ndarray, shape: tuple[int, int], resolution_m: float, inside_xy: tuple[float, float, float, float],
                    footprints: list[tuple[float, float, float, float, float]]) -> np.ndarray:
    """Free mask (H, W) from obstacle footprints.

    inside_xy: (xmin, ymin, xmax, ymax) of the building interior; cells whose square leaves it are not
    free. footprints: (cx, cy, hx, hy, yaw) rectangles in metres/radians; a cell is not free when its
    square overlaps one (tested as: its centre lies within the rectangle grown by the cell's
    circumradius along each axis of the rectangle -- conservative for rotated rectangles).
    """
    h, w = shape
    ys = origin_xy[1] + np.arange(h) * resolution_m
    xs = origin_xy[0] + np.arange(w) * resolution_m
    half = resolution_m / 2.0
    xmin, ymin, xmax, ymax = inside_xy
    free = np.zeros((h, w), dtype=bool)
    rin = (ys - half >= ymin - 1e-9) & (ys + half <= ymax + 1e-9)
    cin = (xs - half >= xmin - 1e-9) & (xs + half <= xmax + 1e-9)
    free[np.ix_(rin, cin)] = True
    for cx, cy, hx, hy, yaw in footprints:
        cs, sn = np.cos(yaw), np.sin(yaw)
        # A cell square of half-size `half` projects onto the rectangle's axes with half-width
        # half * (|cos| + |sin|).
        grow = half * (abs(cs) + abs(sn))
        ex = abs(hx * cs) + abs(hy * sn) + half
        ey = abs(hx * sn) + abs(hy * cs) + half
        r0 = max(int(np.floor((cy - ey - origin_xy[1]) / resolution_m)), 0)
        r1 = min(int(np.ceil((cy + ey - origin_xy[1]) / resolution_m)) + 1, h)
        c0 = max(int(np.floor((cx - ex - origin_xy[0]) / resolution_m)), 0)
        c1 = min(int(np.ceil((cx + ex - origin_xy[0]) / resolution_m)) + 1, w)
        if r0 >= r1 or c0 >= c1:
            continue
        gx, gy = np.meshgrid(xs[c0:c1] - cx, ys[r0:r1] - cy)
        u = gx * cs + gy * sn
        v = -gx * sn + gy * cs
        hit = (np.abs(u) <= hx + grow) & (np.abs(v) <= hy + grow)
        free[r0:r1, c0:c1] &= ~hit
    return free
