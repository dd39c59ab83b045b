"""`hsb view`: what it opens for a file, an episode folder and a suite run (the worst episodes, by final
ATE then failure; report.md links each .rrd), and one-line errors for a folder with no recording and
for a machine with no display."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.inspect.viewer import recordings_of
from harness.inspect.worst import worst_episodes


def hsb(*args, env_extra=None):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")} | (env_extra or {})
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True,
                          timeout=900, env=env)


def _ep(eid, ate, failure=None, status="ok"):
    return {"id": eid, "status": status, "failure": failure, "metrics": {"slam.ate_rmse_m": ate}}


def test_worst_is_by_final_ate_then_failure():
    summary = {"episodes": [_ep("a", 0.05), _ep("b", None, "fell", "fell"), _ep("c", 0.30),
                            _ep("d", 0.30, "lost"), _ep("e", None), _ep("f", 0.10)]}
    assert [e["id"] for e in worst_episodes(summary)] == ["d", "c", "f", "a", "b", "e"]


@pytest.fixture(scope="module")
def suite_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite")
    cfg = root / "two.yaml"
    cfg.write_text("name: two\ndescription: two short oracle episodes with rerun recordings\n"
                   "defaults: {tour_length_m: 3.0, duration_s: 3.0, rerun: true}\n"
                   "matrix:\n  - scenes: [apartment]\n    seeds: [1, 2]\n    slam: [oracle]\n    nav: [tour]\n")
    r = hsb("suite", str(cfg), "--workers", "1", "--out", str(root / "runs"))
    assert r.returncode == 0, r.stderr
    return (root / "runs" / "latest").resolve()


def test_suite_report_links_every_recording_and_view_picks_them(suite_run):
    ids = sorted(p.parent.name for p in suite_run.glob("*/episode.rrd"))
    assert len(ids) == 2
    report = (suite_run / "report.md").read_text()
    for i in ids:
        assert f"[{i}]({i}/episode.rrd)" in report
    assert sorted(p.parent.name for p in recordings_of(suite_run)) == ids
    one = suite_run / ids[0]
    assert recordings_of(one) == [one / "episode.rrd"]
    assert recordings_of(one / "episode.rrd") == [one / "episode.rrd"]


def test_view_without_a_display_says_so_in_one_line(suite_run):
    ep = next(suite_run.glob("*/episode.rrd")).parent
    r = hsb("view", str(ep))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "--web" in lines[0], r.stderr


def test_view_of_a_folder_without_a_recording_names_what_is_missing(suite_run, tmp_path):
    r = hsb("view", str(tmp_path))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no recording" in lines[0] and "episode.rrd" in lines[0], r.stderr
    ep = tmp_path / "ep"
    ep.mkdir()
    (ep / "spec.yaml").write_text("scene: apartment\n")
    r = hsb("view", str(ep))
    assert r.returncode == 2 and "run the episode with --rerun" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "summary.json").write_text((suite_run / "summary.json").read_text())  # episodes absent here
    r = hsb("view", str(suite))
    assert r.returncode == 2 and "no episode of this suite has a recording" in r.stderr
