"""The one statistics module: errors of correlated series, pooled runs, ratios, Poisson fits.

Every check compares with a known answer: an AR(1) process has g = (1 + rho) / (1 - rho);
the error of a mean must cover the truth at the advertised rate over many replicates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granarch.analysis.stats import (
    inefficiency,
    ln_ns_lstsq,
    mean_err,
    pad_counts,
    poisson_polyfit,
    pooled_mean,
    ratio_of_means,
    series_mean,
)
from granarch.experiments.reproduce.verdicts import ar1


def test_mean_err_convention_nan_for_one_sample():
    m, e = mean_err([[1.0, 2.0], [3.0, 4.0]])
    assert np.allclose(m, [2, 3]) and np.allclose(e, [1, 1])
    m, e = mean_err([5.0])
    assert m == 5.0 and np.isnan(e)  # never 0: one sample says nothing about the scatter
    m, e = mean_err([])
    assert np.isnan(m) and np.isnan(e)


def test_pad_counts():
    assert pad_counts([np.array([1, 2]), np.array([3])]).tolist() == [[1, 2], [3, 0]]
    assert pad_counts([]).shape == (0, 1)
    p = pad_counts([[4], [1]], width=3, dtype=np.int64)  # at least 3 columns, integers kept
    assert p.dtype == np.int64 and p.tolist() == [[4, 0, 0], [1, 0, 0]]


def test_ln_ns_lstsq_is_the_curve_through_one_configuration():
    """s = 1 included, zeros left out (ln 0), None below degree + 1 sizes."""
    c = ln_ns_lstsq([7, 3, 0, 1])
    assert np.polyval(c, [1, 2, 4]) == pytest.approx(np.log([7, 3, 1]))
    assert ln_ns_lstsq([7, 0, 3]) is None


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8])
def test_inefficiency_of_ar1(rho):
    rng = np.random.default_rng(1)
    g_true = (1 + rho) / (1 - rho)
    x = ar1(rng, 40_000, g_true)[0]
    assert abs(x.std() - 1.0) < 0.05  # unit variance, stationary from the first sample
    assert inefficiency(x) == pytest.approx(g_true, rel=0.15)


def test_inefficiency_edge_cases():
    assert np.isnan(inefficiency([1.0, 2.0, 3.0]))
    assert inefficiency(np.ones(10)) == 1.0
    # alternating signs (anticorrelated) are not credited below 1
    assert inefficiency(np.tile([1.0, -1.0], 50)) == 1.0


def test_series_error_covers_the_truth_at_the_advertised_rate():
    """A 2-sigma interval from std sqrt(g/n) covers the true mean in ~95 % of AR(1) series
    of 200 taps with g = 4; the naive std/sqrt(n) would cover far less."""
    rng = np.random.default_rng(2)
    cover = naive = 0
    reps = 600
    for _ in range(reps):
        x = ar1(rng, 200, 4.0)[0]
        sm = series_mean(x)
        cover += abs(sm.mean) < 2 * sm.err
        naive += abs(x.mean()) < 2 * x.std(ddof=1) / math.sqrt(x.size)
    assert 0.89 < cover / reps < 0.99
    assert naive / reps < 0.8


def test_pooled_mean_weights_runs_by_length():
    a = series_mean(np.array([1.0, 1.0, 1.0, 1.0]), g=1.0)
    b = series_mean(np.array([3.0, 3.0]), g=1.0)
    m, e = pooled_mean([a, b])
    assert m == pytest.approx((4 * 1 + 2 * 3) / 6) and e == 0.0
    assert np.isnan(pooled_mean([])[0])


def test_ratio_of_means_error_by_monte_carlo():
    rng = np.random.default_rng(3)
    est, errs = [], []
    for _ in range(400):
        b = [10 + 2 * ar1(rng, 100, 3.0)[0] for _ in range(2)]
        a = [0.8 * x + 1.0 * ar1(rng, 100, 3.0)[0] for x in b]
        r, e = ratio_of_means(a, b)
        est.append(r)
        errs.append(e)
    assert np.mean(est) == pytest.approx(0.8, abs=0.005)
    assert np.median(errs) == pytest.approx(np.std(est), rel=0.2)
    with pytest.raises(ValueError, match="same number of runs"):
        ratio_of_means([np.ones(3)], [])


def test_poisson_polyfit_recovers_a_known_curvature():
    rng = np.random.default_rng(4)
    s = np.arange(2, 10, dtype=float)
    coef = np.array([-0.12, -0.3, 7.0])  # highest power first
    est = [poisson_polyfit(s, rng.poisson(np.exp(np.polyval(coef, s))), 2) for _ in range(300)]
    c2 = np.array([f["coef"][0] for f in est])
    se = np.array([math.sqrt(f["cov"][0, 0]) for f in est])
    assert c2.mean() == pytest.approx(-0.12, abs=0.01)
    assert np.median(se) == pytest.approx(c2.std(), rel=0.2)  # Fisher errors are right
    assert all(f["converged"] for f in est)


def test_poisson_polyfit_uses_zero_counts_and_checks_input():
    s = np.arange(1, 6, dtype=float)
    f = poisson_polyfit(s, [100, 30, 9, 0, 1], 1)
    assert f["coef"][0] < 0 and f["dof"] == 3
    with pytest.raises(ValueError, match="counts"):
        poisson_polyfit(s, [1, -1, 1, 1, 1], 1)
    with pytest.raises(ValueError, match="at least 3"):
        poisson_polyfit(s[:2], [1, 1], 2)
