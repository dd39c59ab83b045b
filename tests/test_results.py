"""The results builder (harness/results.py) and the config checks that guard it: the CLI table shows
nav rows only where navigation was scored, oracles are labelled, bad names and options get one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.metrics.navigation import no_navigation
from harness.results import error_result, labels, table_rows
from harness.spec import EpisodeSpec

ROOT = Path(__file__).resolve().parents[1]


def _metrics(nav: dict, oracle_nav: bool) -> dict:
    return {"status": "ok", "episode": {"slam": "rgbd_vo", "nav": "x", "oracle_slam": False, "oracle_nav": oracle_nav},
            "slam": {"ate_rmse_m": 0.1}, "nav": nav, "robot": {"falls": 0}, "compute": {"slam_finish_s": 0.25}}


def test_table_rows_show_navigation_only_where_it_was_scored():
    tour = dict(table_rows(_metrics(no_navigation(), oracle_nav=True)))
    assert "nav.spl" not in tour and tour["slam.ate_rmse_m"] == 0.1 and tour["compute.slam_finish_s"] == 0.25
    scored = {**no_navigation(), "success": 1.0, "spl": 0.8, "soft_spl": 0.7, "goals_reached": 2, "goals_total": 2}
    rows = dict(table_rows(_metrics(scored, oracle_nav=False)))
    assert rows["nav.spl"] == 0.8 and rows["nav.goals_reached"] == 2


def test_oracles_are_labelled_and_errors_keep_what_is_known():
    assert labels(_metrics(no_navigation(), oracle_nav=True)) == ("rgbd_vo", "x (oracle)")
    m = error_result(ValueError("bad pose at frame 3"), episode={"id": "e"})
    assert m == {"status": "error", "error": "ValueError: bad pose at frame 3", "episode": {"id": "e"}}


def test_names_are_checked_in_the_spec_itself():
    with pytest.raises(ValueError, match="unknown navigator 'teleport'; valid: ompl, tour"):
        EpisodeSpec(nav="teleport")
    with pytest.raises(ValueError, match="unknown SLAM system 'orbslam9'"):
        EpisodeSpec(slam="orbslam9")
    with pytest.raises(ValueError, match="unknown planner 'astar'; valid: rrtconnect"):
        EpisodeSpec(nav="ompl", planner="astar")
    assert EpisodeSpec(nav="ompl", planner="BITstar").planner == "bitstar"
    # option mappings left empty do not change an episode's id; set, they do
    assert EpisodeSpec().episode_id != EpisodeSpec(nav_options={"speed_mps": 0.3}).episode_id
    assert EpisodeSpec().settings_hash == EpisodeSpec(slam_options={}, nav_options={}).settings_hash


@pytest.mark.parametrize("config, expected", [
    ("slam: oracle\nslam_options: {n_features: 500}\n",
     "invalid slam_options / nav_options: SLAM system 'oracle' has no option 'n_features'; its options: none"),
    ("nav_options: {warp: 9}\n", "navigator 'tour' has no option 'warp'; its options: speed_mps"),
    ("goals: 5\n", "--goals is not supported: goals are for point-goal navigators"),
])
def test_bad_options_get_one_line_before_anything_runs(tmp_path, config, expected):
    cfg = tmp_path / "spec.yaml"
    cfg.write_text(config)
    r = subprocess.run([sys.executable, "-m", "harness.cli", "run", "--config", str(cfg), "--out", str(tmp_path / "runs")],
                       cwd=ROOT, env=dict(os.environ, MUJOCO_GL="egl"), capture_output=True, text=True, timeout=300)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and expected in lines[0], r.stderr
    assert not (tmp_path / "runs").exists()  # refused before a run folder was made
