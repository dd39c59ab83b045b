"""Tours, goals and starts sampled on a free-space map: pure functions of the map and a generator.

A tour is a closed walk from the start through a chain of seeded waypoints and back, routed along the
middle of doors and aisles, smoothed for a walker that turns at most ~0.6 rad/s at 0.45 m/s, and
checked collision-free at the requested clearance (walls and furniture alike).
"""

from __future__ import annotations

import numpy as np

from .free_space import FreeSpaceMap

WAYPOINT_SPACING_M = 0.3
LEG_RANGE_M = (3.0, 14.0)
ROUNDABOUT_R_M = 0.8  # 0.45 m/s on this circle is 0.56 rad/s of turning


def choose_start(fm: FreeSpaceMap, rng: np.random.Generator, clearance_m: float = 0.6,
                 route_clearance_m: float = 0.45) -> tuple[float, float, float]:
    """(x, y, yaw): a random cell with >= clearance_m, inside the largest region connected at
    route_clearance_m, facing the direction with the longest free view (not a wall)."""
    from scipy import ndimage

    trav = fm.traversable(route_clearance_m)
    labels, n = ndimage.label(trav, structure=np.ones((3, 3), bool))
    if n == 0:
        raise ValueError("scene has no free space at the route clearance; cannot place a start")
    biggest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    clr = fm.clearance_map()
    want = (labels == biggest) & (clr >= max(clearance_m + 0.2, 0.8))
    if not want.any():
        want = (labels == biggest) & (clr >= clearance_m)
    if not want.any():
        raise ValueError(f"scene has no cell with {clearance_m} m clearance for the start")
    cells = np.argwhere(want)
    r, c = cells[int(rng.integers(len(cells)))]
    xy = fm.cell_to_world(np.array([r, c]))
    yaws = np.linspace(-np.pi, np.pi, 32, endpoint=False)
    free_len = np.array([_ray_length(fm, xy, a, route_clearance_m) for a in yaws])
    yaw = float(yaws[int(np.argmax(free_len))])
    return float(xy[0]), float(xy[1]), yaw


def _ray_length(fm: FreeSpaceMap, xy: np.ndarray, yaw: float, clearance_m: float, max_m: float = 15.0) -> float:
    s = np.arange(0.0, max_m, fm.resolution_m)
    pts = xy[None, :] + s[:, None] * np.array([np.cos(yaw), np.sin(yaw)])[None, :]
    ok = fm.is_free(pts, clearance_m)
    bad = np.flatnonzero(~ok)
    return float(s[bad[0]]) if len(bad) else max_m


def _direction(path: np.ndarray, from_end: bool, span_m: float = 1.0) -> np.ndarray:
    """Unit direction of the first (or last) span_m of a path."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if from_end:
        path, seg = path[::-1], seg[::-1]
    acc = np.concatenate([[0.0], np.cumsum(seg)])
    j = int(np.searchsorted(acc, span_m))
    j = min(max(j, 1), len(path) - 1)
    d = path[j] - path[0]
    if from_end:
        d = -d
    n = np.linalg.norm(d)
    return d / n if n > 0 else np.array([1.0, 0.0])


def path_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def sample_tour(fm: FreeSpaceMap, start_xy, length_m: float, rng: np.random.Generator, clearance_m: float = 0.45) -> np.ndarray:
    """(M, 2) world waypoints every ~0.3 m, from start_xy back to start_xy, about length_m long.

    Legs go to random waypoints 3-14 m away (geodesically); among candidates the one needing the
    smallest turn where the legs meet is preferred, and unvisited places over visited ones, so the
    tour explores and avoids hairpins. Raises ValueError when the start is not free at clearance_m."""
    start = np.asarray(start_xy, dtype=np.float64)[:2]
    if not fm.is_free(start, clearance_m):
        raise ValueError(f"tour start {start} is not free at {clearance_m} m clearance")
    if length_m <= 0:
        raise ValueError(f"tour length must be positive, got {length_m} m")
    prefer = clearance_m + 0.5
    reach = fm.reachable_mask(start, clearance_m)
    clr = fm.clearance_map()
    # Waypoints where a roundabout fits, so the tour can turn back there without a hairpin.
    pool = np.argwhere(reach & (clr >= clearance_m + ROUNDABOUT_R_M + 0.05))
    if len(pool) < 1500:  # too few such places (< ~4 m^2) to make a varied tour of
        pool = np.argwhere(reach & (clr >= clearance_m + 0.15))
    if len(pool) < 10:
        pool = np.argwhere(reach)
    visits = np.zeros(fm.free.shape, np.float32)
    legs: list[np.ndarray] = []
    here, heading, total = start, None, 0.0
    # Routes follow the wall-shy graph (pred); lengths are budgeted with plain geodesic metres.
    _, home_pred = fm._dijkstra(start, clearance_m, None, prefer)
    home_dist = fm.distance_field(start, clearance_m)
    for _ in range(200):
        _, pred = fm._dijkstra(here, clearance_m, None, prefer)
        dist = fm.distance_field(here, clearance_m)
        remaining = length_m - total
        cand = pool
        d = dist[cand[:, 0], cand[:, 1]]
        back = home_dist[cand[:, 0], cand[:, 1]]
        if total > 0 and home_dist[fm.world_to_cell(here)] >= remaining - 1.5:
            break  # going home now makes up the length
        ok = np.isfinite(d) & (d >= LEG_RANGE_M[0]) & (d <= LEG_RANGE_M[1])
        # The leg and the way home should not overshoot what is left of the length.
        ok &= d + back <= remaining + 1.5
        if not ok.any():
            ok = np.isfinite(d) & (d >= 1.0) & (d + back <= remaining + 3.0)
        if not ok.any():
            break
        best, best_score = None, np.inf
        idx = np.flatnonzero(ok)
        for i in idx[rng.permutation(len(idx))[:40]]:
            goal = fm.cell_to_world(cand[i])
            leg = fm.trace(pred, here, goal)
            turn = 0.0 if heading is None else float(np.arccos(np.clip(heading @ _direction(leg, False), -1, 1)))
            r, c = fm.world_to_cell(leg)
            seen = float(visits[r, c].mean())
            # Open goals leave room to turn back on a roundabout instead of a hairpin.
            cramped = max(0.0, clearance_m + ROUNDABOUT_R_M + 0.05 - float(clr[cand[i][0], cand[i][1]]))
            score = 3.0 * turn + 1.5 * seen + 4.0 * cramped + rng.uniform(0.0, 0.5)
            if score < best_score:
                best, best_score = leg, score
        legs.append(best)
        total += path_length(best)
        r, c = fm.world_to_cell(best)
        visits[r, c] = 1.0
        from scipy import ndimage  # widen the visited trail so parallel passes count as seen

        visits = ndimage.maximum_filter(visits, size=int(1.0 / fm.resolution_m))
        heading = _direction(best, True)
        here = best[-1]
    home = fm.trace(home_pred, start, here)[::-1] if legs else np.array([start])
    if legs:
        # Prefer coming home by a way not yet walked (round a loop rather than back along the way
        # out: better for loop closure, and no turn-back), if it still fits the length.
        _, pred_new = fm._dijkstra(here, clearance_m, None, prefer, cell_cost=1.0 + 4.0 * visits)
        fresh = fm.trace(pred_new, here, start)
        if total + path_length(fresh) <= length_m + 3.0:
            home = fresh
    legs.append(home)
    dense = legs[0]
    for leg in legs[1:]:
        dense = _join(fm, dense, leg, clearance_m)
    smooth = relax_path(fm, dense, clearance_m)
    return resample(fm, smooth, WAYPOINT_SPACING_M, clearance_m)


def _join(fm: FreeSpaceMap, a: np.ndarray, b: np.ndarray, clearance_m: float) -> np.ndarray:
    """Concatenate leg a (ending at P) and leg b (starting at P). Where they meet at a hairpin or a
    sharp turn (> ~90 deg) and there is room, go round P on a circle instead (a roundabout), the long
    way: a walker then keeps turning at v / R instead of stopping to turn on the spot."""
    P = a[-1]
    if len(a) < 3 or len(b) < 3:
        return np.concatenate([a, b[1:]])
    turn = float(np.arccos(np.clip(_direction(a, True) @ _direction(b, False), -1.0, 1.0)))
    radius = min(ROUNDABOUT_R_M, float(fm.clearance_map()[fm.world_to_cell(P)]) - clearance_m - 0.05)
    if turn < 1.6 or radius < 0.5:
        return np.concatenate([a, b[1:]])
    ia = int(np.flatnonzero(np.linalg.norm(a - P, axis=1) >= radius)[-1]) if np.any(np.linalg.norm(a - P, axis=1) >= radius) else None
    ib = int(np.flatnonzero(np.linalg.norm(b - P, axis=1) >= radius)[0]) if np.any(np.linalg.norm(b - P, axis=1) >= radius) else None
    if ia is None or ib is None:
        return np.concatenate([a, b[1:]])
    A, B = a[ia] - P, b[ib] - P
    ta, tb = np.arctan2(A[1], A[0]), np.arctan2(B[1], B[0])
    short = (tb - ta + np.pi) % (2 * np.pi) - np.pi  # signed short sweep from A to B
    long_ = short - np.sign(short if short != 0 else 1.0) * 2 * np.pi
    n = max(8, int(abs(long_) * radius / fm.resolution_m))
    ang = ta + np.linspace(0.0, long_, n)
    arc = P + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    if not np.all(fm.is_free(arc, clearance_m)):
        return np.concatenate([a, b[1:]])
    return np.concatenate([a[: ia + 1], arc, b[ib:]])


def relax_path(fm: FreeSpaceMap, path: np.ndarray, clearance_m: float, iters: int = 800, alpha: float = 0.5) -> np.ndarray:
    """Laplacian smoothing with fixed ends: each point moves toward its neighbours' midpoint unless that
    would bring it within clearance_m (+3 cm) of an obstacle. Rounds grid zigzags and corners (~1 m radius)."""
    p = _densify(path, fm.resolution_m)
    for _ in range(iters):
        mid = 0.5 * (p[:-2] + p[2:])
        trial = p[1:-1] + alpha * (mid - p[1:-1])
        # A small margin so chords between resampled waypoints keep the clearance too.
        ok = fm.is_free(trial, clearance_m + 0.03)
        p[1:-1][ok] = trial[ok]
    return p


def _densify(path: np.ndarray, step: float) -> np.ndarray:
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.extend(a + t * (b - a))
    return np.array(out, dtype=np.float64)


def resample(fm: FreeSpaceMap, path: np.ndarray, spacing_m: float, clearance_m: float) -> np.ndarray:
    """Points every spacing_m along the path (ends kept); falls back to halving the spacing where a
    chord between resampled points would leave clearance."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    acc = np.concatenate([[0.0], np.cumsum(seg)])
    total = acc[-1]
    if total == 0:
        return path[:1].copy()
    n = max(1, int(round(total / spacing_m)))
    s = np.linspace(0.0, total, n + 1)
    pts = np.stack([np.interp(s, acc, path[:, 0]), np.interp(s, acc, path[:, 1])], axis=1)
    if spacing_m > 0.1 and not segments_free(fm, pts, clearance_m):
        return resample(fm, path, spacing_m / 2, clearance_m)
    return pts


def segments_free(fm: FreeSpaceMap, pts: np.ndarray, clearance_m: float, step: float = 0.025) -> bool:
    """True when every straight segment of the polyline keeps clearance_m (checked every `step` m)."""
    dense = _densify(pts, step)
    return bool(np.all(fm.is_free(dense, clearance_m)))


def turn_rates(path: np.ndarray, speed_mps: float = 0.45, window_m: float = 1.0) -> np.ndarray:
    """Yaw rate (rad/s) a walker at speed_mps needs along the path, heading change over window_m."""
    d = np.diff(path, axis=0)
    seg = np.linalg.norm(d, axis=1)
    keep = seg > 1e-9
    d, seg = d[keep], seg[keep]
    yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    acc = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    j = np.searchsorted(acc, acc + window_m)
    j = np.minimum(j, len(yaw) - 1)
    span = np.maximum(acc[j] - acc, 1e-9)
    return np.abs(yaw[j] - yaw) / span * speed_mps
