"""Statistics across beds: the combination, its t decisions, Holm's rule, the jackknife over
beds, exact Poisson intervals, and the calibration tests under a large bed effect.

The calibration tests draw raw data the way the simulation makes them (per bed: a constant
offset of the bed plus correlated tap noise), run a claim type's whole estimator on them
and count how often it says "agrees" when the claim is false. Each claim type must stay at
or below 5 %; the estimator that pools the beds as one distribution (the negative control)
must fail the same test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from granarch.analysis.stats import ratio_of_means, series_mean
from granarch.experiments.reproduce import beds as Bd
from granarch.experiments.reproduce import verdicts as V
from granarch.experiments.reproduce.claims import _decide_extremum, _ratio_beds
from granarch.experiments.reproduce.verdicts import AGREES, DISAGREES, INCONCLUSIVE, WEAKER


def test_combine_takes_the_larger_error_and_t_on_b_minus_one():
    est = Bd.combine_beds([1.0, 2.0, 3.0, 4.0], [0.1, 0.1, 0.1, 0.1])
    assert est.value == 2.5 and est.dof == 3
    assert est.err_between == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    assert est.err_within == pytest.approx(0.05)
    assert est.err == est.err_between
    lo, hi = est.interval()
    assert hi - est.value == pytest.approx(sps.t.ppf(0.975, 3) * est.err)
    # identical beds: the between-bed error is 0, the within-bed error is the floor
    same = Bd.combine_beds([2.0, 2.0, 2.0], [0.3, 0.3, 0.3])
    assert same.err_between == 0 and same.err == pytest.approx(math.sqrt(3 * 0.09) / 3)
    assert same.tau == 0
    one = Bd.combine_beds([1.0], [0.1])
    assert math.isnan(one.err) and one.dof == 0 and V.decide_bed_effect(one, 1.0) == INCONCLUSIVE
    with pytest.raises(ValueError, match="errs"):
        Bd.combine_beds([1.0, 2.0], [0.1])


def test_tau_estimates_the_bed_effect():
    rng = np.random.default_rng(0)
    v = 3.0 + 0.5 * rng.standard_normal(4000) + 0.1 * rng.standard_normal(4000)
    est = Bd.combine_beds(v, np.full(v.size, 0.1))
    assert est.tau == pytest.approx(0.5, rel=0.05)


def test_bed_decisions_four_ways():
    def est(values):
        return Bd.combine_beds(values, np.full(len(values), 0.001))

    assert V.decide_bed_effect(est([1.0, 1.1, 0.9, 1.0]), 0.5) == AGREES
    # present and significantly below delta: the third outcome, not "agrees"
    assert V.decide_bed_effect(est([0.030, 0.031, 0.029, 0.030]), 0.10) == WEAKER
    assert V.decide_bed_effect(est([0.0, 0.01, -0.01, 0.0]), 0.5) == DISAGREES
    assert V.decide_bed_effect(est([0.0, 1.0, -1.0, 0.5]), 0.5) == INCONCLUSIVE
    assert V.decide_bed_equivalent(est([3.49, 3.5, 3.51, 3.5]), 3.5, 0.1) == AGREES
    assert V.decide_bed_equivalent(est([3.2, 3.21, 3.19, 3.2]), 3.5, 0.1) == DISAGREES
    assert V.decide_bed_equivalent(est([3.2, 3.8, 3.5, 3.4]), 3.5, 0.1) == INCONCLUSIVE
    with pytest.raises(ValueError, match="delta"):
        V.decide_bed_effect(est([1, 2]), 0.0)
    # the scalar decision has the third outcome too
    assert V.decide_effect(0.030, 0.005, 0.10) == WEAKER


def test_holm_step_down():
    p = [0.001, 0.02, 0.012, 0.5]
    # sorted: 0.001 <= 0.05/4, 0.012 <= 0.05/3, 0.02 <= 0.05/2, 0.5 > 0.05
    assert Bd.holm(p, 0.05).tolist() == [True, True, True, False]
    assert Bd.holm([0.02, 0.02], 0.025).tolist() == [False, False]  # 0.02 > 0.025 / 2
    assert Bd.holm([float("nan"), 0.0], 0.05).tolist() == [False, True]


def test_jackknife_over_beds_of_a_mean_is_the_plain_error():
    x = [np.array([1.0, 2.0]), np.array([3.0, 5.0]), np.array([4.0, 4.0])]
    est = Bd.jackknife_beds(lambda bs: float(np.mean([b.mean() for b in bs])), x)
    means = [b.mean() for b in x]
    assert est.value == pytest.approx(np.mean(means))
    assert est.err == pytest.approx(np.std(means, ddof=1) / math.sqrt(3))


def test_poisson_ratio_interval_is_exact_and_handles_zero():
    lo, hi = V.poisson_ratio_interval(0, 30)
    assert lo == 0 and 0 < hi < 0.2
    lo, hi = V.poisson_ratio_interval(100, 100)
    assert lo < 1 < hi and hi == pytest.approx(1 / lo, rel=1e-9)  # symmetric in ln r
    # coverage: the interval holds the true ratio in >= 95 % of Poisson draws
    rng = np.random.default_rng(1)
    cover = 0
    for _ in range(400):
        a, b = rng.poisson(3.0), rng.poisson(6.0)
        if a + b == 0:
            cover += 1
            continue
        lo, hi = V.poisson_ratio_interval(a, b)
        cover += lo <= 0.5 <= hi
    assert cover / 400 >= 0.94
    with pytest.raises(ValueError, match="counts"):
        V.poisson_ratio_interval(0, 0)


def test_beds_needed():
    est = Bd.combine_beds([0.1, 0.3, 0.2, 0.0])  # sd of one bed 0.129
    b = Bd.beds_needed(est, 0.1)
    sd = np.std([0.1, 0.3, 0.2, 0.0], ddof=1)
    assert 0.1 / (sd / math.sqrt(b)) >= Bd.t_crit(b - 1) + Bd.t_crit(b - 1, 0.2)
    assert 0.1 / (sd / math.sqrt(b - 1)) < Bd.t_crit(b - 2) + Bd.t_crit(b - 2, 0.2)


# --------------------------------------------------------------- calibration with a bed effect
B, T, TAU, SIGMA, G = 4, 90, 0.005, 0.002, 3.0


def _beds(rng, mean, tau=TAU, sigma=SIGMA):
    """B fixed-Γ runs of T taps: a bed offset (sd ``tau``) plus AR(1) tap noise."""
    return [mean + tau * rng.standard_normal() + sigma * V.ar1(rng, T, G)[0] for _ in range(B)]


def _contrast_per_bed(a, b):
    ma = [series_mean(x) for x in a]
    mb = [series_mean(x) for x in b]
    return Bd.combine_beds([x.mean - y.mean for x, y in zip(ma, mb, strict=True)],
                           [math.hypot(x.err, y.err) for x, y in zip(ma, mb, strict=True)])


def _contrast_pooled(a, b):
    ma = [series_mean(x) for x in a]
    mb = [series_mean(x) for x in b]
    m1, e1 = Bd.pooled_estimate([x.mean for x in ma], [x.err for x in ma])
    m2, e2 = Bd.pooled_estimate([x.mean for x in mb], [x.err for x in mb])
    return m1 - m2, math.hypot(e1, e2)


def _positive(verdict: str) -> bool:
    """'agrees' or 'weaker': the decision says the effect is there."""
    return verdict in (AGREES, WEAKER)


def _rate(fn, reps=400, seed=0):
    rng = np.random.default_rng(seed)
    return sum(fn(rng) for _ in range(reps)) / reps


@pytest.mark.parametrize("paired", [True, False])
def test_contrast_under_a_bed_effect_agrees_at_most_5_percent(paired):
    """φ(0.71) − φ(4.99) with no true difference and a bed effect 2.5x the tap noise,
    paired within the bed (the two runs of one bed share its offset) or not."""
    def once(rng):
        a = _beds(rng, 0.85)
        b = [x - (x.mean() - 0.85) + TAU * rng.standard_normal() for x in _beds(rng, 0.85)] \
            if not paired else [x + SIGMA * V.ar1(rng, T, G)[0] for x in a]
        return _positive(V.decide_bed_effect(_contrast_per_bed(a, b), 0.006))
    assert _rate(once) <= 0.05


def test_negative_control_pooling_beds_agrees_far_too_often():
    """The estimator that treats the beds as one distribution (within-bed errors in
    quadrature, z = 2) says "agrees" on the same null far more often than 5 %."""
    def once(rng):
        a, b = _beds(rng, 0.85), _beds(rng, 0.85)
        d, e = _contrast_pooled(a, b)
        return _positive(V.decide_effect(d, e, 0.006))
    assert _rate(once) > 0.15


def test_contrast_has_power_when_the_effect_is_there():
    def once(rng):
        a, b = _beds(rng, 0.85 + 0.02), _beds(rng, 0.85)
        return V.decide_bed_effect(_contrast_per_bed(a, b), 0.006) == AGREES
    assert _rate(once, reps=200) > 0.8


def test_ratio_under_a_bed_effect_agrees_at_most_5_percent():
    """Static criterion found / true = 1 exactly on average, beds whose ratio is offset by
    a bed effect (sd 0.1): 'overestimates' must stay at or below 5 %; pooled fails."""
    def data(rng):
        a, b = {}, {}
        for k in range(B):
            r = 1.0 + 0.1 * rng.standard_normal()
            d = rng.poisson(15.0, T).astype(float)
            a[k], b[k] = rng.poisson(np.maximum(r * d, 0)).astype(float), d
        return a, b

    def per_bed(rng):
        a, b = data(rng)
        return _positive(V.decide_bed_effect(_ratio_beds(a, b, r0=1.0), 0.15))

    def pooled(rng):
        a, b = data(rng)
        r, e = ratio_of_means(list(a.values()), list(b.values()))
        return _positive(V.decide_effect(r - 1.0, e, 0.15))

    assert _rate(per_bed) <= 0.05
    assert _rate(pooled) > 0.15


def _ramp_beds(rng, rise, tau=0.004):
    g = np.arange(0, 478) * 0.0134
    f = 0.84 - 0.04 * np.clip(g / 3.5, 0, 1) + rise * np.clip((g - 3.5) / (g[-1] - 3.5), 0, None)
    # a bed effect that is frozen at low Γ and gone at high Γ, as in the simulation
    offs = tau * rng.standard_normal(B)[:, None] * np.exp(-g / 1.5)[None]
    y = f[None] + offs + 0.002 * V.ar1(rng, g.size, 3.0, B)
    return V.Ramp(g, y)


def test_extremum_under_a_bed_effect_agrees_at_most_5_percent():
    from granarch.experiments.reproduce.beds import combine_beds

    def once(rng, rise=0.0, want=(AGREES, WEAKER)):
        i = _ramp_beds(rng, rise).extremum_by_bed("min", edge=0.6, half=0.3)
        parts = {"low": combine_beds(i["low"], i["low_err"]),
                 "high": combine_beds(i["high"], i["high_err"])}
        return _decide_extremum(parts, 0.004) in want

    assert _rate(once, reps=200) <= 0.05
    assert _rate(lambda rng: once(rng, rise=0.012, want=(AGREES,)), reps=100) > 0.8


def test_synthetic_beds_calibration_has_nominal_rate():
    """The report's calibration model: redrawn beds with the measured bed effect decide
    "agrees" under the null at about the t test's one-sided 2.5 %, never above 5 %."""
    est = Bd.combine_beds([0.01, 0.03, -0.02, 0.02], [0.002] * 4)
    rng = np.random.default_rng(3)
    rate = np.mean([_positive(V.decide_bed_effect(Bd.synthetic_beds(rng, est, 0.0), 0.01))
                    for _ in range(2000)])
    assert rate <= 0.05
    rate_eff = np.mean([V.decide_bed_effect(Bd.synthetic_beds(rng, est, 0.2), 0.01) == AGREES
                        for _ in range(500)])
    assert rate_eff > 0.5
