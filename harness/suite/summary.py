"""Episode folders of a suite run -> summary.json and summary.csv.

Groups are (SLAM system, navigation mode, scene family); within a group the statistics run over seeds.
How failures enter (an episode fails when it fell, timed out, errored, or reported tracking lost on more
than the suite's lost_fail_frac of its frames):
- `suite.success` is 1 for an episode that did not fail and 0 for one that did, errors included, so the
  success rate is over every episode of the group.
- Every other metric is averaged over the episodes that have a value for it, failed ones included (a
  fallen episode's ATE up to its fall counts). An episode without a value (an error, a trajectory too
  short to score) is not silently dropped: it is named in the row's `excluded`, and `n` says how many of
  `n_episodes` the mean covers. Every row also lists the group's failures.
"""

from __future__ import annotations

import csv
import io
import math
import time
from pathlib import Path

from harness.atomic import write_json_atomic, write_text_atomic
from harness.suite.stats import describe

SUMMARY_VERSION = "1"
_METRIC_SECTIONS = ("slam", "nav", "robot", "compute")
_EPISODE_NUMBERS = ("duration_s", "frames")
VERSION_KEYS = ("project", "scenes", "walker", "sensors")  # what compare refuses to mix
CSV_COLUMNS = ("slam", "nav", "scene", "metric", "n", "n_episodes", "mean", "median", "ci_low", "ci_high",
               "oracle", "failures", "excluded")


def flat_metrics(metrics: dict) -> dict[str, float | None]:
    """Numeric leaves of metrics.json as dotted names (bools as 0/1), plus derived compute.wall_ms_per_frame."""
    out: dict[str, float | None] = {}
    for section in _METRIC_SECTIONS:
        for k, v in (metrics.get(section) or {}).items():
            if isinstance(v, bool):
                out[f"{section}.{k}"] = float(v)
            elif isinstance(v, (int, float)) and math.isfinite(v):
                out[f"{section}.{k}"] = float(v)
            elif v is None:
                out[f"{section}.{k}"] = None
    ep = metrics.get("episode") or {}
    for k in _EPISODE_NUMBERS:
        v = ep.get(k)
        out[f"episode.{k}"] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    wall, frames = out.get("compute.wall_s"), out.get("episode.frames")
    out["compute.wall_ms_per_frame"] = 1000.0 * wall / frames if wall is not None and frames else None
    return out


def failure_reason(metrics: dict, lost_fail_frac: float) -> str | None:
    """Why an episode counts as a failure (fell | timeout | error | lost 0.62 > 0.5), or None."""
    status = metrics.get("status")
    if status != "ok":
        return status
    lost = (metrics.get("slam") or {}).get("tracking_lost_frac")
    if isinstance(lost, (int, float)) and lost > lost_fail_frac:
        return f"lost {lost:.2f} > {lost_fail_frac:g}"
    return None


def episode_record(metrics: dict, episode_dir: Path, lost_fail_frac: float) -> dict:
    ep = metrics.get("episode") or {}
    reason = failure_reason(metrics, lost_fail_frac)
    flat = flat_metrics(metrics)
    flat["suite.success"] = 0.0 if reason else 1.0
    return {
        "id": episode_dir.name, "scene": ep.get("scene"), "seed": ep.get("seed"), "slam": ep.get("slam"),
        "nav": ep.get("nav"), "oracle_slam": bool(ep.get("oracle_slam")), "status": metrics.get("status"),
        "failure": reason, "error": metrics.get("error"), "versions": metrics.get("versions"),
        "metrics": flat,
    }


def build_summary(suite, records: list[dict], run_info: dict) -> dict:
    """The summary of a suite run: episodes (one record each, in matrix order), groups with statistics
    per metric, the versions that produced them, and how the run was executed."""
    metric_names = sorted({k for r in records for k, v in r["metrics"].items() if v is not None})
    groups = []
    for key in _group_keys(records):
        members = [r for r in records if (r["slam"], r["nav"], r["scene"]) == key]
        failures = [f"{r['id']}: {r['failure']}" for r in members if r["failure"]]
        stats = {}
        for name in metric_names:
            values = [r["metrics"][name] for r in members if r["metrics"].get(name) is not None]
            excluded = [f"{r['id']}: {r['status']}" for r in members if r["metrics"].get(name) is None]
            stats[name] = {**describe(values, key=f"{'/'.join(key)}/{name}", seed=suite.bootstrap_seed,
                                      resamples=suite.bootstrap_resamples),
                           "excluded": excluded}
        groups.append({"slam": key[0], "nav": key[1], "scene": key[2], "oracle": members[0]["oracle_slam"],
                       "n_episodes": len(members), "failures": failures, "metrics": stats})
    counts = {s: sum(r["status"] == s for r in records) for s in ("ok", "fell", "timeout", "error")}
    return {
        "summary_version": SUMMARY_VERSION,
        "suite": suite.name, "suite_digest": suite.digest(), "description": suite.description,
        "lost_fail_frac": suite.lost_fail_frac,
        "bootstrap": {"resamples": suite.bootstrap_resamples, "seed": suite.bootstrap_seed, "level": 0.95,
                      "method": "percentile bootstrap of the mean over seeds"},
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "run": run_info,
        "versions": _versions(records),
        "counts": counts,
        "n_episodes": len(records),
        "failures": [f"{r['id']}: {r['failure']}" for r in records if r["failure"]],
        "groups": groups,
        "episodes": records,
    }


def _group_keys(records: list[dict]) -> list[tuple]:
    keys: list[tuple] = []
    for r in records:
        k = (r["slam"], r["nav"], r["scene"])
        if k not in keys:
            keys.append(k)
    return keys


def _versions(records: list[dict]) -> dict:
    """The versions that produced the episodes; a key whose episodes disagree (a run resumed after an
    upgrade) is a sorted list of all of them, which compare treats as a mismatch."""
    out: dict = {}
    for key in VERSION_KEYS:
        seen = sorted({str(r["versions"][key]) for r in records if r.get("versions") and key in r["versions"]})
        out[key] = seen[0] if len(seen) == 1 else (seen or None)
    pk = next((r["versions"].get("packages") for r in records if r.get("versions")), None)
    out["packages"] = pk
    return out


def summary_csv(summary: dict) -> str:
    """One row per system x nav x family x metric."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for g in summary["groups"]:
        for name, s in g["metrics"].items():
            w.writerow([g["slam"], g["nav"], g["scene"], name, s["n"], g["n_episodes"],
                        *("" if s[k] is None else repr(s[k]) for k in ("mean", "median", "ci_low", "ci_high")),
                        int(g["oracle"]), "; ".join(g["failures"]), "; ".join(s["excluded"])])
    return buf.getvalue()


def write_summary(run_dir: Path, summary: dict) -> None:
    write_json_atomic(run_dir / "summary.json", summary)
    write_text_atomic(run_dir / "summary.csv", summary_csv(summary))
