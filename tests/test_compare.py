"""`hsb compare`'s statistics: seeded bootstrap intervals, paired differences, tolerances and verdicts,
on summaries built in the test (the end-to-end exit codes on real suite runs are in test_suite_run.py)."""

from __future__ import annotations

import numpy as np
import pytest

from harness.suite.compare import CompareError, Tolerance, Tolerances, compare, load_tolerances
from harness.suite.stats import bootstrap_mean_ci, describe

VERSIONS = {"project": "0.1.0", "scenes": "1", "walker": "1", "sensors": "1"}


def summary(values: dict[str, list[float]], statuses: list[str] | None = None) -> dict:
    """A summary of len(values[m]) episodes of one group (office, oracle, tour), seeds 0.."""
    n = len(next(iter(values.values())))
    statuses = statuses or ["ok"] * n
    return {"suite": "s", "versions": dict(VERSIONS), "episodes": [
        {"scene": "office", "seed": i, "slam": "oracle", "nav": "tour", "status": statuses[i],
         "failure": None if statuses[i] == "ok" else statuses[i], "error": None,
         "metrics": {m: v[i] for m, v in values.items()}} for i in range(n)]}


TOLS = Tolerances(metrics={"slam.ate_rmse_m": Tolerance(worse="higher", rel=0.10, abs=0.01),
                           "suite.success": Tolerance(worse="lower")})


def verdict(current: dict, baseline: dict, metric: str = "slam.ate_rmse_m") -> str:
    return next(r.verdict for r in compare(current, baseline, TOLS).rows if r.metric == metric)


def test_bootstrap_interval_is_seeded_keyed_and_brackets_the_mean():
    x = np.random.default_rng(5).normal(1.0, 0.2, size=12)
    a = bootstrap_mean_ci(x, key="g/m", seed=0)
    assert a == bootstrap_mean_ci(x, key="g/m", seed=0)  # reproducible
    assert a != bootstrap_mean_ci(x, key="g/other", seed=0)  # one stream per quantity
    assert a[0] < x.mean() < a[1]
    # the percentile interval of the mean is about mean +- 1.96 sd / sqrt(n)
    half = 1.96 * x.std() / np.sqrt(len(x))
    assert (a[1] - a[0]) / 2 == pytest.approx(half, rel=0.2)
    assert bootstrap_mean_ci([1.0], key="k") is None
    d = describe([], key="k")
    assert d["n"] == 0 and d["mean"] is None


def test_a_constant_paired_change_is_found_even_when_seeds_differ_widely():
    base = [0.05, 0.40, 0.10, 0.90, 0.20]  # seeds differ far more than the change
    cur = [b + 0.08 for b in base]  # the tolerance: 10 % of the mean 0.33 m + 1 cm = 4.3 cm
    # unpaired, the two groups' intervals would overlap widely; paired, the change is exact
    assert verdict(summary({"slam.ate_rmse_m": cur}), summary({"slam.ate_rmse_m": base})) == "regression"
    assert verdict(summary({"slam.ate_rmse_m": base}), summary({"slam.ate_rmse_m": cur})) == "better"
    comp = compare(summary({"slam.ate_rmse_m": cur}), summary({"slam.ate_rmse_m": base}), TOLS)
    assert comp.exit_code == 1 and comp.regressions[0].n_pairs == 5


def test_noise_around_zero_is_no_detectable_change_and_a_small_change_is_within_tolerance():
    base = [0.10, 0.12, 0.08, 0.11, 0.09, 0.10]
    noisy = [b + d for b, d in zip(base, [0.05, -0.04, 0.03, -0.05, 0.04, -0.03])]
    assert verdict(summary({"slam.ate_rmse_m": noisy}), summary({"slam.ate_rmse_m": base})) == "no detectable change"
    small = [b + 0.004 for b in base]  # worse, surely, but within 10 % + 1 cm
    assert verdict(summary({"slam.ate_rmse_m": small}), summary({"slam.ate_rmse_m": base})) == "within tolerance"
    assert compare(summary({"slam.ate_rmse_m": small}), summary({"slam.ate_rmse_m": base}), TOLS).exit_code == 0


def test_success_may_not_drop_and_new_failures_are_listed():
    base = summary({"slam.ate_rmse_m": [0.1] * 4, "suite.success": [1.0] * 4})
    cur = summary({"slam.ate_rmse_m": [0.1] * 4, "suite.success": [0.0] * 4}, statuses=["fell"] * 4)
    comp = compare(cur, base, TOLS)
    assert [r.metric for r in comp.regressions] == ["suite.success"]
    assert len(comp.new_failures) == 4 and comp.new_failures[0].endswith(": fell")


def test_episodes_pair_by_scene_and_seed_not_by_order():
    base = summary({"slam.ate_rmse_m": [0.1, 0.5, 0.9]})
    cur = summary({"slam.ate_rmse_m": [0.1, 0.5, 0.9]})
    cur["episodes"].reverse()
    comp = compare(cur, base, TOLS)
    assert comp.rows[0].verdict == "no detectable change" and comp.rows[0].diff_ci == (0.0, 0.0)
    cur["episodes"].pop()  # seed 0
    comp = compare(cur, base, TOLS)
    assert comp.missing == ["office seed 0 oracle tour"] and comp.exit_code == 1


def test_version_mismatch_and_other_suite_are_refused(tmp_path):
    base = summary({"slam.ate_rmse_m": [0.1, 0.2]})
    cur = summary({"slam.ate_rmse_m": [0.1, 0.2]})
    cur["versions"]["scenes"] = "2"
    with pytest.raises(CompareError, match=r"refusing to compare: scenes version 1 \(baseline\) vs 2"):
        compare(cur, base, TOLS)
    assert compare(cur, base, TOLS, force=True).version_notes == ["scenes version 1 (baseline) vs 2 (current)"]
    cur["suite"] = "other"
    with pytest.raises(CompareError, match="baseline is from suite 's', the current run from suite 'other'"):
        compare(cur, base, TOLS, force=True)


def test_committed_tolerances_load_and_bad_ones_are_one_line_errors(tmp_path):
    tols = load_tolerances()
    assert tols.metrics["slam.ate_rmse_m"] == Tolerance(worse="higher", rel=0.10, abs=0.01)
    assert tols.metrics["suite.success"].worse == "lower"
    bad = tmp_path / "t.yaml"
    bad.write_text("metrics:\n  slam.ate_rmse_m: {worse: higher, relative: 0.1}\n")
    with pytest.raises(CompareError, match="relative: unknown key"):
        load_tolerances(bad)
    bad.write_text("metrics: !!python/object/apply:os.getcwd []\n")
    with pytest.raises(CompareError, match="not a safe YAML"):
        load_tolerances(bad)
