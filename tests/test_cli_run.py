"""`hsb run`, `hsb list`, `hsb export` from the command line: bad input gets one line and a non-zero exit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def hsb(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], cwd=cwd or ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(
    "args, expected",
    [
        (["run", "--scene", "castle"], "unknown scene 'castle'; valid: apartment"),
        (["run", "--robot", "r2d2"], "unknown robot 'r2d2'; valid:"),
        (["run", "--slam", "nope"], "unknown SLAM system 'nope'; valid:"),
        (["run", "--gait", "moonwalk"], "unknown gait 'moonwalk'; valid:"),
        (["run", "--duration", "-1"], "invalid duration_s"),
        # accepted but not built yet: refused, never silently ignored
        (["run", "--no-loop-closure"], "--no-loop-closure is not supported: SLAM system 'oracle' has no loop closure"),
        (["run", "--goals", "3"], "--goals is not supported"),
        (["run", "--planner", "RRTstar"], "--planner is not supported"),
    ],
)
def test_bad_names_and_values_get_one_line(args, expected, tmp_path):
    r = hsb(*args, "--out", str(tmp_path))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())  # refused before any folder was made


def test_zero_camera_rate_is_refused_with_the_reason(tmp_path):
    cfg = tmp_path / "spec.yaml"
    cfg.write_text("rig:\n  camera:\n    rate_hz: 0\n")
    r = hsb("run", "--config", str(cfg), "--out", str(tmp_path / "runs"))
    assert r.returncode == 2
    assert "rate_hz" in r.stderr and "greater than 0" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    cfg.write_text("rig:\n  imu:\n    rate_hz: 7\n")
    r = hsb("run", "--config", str(cfg), "--out", str(tmp_path / "runs"))
    assert r.returncode == 2 and "does not divide the physics rate" in r.stderr


def test_unbuilt_settings_from_a_config_file_are_refused_too(tmp_path):
    cfg = tmp_path / "spec.yaml"
    cfg.write_text("loop_closure: false\n")
    r = hsb("run", "--config", str(cfg), "--out", str(tmp_path / "runs"))
    assert r.returncode == 2 and "--no-loop-closure is not supported" in r.stderr
    assert not (tmp_path / "runs").exists()


def test_episode_id_tells_apart_every_setting_that_changes_the_data():
    from harness.spec import EpisodeSpec

    base = EpisodeSpec()
    variants = [base.model_copy(update=u) for u in (
        {"gait": "human"}, {"dynamic": 2}, {"look_around_dps": 30.0}, {"texture_density": 2.0},
        {"duration_s": 30.0}, {"tour_length_m": 20.0})]
    variants.append(EpisodeSpec.model_validate({"rig": {"camera": {"width": 320, "height": 240}}}))
    variants.append(EpisodeSpec.model_validate({"rig": {"camera_noise": {"pixel_noise_std": 0.0}}}))
    ids = [v.episode_id for v in [base, *variants]]
    assert len(set(ids)) == len(ids), ids
    assert all(i.startswith(f"{v.scene}-s{v.seed}-{v.slam}-{v.nav}-") for i, v in zip(ids, [base, *variants]))
    # what is only written (a sensor log, a recording) does not change the id; the same spec, the same id
    assert base.model_copy(update={"record": True}).episode_id == base.episode_id
    assert EpisodeSpec.model_validate(base.model_dump()).episode_id == base.episode_id


def test_help_lists_every_command():
    r = hsb("--help")
    assert r.returncode == 0
    for command in ("run", "replay", "export", "eval", "list"):
        assert f" {command} " in r.stdout, command


def test_list_names():
    r = hsb("list", "scenes")
    assert r.returncode == 0
    assert r.stdout.split() == ["apartment", "corridor", "office", "warehouse"]
    assert "oracle" in hsb("list", "slam").stdout.split()


def test_run_record_and_export(tmp_path):
    cfg = tmp_path / "spec.yaml"
    cfg.write_text("rig:\n  camera:\n    width: 160\n    height: 120\n")
    r = hsb("run", "--scene", "office", "--seed", "1", "--tour-length", "3", "--duration", "4", "--record",
            "--config", str(cfg), "--out", str(tmp_path / "runs"))
    assert r.returncode in (0, 1), r.stderr  # 1 = timeout status, still an episode
    episode = next((tmp_path / "runs" / "latest").iterdir())
    metrics = json.loads((episode / "metrics.json").read_text())
    assert metrics["status"] in ("ok", "timeout")
    assert "slam.ate_rmse_m" in r.stdout and "(oracle)" in r.stdout

    out = tmp_path / "tum"
    r = hsb("export", str(episode), "--format", "tum-rgbd", "--out", str(out))
    assert r.returncode == 0, r.stderr
    for name in ("rgb.txt", "depth.txt", "groundtruth.txt", "accelerometer.txt", "gyro.txt", "camera.yaml"):
        assert (out / name).is_file(), name
    assert len(list((out / "rgb").iterdir())) == metrics["episode"]["frames"]
    gt = np.loadtxt(out / "groundtruth.txt")
    assert gt.shape == (metrics["episode"]["frames"], 8)

    r = hsb("export", str(episode), "--format", "euroc", "--out", str(tmp_path / "euroc"))
    assert r.returncode == 0, r.stderr
    for sub in ("cam0", "imu0", "state_groundtruth_estimate0"):
        assert (tmp_path / "euroc" / "mav0" / sub / "data.csv").is_file(), sub

    r = hsb("export", str(tmp_path / "nowhere"), "--format", "euroc", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "not an episode folder" in r.stderr


def test_ideal_runs_with_every_realism_knob_off(tmp_path):
    """`hsb run --ideal`: the spec the episode ran with (spec.yaml, which re-runs it) has perfect
    calibration, no time offset and no sensor noise; without --ideal the defaults are on."""
    import yaml

    r = hsb("run", "--scene", "office", "--seed", "2", "--duration", "0.5", "--ideal", "--out", str(tmp_path / "runs"))
    assert r.returncode in (0, 1), r.stderr
    episode = next((tmp_path / "runs" / "latest").iterdir())
    rig = yaml.safe_load((episode / "spec.yaml").read_text())["rig"]
    assert set(rig["calibration_error"].values()) == {0.0}
    assert rig["camera_noise"]["pixel_noise_std"] == rig["camera_noise"]["exposure_s"] == 0.0
    assert rig["imu"]["gyro_noise_density"] == rig["imu"]["initial_accel_bias_std"] == 0.0
    metrics = json.loads((episode / "metrics.json").read_text())
    from harness.sim import SENSORS_VERSION

    assert metrics["versions"]["sensors"] == SENSORS_VERSION
