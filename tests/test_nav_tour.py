"""The oracle route follower: follows its route, stops at the end, and waits for people in its way.
It steers on the ground truth it is given (set_ground_truth), not on the SLAM pose step() is handed."""

import numpy as np
import pytest

from harness.types import NavGroundTruth, NavTask, Pose2D
from nav.interface import OracleNavigator
from nav.tour import TourFollower

NOWHERE = Pose2D(40.0, -30.0, 2.0)  # a SLAM pose far off: the follower must not steer on it


def _follower():
    route = np.stack([np.linspace(0.0, 6.0, 21), np.zeros(21)], axis=1)
    f = TourFollower()
    f.reset(NavTask(goals=route[-1:], success_radius_m=0.5, route=route))
    f.begin_goal(0)
    return f


def _step(f, t, true_pose, people):
    f.set_ground_truth(NavGroundTruth(true_pose, np.array(people, dtype=float).reshape(-1, 2)))
    return f.step(t, NOWHERE, "lost", None)


def test_it_is_an_oracle_navigator_and_needs_its_ground_truth():
    f = _follower()
    assert f.oracle and isinstance(f, OracleNavigator)
    with pytest.raises(RuntimeError, match="set_ground_truth"):
        f.step(0.0, Pose2D(0.0, 0.0, 0.0), "tracking", None)


def test_walks_on_when_nobody_is_in_the_way_and_stops_at_the_end():
    f = _follower()
    cmd = _step(f, 0.0, Pose2D(1.0, 0.0, 0.0), [[2.0, 1.2]])  # beside the route, not in the way
    assert cmd.vx > 0.3 and not cmd.stop and f.waits == 0 and cmd.event is None
    for x in np.arange(1.0, 6.01, 0.3):
        cmd = _step(f, 1.0, Pose2D(float(x), 0.0, 0.0), [])
    assert cmd.stop


def test_waits_for_someone_ahead_and_steps_back_a_bounded_way():
    people = [[2.0, 0.2]]  # 1 m ahead on its way
    f = _follower()
    cmds = {t: _step(f, t, Pose2D(1.0, 0.0, 0.0), people) for t in np.arange(0.0, 14.0, 0.5)}
    assert cmds[0.0].vx == 0.0 and cmds[5.5].vx == 0.0 and f.waits == 1
    assert cmds[0.0].event == "wait" and cmds[0.5].event is None  # the event marks the wait's start only
    assert all(cmds[t].vx < 0.0 for t in (6.0, 8.0, 9.5))  # after 6 s it gives them room
    assert cmds[10.5].vx == 0.0  # then waits, and backs off again later, while there is room
    assert _step(f, 16.5, Pose2D(0.3, 0.0, 0.0), [[1.2, 0.2]]).vx < 0.0  # they follow it
    assert _step(f, 17.0, Pose2D(-0.25, 0.0, 0.0), [[0.6, 0.2]]).vx == 0.0  # 1.25 m back: no more


def test_counts_each_wait_once():
    f = _follower()
    pose = Pose2D(1.0, 0.0, 0.0)
    _step(f, 0.0, pose, [[2.0, 0.2]])
    _step(f, 0.1, pose, [[2.0, 0.2]])
    assert _step(f, 0.2, pose, [[2.0, 2.0]]).vx > 0.0  # they walk off: it walks on
    _step(f, 0.3, pose, [[2.0, 0.0]])
    assert f.waits == 2
