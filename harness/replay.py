"""`hsb replay`: feed a recorded sensor log to any SLAM system and score it, without simulating or
rendering again. One render of a seed then serves every system and every version of one (rendering is
most of an episode's cost on a CPU), and all of them see exactly the same samples.

The replay folder holds what an episode folder holds for SLAM (gt.tum, est_online.tum, est_final.tum,
events.jsonl, metrics.json); metrics.json keeps the recorded episode's scene, seed, walk (robot.*) and
versions, with the replayed system's slam.* and compute.* and a `replay` block naming the source.
Formats: `hsb` (a folder that `hsb run --record` wrote), `tum-rgbd` and `euroc` (those datasets' folders,
as they are published or as `hsb export` writes them; harness/datasets.py).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Iterator

import numpy as np

from harness.atomic import write_json_atomic
from harness.types import Trajectory

REPLAY_FORMATS = ("hsb", "tum-rgbd", "euroc")


class ReplayError(ValueError):
    """Input a replay cannot use (no sensor log, a stream the system needs is not in it, ...)."""


def _samples(log, streams: frozenset[str]) -> Iterator[tuple[str, object, dict | None]]:
    """("imu", ImuSample, gt) and ("frame", Frame, gt) in time order (harness.record.time_ordered);
    only the camera streams in `streams` are decoded (none for a system that takes no images)."""
    from harness.record import time_ordered

    cams = frozenset(streams) & {"left", "right", "depth"}
    return time_ordered(log.imu(), log.frames(load_images=bool(cams), streams=cams))


def prepare(episode_dir: Path, slam_name: str, fmt: str = "hsb", loop_closure: bool = True,
            slam_options: dict | None = None):
    """Open the input and make the system (with constructor options slam_options): (reader, system,
    source metrics). Raises ReplayError (a one-line reason) on input it cannot use, before anything is
    written."""
    import slam.registry
    from harness.record import SensorLogReader, has_sensor_log

    episode_dir = Path(episode_dir)
    if fmt not in REPLAY_FORMATS:
        raise ReplayError(f"replay format {fmt!r} is not available yet; valid: {', '.join(REPLAY_FORMATS)}")
    if not episode_dir.is_dir():
        raise ReplayError(f"no such folder: {episode_dir}")
    if slam_name not in slam.registry.names():
        raise ReplayError(f"unknown SLAM system {slam_name!r}; valid: {', '.join(slam.registry.names())}")
    if not loop_closure and not slam.registry.has_loop_closure(slam_name):
        raise ReplayError(f"--no-loop-closure: SLAM system {slam_name!r} has no loop closure to turn off")
    if fmt == "hsb":
        if not has_sensor_log(episode_dir):
            raise ReplayError(f"{episode_dir} has no finished sensor log (run it with hsb run --record)")
        log = SensorLogReader(episode_dir)
        recorded = set(log.streams) | {"imu"}  # the log always holds the IMU
        source = _source_metrics(episode_dir)
    else:
        from harness.datasets import DatasetError, EurocReader, TumRgbdReader

        try:
            log = (EurocReader if fmt == "euroc" else TumRgbdReader)(episode_dir)
        except DatasetError as exc:
            raise ReplayError(str(exc)) from None
        recorded = set(log.streams)
        source = {"episode": {"id": episode_dir.resolve().name, "dataset": fmt}}
    system = slam.registry.create(slam_name, **(slam_options or {}), **({} if loop_closure else {"loop_closure": False}))
    missing = set(system.streams) - recorded
    if missing:
        raise ReplayError(f"SLAM system {slam_name!r} needs streams {sorted(missing)} that the log of "
                          f"{episode_dir} does not hold (it has {sorted(recorded)})")

    return log, system, source


def replay(episode_dir: Path, slam_name: str, out_dir: Path, fmt: str = "hsb", prepared=None) -> dict:
    """Replay the samples in episode_dir (a sensor log or a dataset of format fmt) into SLAM system
    slam_name; write the replay folder out_dir and return its metrics. prepared: what prepare() gave
    for these arguments (else it is called here)."""
    from harness.driver import SlamDriver
    from harness.episode import EventWriter
    from harness.results import error_result

    episode_dir = Path(episode_dir)
    log, system, source = prepared or prepare(episode_dir, slam_name, fmt)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    events = EventWriter(out_dir / "events.jsonl")
    driver = SlamDriver(system, slam_name)
    try:
        gt_of_frame, final, wall_s = _drive(log, driver, events, episode_dir)
        metrics = _result(log, driver, source, gt_of_frame, final, wall_s, episode_dir, fmt, out_dir, events)
    except Exception as exc:
        import traceback

        events.write(None, "error", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
        events.close()
        write_json_atomic(out_dir / "metrics.json",
                          error_result(exc, replay={"source": str(episode_dir), "format": fmt}))
        raise
    events.close()
    write_json_atomic(out_dir / "metrics.json", metrics)
    return metrics


def _drive(log, driver, events, episode_dir: Path) -> tuple[dict[int, np.ndarray], Trajectory, float]:
    """Every recorded sample into the system, in time order: (ground truth by frame index, the final
    trajectory, wall seconds). Frames without ground truth (outside a dataset's) have none."""
    wall0 = time.perf_counter()
    gt_of_frame: dict[int, np.ndarray] = {}
    driver.reset(log.rig_nominal, lambda i: gt_of_frame[i])
    events.write(0.0, "start", replay_of=str(episode_dir), slam=driver.name)
    for kind, item, gt in _samples(log, driver.streams):
        if kind == "imu":
            driver.on_imu(item)
            continue
        if gt.get("T_world_left_optical") is not None:
            gt_of_frame[item.index] = np.asarray(gt["T_world_left_optical"], dtype=float)
        driver.on_frame(item)
    final = driver.finish()
    return gt_of_frame, final, time.perf_counter() - wall0


def _result(log, driver, source: dict, gt_of_frame: dict, final: Trajectory, wall_s: float, episode_dir: Path,
            fmt: str, out_dir: Path, events) -> dict:
    """Score the replay, write its trajectories and end event; its metrics (harness/results.py)."""
    from harness.formats.tum import write_tum
    from harness.metrics.navigation import no_navigation
    from harness.results import compute_part, replay_result, slam_part

    t = np.array(driver.frame_t)
    t_last = float(t[-1]) if len(t) else 0.0
    with_gt = sorted(gt_of_frame)
    gt = Trajectory.from_matrices(t[with_gt], np.array([gt_of_frame[i] for i in with_gt]).reshape(-1, 4, 4))
    slam_scores = slam_part(driver, gt, final)
    if "unscored_reason" in slam_scores:
        events.write(t_last, "unscored", reason=slam_scores["unscored_reason"])
    sim_s = float(source.get("episode", {}).get("duration_s") or t_last)
    replay_info = {"source": str(episode_dir), "format": fmt, "recorded_status": source.get("status"),
                   "frames_with_gt": len(with_gt), "t0_ns": getattr(log, "t0_ns", None), "frames": len(t)}
    metrics = replay_result(source, driver.name, driver.oracle, replay_info, slam_scores, no_navigation(),
                            compute_part(wall_s, sim_s, None, driver))
    write_tum(out_dir / "gt.tum", gt)
    write_tum(out_dir / "est_online.tum", driver.online())
    write_tum(out_dir / "est_final.tum", final)
    events.write(t_last, "end", status="ok")
    return metrics


def _source_metrics(episode_dir: Path) -> dict:
    path = episode_dir / "metrics.json"
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ReplayError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
