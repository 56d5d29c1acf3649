"""The benchmark's statistics: the distribution-free interval of the median cost by round
(``benchmarks/bench_engine.py``) covers the median as often as it claims."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_engine import median_interval  # noqa: E402


def test_median_interval_picks_the_binomial_order_statistics():
    # n = 12: P(B <= 2) = 79/4096 = 0.0193 <= 0.025 < P(B <= 3) = 0.073, so x_(3) and x_(10)
    x = np.arange(12.0)[::-1]
    assert median_interval(x) == (2.0, 9.0)
    # n = 30 (the deposition's DEPOSITION_ROUNDS): P(B <= 9) = 0.021 <= 0.025 < P(B <= 10)
    # = 0.049, so the rounds ranked 10 and 21
    assert median_interval(np.arange(30.0)) == (9.0, 20.0)
    # n = 5: P(B = 0) = 1/32 > 0.025, no 95 % interval from five rounds
    lo, hi = median_interval(np.arange(5.0))
    assert np.isnan(lo) and np.isnan(hi)


@pytest.mark.slow
def test_median_interval_covers_the_median_at_its_level():
    # a skewed law (the machine's slow spells make a round's cost skewed): exponential,
    # median ln 2; 4000 intervals of 12 rounds each, guaranteed coverage 1 - 2 * 79/4096
    rng = np.random.default_rng(7)
    hits = 0
    trials = 4000
    for _ in range(trials):
        lo, hi = median_interval(rng.exponential(size=12))
        hits += lo <= np.log(2.0) <= hi
    exact = 1.0 - 2.0 * 79.0 / 4096.0
    se = np.sqrt(exact * (1.0 - exact) / trials)
    assert abs(hits / trials - exact) < 4.0 * se


def test_median_interval_rejects_a_bad_level():
    with pytest.raises(ValueError, match="level"):
        median_interval(np.arange(10.0), level=1.5)
