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


def path_is_free(blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float, path_xy: np.ndarray) -> bool:
    """True when no cell that the polyline path_xy (N, 2) crosses is blocked (or off the grid).

    Each segment is sampled at a quarter cell, finer than any cell it can cross."""
    path = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    pts = densify(path, 0.25 * resolution_m)
    rc = np.rint((pts - origin_xy) / resolution_m).astype(np.int64)
    r, c = rc[:, 1], rc[:, 0]
    h, w = blocked.shape
    if np.any((r < 0) | (r >= h) | (c < 0) | (c >= w)):
        return False
    return not bool(blocked[r, c].any())


def shortcut(blocked: np.ndarray, origin_xy: np.ndarray, resolution_m: float, path_xy: np.ndarray) -> np.ndarray:
    """Greedy line of sight on the grid: from each kept vertex jump to the farthest later vertex reachable
    in a free straight line. Fewer corners means fewer turns in place for the walker; deterministic."""
    path = np.asarray(path_xy, dtype=np.float64)
    out, i = [path[0]], 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not path_is_free(blocked, origin_xy, resolution_m, path[[i, j]]):
            j -= 1
        out.append(path[j])
        i = j
    return np.array(out)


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
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(lambda s: not cell_blocked(s[0], s[1]))
        # Motion checks every cell (the validity checker is a Python call, the planner's main cost); the
        # corners this can clip are caught by the cell-by-cell re-check of the final path.
        si.setStateValidityCheckingResolution(res / max(space.getMaximumExtent(), 1e-9))
        si.setup()
        pdef = ob.ProblemDefinition(si)
        s, g = space.allocState(), space.allocState()
        s[0], s[1], g[0], g[1] = start[0], start[1], goal[0], goal[1]
        pdef.setStartAndGoalStates(s, g, self.cfg.goal_tolerance_m)
        planner = self._make(og, ob, si, pdef)
        planner.setProblemDefinition(pdef)
        planner.setup()

        checks = [0]
        cap = self.cfg.max_iterations if self.cfg.name == "rrtconnect" else self.cfg.optimal_iterations

        def stop() -> bool:  # counted, so the same seed stops at the same place (not PRM*)
            checks[0] += 1
            return checks[0] > cap

        ptc = ob.PlannerTerminationCondition(stop)
        if self.cfg.name == "prmstar":  # its roadmap thread ignores the count: bound it by time (not reproducible)
            ptc = ob.plannerOrTerminationCondition(ptc, ob.timedPlannerTerminationCondition(self.cfg.prm_seconds))
        planner.solve(ptc)
        if not pdef.hasExactSolution():
            return PlanResult(None, f"no path found in {cap} planner iterations ({self.cfg.name})",
                              1e3 * (time.perf_counter() - t0))
        path = pdef.getSolutionPath()
        raw = _states_xy(path, start, goal)
        simplifier = og.PathSimplifier(si)
        simplifier.reduceVertices(path)
        simplifier.ropeShortcutPath(path)
        for xy in (_states_xy(path, start, goal), raw):  # simplified first; the raw path if it clips
            if path_is_free(blocked, origin, res, xy):
                xy = shortcut(blocked, origin, res, xy)
                return PlanResult(xy, "ok", 1e3 * (time.perf_counter() - t0))
        # Discrete motion checks clipped a grid corner on both.
        return PlanResult(None, "path crosses a blocked cell in the cell-by-cell re-check",
                          1e3 * (time.perf_counter() - t0))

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


def _states_xy(path, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(N, 2) of an OMPL path, its ends snapped to the exact start and goal (within the goal tolerance)."""
    xy = np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])
    xy[0], xy[-1] = start, goal
    return xy
