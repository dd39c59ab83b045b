"""Seeded bootstrap statistics over seeds (pure: arrays in, numbers out).

The interval is the percentile bootstrap of the mean: resample the values with replacement, take the
mean of each resample, report the 2.5 and 97.5 percentiles. The random stream is derived from a seed
and a key naming the quantity (system, family, metric), so a summary is reproducible and one quantity's
interval does not depend on which others were computed before it.
"""

from __future__ import annotations

import hashlib

import numpy as np


def _rng(seed: int, key: str) -> np.random.Generator:
    digest = int.from_bytes(hashlib.sha1(key.encode()).digest()[:8], "little")
    return np.random.default_rng([seed, digest])


def bootstrap_mean_ci(values, key: str, seed: int = 0, resamples: int = 2000,
                      level: float = 0.95) -> tuple[float, float] | None:
    """(low, high) percentile-bootstrap interval of the mean of values; None for fewer than 2 values
    (one seed says nothing about the spread)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return None
    idx = _rng(seed, key).integers(0, x.size, size=(resamples, x.size))
    means = x[idx].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def describe(values, key: str, seed: int = 0, resamples: int = 2000) -> dict:
    """n, mean, median, 95 % bootstrap interval of the mean (ci_low, ci_high; null below 2 values)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return {"n": 0, "mean": None, "median": None, "ci_low": None, "ci_high": None}
    ci = bootstrap_mean_ci(x, key, seed, resamples)
    return {"n": int(x.size), "mean": float(x.mean()), "median": float(np.median(x)),
            "ci_low": None if ci is None else ci[0], "ci_high": None if ci is None else ci[1]}
