"""The story of `hsb suite`: plan the run folder, run what is not finished, summarize, report.

A run folder (OUT/<stamp>/) holds suite.yaml (the validated suite it runs), one folder per episode and,
once every episode has finished, summary.json, summary.csv and report.md. An episode is finished when
its metrics.json is present and valid (written atomically, last); --resume picks the newest run of the
same suite in OUT and runs only the unfinished episodes, so a killed suite loses only those in flight.
"""

from __future__ import annotations

import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from harness.atomic import write_text_atomic
from harness.suite.executors import STATUSES, make_executor, read_finished
from harness.suite.matrix import SuiteError, SuiteSpec
from harness.suite.summary import build_summary, episode_record, write_summary

SUITE_FILE = "suite.yaml"


@dataclass
class SuiteRun:
    run_dir: Path
    summary: dict
    ran: list[str]       # episode ids run by this call
    skipped: list[str]   # finished before this call (--resume)


def run_suite(suite: SuiteSpec, out_root: Path, executor: str = "local", workers: int = 1,
              address: str | None = None, resume: bool = False, progress: bool = True) -> SuiteRun:
    specs = suite.episodes()
    run_dir = find_resumable(out_root, suite) if resume else _new_run(out_root, suite)
    pending, skipped = _plan(run_dir, specs)
    timing: dict[str, float] = {}
    ran = _execute(pending, executor, workers, address, len(specs), len(skipped), progress,
                   initial=_count_statuses(run_dir, skipped), timing=timing)
    summary = summarize(run_dir, suite, specs, {"executor": executor, "workers": workers, "resumed": resume,
                                                "skipped": len(skipped), **timing})
    from harness.suite.report import write_report

    write_report(run_dir, summary)
    return SuiteRun(run_dir, summary, ran, skipped)


def _new_run(out_root: Path, suite: SuiteSpec) -> Path:
    from harness.episode import new_run_dir

    run_dir = new_run_dir(out_root)
    write_text_atomic(run_dir / SUITE_FILE, yaml.safe_dump(
        {"digest": suite.digest(), **suite.model_dump(mode="json")}, sort_keys=False))
    return run_dir


def find_resumable(out_root: Path, suite: SuiteSpec) -> Path:
    """The newest run of this suite under out_root (SuiteError if there is none, or if the suite file
    has changed since: resuming it would mix two suites in one summary). Points `latest` at it."""
    out_root = Path(out_root)
    runs = sorted((p for p in out_root.glob("*/" + SUITE_FILE) if not p.parent.is_symlink()),
                  key=lambda p: p.parent.name, reverse=True)
    for path in runs:
        data = yaml.safe_load(path.read_text()) or {}
        if data.get("name") != suite.name:
            continue
        if data.get("digest") != suite.digest():
            raise SuiteError(f"cannot resume {path.parent}: suite {suite.name} has changed since it started "
                             f"(digest {data.get('digest')} != {suite.digest()}); run it without --resume")
        _point_latest(out_root, path.parent)
        return path.parent
    raise SuiteError(f"nothing to resume: no run of suite {suite.name} in {out_root}")


def _point_latest(out_root: Path, run_dir: Path) -> None:
    latest = out_root / "latest"
    tmp = out_root / f".latest.{run_dir.name}"
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(run_dir.name)
    tmp.replace(latest)  # atomic: `latest` is never missing


def _plan(run_dir: Path, specs) -> tuple[list[Path], list[str]]:
    """Folders of the episodes still to run (an unfinished folder is cleared and gets its spec.yaml),
    and the ids of those finished before."""
    pending, skipped = [], []
    for spec in specs:
        d = run_dir / spec.episode_id
        if read_finished(d) is not None:
            skipped.append(spec.episode_id)
            continue
        if d.exists():  # killed in flight: its partial files would mix with the rerun's
            shutil.rmtree(d)
        d.mkdir(parents=True)
        write_text_atomic(d / "spec.yaml", spec.to_yaml())
        pending.append(d)
    return pending, skipped


def _count_statuses(run_dir: Path, ids: list[str]) -> dict[str, int]:
    counts = dict.fromkeys(STATUSES, 0)
    for i in ids:
        counts[read_finished(run_dir / i)["status"]] += 1
    return counts


def _execute(pending: list[Path], kind: str, workers: int, address: str | None, total: int, done: int,
             progress: bool, initial: dict[str, int], timing: dict[str, float]) -> list[str]:
    """Run the pending episodes with a progress bar; timing gets executor_start_s (starting the pool or
    the Ray cluster) and execute_wall_s (from then until the last episode finished), in seconds."""
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    counts = dict(initial)
    show = lambda: "  ".join(f"{s} {counts[s]}" for s in STATUSES)  # noqa: E731
    ran: list[str] = []
    if not pending:
        return ran
    t0 = time.perf_counter()
    executor = make_executor(kind, workers, address)
    timing["executor_start_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    columns = (TextColumn("suite"), BarColumn(), MofNCompleteColumn(), TextColumn("eta"), TimeRemainingColumn(),
               TimeElapsedColumn(), TextColumn("{task.fields[counts]}"))
    console = Console(file=sys.stderr)
    try:
        with Progress(*columns, console=console, disable=not progress) as bar:
            task = bar.add_task("suite", total=total, completed=done, counts=show())
            for episode_dir, status in executor.run(pending):
                counts[status] += 1
                ran.append(episode_dir.name)
                bar.update(task, advance=1, counts=show())
                if not console.is_terminal and progress:  # CI logs: one line per finished episode
                    print(f"[{done + len(ran)}/{total}] {status:7s} {episode_dir.name}  ({show()})",
                          file=sys.stderr, flush=True)
    finally:
        timing["execute_wall_s"] = time.perf_counter() - t1
        executor.close()
    return ran


def summarize(run_dir: Path, suite: SuiteSpec, specs, run_info: dict) -> dict:
    """Read every episode of the matrix from run_dir and write summary.json and summary.csv."""
    records = []
    for spec in specs:
        d = run_dir / spec.episode_id
        metrics = read_finished(d)
        if metrics is None:
            raise SuiteError(f"episode {spec.episode_id} has no valid metrics.json in {run_dir}")
        records.append(episode_record(metrics, d, suite.lost_fail_frac))
    summary = build_summary(suite, records, {**run_info, "finished_utc": time.strftime(
        "%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    write_summary(run_dir, summary)
    return summary
