"""Occupancy grid from depth and the online pose estimate: 5 cm cells on the floor plane, log-odds.

Frames: the grid lives in the start frame (x forward, y left at the start, metres); rows run along y,
columns along x; cell (0, 0) has its centre at `origin_xy`. The camera is taken as level at a known
height above the floor, looking along the base's heading (the walker's neck holds the gaze level on
the walking heading, robots/walker/controller.py), so a depth pixel's height above the floor is
camera height - its optical y.

Update per frame (`integrate_depth`), vectorised numpy:
- hits: every sampled depth pixel whose point lies in the body's height band (what the humanoid
  would hit: above the floor's noise, below the top of the head) adds `hit_logodds` to its cell;
- misses: each sampled image column is a 2-D ray from the camera to its nearest band hit (or to its
  farthest return when nothing in the column is in the band: the floor was seen that far), and every
  cell the ray crosses before it adds `miss_logodds` (except cells hit in the same frame and their
  neighbours: grazing rays must not open walls), so a person who walked away is cleared again.
Log-odds are clamped so a cell can change its mind in a few frames. Unknown cells (log-odds 0) count
as free for planning: the map is built as the robot goes.

Transient cells (people): a hit on a cell that the map had already seen as free (log-odds at
`free_seen_logodds` or below) is something that moved in. Such a cell is forgotten (log-odds back to
0) once it has gone `transient_forget_s` without a hit, out of view, unless it lies within
`transient_keep_m` of the camera (the blind zone under the camera, where nothing is seen again).
A person standing still in view keeps being hit and stays on the map; one who walked on out of view
no longer closes a passage they stood in (a plain log-odds map kept them there as a wall). Someone
walking away steps onto floor their own body hid, never seen free: a first hit within `person_reach_m`
of a cell that misses just cleared (vacated: something left it) is moved in as well.

Inflation (`inflated`): a cell is blocked when an occupied cell's centre lies within the robot's radius
plus a safety margin of its centre (touching a wall can topple the walker). With the defaults
(0.28 + 0.07 m, and one cell more for planning) a 1.1 m door (the scenes' narrowest) keeps a lane of free centres open
(tests/test_nav_grid.py checks it).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from harness.types import CameraIntrinsics, Pose2D

# The humanoid's half-width: arms at y = +-0.22 m with 0.04 m capsules (robots/humanoid.py) -> 0.26 m.
ROBOT_RADIUS_M = 0.28
# Clearance kept beyond the body: pose error and gait sway (the trunk sways some cm sideways a step).
# The planner keeps one more cell (nav/planner.py grows the blocked cells by one), so planned paths keep
# 0.28 + 0.07 + 0.05 = 0.40 m from what the map saw, and a path is replanned only once the map comes
# within 0.35 m of it (a wall growing by a cell as more of it comes into view leaves the path valid).
SAFETY_MARGIN_M = 0.07
MAX_GRID_M = 100.0  # the grid grows to hold far goals up to this size (10 MB); goals beyond stay off the map


@dataclass(frozen=True)
class GridConfig:
    """Mapping parameters; metres, log-odds units."""

    resolution_m: float = 0.05
    size_m: float = 48.0  # square grid centred on the start (the navigator grows it for farther goals)
    band_min_m: float = 0.15  # above the floor: depth noise on the floor stays below it at 4 m
    band_max_m: float = 1.75  # the top of the head (~1.65 m) plus a little
    max_range_m: float = 4.5  # depth noise grows with range; farther hits are not trusted
    min_range_m: float = 0.25
    pixel_step: int = 4  # use every 4th pixel in each direction: 160 x 120 rays at 640 x 480
    hit_logodds: float = 0.9
    miss_logodds: float = -0.4
    clamp_min: float = -2.0
    clamp_max: float = 3.5
    occupied_logodds: float = 0.6  # one hit marks a cell; a few misses clear it
    free_seen_logodds: float = -1.5  # four misses: the cell was seen free (floor), so a hit there moved in
    transient_forget_s: float = 4.0  # a moved-in cell not hit for this long (out of view) is forgotten
    # ... unless this close to the camera: a level camera 1.5 m up with a 60 deg vertical view sees the
    # floor only from 2.7 m on and a 0.5 m-high bed from 1.9 m on, so what is nearer is never re-seen
    transient_keep_m: float = 2.5
    # a person's near side is 6-8 cells; single moved-in cells are noise at a wall's edge, not people
    people_min_cells: int = 4
    # Someone walking away down a corridor steps onto floor their own body hid, never seen free: a hit on
    # a cell not yet occupied within this of a cell that misses just cleared (vacated in the last
    # vacated_keep_s) is moved in too (else each step they took was mapped as a wall, which closed a
    # 1.1 m corridor behind them)
    person_reach_m: float = 0.5
    vacated_keep_s: float = 1.0
    # an obstacle hit above this is seen by a level camera from 0.6 m on (1.58 m up, 30 deg half view):
    # rays may clear it when it has gone; one never hit above it may be low and unseen when near
    tall_m: float = 1.2
    # where decay() leaves an occupied cell: above occupied_logodds by half a miss, so that one miss
    # clears it and one hit brings it back to well occupied
    decayed_occupied_logodds: float = 0.8
    robot_radius_m: float = ROBOT_RADIUS_M
    safety_margin_m: float = SAFETY_MARGIN_M

    @property
    def inflation_m(self) -> float:
        return self.robot_radius_m + self.safety_margin_m

    def holding(self, xy, margin_m: float) -> "GridConfig":
        """This config, or one with a larger grid if needed, so that every point xy (N, 2) of the start
        frame lies at least margin_m inside it. It grows by whole pairs of cells, so the cells keep
        their places (the same cell centres as the default grid, only more of them)."""
        n = int(round(self.size_m / self.resolution_m))
        need = 2.0 * (float(np.abs(np.asarray(xy, dtype=np.float64)).max(initial=0.0)) + margin_m) / self.resolution_m
        if need <= n or need * self.resolution_m > MAX_GRID_M:  # beyond any scene: left off the map (given up)
            return self
        n_big = n + 2 * int(np.ceil((need - n) / 2.0))
        return replace(self, size_m=n_big * self.resolution_m)


class OccupancyGrid:
    """Log-odds occupancy grid in the start frame (see the module docstring)."""

    def __init__(self, config: GridConfig | None = None) -> None:
        self.cfg = config or GridConfig()
        n = int(round(self.cfg.size_m / self.cfg.resolution_m))
        self.logodds = np.zeros((n, n), dtype=np.float32)
        half = (n - 1) / 2.0 * self.cfg.resolution_m
        self.origin_xy = np.array([-half, -half])
        self._inflated: np.ndarray | None = None  # cached until the next update
        self.free_seen = np.zeros((n, n), dtype=bool)  # cells once seen free (see the module docstring)
        self.static = np.zeros((n, n), dtype=bool)  # cells of a given map (mark_occupied): never cleared outside
        self.tall = np.zeros((n, n), dtype=bool)  # cells ever hit above cfg.tall_m (walls, people; not a bed)
        self._transient = np.zeros(0, dtype=np.int64)  # flat indices of moved-in cells on the map
        self._transient_hit_t = np.zeros(0, dtype=np.float64)  # their last hit, s
        self.last_transient_t = -np.inf  # sim time of the latest hit on a moved-in cell, s
        self._vacated = np.zeros(0, dtype=np.int64)  # flat indices of cells lately cleared by misses ...
        self._vacated_t = np.zeros(0, dtype=np.float64)  # ... and when, s
        # rows r0..r1, cols c0..c1 (half open) holding every cell ever given log-odds: a box that only
        # grows, so the known part is found in it instead of by scanning the whole grid (a 960 x 960 scan
        # cost ~5 ms a plan on the loaded VM)
        self._touched = [n, 0, n, 0]

    # -- coordinates --------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.logodds.shape

    def world_to_cell(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """Start-frame xy (..., 2) metres -> (row, col) int arrays (may be off the grid: see in_bounds)."""
        rc = np.rint((np.asarray(xy, dtype=np.float64) - self.origin_xy) / self.cfg.resolution_m).astype(np.int64)
        return rc[..., 1], rc[..., 0]

    def cell_to_world(self, rows, cols) -> np.ndarray:
        """Cell centres (..., 2) metres, start frame."""
        return np.stack([np.asarray(cols, dtype=np.float64), np.asarray(rows, dtype=np.float64)],
                        axis=-1) * self.cfg.resolution_m + self.origin_xy

    def in_bounds(self, rows, cols) -> np.ndarray:
        h, w = self.shape
        rows, cols = np.asarray(rows), np.asarray(cols)
        return (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)

    def _touch(self, rows: np.ndarray, cols: np.ndarray) -> None:
        """Grow the touched box to hold these cells (in-grid rows and cols)."""
        if len(rows):
            b = self._touched
            b[0], b[1] = min(b[0], int(rows.min())), max(b[1], int(rows.max()) + 1)
            b[2], b[3] = min(b[2], int(cols.min())), max(b[3], int(cols.max()) + 1)

    def known_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(low, high) start-frame metres: the centres of the extreme cells with non-zero log-odds (seen
        or given), or None when the map knows nothing; the same as scanning the whole grid."""
        r0, r1, c0, c1 = self._touched
        if r0 >= r1:
            return None
        known = self.logodds[r0:r1, c0:c1] != 0
        rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
        if not len(rows):
            return None
        return self.cell_to_world(r0 + rows[0], c0 + cols[0]), self.cell_to_world(r0 + rows[-1], c0 + cols[-1])

    # -- state --------------------------------------------------------------------------------
    @property
    def occupied(self) -> np.ndarray:
        """(H, W) bool: cells the map believes hold an obstacle."""
        return self.logodds > self.cfg.occupied_logodds

    def inflated(self) -> np.ndarray:
        """(H, W) bool: cells the robot's centre must not enter (an occupied cell's centre within the
        inflation radius of the cell's centre; off-grid counts as blocked by the callers)."""
        if self._inflated is None:
            self._inflated = self._inflate(self.occupied)
        return self._inflated

    def inflated_for_planning(self, xy, near_m: float) -> np.ndarray:
        """(H, W) bool like inflated(), but moved-in (people) cells farther than near_m from xy count
        as free: a person far down a corridor will have moved on by the time the robot gets there (as
        one walking away along it does), and the path is re-checked as they come near."""
        far = self._transient
        if len(far):
            r, c = self.world_to_cell(np.asarray(xy, dtype=np.float64))
            k = near_m / self.cfg.resolution_m
            far = far[(far // self.shape[1] - r) ** 2 + (far % self.shape[1] - c) ** 2 > k * k]
        if not len(far):
            return self.inflated()
        occ = self.occupied
        occ.reshape(-1)[far] = False  # a fresh array: the map is not changed
        return self._inflate(occ)

    def _inflate(self, occ: np.ndarray) -> np.ndarray:
        if not occ.any():
            return occ
        # Only the bounding box of occupied cells plus the radius can be blocked: the EDT on the whole
        # 960 x 960 grid costs ~40 ms, on the seen part a few ms.
        r_cells = self.cfg.inflation_m / self.cfg.resolution_m
        pad = int(np.ceil(r_cells)) + 1
        t0, t1, u0, u1 = self._touched  # occupied cells lie in the touched box: scan only that
        rows, cols = np.nonzero(occ[t0:t1, u0:u1])
        if not len(rows):
            return np.zeros_like(occ)
        rows, cols = rows + t0, cols + u0
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, occ.shape[0])
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, occ.shape[1])
        d = ndimage.distance_transform_edt(~occ[r0:r1, c0:c1])
        out = np.zeros_like(occ)
        out[r0:r1, c0:c1] = d <= r_cells
        return out

    def mark_occupied(self, xy) -> None:
        """Set the cells holding the points xy (N, 2) to fully occupied (tests and known maps)."""
        r, c = self.world_to_cell(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        ok = self.in_bounds(r, c)
        self.logodds[r[ok], c[ok]] = self.cfg.clamp_max
        self.static[r[ok], c[ok]] = True
        self._touch(r[ok], c[ok])
        self._inflated = None

    def clear_around(self, xy, radius_m: float) -> None:
        """Forget (log-odds 0) every cell within radius_m of xy: recovery after getting stuck, when the
        map near the robot may hold its own mistakes."""
        r, c = self.world_to_cell(np.asarray(xy, dtype=np.float64))
        k = int(np.ceil(radius_m / self.cfg.resolution_m))
        rr, cc = np.mgrid[r - k:r + k + 1, c - k:c + k + 1]
        inside = ((rr - r) ** 2 + (cc - c) ** 2 <= k * k) & self.in_bounds(rr, cc)
        self.logodds[rr[inside], cc[inside]] = 0.0
        self._inflated = None

    def clear_outside(self, xy, radius_m: float) -> None:
        """Forget every sensed cell farther than radius_m from xy (ROS's costmap clearing): after a failed
        plan, when pose error may have smeared old parts of the map across the way; what is near the
        robot (in view, and in its blind zone) and the cells of a given map (mark_occupied, like ROS's
        static layer) are kept."""
        r, c = self.world_to_cell(np.asarray(xy, dtype=np.float64))
        k = radius_m / self.cfg.resolution_m
        rows, cols = np.nonzero((self.logodds != 0) & ~self.static)
        far = (rows - r) ** 2 + (cols - c) ** 2 > k * k
        self.logodds[rows[far], cols[far]] = 0.0
        self.free_seen[rows[far], cols[far]] = False
        self._inflated = None

    def decay(self, factor: float) -> None:
        """Scale every log-odds by factor in [0, 1] (after a jump of the pose estimate the old map is
        misplaced by the jump: it is believed less, and what is seen from now on wins), but an occupied
        cell stays occupied, at `decayed_occupied_logodds`, until a ray sees through it: one miss then
        clears it. Scaling alone took every wall below occupied after two decays (3.5 x 0.3 x 0.3 = 0.32
        < 0.6), also those out of view and, for good, the low ones in the camera's blind zone (rays
        there never clear them, nothing re-marks them either); rgbd relocalized three times in 0.7 s
        on office s3 before its fall."""
        occ = self.occupied & ~self.static
        floor = np.minimum(self.logodds[occ], np.float32(self.cfg.decayed_occupied_logodds))
        self.logodds[~self.static] *= np.float32(factor)
        self.logodds[occ] = np.maximum(self.logodds[occ], floor)
        self.free_seen &= self.logodds <= self.cfg.free_seen_logodds
        self._inflated = None

    @property
    def transient_cells(self) -> int:
        """How many moved-in (people) cells the map holds now."""
        return int(len(self._transient))

    def transient_xy(self) -> np.ndarray:
        """(N, 2) start-frame centres (m) of the moved-in (people) cells on the map now."""
        return self.cell_to_world(self._transient // self.shape[1], self._transient % self.shape[1]).reshape(-1, 2)

    @property
    def people_on_map(self) -> bool:
        """Enough moved-in cells on the map now to be someone (people_min_cells)."""
        return len(self._transient) >= self.cfg.people_min_cells

    def blocked_at(self, xy, inflated: np.ndarray | None = None) -> np.ndarray:
        """True where the robot's centre at xy (..., 2) would be inside the inflated map (or the given
        `inflated` array, e.g. inflated_for_planning's) or off the grid."""
        r, c = self.world_to_cell(xy)
        ok = self.in_bounds(r, c)
        out = np.ones(np.shape(r), dtype=bool)
        inf = self.inflated() if inflated is None else inflated
        out[ok] = inf[r[ok], c[ok]]
        return out

    # -- update -------------------------------------------------------------------------------
    def integrate_depth(self, depth_m: np.ndarray, K: CameraIntrinsics, pose: Pose2D, camera_height_m: float,
                        t: float | None = None) -> None:
        """Fold one depth image into the map.

        depth_m: (H, W) float planar z-depth in metres, 0 = no return. K: its intrinsics (pixels).
        pose: the camera's 2-D pose in the start frame (x, y m, yaw rad of its optical axis).
        camera_height_m: the optical centre's height above the floor, m.
        t: sim time, s; with it, moved-in cells are tracked and forgotten (see the module docstring).
        """
        cfg = self.cfg
        step = cfg.pixel_step
        z = np.asarray(depth_m, dtype=np.float32)[::step, ::step]
        v, u = np.mgrid[0:z.shape[0], 0:z.shape[1]]
        u = (u * step).astype(np.float32)
        v = (v * step).astype(np.float32)
        valid = (z > cfg.min_range_m) & np.isfinite(z)
        x_cam = (u - K.cx) / K.fx * z  # optical x: right
        y_cam = (v - K.cy) / K.fy * z  # optical y: down
        height = camera_height_m - y_cam
        fwd, left = z, -x_cam
        rng2d = np.hypot(fwd, left)
        in_band = valid & (height > cfg.band_min_m) & (height < cfg.band_max_m) & (rng2d < cfg.max_range_m)

        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        wx = pose.x + c * fwd - s * left
        wy = pose.y + s * fwd + c * left

        # Misses: one 2-D ray per image column, to its nearest band hit or its farthest return.
        hit_rng = np.where(in_band, rng2d, np.inf).min(axis=0)
        seen_rng = np.where(valid, np.minimum(rng2d, cfg.max_range_m), 0.0).max(axis=0)
        ray_len = np.where(np.isfinite(hit_rng), hit_rng - cfg.resolution_m, seen_rng)
        col_left = -((u[0] - K.cx) / K.fx)  # left / forward of each column's ray
        ang = np.arctan2(col_left, 1.0) + pose.yaw
        n_samp = int(np.ceil(cfg.max_range_m / (0.5 * cfg.resolution_m)))
        ts = (np.arange(n_samp, dtype=np.float32) + 0.5) * (0.5 * cfg.resolution_m)
        along = ts[None, :] < ray_len[:, None]
        mx = pose.x + np.cos(ang)[:, None] * ts[None, :]
        my = pose.y + np.sin(ang)[:, None] * ts[None, :]
        hits = self._cells(wx[in_band], wy[in_band])
        misses = self._cells(mx[along], my[along])
        # Nearer than where the lowest image row meets the band's bottom, a ray only shows that nothing
        # tall stands there: a bed or a table below the view is not seen. Occupied cells there that were
        # never hit above tall_m keep their log-odds (rays over a bed cleared it and the walker stepped
        # into the blanket and fell: apartment s2 --dynamic 3); tall ones (walls, people) would be seen.
        flat = self.logodds.reshape(-1)
        high = in_band & (height > cfg.tall_m)
        self.tall.reshape(-1)[self._cells(wx[high], wy[high])] = True
        blind_m = (camera_height_m - cfg.band_min_m) * K.fy / max(K.height - 1 - K.cy, 1e-9)
        near = self._cells(mx[along & (ts[None, :] < blind_m)], my[along & (ts[None, :] < blind_m)])
        keep = near[(flat[near] > cfg.occupied_logodds) & ~self.tall.reshape(-1)[near]]
        misses = misses[~np.isin(misses, keep, assume_unique=True)]
        # A ray that grazes a wall passes through cells that neighbouring columns hit in this very frame:
        # those cells and their 4-neighbours take no miss (it opened walls seen edge-on, and the planner
        # then routed through them).
        w = self.shape[1]
        guard = np.unique(np.concatenate([hits, hits - 1, hits + 1, hits - w, hits + w]))
        misses = misses[~np.isin(misses, guard, assume_unique=True)]
        was_occupied = misses[flat[misses] > cfg.occupied_logodds]
        flat[misses] += np.float32(cfg.miss_logodds)
        flat[hits] += np.float32(cfg.hit_logodds)
        for cells in (hits, misses):  # sorted (np.unique, then a subset): the ends bound the rows
            if len(cells):
                self._touch(cells[[0, -1]] // w, cells % w)
        np.clip(self.logodds, cfg.clamp_min, cfg.clamp_max, out=self.logodds)
        if t is not None:
            vacated = was_occupied[flat[was_occupied] <= cfg.occupied_logodds]
            self._track_transient(hits, misses, vacated, float(t), np.array([pose.x, pose.y]))
        self._inflated = None

    def _track_transient(self, hits: np.ndarray, misses: np.ndarray, vacated: np.ndarray, t: float,
                         cam_xy: np.ndarray) -> None:
        """Note this frame's hits on cells once seen free or next to cells just vacated, forget moved-in
        cells not hit for a while. vacated: cells this frame's misses took from occupied to not."""
        seen = self.free_seen.reshape(-1)
        moved_in = hits[seen[hits]]
        if len(moved_in) >= self.cfg.people_min_cells:
            self.last_transient_t = t
        moved_in = np.union1d(moved_in, self._next_to_vacated(hits, vacated, t))
        cells = np.concatenate([self._transient, moved_in])
        hit_t = np.concatenate([self._transient_hit_t, np.full(len(moved_in), t)])
        cells, first = np.unique(cells[::-1], return_index=True)  # the newest time of a cell listed twice
        hit_t = hit_t[::-1][first]
        hit_t[np.isin(cells, hits, assume_unique=True)] = t  # hit again this frame
        flat = self.logodds.reshape(-1)
        gone = flat[cells] <= self.cfg.occupied_logodds  # cleared by misses: no longer on the map
        old = t - hit_t > self.cfg.transient_forget_s
        if old.any():
            xy = self.cell_to_world(cells // self.shape[1], cells % self.shape[1])
            old &= np.linalg.norm(xy - cam_xy, axis=1) > self.cfg.transient_keep_m
        flat[cells[old]] = 0.0
        keep = ~(gone | old)
        self._transient, self._transient_hit_t = cells[keep], hit_t[keep]
        seen[misses] |= flat[misses] <= self.cfg.free_seen_logodds

    def _next_to_vacated(self, hits: np.ndarray, vacated: np.ndarray, t: float) -> np.ndarray:
        """This frame's hits within person_reach_m of a cell vacated in the last `vacated_keep_s` (something
        left it: a person's body moves on from the cells it held into the next ones), on cells not yet
        occupied before this frame and not given (mark_occupied)."""
        cfg = self.cfg
        self._vacated = np.concatenate([self._vacated[self._vacated_t >= t - cfg.vacated_keep_s], vacated])
        self._vacated_t = np.concatenate([self._vacated_t[self._vacated_t >= t - cfg.vacated_keep_s],
                                          np.full(len(vacated), t)])
        if len(self._vacated) < cfg.people_min_cells or not len(hits):
            return hits[:0]
        flat, w = self.logodds.reshape(-1), self.shape[1]
        cand = hits[(flat[hits] <= cfg.hit_logodds + 1e-6) & ~self.static.reshape(-1)[hits]]
        if not len(cand):
            return cand
        k2 = (cfg.person_reach_m / cfg.resolution_m) ** 2
        vr, vc = self._vacated // w, self._vacated % w
        d2 = (cand[:, None] // w - vr[None, :]) ** 2 + (cand[:, None] % w - vc[None, :]) ** 2
        return cand[d2.min(axis=1) <= k2]

    def _cells(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Unique flat indices of the in-grid cells holding the points: one update per cell per frame,
        however many samples fell in it."""
        r, c = self.world_to_cell(np.stack([x, y], axis=-1))
        ok = self.in_bounds(r, c)
        return np.unique(r[ok] * self.shape[1] + c[ok])
