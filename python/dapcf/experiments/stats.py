"""Intervals for the experiments' tables: success rates get a Wilson score interval, means a
percentile bootstrap interval, both 95 % by default and both from SciPy.

Wilson rather than the normal approximation because the rates are often 0 or 1 over 10-20
trials, where the normal interval collapses to a point. The bootstrap is seeded, so a report
regenerates bit for bit from the same per-flight results.
"""
from __future__ import annotations

import math
from typing import Iterable, Optional

import numpy as np
from scipy import stats as _st

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20261217


def wilson_ci(successes: int, trials: int, confidence: float = CONFIDENCE) -> Optional[list]:
    """[low, high] of a binomial proportion (Wilson score interval); None without trials."""
    if trials <= 0:
        return None
    ci = _st.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return [float(ci.low), float(ci.high)]


def finite(xs: Iterable) -> list:
    return [float(x) for x in xs if x is not None and math.isfinite(float(x))]


def bootstrap_ci(xs: Iterable, confidence: float = CONFIDENCE, seed: int = BOOTSTRAP_SEED) -> Optional[list]:
    """[low, high] of the mean (percentile bootstrap); None for no samples, [x, x] for one
    sample or identical samples (no spread to resample)."""
    v = finite(xs)
    if not v:
        return None
    if len(v) == 1 or min(v) == max(v):
        return [v[0], v[0]]
    res = _st.bootstrap((np.asarray(v),), np.mean, confidence_level=confidence, n_resamples=BOOTSTRAP_RESAMPLES,
                        method="percentile", random_state=np.random.default_rng(seed))
    return [float(res.confidence_interval.low), float(res.confidence_interval.high)]


def separated(a: Optional[list], b: Optional[list]) -> Optional[bool]:
    """Whether two intervals do not overlap (None when either is missing)."""
    if a is None or b is None:
        return None
    return a[1] < b[0] or b[1] < a[0]
