"""Restricted random-walk model of arch spans (To, Lai & Pak 2001; paper Fig. 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granarch.analysis.randomwalk import (
    sample_spans,
    sample_walks,
    span_histogram,
    span_mean,
    span_variance,
)


def test_closed_forms_from_quadrature():
    # E[cos] and Var[cos] for theta ~ U(-pi/2, pi/2), by a midpoint rule
    t = (np.arange(200000) + 0.5) / 200000 * math.pi - math.pi / 2
    m, v = np.cos(t).mean(), np.cos(t).var()
    for s in (2, 3, 7):
        assert span_mean(s) == pytest.approx((s - 1) * m, rel=1e-8)
        assert span_variance(s) == pytest.approx((s - 1) * v, rel=1e-6)


@pytest.mark.parametrize("s", [2, 3, 4])
def test_sampled_span_mean_and_variance_match_closed_form(s):
    n = 200_000
    x = sample_spans(s, n, seed=s)
    mean, var = x.mean(), x.var(ddof=1)
    se_mean = math.sqrt(var / n)
    m4 = np.mean((x - mean) ** 4)
    se_var = math.sqrt((m4 - var**2) / n)
    assert abs(mean - 2 * (s - 1) / math.pi) < 4 * se_mean
    assert abs(var - (s - 1) * (0.5 - 4 / math.pi**2)) < 4 * se_var


def test_walk_angles_are_ordered_and_in_range():
    th = sample_walks(5, 1000, seed=1)
    assert th.shape == (1000, 4)
    assert np.all(np.diff(th, axis=1) < 0)
    assert np.all(np.abs(th) < math.pi / 2 + 1e-15)


def _min_nonneighbour_distance(theta):
    n, m = theta.shape
    pos = np.zeros((n, m + 1, 2))
    for k in range(m):
        pos[:, k + 1, 0] = pos[:, k, 0] + np.cos(theta[:, k])
        pos[:, k + 1, 1] = pos[:, k, 1] + np.sin(theta[:, k])
    best = np.full(n, np.inf)
    for a in range(m + 1):
        for b in range(a + 2, m + 1):
            best = np.minimum(best, np.hypot(*(pos[:, b] - pos[:, a]).T))
    return best


@pytest.mark.parametrize("s", [3, 4, 5])
def test_overlap_rejection_never_yields_overlaps(s):
    th = sample_walks(s, 5000, seed=2, reject_overlaps=True)
    assert th.shape == (5000, s - 1)
    assert np.all(_min_nonneighbour_distance(th) >= 1.0)


def test_overlap_rejection_for_three_disks():
    """s = 3: disks 1 and 3 overlap iff theta_1 - theta_2 > 2 pi / 3; for two ordered
    uniforms on an interval of length pi that has probability (1/3)^2 = 1/9. A rejected walk
    has |end - end| < 1, so its span is < 1: rejection removes short spans only."""
    th, acc = sample_walks(3, 100_000, seed=3, reject_overlaps=True, return_acceptance=True)
    n_drawn = 100_000 / acc
    assert abs(acc - 8 / 9) < 4 * math.sqrt(8 / 81 / n_drawn)
    free = sample_walks(3, 100_000, seed=4)
    overl = _min_nonneighbour_distance(free) < 1.0
    assert overl.any()
    spans_free = np.cos(free).sum(axis=1)
    assert np.all(spans_free[overl] < 1.0)
    spans_rej = np.cos(th).sum(axis=1)
    p_short_free, p_short_rej = np.mean(spans_free < 1), np.mean(spans_rej < 1)
    se = math.sqrt(p_short_free * (1 - p_short_free) / 100_000)
    assert p_short_rej < p_short_free - 4 * se
    assert spans_rej.mean() > spans_free.mean()


def test_two_disk_walks_have_nothing_to_reject():
    a = sample_spans(2, 1000, seed=5)
    b = sample_spans(2, 1000, seed=5, reject_overlaps=True)
    assert np.array_equal(a, b)
    assert np.all((a > 0) & (a <= 1))


def test_span_histogram_is_a_density_on_0_to_s_minus_1():
    dens, edges = span_histogram(4, bins=30, n_samples=20_000, seed=6)
    assert edges[0] == 0.0 and edges[-1] == 3.0
    assert np.sum(dens * np.diff(edges)) == pytest.approx(1.0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="s must be"):
        sample_spans(1, 10)
    with pytest.raises(ValueError, match="n_samples"):
        sample_spans(3, -1)
