"""Short real closed-loop episodes: the humanoid walks by its own control in a generated apartment, the
OMPL navigator maps from rendered depth and steers on the (oracle) SLAM estimate to a goal ~3 m away; a
goal it cannot reach ends that goal as failed, with the reason in events.jsonl, long before its budget."""

import json

import numpy as np

from harness.episode import Episode
from harness.spec import EpisodeSpec
from nav.ompl_nav import OmplNavigator
from robots.walker import COMMAND_RANGES

_WALKER = COMMAND_RANGES["steady"]  # the default gait's proven range (all gaits share it today)
VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S = _WALKER.vx_mps, _WALKER.vy_mps, _WALKER.yaw_rate_rad_s


def goal_about(scene, dist_m: float) -> np.ndarray:
    """A free cell ~dist_m (geodesic) from the start, the one most straight ahead, with room around it."""
    fm = scene.free_map
    x0, y0, yaw0 = scene.start
    d = fm.distance_field(np.array([x0, y0]), 0.45)
    cand = np.argwhere(np.isfinite(d) & (np.abs(d - dist_m) < 0.3) & (fm.clearance_map() > 0.5))
    xy = fm.cell_to_world(cand)
    return xy[np.argmax((xy - [x0, y0]) @ [np.cos(yaw0), np.sin(yaw0)])]


def test_reaches_a_goal_3_m_away_with_oracle_slam(tmp_path, monkeypatch):
    import scenes

    import harness.tasks.pointnav as pointnav

    scene = scenes.generate("apartment", 0, asset_dir=tmp_path / "probe")
    goal = goal_about(scene, 3.0)
    # the pointnav task's sampler keeps its rules (>= 3 m geodesic) but draws far goals on this seed: the
    # test picks the 3 m one; the task, its budget and scoring, the navigator and the walk are the real ones
    monkeypatch.setattr(pointnav, "sample_goals", lambda fm, start_xy, k, rng: goal[None])
    spec = EpisodeSpec(scene="apartment", seed=0, slam="oracle", nav="ompl", goals=1, success_radius_m=0.36,
                       duration_s=40.0)
    ep = Episode(spec, tmp_path / "ep")
    m = ep.run()
    assert m["status"] == "ok"  # it stopped: not fallen, not timed out
    assert m["nav"]["success"] == 1.0 and m["nav"]["goals_reached"] == 1
    assert m["nav"]["final_dist_to_goal_m"] < 0.36
    assert m["robot"]["falls"] == 0 and m["robot"]["collisions"] == 0
    assert m["nav"]["spl"] > 0.8
    assert m["versions"]["nav"] == OmplNavigator.version
    events = [json.loads(line) for line in (tmp_path / "ep" / "events.jsonl").read_text().splitlines()]
    kinds = [e["type"] for e in events]
    assert "nav_plan" in kinds and "nav_arrived" in kinds and kinds[-3:] == ["goal", "stop", "end"]
    assert m["nav"]["plan_ms_p95"] is not None and m["nav"]["plan_ms_p95"] > 0
    cmd = np.array(ep.nav.commands)
    assert np.all((cmd[:, 1] >= VX_RANGE_MPS[0]) & (cmd[:, 1] <= VX_RANGE_MPS[1]))
    assert np.all(np.abs(cmd[:, 2]) <= VY_RANGE_MPS[1]) and np.all(np.abs(cmd[:, 3]) <= YAW_RATE_RANGE_RAD_S[1])
    assert len(ep.nav.map_ms) == m["episode"]["frames"]  # every frame's depth went into the map


def test_unreachable_goal_in_a_real_episode_fails_that_goal_with_its_reason(tmp_path, monkeypatch):
    import scenes

    import harness.tasks.pointnav as pointnav

    scene = scenes.generate("apartment", 0, asset_dir=tmp_path / "probe")
    x0, y0, yaw0 = scene.start
    # 80 m ahead: outside the apartment and beyond the largest map the navigator makes (nav.grid.MAX_GRID_M)
    goal = np.array([x0 + 80.0 * np.cos(yaw0), y0 + 80.0 * np.sin(yaw0)])
    monkeypatch.setattr(pointnav, "sample_goals", lambda fm, start_xy, k, rng: goal[None])
    spec = EpisodeSpec(scene="apartment", seed=0, slam="oracle", nav="ompl", goals=1, success_radius_m=0.36,
                       duration_s=60.0)
    ep = Episode(spec, tmp_path / "ep")
    m = ep.run()
    assert m["status"] == "ok"  # the leg ended by the navigator's stop, long before the duration cap
    assert m["nav"]["success"] == 0.0 and m["nav"]["goals_reached"] == 0
    events = [json.loads(line) for line in (tmp_path / "ep" / "events.jsonl").read_text().splitlines()]
    failed = [e for e in events if e["type"] == "nav_goal_failed"]
    assert len(failed) == 1 and failed[0]["goal"] == 0 and "off the map" in failed[0]["reason"]
    leg = next(e for e in events if e["type"] == "goal")
    assert leg["stopped"] and not leg["out_of_time"] and leg["t"] < 40.0  # given up, not timed out
    assert m["robot"]["falls"] == 0
