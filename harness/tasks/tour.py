"""The tour task (`--nav tour`): a seeded route from the start back to it, driven by the oracle route
follower so that every SLAM system sees the same sensor data for a seed. The episode ends when the
navigator says it has arrived; navigation is not scored (nav.* all null: the follower is an oracle)."""

from __future__ import annotations

import numpy as np

from harness.metrics.navigation import no_navigation, path_length_m
from harness.tasks import Decision, to_start_frame
from harness.types import NavTask, WalkCommand


class TourTask:
    name = "tour"

    def __init__(self, scene, T_world_start: np.ndarray, length_m: float, success_radius_m: float,
                 rng: np.random.Generator) -> None:
        self.route_world = scene.sample_tour(length_m, rng)
        route = to_start_frame(T_world_start, self.route_world)
        self.nav_task = NavTask(goals=route[-1:], success_radius_m=success_radius_m, route=route)

    def start(self, navigator, extras: dict | None = None) -> None:
        self.nav_task.extras.update(extras or {})
        navigator.reset(self.nav_task)
        navigator.begin_goal(0)

    def after_step(self, t: float, base_xy: np.ndarray, command: WalkCommand) -> Decision:
        if command.stop:
            return Decision(end=True, events=[("stop", {"reason": "navigator arrived"})])
        return Decision()

    def finish(self, base_xy: np.ndarray) -> None:
        """Nothing to close: the tour is not scored."""

    def nav_metrics(self, collisions: int, plan_ms=None) -> dict:
        return no_navigation()

    def route_world_xy(self) -> np.ndarray:
        """(M,2) world xy of what the robot is asked to walk (for inspection): the tour's route."""
        return self.route_world

    def episode_fields(self) -> dict:
        return {"tour_length_m": path_length_m(self.route_world)}
