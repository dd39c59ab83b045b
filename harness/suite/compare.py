"""`hsb compare CURRENT BASELINE`: is the current suite run worse than the baseline, beyond chance?

Episodes are paired by (scene, seed, SLAM system, nav mode). For each group (system, nav, family) and
each metric in the tolerances file, the paired differences current - baseline get a seeded 95 %
bootstrap interval of their mean. Oriented so that positive is worse, the verdict is
- regression: the whole interval lies beyond the tolerance (rel * |baseline mean| + abs),
- better: the whole interval lies below zero,
- within tolerance: the interval excludes zero but not beyond the tolerance,
- no detectable change: the interval contains zero.
A single pair has no spread to resample: its interval is its difference.
Exit code (compare_exit_code): 1 on a regression, a baseline episode missing from the current run, or an
episode that errors now and did not before; 0 otherwise. Summaries of different suites, or (unless
forced) of different project, scene-generator, walker or sensor versions, are refused.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from harness.suite.stats import bootstrap_mean_ci
from harness.suite.summary import VERSION_KEYS

DEFAULT_TOLERANCES = Path(__file__).resolve().parents[2] / "results" / "baselines" / "tolerances.yaml"


class CompareError(ValueError):
    """Summaries that cannot be compared: one line, exit 2."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Tolerance(_Strict):
    worse: str = Field(pattern="^(higher|lower)$", description="which direction is a regression")
    rel: float = Field(0.0, ge=0.0, description="share of the baseline mean")
    abs: float = Field(0.0, ge=0.0, description="in the metric's own unit")


class Tolerances(_Strict):
    bootstrap_resamples: int = Field(2000, ge=100)
    bootstrap_seed: int = Field(0, ge=0)
    metrics: dict[str, Tolerance] = Field(min_length=1)


def load_tolerances(path: Path | None = None) -> Tolerances:
    import yaml

    path = Path(path or DEFAULT_TOLERANCES)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise CompareError(f"tolerances file not found: {path}") from None
    except yaml.YAMLError as exc:
        raise CompareError(f"{path}: not a safe YAML file: {getattr(exc, 'problem', exc)}") from None
    try:
        return Tolerances.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"]
        raise CompareError(f"{path}: {'.'.join(map(str, err['loc']))}: {msg}") from None


def load_summary(path: Path) -> dict:
    """A summary.json, or a suite run folder holding one."""
    path = Path(path)
    if path.is_dir():
        path = path / "summary.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CompareError(f"summary not found: {path}") from None
    except ValueError as exc:
        raise CompareError(f"{path}: not a JSON summary: {exc}") from None
    if not isinstance(data, dict) or "suite" not in data or "episodes" not in data:
        raise CompareError(f"{path}: not a suite summary (no suite / episodes)")
    return data


@dataclass
class Row:
    slam: str
    nav: str
    scene: str
    metric: str
    n_pairs: int
    baseline_mean: float
    current_mean: float
    diff_mean: float          # current - baseline
    diff_ci: tuple[float, float]
    tolerance: float          # in the metric's unit, in the worse direction
    verdict: str


@dataclass
class Comparison:
    suite: str
    rows: list[Row] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)      # in the baseline, not in the current run
    added: list[str] = field(default_factory=list)        # in the current run only
    new_errors: list[str] = field(default_factory=list)
    new_failures: list[str] = field(default_factory=list)  # fell / timeout / lost now, not before (not errors)
    version_notes: list[str] = field(default_factory=list)  # mismatches accepted with --force

    @property
    def regressions(self) -> list[Row]:
        return [r for r in self.rows if r.verdict == "regression"]

    @property
    def exit_code(self) -> int:
        return 1 if (self.regressions or self.missing or self.new_errors) else 0


def _key(e: dict) -> tuple:
    return (e["scene"], e["seed"], e["slam"], e["nav"])


def _name(k: tuple) -> str:
    return f"{k[0]} seed {k[1]} {k[2]} {k[3]}"


def check_comparable(current: dict, baseline: dict, force: bool) -> list[str]:
    """CompareError unless the two are the same suite and, unless forced, the same versions; returns
    the version mismatches that force let through."""
    if current["suite"] != baseline["suite"]:
        raise CompareError(f"baseline is from suite {baseline['suite']!r}, the current run from suite "
                           f"{current['suite']!r}: compare runs of the same suite")
    notes = []
    for k in VERSION_KEYS:
        a, b = current.get("versions", {}).get(k), baseline.get("versions", {}).get(k)
        if a != b:
            notes.append(f"{k} version {b} (baseline) vs {a} (current)")
    if notes and not force:
        raise CompareError(f"refusing to compare: {notes[0]}; rerun the baseline or pass --force")
    return notes


def compare(current: dict, baseline: dict, tolerances: Tolerances, force: bool = False) -> Comparison:
    out = Comparison(current["suite"], version_notes=check_comparable(current, baseline, force))
    cur = {_key(e): e for e in current["episodes"]}
    base = {_key(e): e for e in baseline["episodes"]}
    out.missing = [_name(k) for k in base if k not in cur]
    out.added = [_name(k) for k in cur if k not in base]
    for k in base:
        if k in cur:
            if cur[k]["status"] == "error" and base[k]["status"] != "error":
                out.new_errors.append(f"{_name(k)}: {cur[k].get('error') or 'error'}")
            elif cur[k].get("failure") and not base[k].get("failure"):
                out.new_failures.append(f"{_name(k)}: {cur[k]['failure']}")
    groups: dict[tuple, list[tuple]] = {}
    for k in base:
        if k in cur:
            groups.setdefault((k[2], k[3], k[0]), []).append(k)
    for (system, nav, scene), keys in groups.items():
        for metric, tol in tolerances.metrics.items():
            pairs = [(base[k]["metrics"].get(metric), cur[k]["metrics"].get(metric)) for k in keys]
            pairs = [(b, c) for b, c in pairs if b is not None and c is not None]
            if pairs:
                out.rows.append(_row(system, nav, scene, metric, np.array(pairs, float), tol, tolerances))
    return out


def _row(system, nav, scene, metric, pairs: np.ndarray, tol: Tolerance, tols: Tolerances) -> Row:
    b, c = pairs[:, 0], pairs[:, 1]
    d = c - b
    ci = bootstrap_mean_ci(d, key=f"{system}/{nav}/{scene}/{metric}", seed=tols.bootstrap_seed,
                           resamples=tols.bootstrap_resamples) or (float(d[0]), float(d[0]))
    sign = 1.0 if tol.worse == "higher" else -1.0
    lo, hi = sorted((sign * ci[0], sign * ci[1]))  # oriented: positive = worse
    limit = tol.rel * abs(float(b.mean())) + tol.abs
    eps = 1e-12 * max(1.0, abs(float(b.mean())))  # float noise in a difference of equal values is no change
    if lo > limit + eps:
        verdict = "regression"
    elif hi < -eps:
        verdict = "better"
    elif lo > eps:
        verdict = "within tolerance"
    else:
        verdict = "no detectable change"
    return Row(system, nav, scene, metric, len(d), float(b.mean()), float(c.mean()), float(d.mean()),
               (float(ci[0]), float(ci[1])), limit, verdict)


def print_comparison(comp: Comparison, file=None) -> None:
    """A table naming each metric, both values, the paired difference with its interval and the verdict;
    then missing episodes, new errors and new failures."""
    from rich.console import Console
    from rich.table import Table

    console = Console(file=file, width=160)
    table = Table(title=f"compare: suite {comp.suite}", show_lines=False)
    for col, just in (("system / nav / family", "left"), ("metric", "left"), ("pairs", "right"),
                      ("baseline", "right"), ("current", "right"), ("diff (95 % CI)", "right"),
                      ("tolerance", "right"), ("verdict", "left")):
        table.add_column(col, justify=just)
    style = {"regression": "bold red", "better": "green", "within tolerance": "yellow"}
    for r in comp.rows:
        table.add_row(f"{r.slam} / {r.nav} / {r.scene}", r.metric, str(r.n_pairs), f"{r.baseline_mean:.4g}",
                      f"{r.current_mean:.4g}", f"{r.diff_mean:+.3g} [{r.diff_ci[0]:+.3g}, {r.diff_ci[1]:+.3g}]",
                      f"{r.tolerance:.3g}", f"[{style.get(r.verdict, '')}]{r.verdict}[/]" if r.verdict in style
                      else r.verdict)
    console.print(table)
    for title, items in (("version mismatches (--force)", comp.version_notes),
                         ("missing from the current run", comp.missing), ("new errors", comp.new_errors),
                         ("new failures", comp.new_failures), ("not in the baseline", comp.added)):
        for item in items:
            console.print(f"{title}: {item}", highlight=False)
    verdict = ("REGRESSION" if comp.exit_code else "OK")
    console.print(f"{verdict}: {len(comp.regressions)} regressions, {len(comp.missing)} missing, "
                  f"{len(comp.new_errors)} new errors, {len(comp.new_failures)} new failures, "
                  f"{sum(r.verdict == 'better' for r in comp.rows)} better", highlight=False)
