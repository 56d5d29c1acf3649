"""Verdicts that can fail: each decision gives each of agrees / disagrees / inconclusive on
data made to give it, and the Monte-Carlo calibration finds the error rates it must.

The synthetic ramps mimic the standard run: 2 beds, ΔΓ = 0.0134 up to 6.4, noise σ with
inefficiency g along the ramp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granarch.experiments.reproduce import verdicts as V
from granarch.experiments.reproduce.claims import Claim, _fmt, claims_table
from granarch.experiments.reproduce.data import ReproData
from granarch.experiments.reproduce.verdicts import AGREES, DISAGREES, INCONCLUSIVE, Ramp

GAMMA = np.arange(0, 478) * 0.0134


def _ramp(curve, sigma=0.003, g=3.0, beds=2, seed=0) -> Ramp:
    rng = np.random.default_rng(seed)
    r = Ramp(GAMMA, np.zeros((beds, GAMMA.size)))
    r.sigma = np.full(GAMMA.size, sigma)
    r.g = g
    return r.synthetic(rng, curve)


def _falls(rise=0.0):
    """0.84 at Γ = 0 falling to 0.80 at Γ = 3.5, then rising linearly by ``rise``."""
    f = 0.84 - 0.04 * np.clip(GAMMA / 3.5, 0, 1)
    return f + rise * np.clip((GAMMA - 3.5) / (GAMMA[-1] - 3.5), 0, None)


def test_decide_effect_three_ways_and_input():
    assert V.decide_effect(1.0, 0.1, 0.5) == AGREES
    assert V.decide_effect(0.0, 0.1, 0.5) == DISAGREES  # excludes an effect of 0.5
    assert V.decide_effect(0.1, 0.2, 0.5) == INCONCLUSIVE
    assert V.decide_effect(float("nan"), 0.1, 0.5) == INCONCLUSIVE
    assert V.decide_effect(1.0, float("nan"), 0.5) == INCONCLUSIVE
    with pytest.raises(ValueError, match="delta"):
        V.decide_effect(1.0, 0.1, 0.0)


def test_decide_equivalent_three_ways():
    assert V.decide_equivalent(3.48, 0.01, 3.5, 0.1) == AGREES
    assert V.decide_equivalent(3.33, 0.012, 3.5, 0.1) == DISAGREES  # the old "agrees" case
    assert V.decide_equivalent(3.45, 0.05, 3.5, 0.1) == INCONCLUSIVE
    assert V.decide_equivalent(3.5, float("nan"), 3.5, 0.1) == INCONCLUSIVE
    with pytest.raises(ValueError, match="tol"):
        V.decide_equivalent(3.5, 0.1, 3.5, 0.0)


def test_ramp_noise_is_measured_from_bed_differences():
    r = _ramp(_falls(), sigma=0.004, g=3.0, seed=1)
    fresh = Ramp(r.gamma, r.y)  # re-measure from the data alone
    assert np.median(fresh.sigma) == pytest.approx(0.004, rel=0.2)
    assert fresh.g == pytest.approx(3.0, rel=0.35)
    with pytest.raises(ValueError, match="two independent beds"):
        Ramp(GAMMA, np.zeros((1, GAMMA.size)))


def test_extremum_contrast_locates_on_other_beds_and_measures_the_rise():
    r = _ramp(_falls(rise=0.01), sigma=0.001, seed=2)
    i = V.extremum_contrast(Ramp(r.gamma, r.y), "min")
    assert abs(i["gamma_star"] - 3.5) < 0.7
    assert i["high"] == pytest.approx(0.01 * 0.93, abs=0.003)  # window means, not endpoints
    assert i["low"] > 0.03
    j = V.extremum_contrast(Ramp(r.gamma, -r.y), "max")
    assert j["high"] == pytest.approx(i["high"]) and j["low"] == pytest.approx(i["low"])


def _extremum_verdict(r: Ramp, delta: float) -> str:
    i = V.extremum_contrast(Ramp(r.gamma, r.y), "min")
    if i["low"] < -2 * i["low_err"]:
        return DISAGREES
    if i["high"] > 2 * i["high_err"] and i["low"] > 2 * i["low_err"]:
        return AGREES
    v = V.decide_effect(i["high"], i["high_err"], delta)
    return INCONCLUSIVE if v == AGREES else v


def test_extremum_verdict_gives_each_outcome():
    assert _extremum_verdict(_ramp(_falls(rise=0.01), 0.001, seed=3), 0.004) == AGREES
    assert _extremum_verdict(_ramp(_falls(rise=0.0), 0.001, seed=3), 0.004) == DISAGREES
    assert _extremum_verdict(_ramp(_falls(rise=0.004), 0.01, seed=3), 0.004) == INCONCLUSIVE
    rising = _ramp(0.80 + 0.01 * GAMMA, 0.001, seed=3)
    assert _extremum_verdict(rising, 0.004) == DISAGREES  # no fall from low Γ at all


def test_the_old_biased_test_is_gone():
    """Picking the minimum of noise and testing the rise from that same point says
    'agrees' on a flat curve about a third of the time (the bug this replaces); the
    cross-fitted test stays below 5 %."""
    rng = np.random.default_rng(5)
    old = new = 0
    reps = 150
    base = _ramp(np.zeros(GAMMA.size), 0.003, g=1.0)
    for _ in range(reps):
        r = base.synthetic(rng, np.full(GAMMA.size, 0.8))
        y = r.y.mean(axis=0)
        i = int(np.argmin(y))
        e = 0.003 / math.sqrt(2)
        if 0 < i < y.size - 1 and y[0] - y[i] > 2 * math.hypot(e, e) \
                and y[-1] - y[i] > 2 * math.hypot(e, e):
            old += 1
        new += _extremum_verdict(Ramp(r.gamma, r.y), 0.001) == AGREES
    assert old / reps > 0.15
    assert new / reps < 0.05


def test_calibration_of_the_extremum_claim_meets_its_targets():
    """False positive <= 5 % with no rise (flat; falls then flat), power >= 80 % for the
    smallest rise at a noise level where the rise is 8 error bars."""
    measured = _ramp(_falls(rise=0.005), sigma=0.002, g=3.0, seed=6)
    r = Ramp(measured.gamma, measured.y)
    delta = 0.004
    shapes = V.extremum_shapes(r, "min", delta)

    def estimate(rng, truth):
        syn = r.synthetic(rng, shapes[truth])
        return _extremum_verdict(syn, delta), 0.0, 0.0

    cal = V.calibrate(estimate, ("flat", "falls_then_flat"), "smallest_rise", reps=150, seed=1)
    assert cal["false_positive"] <= 0.06
    assert cal["power"] >= 0.8
    assert cal["false_disagree"] <= 0.06


def test_calibrate_checks_reps():
    with pytest.raises(ValueError, match="reps"):
        V.calibrate(lambda rng, t: (AGREES, 0, 0), ("a",), "b", reps=0)


def test_an_unreliable_disagreement_becomes_inconclusive_and_low_power_is_said():
    c = Claim("x", "x", "x", "x", theta=0.0, err=1.0, delta=0.5, verdict=DISAGREES,
              estimate=lambda rng, truth: (DISAGREES, 0.0, 1.0), nulls=("none",),
              effect="smallest")
    c.calibrate(reps=20)
    assert c.verdict == INCONCLUSIVE and "100%" in c.note
    c = Claim("y", "y", "y", "y", theta=0.0, err=1.0, delta=0.5, verdict=INCONCLUSIVE,
              estimate=lambda rng, truth: (INCONCLUSIVE, 0.0, 1.0), nulls=("none",),
              effect="smallest")
    c.calibrate(reps=20)
    assert c.verdict == INCONCLUSIVE and "power 0.00" in c.note


def _gaussian_estimator(shrink: float, delta: float = 1.0):
    """A mean of 30 unit-variance draws (shift 0 or ``delta``) whose error bar is the true
    one times ``shrink``: below 1 the bar is too small and z = 2 says 'agrees' too often,
    ``P(N > 2 shrink)`` under the null."""
    def estimate(rng, truth):
        shift = 0.0 if truth == "none" else delta
        x = rng.standard_normal(30) + shift
        th, er = float(x.mean()), shrink / math.sqrt(30)
        return V.decide_effect(th, er, delta), th, er
    return estimate


def test_threshold_context_sets_and_restores_z():
    assert V.current_z() == V.Z
    with V.threshold(3.0):
        assert V.current_z() == 3.0
        assert V.decide_effect(2.5, 1.0, 4.0) == INCONCLUSIVE
    assert V.current_z() == V.Z and V.decide_effect(2.5, 1.0, 4.0) == AGREES
    with pytest.raises(ValueError, match="z"):
        with V.threshold(-1.0):
            pass


def test_a_sound_estimator_keeps_z_two():
    """Honest error bars: P(N > 2) = 2.3 % < 4 %, so z stays 2 (400 sets: the rate is 2.3 %
    within ±0.75 %, far below the 4 % that would raise it)."""
    cal = V.calibrate_threshold(_gaussian_estimator(1.0), ("none",), "smallest", reps=400,
                              seed=3)
    assert cal["z"] == V.Z and list(cal["z_search"]) == [V.Z]
    assert cal["false_positive"] < V.FPR_MAX


def test_too_small_error_bars_raise_z_until_the_rate_is_five_percent():
    """Bars 0.7 of the truth: at z = 2 the false-positive rate is P(N > 1.4) = 8.1 %; it is
    at most 4 % from z = 1.75 / 0.7 = 2.5 on, so the search stops at 2.5 or 2.75 (Monte-Carlo
    noise), and the independent sample's rate there is within its error of <= 4 % (the
    power at delta = 1, 5.5 true standard errors, stays 100 %)."""
    cal = V.calibrate_threshold(_gaussian_estimator(0.7), ("none",), "smallest", reps=400,
                              seed=5)
    assert cal["z_search"][V.Z] > V.FPR_MAX
    assert cal["z"] in (2.5, 2.75)
    assert cal["false_positive"] <= V.FPR_MAX
    assert cal["power"] == 1.0


def test_a_claim_whose_threshold_rises_is_decided_again():
    """θ = 2.2 σ agrees at z = 2; with bars 0.7 of the truth the V.threshold rises to 2.5 or
    more, where 2.2 σ no longer agrees."""
    est = _gaussian_estimator(0.7, delta=4.0)
    theta, err, delta = 2.2, 1.0, 4.0
    c = Claim("x", "x", "x", "x", theta=theta, err=err, delta=delta,
              verdict=V.decide_effect(theta, err, delta), estimate=est, nulls=("none",),
              effect="smallest", redecide=lambda: V.decide_effect(theta, err, delta))
    assert c.verdict == AGREES
    c.calibrate(reps=400, seed=5)
    assert c.z >= 2.5 and c.verdict == INCONCLUSIVE
    assert c.row()["z"] == c.z and c.row()["false_positive"] <= V.FPR_MAX
    assert V.FPR_SELECT < V.FPR_MAX


def test_format_never_prints_minus_zero():
    assert _fmt(-0.0001, 0.026) == "0.000 ± 0.026"
    assert _fmt(-0.162, 0.01) == "-0.162 ± 0.010"
    assert _fmt(float("nan")) == "n/a"


def test_claims_table_without_data_is_all_inconclusive():
    import pandas as pd

    data = ReproData(taps=pd.DataFrame(), ramps={}, fixed={}, confs={}, burn=0)
    rows = claims_table(data, calibrate_reps=0)
    assert len(rows) >= 9 and all(c.verdict == INCONCLUSIVE for c in rows)
    assert all("not measured" in c.measured for c in rows)
