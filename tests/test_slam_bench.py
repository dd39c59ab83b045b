"""scripts/bench_slam.py keeps finished work: recordings keyed by what makes their data, each replay's row
keyed by the system's version and options, so a rerun computes only what is missing."""

from __future__ import annotations

import importlib.util
import json
import subprocess
from pathlib import Path

import pytest

import scenes
from harness.sim import SENSORS_VERSION

_spec = importlib.util.spec_from_file_location("bench_slam", Path(__file__).parents[1] / "scripts" / "bench_slam.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def test_recording_folders_are_keyed_by_family_seed_settings_and_versions(tmp_path):
    a = bench.recording_dir("apartment", 1, None, tmp_path)
    assert a.name.startswith("apartment-s1-") and f"scenes{scenes.SCENES_VERSION}" in a.name
    assert f"sensors{SENSORS_VERSION}" in a.name
    assert a == bench.recording_dir("apartment", 1, None, tmp_path)
    others = {bench.recording_dir("apartment", 2, None, tmp_path), bench.recording_dir("office", 1, None, tmp_path),
              bench.recording_dir("apartment", 1, 30.0, tmp_path), bench.recording_dir("apartment", 1, None, tmp_path, 3)}
    assert a not in others and len(others) == 4


def test_a_replay_key_changes_with_the_system_its_options_and_loop_closure():
    k = bench.system_key("rgbd", True)
    assert k == bench.system_key("rgbd", True)
    assert len({k, bench.system_key("rgbd", False), bench.system_key("stereo", True), bench.system_key("seed-vo", True)}) == 4


def test_a_kept_replay_is_reused_and_fresh_recomputes_it(tmp_path):
    ep = tmp_path / "no-such-recording"  # a child replay of it would fail: reuse must not start one
    d = bench.replay_dir(ep, "rgbd", False, tmp_path / "out")
    assert d.name.startswith("rgbd-nolc-")
    d.mkdir(parents=True)
    (d / "bench.json").write_text(json.dumps({"slam": {"ate_rmse_m": 0.5}}))
    m = bench.run_replay(ep, "rgbd", False, tmp_path / "out")
    assert m["slam"]["ate_rmse_m"] == 0.5 and m["tag"] == "rgbd-nolc"
    with pytest.raises(subprocess.CalledProcessError):
        bench.run_replay(ep, "rgbd", False, tmp_path / "out", fresh=True)
    assert not (d / "bench.json").exists()


def test_an_unknown_family_or_system_is_a_one_line_error(capsys):
    assert bench.main(["--families", "castle", "--out", "/nonexistent"]) == 2
    assert bench.main(["--systems", "orbslam9", "--out", "/nonexistent"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "castle" in err[0] and "orbslam9" in err[1]


def test_a_replay_lost_on_every_frame_is_a_row_of_misses_not_a_crash():
    # rgbd_vo on corridor s1 answers 2 frames of 2076: the harness scores no ATE and no bad frames
    slam = {k: None for k in ("ate_rmse_m", "ate_online_rmse_m", "rpe_trans_rmse_m", "drift_pct", "bad_frames_frac", "scale")}
    m = {"tag": "rgbd", "slam": {**slam, "tracking_lost_frac": 0.999}, "robot": {"distance_m": 59.1},
         "compute": {"slam_ms_p50": 4.0, "slam_ms_p95": 12.0, "slam_cpu_s_per_sim_s": 0.07, "peak_rss_mb": 140.0},
         "episode": {"duration_s": 138.4}}
    r = bench.row(m, "corridor", 1)
    assert r["ate_pct"] is None and r["bad_pct"] is None and abs(r["lost_pct"] - 99.9) < 1e-9
    assert "ate" in bench.misses(r).split() and "bad" in bench.misses(r).split()
    assert "| - |" in bench.table([r])


def test_a_replay_draw_is_its_own_deterministic_stream_and_draw_0_is_the_default():
    import numpy as np

    import slam.registry
    from slam.pnp import draw_seed

    uv = np.array([[10.5, 20.25], [300.0, 41.0]])
    assert draw_seed(0, uv) == 0  # the systems' default: every RANSAC seeded alike, as before the option
    assert draw_seed(7, uv) == draw_seed(7, uv.copy())
    assert len({draw_seed(k, uv) for k in (1, 2, 3)} | {draw_seed(1, uv + 1.0)}) == 4
    from slam.keyframe_slam import _roundoff_nudge

    N = _roundoff_nudge(1001, 5)
    assert np.array_equal(N, _roundoff_nudge(1001, 5)) and not np.array_equal(N, _roundoff_nudge(1001, 6))
    assert 0 < np.abs(N - np.eye(4)).max() < 1e-8 and abs(np.linalg.det(N[:3, :3]) - 1) < 1e-12
    # the default draw leaves the options (and so every kept replay's key) as they were
    assert "replay_draw" not in slam.registry.create("rgbd").options
    assert slam.registry.create("rgbd", replay_draw=1001).options["replay_draw"] == 1001
    keys = {bench.system_key("rgbd", True, d) for d in (0, bench.draw_of(1, 1), bench.draw_of(1, 2), bench.draw_of(2, 1))}
    assert len(keys) == 4
    assert "-draw1001-" in bench.replay_dir(Path("ep"), "rgbd", True, Path("out"), 1001).name


def test_the_draw_summary_sets_the_default_beside_the_other_draws_spread():
    rows = [{"family": "office", "seed": 1, "system": "rgbd", "draw": d, "ate_m": a}
            for d, a in ((0, 0.25), (1001, 0.2), (1002, 0.4), (1003, None))]
    rows.append({"family": "office", "seed": 1, "system": "rgbd-nolc", "draw": 0, "ate_m": 0.38})
    s = {r["system"]: r for r in bench.draw_summary(rows)}
    r = s["rgbd"]
    assert r["ate_default_m"] == 0.25 and r["draws"] == 3 and r["n_failed"] == 1
    assert abs(r["ate_mean_m"] - 0.3) < 1e-12 and abs(r["ate_std_m"] - 0.1414213562) < 1e-9
    assert (r["ate_min_m"], r["ate_max_m"]) == (0.2, 0.4)
    assert s["rgbd-nolc"]["draws"] == 0 and s["rgbd-nolc"]["ate_mean_m"] is None
    assert "| office | 1 | rgbd | 0.2500 | 3 | 0.3000 | 0.1414 | 0.2000 | 0.4000 | 1 |" in bench.draw_table([r])
