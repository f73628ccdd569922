"""The experiments' intervals: Wilson for rates, a seeded percentile bootstrap for means."""
import numpy as np
import pytest

from dapcf.experiments.stats import bootstrap_ci, separated, wilson_ci


def test_wilson_matches_the_closed_form():
    # Wilson score interval, z = 1.95996: centre (k + z²/2)/(n + z²), half-width
    # z/(n + z²)·sqrt(k(n−k)/n + z²/4).
    z, k, n = 1.959963984540054, 17, 20
    c = (k + z * z / 2) / (n + z * z)
    h = z / (n + z * z) * np.sqrt(k * (n - k) / n + z * z / 4)
    assert wilson_ci(k, n) == pytest.approx([c - h, c + h], abs=1e-9)


def test_wilson_is_not_a_point_at_all_or_nothing():
    lo, hi = wilson_ci(20, 20)
    assert hi == pytest.approx(1.0) and 0.80 < lo < 0.85   # 20/20 still admits ≈ 16 %
    lo, hi = wilson_ci(0, 20)
    assert lo == pytest.approx(0.0, abs=1e-12) and 0.15 < hi < 0.20
    assert wilson_ci(0, 0) is None


def test_bootstrap_brackets_the_mean_and_narrows_with_samples():
    rng = np.random.default_rng(0)
    small = rng.normal(1.0, 0.1, 10)
    large = rng.normal(1.0, 0.1, 400)
    a, b = bootstrap_ci(small), bootstrap_ci(large)
    assert a[0] < small.mean() < a[1] and b[0] < large.mean() < b[1]
    assert (b[1] - b[0]) < 0.5 * (a[1] - a[0])               # ~1/sqrt(n)
    # about ±1.96 σ/√n for a normal sample
    assert (b[1] - b[0]) / 2 == pytest.approx(1.96 * 0.1 / np.sqrt(400), rel=0.25)


def test_bootstrap_is_seeded_and_skips_missing_values():
    xs = [0.1, 0.2, None, float("nan"), 0.4, 0.3]
    assert bootstrap_ci(xs) == bootstrap_ci(list(xs))
    assert bootstrap_ci([]) is None and bootstrap_ci([None]) is None
    assert bootstrap_ci([2.0]) == [2.0, 2.0] and bootstrap_ci([3.0, 3.0]) == [3.0, 3.0]


def test_separated():
    assert separated([0.0, 1.0], [1.5, 2.0]) is True
    assert separated([0.0, 1.0], [0.5, 2.0]) is False
    assert separated(None, [0.0, 1.0]) is None
