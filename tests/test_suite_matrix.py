"""Suite files: safe YAML only, unknown keys / names / training seeds refused with one line, exit 2,
nothing written; the shipped suites expand to valid episodes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.suite.matrix import TRAINING_SEED_MIN, SuiteError, load_suite, suite_names

ROOT = Path(__file__).resolve().parents[1]


def hsb(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


TINY = """\
name: mini
matrix:
  - scenes: [corridor]
    seeds: [1, 2]
    slam: [oracle]
    nav: [tour]
    overrides: {duration_s: 5.0}
"""


def test_shipped_suites_expand_to_distinct_valid_episodes():
    assert {"tiny", "smoke", "nightly", "full"} <= set(suite_names())
    for name in suite_names():
        episodes = load_suite(name).episodes()
        ids = [e.episode_id for e in episodes]
        assert len(ids) == len(set(ids)), name
        assert all(0 <= e.seed < TRAINING_SEED_MIN for e in episodes)
    tiny = load_suite("tiny").episodes()
    assert [(e.scene, e.seed) for e in tiny] == [("corridor", 1), ("corridor", 2), ("apartment", 1), ("apartment", 2)]
    assert all(e.duration_s == 12.0 and e.tour_length_m == 3.0 for e in tiny)
    assert len(load_suite("nightly").episodes()) == 40


def test_overrides_deep_merge_into_the_episode_spec(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("name: m\ndefaults: {duration_s: 7.0, rig: {camera: {width: 320}}}\nmatrix:\n"
                 "  - {scenes: [office], seeds: {first: 3, count: 2}, slam: [oracle, rgbd_vo],\n"
                 "     overrides: {rig: {camera: {height: 240}}}}\n")
    eps = load_suite(f).episodes()
    assert [(e.seed, e.slam) for e in eps] == [(3, "oracle"), (3, "rgbd_vo"), (4, "oracle"), (4, "rgbd_vo")]
    assert all((e.rig.camera.width, e.rig.camera.height, e.duration_s) == (320, 240, 7.0) for e in eps)
    assert all(e.rig.camera.fovy_deg == 60.0 for e in eps)  # the rest of the rig keeps its defaults


@pytest.mark.parametrize("text, expected", [
    (TINY.replace("name: mini", "name: mini\ncolour: red"), "colour: unknown key"),
    (TINY.replace("    overrides", "    seed_list: [3]\n    overrides"), "matrix.0.seed_list: unknown key"),
    (TINY.replace("slam: [oracle]", "slam: [orbslam9]"), "unknown SLAM system 'orbslam9'; valid: mono, oracle"),
    (TINY.replace("scenes: [corridor]", "scenes: [castle]"), "unknown scene 'castle'"),
    (TINY.replace("nav: [tour]", "nav: [teleport]"), "unknown navigator 'teleport'"),
    (TINY.replace("seeds: [1, 2]", "seeds: [1, 1000]"), "seed 1000 is in the training range (>= 1000)"),
    (TINY.replace("seeds: [1, 2]", "seeds: {first: 998, count: 3}"), "seed 1000 is in the training range"),
    (TINY.replace("{duration_s: 5.0}", "{duration_s: -5.0}"), "invalid episode setting duration_s"),
    (TINY.replace("{duration_s: 5.0}", "{seed: 3}"), "seed is a matrix axis, not an override"),
    (TINY.replace("{duration_s: 5.0}", "{warp: 9}"), "invalid episode setting warp: Extra inputs"),
    ("name: x\nmatrix: !!python/object/apply:os.system [echo pwned]\n", "not a safe suite YAML"),
    ("!!python/object:harness.spec.EpisodeSpec {}\n", "not a safe suite YAML"),
])
def test_bad_suite_files_are_one_line_errors(tmp_path, text, expected):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(SuiteError, match=None) as info:
        load_suite(f)
    assert expected in str(info.value)
    assert "\n" not in str(info.value)


def test_cli_bad_input_exit_2_and_nothing_written(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.replace("name: mini", "name: mini\nfoo: 1"))
    tag = tmp_path / "tag.yaml"
    tag.write_text("!!python/object/apply:os.system ['touch " + str(tmp_path / "pwned") + "']\n")
    gait = tmp_path / "gait.yaml"
    gait.write_text(TINY.replace("{duration_s: 5.0}", "{gait: moonwalk}"))
    out = tmp_path / "runs"
    for args, expected in ((["nosuch"], "unknown suite 'nosuch'; valid: full, nightly, smoke, tiny"),
                           ([str(bad)], "foo: unknown key"),
                           ([str(tag)], "not a safe suite YAML"),
                           ([str(gait)], "unknown gait 'moonwalk'"),
                           (["tiny", "--executor", "slurm"], "unknown executor 'slurm'"),
                           (["tiny", "--resume"], "nothing to resume: no run of suite tiny")):
        r = hsb("suite", *args, "--out", str(out))
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0], (args, r.stderr)
    assert not out.exists() and not (tmp_path / "pwned").exists()
