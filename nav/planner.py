"""Global planning with OMPL on the inflated occupancy grid: a 2-D path for the base's centre.

State space: R^2 (x, y metres in the start frame) bounded by the grid; a state is valid when its cell is
not blocked in the inflated grid. Heading is the trajectory's business (nav/trajectory.py).

Reproducibility (FACTS.md): OMPL's random stream is seeded once per process (`seed_ompl`) and every
planner stops on a count of termination checks, not on wall-clock time, so the same seed in a fresh
process gives the same path. PRM* is the exception: it grows its roadmap in a thread on wall-clock
time, so its paths are not bit-reproducible. Discrete motion checks can clip grid corners, so the
simplified path is re-checked cell by cell (`path_is_free`) and refused if it crosses a blocked cell.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from harness.metrics.navigation import path_length_m

PLANNERS = ("rrtconnect", "rrtstar", "informedrrtstar", "bitstar", "prmstar")
DEFAULT_PLANNER = "rrtconnect"

_SEEDED: list[int] = []  # the seed OMPL was given in this process, if any


class PlanningError(ValueError):
    """A start or goal the planner cannot use (inside an obstacle, off the map): the caller's mistake."""


@dataclass(frozen=True)
class PlannerConfig:
    name: str = DEFAULT_PLANNER
    # Termination checks before giving up: RRT-Connect finds 20 m paths in a few hundred; the
    # asymptotically optimal planners use the whole budget to improve theirs.
    max_iterations: int = 4000
    optimal_iterations: int = 1500  # rrtstar / informedrrtstar / bitstar: iterations spent improving
    # RRT-Connect's first solution takes a random way round each obstacle; replanning every few frames
    # then switched between ways (SPL lost to the zig-zag). Solving `tries` times and keeping the
    # shortest checked path picks the short way round nearly every time, so replans keep the route (on the
    # test grid one solve in four takes the long way; with 4 tries, about 1 plan in 250).
    tries: int = 4
    range_m: float = 1.5  # RRT step
    goal_tolerance_m: float = 0.05
    prm_seconds: float = 0.08  # PRM*'s wall-clock budget

    def __post_init__(self) -> None:
        if self.name not in PLANNERS:
            raise ValueError(f"unknown planner {self.name!r}; valid: {', '.join(PLANNERS)}")


@dataclass
class PlanResult:
    """path_xy (N, 2) metres start frame, or None; reason says why not; plan_ms wall time of the call."""

    path_xy: np.ndarray | None
    reason: str
    plan_ms: float


def seed_ompl(seed: int) -> None:
    """Seed OMPL's random stream, once per process (OMPL ignores later seeds for streams already made)."""
    from ompl import util as ou

    if _SEEDED:
        return
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)  # OMPL refuses 0
    _SEEDED.append(int(seed))
    try:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
    except AttributeError:  # older bindings: leave OMPL's default log level
        pass


def path_is_free(blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float, path_xy: np.ndarray,
                 exact: bool = True) -> bool:
    """True when no cell that the polyline path_xy (N, 2) crosses is blocked (or off the grid).

    exact: every cell a segment passes through is checked (a check sampled every quarter cell, exact=False,
    lets a segment clip a blocked cell's corner by up to a centimetre between two samples)."""
    path = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    origin = np.asarray(origin_xy, dtype=np.float64)
    if exact:
        pts = np.concatenate([path] + [_inside_crossed_cells(a, b, origin, resolution_m)
                                       for a, b in zip(path[:-1], path[1:])])
    else:
        pts = densify(path, 0.25 * resolution_m)
    rc = np.rint((pts - origin) / resolution_m).astype(np.int64)
    r, c = rc[:, 1], rc[:, 0]
    h, w = blocked.shape
    if np.any((r < 0) | (r >= h) | (c < 0) | (c >= w)):
        return False
    return not bool(blocked[r, c].any())


def _inside_crossed_cells(a: np.ndarray, b: np.ndarray, origin: np.ndarray, res: float) -> np.ndarray:
    """(M, 2) one point strictly inside each cell the segment a -> b passes through: the midpoints between
    the parameters where it crosses cell boundaries (at origin + (k + 1/2) res on either axis)."""
    d = b - a
    ts = [np.array([0.0, 1.0])]
    for ax in (0, 1):
        if abs(d[ax]) > 1e-12:
            lo, hi = sorted((a[ax], b[ax]))
            ks = np.arange(math.ceil((lo - origin[ax]) / res - 0.5), math.floor((hi - origin[ax]) / res - 0.5) + 1)
            ts.append((origin[ax] + (ks + 0.5) * res - a[ax]) / d[ax])
    t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
    mid = 0.5 * (t[:-1] + t[1:])
    return a + mid[:, None] * d


def shortcut(blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float, path_xy: np.ndarray,
             step_m: float = 0.2, passes: int = 2) -> np.ndarray:
    """String pulling on the grid: walk the path densified every step_m metres and, from each kept point,
    jump to the farthest point ahead reached by a free straight line; `passes` times (each pass pulls
    the corners of the previous one tighter). Jumping between points along the segments, not only
    between the planner's vertices, takes the path close to the taut one round the same obstacles
    (vertex-only jumps left RRT-Connect's paths 13 % longer than the optimum on the test grid).
    Deterministic; the result is free wherever the input was."""
    out = np.asarray(path_xy, dtype=np.float64)
    for _ in range(passes):
        pts = densify(out, step_m)
        kept, i = [pts[0]], 0
        while i < len(pts) - 1:
            j = _farthest_visible(blocked, origin_xy, resolution_m, pts, i)
            kept.append(pts[j])
            i = j
        out = _drop_collinear(np.array(kept))
    return out


def _farthest_visible(blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float, pts: np.ndarray, i: int) -> int:
    """An index j > i with a free straight line pts[i] -> pts[j], as far along as a galloping then
    bisecting search finds (a few line checks instead of one per point; i + 1 when nothing farther is)."""
    free = lambda j: path_is_free(blocked, origin_xy, resolution_m, pts[[i, j]])  # noqa: E731
    good, step = i + 1, 1
    while good + step < len(pts) and free(good + step):
        good += step
        step *= 2
    bad = min(good + step, len(pts))  # first index known (or assumed, past the end) not visible
    while bad - good > 1:
        mid = (good + bad) // 2
        good, bad = (mid, bad) if free(mid) else (good, mid)
    return good


def _drop_collinear(path: np.ndarray, tol_m: float = 1e-3) -> np.ndarray:
    """The polyline without vertices that lie on the straight line between their neighbours."""
    if len(path) < 3:
        return path
    keep = [0]
    for i in range(1, len(path) - 1):
        a, b, c = path[keep[-1]], path[i], path[i + 1]
        ab, ac = b - a, c - a
        n = np.linalg.norm(ac)
        if n < 1e-9 or abs(ab[0] * ac[1] - ab[1] * ac[0]) / n > tol_m:
            keep.append(i)
    keep.append(len(path) - 1)
    return path[keep]


def densify(path_xy: np.ndarray, step_m: float) -> np.ndarray:
    """The polyline's vertices plus points every step_m metres along each segment."""
    path = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    if len(path) < 2:
        return path
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step_m)))
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.concatenate(out)


class GridPlanner:
    """OMPL on one blocked-cell grid (rows = y, cols = x). `plan(start, goal)` -> PlanResult."""

    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.cfg = config or PlannerConfig()

    def plan(self, blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float, start_xy, goal_xy,
             bounds_xy: tuple[np.ndarray, np.ndarray] | None = None) -> PlanResult:
        """A collision-free path from start_xy to goal_xy (metres, start frame) on `blocked`.

        bounds_xy: (low (2,), high (2,)) metres to sample in (default the whole grid): the navigator
        passes the seen part of the map plus a margin, which keeps RRT from exploring empty unknown space.

        Raises PlanningError when the start or the goal is blocked or off the grid (say which);
        returns a PlanResult with path None and a reason when no path was found in the budget."""
        from ompl import base as ob
        from ompl import geometric as og

        t0 = time.perf_counter()
        blocked = np.asarray(blocked, dtype=bool)
        origin = np.asarray(origin_xy, dtype=np.float64)
        h, w = blocked.shape
        res = float(resolution_m)

        def cell_blocked(x: float, y: float) -> bool:
            c = int(round((x - origin[0]) / res))
            r = int(round((y - origin[1]) / res))
            return not (0 <= r < h and 0 <= c < w) or bool(blocked[r, c])

        start = np.asarray(start_xy, dtype=np.float64).reshape(2)
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        if cell_blocked(*start):
            raise PlanningError(f"start {start.round(2).tolist()} m is inside an obstacle (inflated) or off the map")
        if cell_blocked(*goal):
            raise PlanningError(f"goal {goal.round(2).tolist()} m is inside an obstacle (inflated) or off the map")
        if path_is_free(blocked, origin, res, np.stack([start, goal])):
            return PlanResult(np.stack([start, goal]), "straight line", 1e3 * (time.perf_counter() - t0))

        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        lo, hi = origin.copy(), origin + np.array([w - 1, h - 1]) * res
        if bounds_xy is not None:
            lo = np.maximum(lo, np.minimum(np.minimum(bounds_xy[0], start), goal))
            hi = np.minimum(hi, np.maximum(np.maximum(bounds_xy[1], start), goal))
        bounds.setLow(0, lo[0]), bounds.setHigh(0, hi[0])
        bounds.setLow(1, lo[1]), bounds.setHigh(1, hi[1])
        space.setBounds(bounds)
        cap = self.cfg.max_iterations if self.cfg.name == "rrtconnect" else self.cfg.optimal_iterations
        # The checker first sees the blocked cells grown by one cell (8-neighbours): a motion sampled every
        # 2 cells then cannot clip a corner of the real grid between its samples (next to the start and goal
        # the cells stay as they are, so both stay valid), and the path keeps a cell of clearance, so a
        # wall that grows by a cell as more of it comes into view does not invalidate it (hysteresis).
        # Where the grown cells close a narrow passage, the real grid, checked every quarter cell.
        # A grid whose free cells do not join the start to the goal (8-connected, inside the sampling box)
        # has no path: OMPL would spend its whole budget finding none (a closed door, a person in a 1.1 m
        # corridor cost 4000 iterations on the grown cells, then 4000 more at four times the resolution).
        best, found, connected = None, False, False
        for grown in (True, False):
            if grown:
                check, c0, r0 = _dilated_crop(blocked, origin, res, lo, hi, start, goal)
            else:
                check, c0, r0 = blocked, 0, 0
            if not _connected(check, c0, r0, origin, res, lo, hi, start, goal):
                continue
            connected = True
            # Motions on the grown cells are checked every 2 cells: every point of a motion then lies within
            # one cell of a checked state, in a cell next to it, which the growing kept free on the real grid.
            # On the real grid (a narrow passage the grown cells close): every quarter cell, as the path is.
            best, found = self._search(og, ob, space, check, c0, r0, origin, res, cap, start, goal, blocked,
                                       2.0 if grown else 0.25)
            if best is not None:
                break
        ms = 1e3 * (time.perf_counter() - t0)
        if best is not None:
            return PlanResult(best, "ok", ms)
        if not connected:
            return PlanResult(None, "no path: no free cells join the start to the goal on the map", ms)
        if not found:
            budget = f"{self.cfg.prm_seconds:g} s" if self.cfg.name == "prmstar" else f"{cap} planner iterations"
            return PlanResult(None, f"no path found in {budget} ({self.cfg.name})", ms)
        # Discrete motion checks clipped a grid corner on every solution.
        return PlanResult(None, "path crosses a blocked cell in the cell-by-cell re-check", ms)

    def _search(self, og, ob, space, check, c0, r0, origin, res, cap, start, goal, blocked, step_cells):
        """OMPL on the checker grid `check` (its cell (0, 0) is the grid's (r0, c0)), `tries` counted
        solves for RRT-Connect: (the shortest re-checked path or None, whether any solve found a path)."""
        ch, cw = check.shape

        inv, ox, oy = 1.0 / res, origin[0] + (c0 - 0.5) * res, origin[1] + (r0 - 0.5) * res
        # one byte a cell: indexing bytes is as cheap as nested lists in Python, and making it costs
        # microseconds where tolist() cost ~10 ms on a large grid
        cells = np.ascontiguousarray(check, dtype=np.uint8).tobytes()

        def state_valid(s) -> bool:  # the planner's hot loop (a Python call per state)
            c = (s[0] - ox) * inv  # + 0.5 cell folded into ox, oy: floor = nearest cell
            r = (s[1] - oy) * inv
            return 0.0 <= r < ch and 0.0 <= c < cw and not cells[int(r) * cw + int(c)]

        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(state_valid)
        # Motion checks every step_cells cells (the validity checker is a Python call, the main cost).
        si.setStateValidityCheckingResolution(step_cells * res / max(space.getMaximumExtent(), 1e-9))
        si.setup()
        pdef = ob.ProblemDefinition(si)
        s, g = space.allocState(), space.allocState()
        s[0], s[1], g[0], g[1] = start[0], start[1], goal[0], goal[1]
        pdef.setStartAndGoalStates(s, g, self.cfg.goal_tolerance_m)
        planner = self._make(og, ob, si, pdef)
        planner.setProblemDefinition(pdef)
        planner.setup()
        # the optimal ones improve their own path: a second solve only when the first one's path clipped a cell
        optimal = self.cfg.name != "rrtconnect"
        tries = 2 if optimal else self.cfg.tries
        best, found = None, False
        for k in range(tries):
            if k:
                planner.clear()
                pdef.clearSolutionPaths()
            xy = self._solve_once(og, ob, si, pdef, planner, cap, start, goal, blocked, origin, res)
            if xy is False:  # nothing in the whole budget: more tries would only spend it again
                break
            found = True
            if xy is not None and (best is None or path_length_m(xy) < path_length_m(best)):
                best = xy
            if best is not None and (optimal or path_length_m(best) <= 1.02 * float(np.linalg.norm(goal - start))):
                break  # as short as the straight line allows (or an optimal planner's): another try cannot do better
        if best is not None:  # string-pulled on the checker grid, so it keeps the checker's clearance
            pulled = shortcut(check, origin + np.array([c0, r0]) * res, res, best)
            best = pulled if path_is_free(blocked, origin, res, pulled) else best
        return best, found

    def _solve_once(self, og, ob, si, pdef, planner, cap, start, goal, blocked, origin, res):
        """One counted solve: the simplified, re-checked path; None if every candidate clips a blocked
        cell; False if the planner found nothing in `cap` iterations."""
        checks = [0]

        def stop() -> bool:  # counted, so the same seed stops at the same place (not PRM*)
            checks[0] += 1
            return checks[0] > cap

        ptc = ob.PlannerTerminationCondition(stop)
        if self.cfg.name == "prmstar":
            # PRM* checks its termination condition from a second thread (OMPL's PRM::checkForSolution): a
            # Python callable there waits for the GIL that the solving thread holds, and the episode hung
            # (found by bench_nav --offline on apartment s2). Only a C++ condition, wall-clock time: not
            # reproducible, as the module docstring says.
            ptc = ob.timedPlannerTerminationCondition(self.cfg.prm_seconds)
        planner.solve(ptc)
        if not pdef.hasExactSolution():
            return False
        path = pdef.getSolutionPath()
        raw = _states_xy(path, start, goal)
        simplifier = og.PathSimplifier(si)
        simplifier.reduceVertices(path)
        simplifier.ropeShortcutPath(path)
        candidates = (_states_xy(path, start, goal), raw)  # simplified first; the raw path if it clips
        for exact in (True, False):  # a path that grazes a corner between quarter-cell samples only if no other
            for xy in candidates:
                if path_is_free(blocked, origin, res, xy, exact=exact):
                    return xy
        return None

    def _make(self, og, ob, si, pdef):
        name = self.cfg.name
        if name == "rrtconnect":
            p = og.RRTConnect(si)
            p.setRange(self.cfg.range_m)
            return p
        # The optimal planners: minimise path length and keep improving for the iteration budget.
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        if name == "rrtstar":
            p = og.RRTstar(si)
            p.setRange(self.cfg.range_m)
        elif name == "informedrrtstar":
            p = og.InformedRRTstar(si)
            p.setRange(self.cfg.range_m)
        elif name == "bitstar":
            p = og.BITstar(si)
            p.setSamplesPerBatch(200)
        else:  # prmstar: roadmap grown on wall-clock time in a thread: not bit-reproducible
            p = og.PRMstar(si)
        return p


def _dilated_crop(blocked: np.ndarray, origin: np.ndarray, res: float, lo: np.ndarray, hi: np.ndarray,
                  start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, int, int]:
    """(the blocked cells inside the sampling bounds grown by one cell, first col, first row): a point
    within half a cell of a free sample then lies in a free cell of `blocked`. Within two cells of the
    start and the goal the cells are the original ones."""
    h, w = blocked.shape
    c0, r0 = (np.floor((lo - origin) / res).astype(int) - 2).clip(0)
    c1, r1 = np.ceil((hi - origin) / res).astype(int) + 3
    c1, r1 = min(c1, w), min(r1, h)
    crop = blocked[r0:r1, c0:c1]
    # 8-neighbour dilation as nine shifted ORs of views (scipy's binary_dilation took ~14 ms on the
    # whole grid, this ~1 ms)
    pad = np.pad(crop, 1)
    grown = np.zeros_like(crop)
    for dr in range(3):
        for dc in range(3):
            grown |= pad[dr:dr + crop.shape[0], dc:dc + crop.shape[1]]
    for p in (start, goal):  # the original cells in a small window round each end
        pc, pr = np.rint((p - origin) / res).astype(int) - (c0, r0)
        ra, rb, ca, cb = max(pr - 2, 0), max(pr + 3, 0), max(pc - 2, 0), max(pc + 3, 0)
        rr, cc = np.mgrid[ra:rb, ca:cb]
        near = (rr - pr) ** 2 + (cc - pc) ** 2 <= 4
        win = grown[ra:rb, ca:cb]
        win[near] = crop[ra:rb, ca:cb][near]
    return grown, int(c0), int(r0)


def _connected(check: np.ndarray, c0: int, r0: int, origin: np.ndarray, res: float, lo: np.ndarray,
               hi: np.ndarray, start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether the free cells of `check` (its cell (0, 0) is the grid's (r0, c0)) within the sampling box
    lo..hi (metres, one cell of margin) join the start's cell to the goal's, 8-connected. 8-connected is
    the generous reading (a motion between diagonal cells needs a free side cell too), so False means
    no planner can find a path there; a few ms on a seen map where a failing search cost hundreds."""
    from scipy import ndimage

    ca, ra = np.floor((lo - origin) / res).astype(int) - 1 - (c0, r0)
    cb, rb = np.ceil((hi - origin) / res).astype(int) + 2 - (c0, r0)
    ca, ra = max(int(ca), 0), max(int(ra), 0)
    box = ~check[ra:max(int(rb), ra), ca:max(int(cb), ca)]
    (sc, sr), (gc, gr) = (np.rint((p - origin) / res).astype(int) - (c0 + ca, r0 + ra) for p in (start, goal))
    h, w = box.shape
    if not (0 <= sr < h and 0 <= sc < w and 0 <= gr < h and 0 <= gc < w) or not (box[sr, sc] and box[gr, gc]):
        return True  # an end the box does not hold as free: let the search and its checks say
    labels, _ = ndimage.label(box, structure=np.ones((3, 3), dtype=bool))
    return bool(labels[sr, sc] == labels[gr, gc])


def _states_xy(path, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(N, 2) of an OMPL path, its ends snapped to the exact start and goal (within the goal tolerance)."""
    xy = np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])
    xy[0], xy[-1] = start, goal
    return xy
