"""Pinned outputs: the episode's refactor into parts (issue 9) must not change a byte of what it writes.

A short real episode (apartment seed 1, 8 s, with --record) run with rgbd_vo and with the oracle, and a
replay of the rgbd_vo sensor log into rgbd_vo, are compared with sha256 digests of gt.tum, imu.csv and
est_*.tum and with their metrics.json values (compute.* timings reduced to which keys are null; the
replay's source path left out), all generated on the code before the refactor began and stored in
tests/fixtures/pinned_episode_outputs.json. Keys added since are allowed; a pinned key that changes or
vanishes is a failure. Regenerate (only for an intended change of outputs, e.g. a scene or sensor
version bump, and say so in the commit): `python tests/test_episode_pinned.py --write`.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "pinned_episode_outputs.json"
FILES = ("gt.tum", "imu.csv", "est_online.tum", "est_final.tum")
RUNS = {  # name -> spec fields
    "rgbd_vo": dict(scene="apartment", seed=1, slam="rgbd_vo", duration_s=8.0, record=True),
    "oracle": dict(scene="apartment", seed=1, slam="oracle", duration_s=8.0, record=True),
}
# Keys whose values are wall-clock measurements, a path of this machine, or the versions of the
# installed packages (a fresh venv may resolve newer ones: what the outputs depend on is pinned by the
# file digests and the other metrics), not outputs.
TIMING_BLOCK = "compute"
UNPINNED = {"replay.source"}
UNPINNED_PREFIXES = ("versions.packages.",)


def flatten(d: dict, prefix: str = "") -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}; the compute block becomes {"compute.k": is-null}."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        elif key.startswith(TIMING_BLOCK + "."):
            out[key] = v is None
        elif key not in UNPINNED and not key.startswith(UNPINNED_PREFIXES):
            out[key] = v
    return out


def outputs(folder: Path) -> dict:
    """sha256 of the pinned files present in folder (a replay writes no imu.csv) and flat metrics."""
    digests = {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in FILES if (folder / n).is_file()}
    return {"files": digests, "metrics": flatten(json.loads((folder / "metrics.json").read_text()))}


def produce(root: Path) -> dict:
    """Run the pinned episodes and the replay under root; their outputs by name."""
    from harness.episode import Episode
    from harness.replay import replay
    from harness.spec import EpisodeSpec

    got = {}
    for name, fields in RUNS.items():
        Episode(EpisodeSpec(**fields), root / name).run()
        got[name] = outputs(root / name)
    replay(root / "rgbd_vo", "rgbd_vo", root / "replay_rgbd_vo")
    got["replay_rgbd_vo"] = outputs(root / "replay_rgbd_vo")
    return got


@pytest.fixture(scope="module")
def produced(tmp_path_factory) -> dict:
    return produce(tmp_path_factory.mktemp("pinned"))


@pytest.mark.parametrize("name", [*RUNS, "replay_rgbd_vo"])
def test_outputs_match_the_pinned_ones(produced, name):
    pinned = json.loads(FIXTURE.read_text())[name]
    got = produced[name]
    assert got["files"] == pinned["files"], f"{name}: file digests changed"
    missing = sorted(set(pinned["metrics"]) - set(got["metrics"]))
    assert not missing, f"{name}: pinned metrics vanished: {missing}"
    changed = {k: (pinned["metrics"][k], got["metrics"][k]) for k in pinned["metrics"]
               if got["metrics"][k] != pinned["metrics"][k]}
    assert not changed, f"{name}: pinned metrics changed (pinned, now): {changed}"


def test_the_pinned_runs_are_real_walks():
    """The pins describe episodes worth pinning: the robot walked and rgbd_vo tracked it."""
    pinned = json.loads(FIXTURE.read_text())
    for name in RUNS:
        m = pinned[name]["metrics"]
        assert m["status"] == "timeout" and m["episode.frames"] == 120, name  # 8 s at 15 Hz, tour unfinished
        assert m["robot.distance_m"] > 1.0 and m["robot.falls"] == 0, name
    assert pinned["oracle"]["metrics"]["slam.ate_rmse_m"] < 1e-6
    assert 0.0 < pinned["rgbd_vo"]["metrics"]["slam.ate_rmse_m"] < 0.2
    assert pinned["rgbd_vo"]["files"]["gt.tum"] == pinned["oracle"]["files"]["gt.tum"]  # same walk


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_episode_pinned.py --write   (regenerates the pinned outputs)")
    import tempfile

    from harness.atomic import write_json_atomic

    with tempfile.TemporaryDirectory() as tmp:
        write_json_atomic(FIXTURE, produce(Path(tmp)))
    print(f"wrote {FIXTURE}")
