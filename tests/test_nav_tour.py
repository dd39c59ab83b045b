"""The oracle route follower: follows its route, stops at the end, and waits for people in its way."""

import numpy as np

from harness.types import NavTask, Pose2D
from nav.tour import TourFollower


def _follower(people):
    route = np.stack([np.linspace(0.0, 6.0, 21), np.zeros(21)], axis=1)
    f = TourFollower()
    f.reset(NavTask(goals=route[-1:], success_radius_m=0.5, route=route))
    f.attach_ground_truth_obstacles(lambda: people)
    return f


def test_walks_on_when_nobody_is_in_the_way():
    f = _follower(np.array([[2.0, 1.2]]))  # beside the route, not in the way
    cmd = f.step(0.0, Pose2D(1.0, 0.0, 0.0), None)
    assert cmd.vx > 0.3 and not cmd.stop and f.waits == 0


def test_waits_for_someone_ahead_and_steps_back_a_bounded_way():
    people = np.array([[2.0, 0.2]])  # 1 m ahead on its way
    f = _follower(people)
    cmds = {t: f.step(t, Pose2D(1.0, 0.0, 0.0), None) for t in np.arange(0.0, 14.0, 0.5)}
    assert cmds[0.0].vx == 0.0 and cmds[5.5].vx == 0.0 and f.waits == 1
    assert all(cmds[t].vx < 0.0 for t in (6.0, 8.0, 9.5))  # after 6 s it gives them room
    assert cmds[10.5].vx == 0.0  # then waits, and backs off again later, while there is room
    people[0] = [1.2, 0.2]  # they follow it
    assert f.step(16.5, Pose2D(0.3, 0.0, 0.0), None).vx < 0.0
    people[0] = [0.6, 0.2]
    assert f.step(17.0, Pose2D(-0.25, 0.0, 0.0), None).vx == 0.0  # 1.25 m back from where it began: no more


def test_counts_each_wait_once():
    people = np.array([[2.0, 0.2]])
    f = _follower(people)
    pose = Pose2D(1.0, 0.0, 0.0)
    f.step(0.0, pose, None)
    f.step(0.1, pose, None)
    people[0] = [2.0, 2.0]  # they walk off: it walks on
    assert f.step(0.2, pose, None).vx > 0.0
    people[0] = [2.0, 0.0]
    f.step(0.3, pose, None)
    assert f.waits == 2
