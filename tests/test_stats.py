"""The one statistics module: errors of correlated series, pooled runs, ratios, Poisson fits,
weighted lines, the geometric law's fit and bootstrap test, censored rank correlation.

Every check compares with a known answer: an AR(1) process has g = (1 + rho) / (1 - rho);
the error of a mean must cover the truth at the advertised rate over many replicates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from granarch.analysis.stats import (
    censored_rank_correlation,
    checked_points,
    chi2_p,
    geometric_fit,
    geometric_ks,
    inefficiency,
    line_fit,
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


# ------------------------------------------------------------------ fits and tests
def test_checked_points_and_chi2_p():
    with pytest.raises(ValueError, match="same length"):
        checked_points([1, 2, 3], [1, 2], [0.1, 0.1])
    with pytest.raises(ValueError, match="> 0"):
        checked_points([1, 2], [1, 2], [0.1, 0.0], ("D", "Q", "Q_err"))
    with pytest.raises(ValueError, match="finite"):
        checked_points([1, np.nan], [1, 2], [0.1, 0.1])
    assert chi2_p(3.0, 3) == pytest.approx(0.3916251762710877)
    assert math.isnan(chi2_p(1.0, 0))


def test_line_fit_errors_cover_the_truth_and_its_chi2_is_calibrated():
    """y = 1 + 0.5 x with unit errors at 6 points: over 400 replicates the slope's error
    covers the truth about 68% of the time and the chi-square p-value is below 5% about 5%
    of the time; a parabola is rejected."""
    rng = np.random.default_rng(29)
    x = np.linspace(0.0, 5.0, 6)
    e = np.full(6, 0.5)
    hits, low = [], []
    for _ in range(400):
        f = line_fit(x, 1.0 + 0.5 * x + e * rng.standard_normal(6), e)
        hits.append(abs(f.slope - 0.5) < f.slope_err)
        low.append(f.p_value < 0.05)
    assert 0.6 < np.mean(hits) < 0.76 and 0.02 < np.mean(low) < 0.09
    assert f.dof == 4 and f.cov.shape == (2, 2)
    assert line_fit(x, x**2, e).p_value < 1e-6
    with pytest.raises(ValueError, match="at least 2"):
        line_fit([1.0], [1.0], [1.0])


def test_geometric_ks_is_the_supremum_over_the_integers():
    rng = np.random.default_rng(1)
    for s_min in (0, 3):
        x = s_min - 1 + rng.geometric(0.2, size=40)
        grid = np.arange(s_min - 1, 300)
        fn = (x[:, None] <= grid).mean(axis=0)
        f = 1.0 - 0.8 ** (grid - s_min + 1)
        assert geometric_ks(x, s_min, 0.2) == pytest.approx(np.abs(fn - f).max(), abs=1e-14)
    # several samples at once along an axis, each with its own MLE
    xs = rng.geometric(0.1, size=(3, 50)) - 1
    assert np.allclose(geometric_ks(xs, 0), [geometric_ks(r, 0) for r in xs])
    assert np.allclose(geometric_ks(xs.T, 0, axis=0), geometric_ks(xs, 0))


def test_geometric_fit_is_the_mle_and_recovers_the_parameter():
    """Values >= 0 from a geometric law of mean 80: the fit's p is scipy's MLE of the same
    law, it is within its error of the truth, and the geometric law is not rejected."""
    rng = np.random.default_rng(21)
    p_true = 1 / 81
    s = rng.geometric(p_true, size=300) - 1
    f = geometric_fit(s)
    ref = sps.fit(sps.geom, s + 1, bounds={"p": (1e-6, 1.0), "loc": (0, 0)})
    assert f.p == pytest.approx(ref.params.p, rel=1e-5)
    assert f.n_tail == 300 and f.s_min == 0
    assert abs(f.p - p_true) < 3 * f.p_err
    assert abs(f.scale - 80) < 3 * f.scale_err
    assert f.p_value > 0.05


def test_geometric_fit_bootstrap_test_has_its_level():
    """Over 200 geometric samples the bootstrap KS test rejects at 5% about 5% of the time."""
    rng = np.random.default_rng(9)
    reject = [geometric_fit(rng.geometric(1 / 31, size=100) - 1, n_boot=199,
                            seed=k).p_value < 0.05 for k in range(200)]
    assert np.mean(reject) < 0.1


@pytest.mark.parametrize("law", ["peaked", "heavy"])
def test_geometric_fit_rejects_values_that_are_not_exponential(law):
    """Peaked values (gamma of shape 4, rounded) and heavy-tailed ones (lognormal) of about
    the same mean are rejected."""
    rng = np.random.default_rng(13)
    s = (np.round(rng.gamma(4.0, 25.0, size=200)) if law == "peaked"
         else np.floor(rng.lognormal(3.5, 1.2, size=200)))
    assert geometric_fit(s, seed=1).p_value <= 0.01


def test_geometric_fit_of_the_tail_alone():
    """An excess of small values (0-4) on top of a geometric tail: the whole sample is
    rejected; the tail s >= 10 is accepted and gives the tail's parameter."""
    rng = np.random.default_rng(17)
    s = np.r_[rng.integers(0, 5, size=150), 10 + rng.geometric(1 / 51, size=300) - 1]
    assert geometric_fit(s, seed=2).p_value <= 0.01
    f = geometric_fit(s, s_min=10, seed=2)
    assert f.n_tail == 300
    assert abs(f.scale - 50) < 3 * f.scale_err and f.p_value > 0.05


def test_geometric_fit_bad_input():
    with pytest.raises(ValueError, match="integers"):
        geometric_fit([1.5, 2, 3])
    with pytest.raises(ValueError, match="integers"):
        geometric_fit([-1, 2, 3])
    with pytest.raises(ValueError, match="at least 2"):
        geometric_fit([1, 2, 30], s_min=10)


def _times(rng, n, slope):
    """x uniform in 140-240; times exponential with a mean ``20 exp(-slope (x - 190) /
    50)`` (slope > 0: a negative rank correlation)."""
    x = rng.uniform(140.0, 240.0, n)
    return x, rng.exponential(20.0 * np.exp(-slope * (x - 190.0) / 50.0))


def test_censored_rank_correlation_finds_a_negative_trend():
    rng = np.random.default_rng(41)
    r = censored_rank_correlation(*_times(rng, 150, 1.5))
    assert r.rho < -0.3 and r.p_negative < 1e-4 and r.p_value < 2e-4
    assert r.n_events == 150 and r.n_censored == 0 and math.isnan(r.p_censored_smaller)


def test_censored_rank_correlation_no_false_alarms():
    """x and t independent: a false alarm at 5% about 5% of the time."""
    rng = np.random.default_rng(43)
    alarms = [censored_rank_correlation(*_times(rng, 60, 0.0)).p_negative < 0.05
              for _ in range(300)]
    assert 0.02 < np.mean(alarms) < 0.09


def test_censored_rank_correlation_keeps_censored_samples_apart():
    """Observation stopped at 30: the later events are censored, left out of rho (which is
    Spearman's of the others), counted, and their x seen to be smaller."""
    rng = np.random.default_rng(47)
    x, t = _times(rng, 200, 1.5)
    seen = t <= 30.0
    r = censored_rank_correlation(x, np.where(seen, t, 30.0), seen)
    ref = sps.spearmanr(x[seen], t[seen])
    assert r.rho == pytest.approx(ref.statistic) and r.p_value == pytest.approx(ref.pvalue)
    assert r.n_events == seen.sum() and r.n_censored == (~seen).sum() > 10
    assert r.mean_x_censored < r.mean_x_events and r.p_censored_smaller < 1e-3
    with pytest.raises(ValueError, match="same length"):
        censored_rank_correlation([1.0, 2.0], [1.0])
