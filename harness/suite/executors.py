"""Executors: run suite episodes, each in a fresh process, and yield each one's status as it finishes.

Both executors start the same command for an episode (`python -m harness.suite.worker EPISODE_DIR`), so
an episode's data and scores do not depend on which one ran it:

- local: a thread per worker slot, each waiting on one subprocess at a time (the threads only wait;
  the episodes run in their own processes, one per core).
- ray: a Ray task per episode runs the same subprocess in a node-local temporary folder and returns the
  folder's files, which the driver writes into the run (metrics.json last), so a cluster needs no shared
  file system. Without --address a local Ray is started for the run, bound to 127.0.0.1 with the
  dashboard off, and shut down after.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import traceback
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Iterable, Iterator

from harness.atomic import write_bytes_atomic, write_json_atomic

STATUSES = ("ok", "fell", "timeout", "error")
WORKER_LOG = "worker.log"  # the episode process's stdout and stderr


def read_finished(episode_dir: Path) -> dict | None:
    """The episode's metrics if it finished (metrics.json present, parses, has a known status), else None."""
    try:
        metrics = json.loads((Path(episode_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(metrics, dict) or metrics.get("status") not in STATUSES:
        return None
    return metrics


def _worker_env() -> dict:
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault("MUJOCO_GL", "egl")
    return env


def run_episode_process(episode_dir: Path) -> str | None:
    """Run the episode whose spec.yaml is in episode_dir in a fresh Python process; return its status,
    or None if it was interrupted (Ctrl-C: left unfinished for --resume). If the process dies without
    writing metrics.json (a segfault, the OOM killer), an error episode is recorded for it with the tail
    of its output as the traceback."""
    from harness.suite.worker import INTERRUPTED

    episode_dir = Path(episode_dir)
    with open(episode_dir / WORKER_LOG, "wb") as log:
        proc = subprocess.run([sys.executable, "-m", "harness.suite.worker", str(episode_dir)],
                              stdout=log, stderr=subprocess.STDOUT, env=_worker_env())
    metrics = read_finished(episode_dir)
    if metrics is None and proc.returncode in (INTERRUPTED, -signal.SIGINT):
        return None
    if metrics is None:
        tail = (episode_dir / WORKER_LOG).read_bytes()[-4000:].decode(errors="replace")
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
        record_dead_worker(episode_dir, f"episode process died ({how}) before writing metrics.json", tail)
        metrics = read_finished(episode_dir)
    return metrics["status"]


def record_dead_worker(episode_dir: Path, error: str, tail: str) -> None:
    """An error episode for a process that could not record its own end."""
    import yaml

    spec = yaml.safe_load((episode_dir / "spec.yaml").read_text())
    with open(episode_dir / "events.jsonl", "a") as f:
        f.write(json.dumps({"t": None, "type": "error", "error": error, "traceback": tail}) + "\n")
    write_json_atomic(episode_dir / "metrics.json", {
        "status": "error",
        "error": error,
        "episode": {"id": episode_dir.name, "scene": spec["scene"], "seed": spec["seed"], "robot": spec["robot"],
                    "slam": spec["slam"], "nav": spec["nav"], "duration_s": None},
    })


class LocalExecutor:
    """A pool of `workers` episode processes on this machine."""

    name = "local"

    def __init__(self, workers: int):
        self.workers = max(1, int(workers))

    def run(self, episode_dirs: Iterable[Path]) -> Iterator[tuple[Path, str]]:
        """Yield (episode_dir, status) as episodes finish."""
        with ThreadPoolExecutor(self.workers, thread_name_prefix="hsb-episode") as pool:
            futures = {pool.submit(run_episode_process, d): d for d in episode_dirs}
            try:
                for fut in _as_completed(futures):
                    status = fut.result()
                    if status is not None:
                        yield futures[fut], status
            finally:
                for fut in futures:
                    fut.cancel()

    def close(self) -> None:
        pass


def _as_completed(futures):
    pending = set(futures)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        yield from done


def _ray_episode(spec_yaml: str, episode_name: str) -> dict[str, bytes]:
    """A Ray task: the episode in a node-local temporary folder, returned as {relative path: bytes}."""
    with tempfile.TemporaryDirectory(prefix="hsb-ray-") as tmp:
        episode_dir = Path(tmp) / episode_name
        episode_dir.mkdir()
        (episode_dir / "spec.yaml").write_text(spec_yaml)
        try:
            run_episode_process(episode_dir)
        except Exception:  # noqa: BLE001 - whatever went wrong on the node is recorded, not lost
            record_dead_worker(episode_dir, "episode task failed on its Ray node", traceback.format_exc())
        return {str(p.relative_to(episode_dir)): p.read_bytes()
                for p in sorted(episode_dir.rglob("*")) if p.is_file()}


class RayExecutor:
    """Episodes as Ray tasks on a local Ray started for the run, or on the cluster at `address`."""

    name = "ray"

    def __init__(self, workers: int, address: str | None = None):
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no phoning home from a benchmark run
        if not address:
            # Ray rewrites a 127.0.0.1 node address to the machine's IP and then binds its gRPC servers
            # to all interfaces; with "clusters" off (read when ray is imported) the node is 127.0.0.1
            # and every server listens on loopback only.
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        import ray

        self.ray = ray
        self.workers = max(1, int(workers))
        env_vars = {k: os.environ[k] for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "OPENBLAS_NUM_THREADS",
                                                "PYTHONPATH") if k in os.environ}
        common = dict(include_dashboard=False, log_to_driver=False, configure_logging=False,
                      runtime_env={"env_vars": env_vars})
        if address:
            ray.init(address=address, **common)
        else:  # a private single-node cluster: only 127.0.0.1 sockets, gone when the run ends
            ray.init(num_cpus=self.workers, **common)
        # The Ray worker only waits on the episode's own fresh subprocess, so it is reused across tasks:
        # max_calls=1 would also start and import a new Ray worker (seconds of CPU) for every episode.
        self._task = ray.remote(num_cpus=1)(_ray_episode)

    def run(self, episode_dirs: Iterable[Path]) -> Iterator[tuple[Path, str]]:
        ray = self.ray
        queue = list(episode_dirs)
        in_flight: dict = {}
        while queue or in_flight:
            while queue and len(in_flight) < self.workers:  # at most `workers` episodes in flight
                d = queue.pop(0)
                in_flight[self._task.remote((d / "spec.yaml").read_text(), d.name)] = d
            done, _ = ray.wait(list(in_flight), num_returns=1)
            d = in_flight.pop(done[0])
            files = ray.get(done[0])
            if "metrics.json" in files:  # absent only when the episode was interrupted: left for --resume
                yield d, _unpack(files, d)

    def close(self) -> None:
        self.ray.shutdown()


def _unpack(files: dict[str, bytes], episode_dir: Path) -> str:
    """Write a Ray task's episode files into the run, metrics.json last (it marks the episode finished)."""
    for rel, data in files.items():
        if rel != "metrics.json":
            write_bytes_atomic(episode_dir / rel, data)
    write_bytes_atomic(episode_dir / "metrics.json", files["metrics.json"])
    return read_finished(episode_dir)["status"]


def make_executor(kind: str, workers: int, address: str | None = None):
    if kind == "local":
        if address:
            raise ValueError("--address is for --executor ray")
        return LocalExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers, address)
    raise ValueError(f"unknown executor {kind!r}; valid: local, ray")
