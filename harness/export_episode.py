"""`hsb export`: any episode folder to a dataset format (TUM RGB-D, EuRoC, rosbag2), from its sensor
log or, when the run had no --record, by re-simulating the episode deterministically from its spec.yaml."""

from __future__ import annotations

import tempfile
from pathlib import Path

FORMATS = ("tum-rgbd", "euroc", "rosbag2")


def export_episode(episode_dir: Path, fmt: str, out_dir: Path) -> None:
    from harness import export
    from harness.record import has_sensor_log

    episode_dir = Path(episode_dir)
    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    if not (episode_dir / "spec.yaml").is_file():
        raise FileNotFoundError(f"{episode_dir}: not an episode folder (no spec.yaml)")
    from harness.inspect.rosbag2 import export_rosbag2

    exporter = {"tum-rgbd": export.export_tum_rgbd, "euroc": export.export_euroc, "rosbag2": export_rosbag2}[fmt]
    if has_sensor_log(episode_dir):  # a crashed run's unfinished log does not count
        exporter(episode_dir, out_dir)
        return
    with tempfile.TemporaryDirectory(prefix="hsb-resim-") as tmp:
        exporter(resimulate_with_log(episode_dir, Path(tmp)), out_dir)


def resimulate_with_log(episode_dir: Path, work_dir: Path) -> Path:
    """Re-run the episode of episode_dir with recording on into work_dir; same seed, same sensor data."""
    from harness.episode import Episode
    from harness.spec import EpisodeSpec

    spec = EpisodeSpec.from_yaml_file(episode_dir / "spec.yaml").model_copy(update={"record": True})
    resim_dir = work_dir / episode_dir.name
    Episode(spec, resim_dir).run()
    return resim_dir
