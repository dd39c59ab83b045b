"""`hsb suite` end to end on the tiny suite (real episodes, each in its own process): local and Ray give
the same metrics, a SIGKILLed suite resumes without losing or rerunning a finished episode, a killed
episode process is an error episode while the suite goes on, summary.csv and report.md hold what they
promise, and `hsb compare` judges real summaries."""

from __future__ import annotations

import copy
import csv
import ipaddress
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

ROOT = Path(__file__).resolve().parents[1]
TIMING_SECTIONS = ("compute",)  # wall time, CPU time, RSS: what may differ between two runs


def hsb_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "harness.cli", *args]


def hsb(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(hsb_cmd(*args), cwd=ROOT, env=dict(os.environ, MUJOCO_GL="egl"),
                          capture_output=True, text=True, timeout=timeout)


def episode_dirs(run_dir: Path) -> list[Path]:
    return sorted(p for p in run_dir.iterdir() if (p / "spec.yaml").is_file())


def finished_metrics(out: Path) -> list[Path]:
    """metrics.json files under the run folders of out (not through the `latest` link)."""
    return sorted(p for p in out.glob("*/*/metrics.json") if p.parents[1].name != "latest")


def without_timings(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in TIMING_SECTIONS}


def run_watching_sockets(*args: str) -> tuple[subprocess.CompletedProcess, set[str]]:
    """Run hsb; also return the addresses of every listening socket its process tree opened."""
    proc = subprocess.Popen(hsb_cmd(*args), cwd=ROOT, env=dict(os.environ, MUJOCO_GL="egl"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    listening: set[str] = set()

    def watch() -> None:  # every listening socket of the suite's process tree while it runs
        parent = psutil.Process(proc.pid)
        while proc.poll() is None:
            try:
                pids = {parent.pid} | {c.pid for c in parent.children(recursive=True)}
                for c in psutil.net_connections(kind="inet"):
                    if c.status == psutil.CONN_LISTEN and c.pid in pids:
                        listening.add(c.laddr.ip)
            except (psutil.Error, OSError):
                pass
            time.sleep(0.5)

    watcher = threading.Thread(target=watch)
    watcher.start()
    stdout, stderr = proc.communicate(timeout=600)
    watcher.join()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), listening


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local")
    r, listening = run_watching_sockets("suite", "tiny", "--executor", "local", "--workers", "2", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "suite tiny: 4 episodes (ran 4, 0 finished before)" in r.stdout
    assert listening == set()  # the local pool opens no network socket
    return (out / "latest").resolve()


def test_ray_gives_the_same_metrics_as_local_and_listens_on_loopback_only(local_run, tmp_path):
    r, listening = run_watching_sockets("suite", "tiny", "--executor", "ray", "--workers", "2", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-3000:]
    ray_run = (tmp_path / "latest").resolve()
    local_eps, ray_eps = episode_dirs(local_run), episode_dirs(ray_run)
    assert [p.name for p in local_eps] == [p.name for p in ray_eps] and len(local_eps) == 4
    for a, b in zip(local_eps, ray_eps):
        ma, mb = (json.loads((p / "metrics.json").read_text()) for p in (a, b))
        assert without_timings(ma) == without_timings(mb), a.name
        for f in ("gt.tum", "est_final.tum", "est_online.tum", "imu.csv"):
            assert (a / f).read_bytes() == (b / f).read_bytes(), (a.name, f)
    sa, sb = (json.loads((r / "summary.json").read_text()) for r in (local_run, ray_run))
    assert sb["run"]["executor"] == "ray" and sa["run"]["executor"] == "local"
    for ga, gb in zip(sa["groups"], sb["groups"]):
        assert {k: v for k, v in ga["metrics"].items() if not k.startswith("compute.")} == \
               {k: v for k, v in gb["metrics"].items() if not k.startswith("compute.")}
    assert listening, "the Ray run opened no listening socket: the watcher saw nothing"
    assert all(ipaddress.ip_address(ip.removeprefix("::ffff:")).is_loopback for ip in listening), listening


def test_summary_csv_has_one_row_per_system_family_metric_and_lists_failures(local_run):
    pandas = pytest.importorskip("pandas")
    table = pandas.read_csv(local_run / "summary.csv")
    summary = json.loads((local_run / "summary.json").read_text())
    metrics = {m for g in summary["groups"] for m in g["metrics"]}
    assert len(table) == len(summary["groups"]) * len(metrics) == len(table.drop_duplicates(
        ["slam", "nav", "scene", "metric"]))
    assert set(table["scene"]) == {"corridor", "apartment"} and set(table["slam"]) == {"oracle"}
    assert {"slam.ate_rmse_m", "suite.success", "robot.distance_m", "compute.wall_ms_per_frame"} <= metrics
    for scene in ("corridor", "apartment"):
        statuses = {p.name: json.loads((p / "metrics.json").read_text())["status"]
                    for p in episode_dirs(local_run) if p.name.startswith(scene)}
        row = table[(table.scene == scene) & (table.metric == "suite.success")].iloc[0]
        assert row["n"] == row["n_episodes"] == 2  # every episode enters the success rate
        assert row["mean"] == pytest.approx(sum(s == "ok" for s in statuses.values()) / 2)
        failed = [f"{i}: {s}" for i, s in statuses.items() if s != "ok"]
        listed = row["failures"] if isinstance(row["failures"], str) else ""
        assert sorted(filter(None, listed.split("; "))) == sorted(failed)
        dist = [json.loads((p / "metrics.json").read_text())["robot"]["distance_m"]
                for p in episode_dirs(local_run) if p.name.startswith(scene)]
        drow = table[(table.scene == scene) & (table.metric == "robot.distance_m")].iloc[0]
        assert drow["mean"] == pytest.approx(sum(dist) / 2)
        assert drow["ci_low"] <= drow["mean"] <= drow["ci_high"]


def test_report_references_plots_that_exist(local_run):
    report = (local_run / "report.md").read_text()
    refs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert {"plots/ate.png", "plots/success.png", "plots/time_per_frame.png", "plots/worst_1.png"} <= set(refs)
    for ref in refs:
        data = (local_run / ref).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, ref
    assert sorted(refs) == sorted(f"plots/{p.name}" for p in (local_run / "plots").iterdir())
    assert "| oracle (oracle) | tour | corridor | 2 |" in report


def test_sigkill_then_resume_loses_and_reruns_nothing(tmp_path):
    proc = subprocess.Popen(hsb_cmd("suite", "tiny", "--workers", "2", "--out", str(tmp_path)), cwd=ROOT,
                            env=dict(os.environ, MUJOCO_GL="egl"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    finished: list[Path] = []
    while time.monotonic() < deadline and proc.poll() is None:
        finished = finished_metrics(tmp_path)
        if finished:
            break
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = finished_metrics(tmp_path)
    assert 1 <= len(finished) < 4, "the suite must be killed mid-run"
    before = {p.parent.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in finished}
    time.sleep(2.0)  # an orphaned episode process would finish and write here: it must have died too
    assert sorted(p.parent.name for p in finished_metrics(tmp_path)) == sorted(before)
    r = hsb("suite", "tiny", "--workers", "2", "--resume", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"(ran {4 - len(before)}, {len(before)} finished before)" in r.stdout
    run_dir = (tmp_path / "latest").resolve()
    assert len([p for p in tmp_path.glob("*/suite.yaml") if p.parent.name != "latest"]) == 1  # resumed in place, no second run folder
    for name, (mtime, data) in before.items():
        p = run_dir / name / "metrics.json"
        assert (p.stat().st_mtime_ns, p.read_bytes()) == (mtime, data), f"{name} was rerun"
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["n_episodes"] == 4 and summary["run"]["skipped"] == len(before)
    assert sum(summary["counts"].values()) == 4


def test_killed_episode_process_is_an_error_episode_and_the_suite_goes_on(tmp_path):
    suite = tmp_path / "two.yaml"
    suite.write_text("name: two\ndefaults: {tour_length_m: 3.0, duration_s: 12.0}\nmatrix:\n"
                     "  - {scenes: [corridor], seeds: [1, 2], slam: [oracle], nav: [tour]}\n")
    out = tmp_path / "runs"
    proc = subprocess.Popen(hsb_cmd("suite", str(suite), "--workers", "1", "--out", str(out)), cwd=ROOT,
                            env=dict(os.environ, MUJOCO_GL="egl"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    victim = None
    deadline = time.monotonic() + 120
    while victim is None and time.monotonic() < deadline:  # the first episode's process, as the OOM killer would
        for child in parent.children(recursive=True):
            if "harness.suite.worker" in " ".join(child.cmdline()):
                victim = child
                break
        time.sleep(0.1)
    assert victim is not None
    victim.kill()
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr[-3000:]
    run_dir = (out / "latest").resolve()
    summary = json.loads((run_dir / "summary.json").read_text())
    first, second = summary["episodes"]
    assert first["status"] == "error" and "signal 9" in first["error"]
    assert second["status"] in ("ok", "timeout", "fell")  # the suite went on
    events = [json.loads(line) for line in (run_dir / first["id"] / "events.jsonl").read_text().splitlines()]
    assert events[-1]["type"] == "error" and "traceback" in events[-1]
    assert f"{first['id']}: error" in summary["failures"]
    ate = next(g for g in summary["groups"])["metrics"]["suite.success"]
    assert ate["n"] == 2  # the error episode counts in the success rate


# --- hsb compare on real summaries ---------------------------------------------------------------------
def _write(path: Path, summary: dict) -> Path:
    path.write_text(json.dumps(summary))
    return path


def test_compare_exit_codes_on_real_summaries(local_run, tmp_path):
    real = json.loads((local_run / "summary.json").read_text())
    current = local_run / "summary.json"
    r = hsb("compare", str(current), str(current))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "no detectable change" in r.stdout and "regression" not in r.stdout.replace("0 regressions", "")

    worse = copy.deepcopy(real)  # the baseline walked less far and was worse in ATE by 5 cm everywhere
    for e in worse["episodes"]:
        if e["metrics"].get("slam.ate_rmse_m") is not None:
            e["metrics"]["slam.ate_rmse_m"] += 0.05
    worse_path = _write(tmp_path / "worse.json", worse)
    r = hsb("compare", str(current), str(worse_path))
    assert r.returncode == 0, r.stdout
    assert "better" in r.stdout
    r = hsb("compare", str(worse_path), str(current))  # judged against a baseline better beyond tolerance
    assert r.returncode == 1, r.stdout
    row = next(line for line in r.stdout.splitlines() if "slam.ate_rmse_m" in line and "regression" in line)
    assert "+0.05 [+0.05, +0.05]" in row  # metric, both values and the paired interval in one row

    missing = copy.deepcopy(real)
    dropped = missing["episodes"].pop(0)
    r = hsb("compare", str(_write(tmp_path / "missing.json", missing)), str(current))
    assert r.returncode == 1 and f"missing from the current run: {dropped['scene']} seed {dropped['seed']}" in r.stdout

    errored = copy.deepcopy(real)
    errored["episodes"][1].update(status="error", error="RuntimeError: boom", failure="error")
    r = hsb("compare", str(_write(tmp_path / "errored.json", errored)), str(current))
    assert r.returncode == 1 and "new errors:" in r.stdout and "boom" in r.stdout

    other_walker = copy.deepcopy(real)
    other_walker["versions"]["walker"] = "9.9.9"
    path = _write(tmp_path / "walker.json", other_walker)
    r = hsb("compare", str(current), str(path))
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert "refusing to compare: walker version 9.9.9 (baseline)" in r.stderr
    r = hsb("compare", str(current), str(path), "--force")
    assert r.returncode == 0 and "version mismatches (--force): walker" in r.stdout

    other_suite = copy.deepcopy(real)
    other_suite["suite"] = "smoke"
    path = _write(tmp_path / "smoke.json", other_suite)
    r = hsb("compare", str(current), str(path))
    assert r.returncode == 2 and "baseline is from suite 'smoke'" in r.stderr
    out = tmp_path / "runs"
    r = hsb("suite", "tiny", "--baseline", str(path), "--out", str(out))
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "is from suite 'smoke', not 'tiny'" in r.stderr
    assert not out.exists()
