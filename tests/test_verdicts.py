"""Verdicts that can fail: each decision gives each of its outcomes on data made to give it,
the per-bed extremum test is unbiased where picking the minimum of the data is not, and the
Monte-Carlo calibration machinery finds the error rates it must.

The synthetic ramps mimic the standard run: 4 beds, ΔΓ = 0.0134 up to 6.4, noise σ with
inefficiency g along the ramp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granarch.experiments.reproduce import verdicts as V
from granarch.experiments.reproduce.beds import combine_beds
from granarch.experiments.reproduce.claims import _decide_extremum, _fmt, claims_table
from granarch.experiments.reproduce.data import ReproData
from granarch.experiments.reproduce.verdicts import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    NOT_MEASURED,
    WEAKER,
    Ramp,
)

GAMMA = np.arange(0, 478) * 0.0134


def _ramp(curve, sigma=0.003, g=3.0, beds=4, seed=0) -> Ramp:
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


def _extremum_verdict(r: Ramp, delta: float) -> str:
    i = r.extremum_by_bed("min", edge=0.6, half=0.3)
    return _decide_extremum({"low": combine_beds(i["low"], i["low_err"]),
                             "high": combine_beds(i["high"], i["high_err"])}, delta)


def test_extremum_by_bed_locates_on_other_beds_and_measures_the_rise():
    r = _ramp(_falls(rise=0.01), sigma=0.001, seed=2)
    i = r.extremum_by_bed("min", edge=0.6, half=0.3)
    assert len(i["gamma_star"]) == 4
    assert all(3.0 <= g <= 4.2 for g in i["gamma_star"])
    assert np.mean(i["high"]) == pytest.approx(0.01 * (5.8 - 3.5) / (GAMMA[-1] - 3.5) + 0.0,
                                               abs=0.004)
    assert np.mean(i["low"]) == pytest.approx(0.04, abs=0.005)
    with pytest.raises(ValueError, match="kind"):
        r.extremum_by_bed("mid")


def test_extremum_verdict_gives_each_outcome():
    assert _extremum_verdict(_ramp(_falls(rise=0.02), 0.001, seed=3), 0.004) == AGREES
    assert _extremum_verdict(_ramp(_falls(rise=0.0), 0.001, seed=3), 0.004) == DISAGREES
    assert _extremum_verdict(_ramp(_falls(rise=0.004), 0.01, seed=3), 0.004) == INCONCLUSIVE
    rising = _ramp(0.80 + 0.01 * GAMMA, 0.001, seed=3)
    assert _extremum_verdict(rising, 0.004) == DISAGREES  # no fall from low Γ at all


def test_the_old_biased_test_is_gone():
    """Picking the minimum of noise and testing the rise from that same point says
    'agrees' on a flat curve a large share of the time; locating each bed's minimum on the
    other beds stays below 5 %."""
    rng = np.random.default_rng(5)
    old = new = 0
    reps = 150
    base = _ramp(np.zeros(GAMMA.size), 0.003, g=1.0)
    for _ in range(reps):
        r = base.synthetic(rng, np.full(GAMMA.size, 0.8))
        y = r.y.mean(axis=0)
        i = int(np.argmin(y))
        e = 0.003 / math.sqrt(4)
        if 0 < i < y.size - 1 and y[0] - y[i] > 2 * math.hypot(e, e) \
                and y[-1] - y[i] > 2 * math.hypot(e, e):
            old += 1
        new += _extremum_verdict(Ramp(r.gamma, r.y), 0.001) in (AGREES, WEAKER)
    assert old / reps > 0.15
    assert new / reps < 0.05


def test_bed_windows_error_is_local_and_the_check_is_near_one():
    """Beds that differ by tap noise alone: bed differences over their errors have rms ≈ 1;
    with a persistent offset per bed the rms is far above 1 (the bed effect)."""
    rng = np.random.default_rng(8)
    y = 0.8 + 0.003 * V.ar1(rng, GAMMA.size, 3.0, 6)
    ok = Ramp(GAMMA, y).window_check(0.0, 1.2)
    assert 0.6 < ok["rms_pair_z"] < 1.6
    off = Ramp(GAMMA, y + 0.01 * rng.standard_normal(6)[:, None]).window_check(0.0, 1.2)
    assert off["rms_pair_z"] > 3 and off["tau"] == pytest.approx(0.01, rel=0.6)


def test_calibrate_checks_reps():
    with pytest.raises(ValueError, match="reps"):
        V.calibrate(lambda rng, t: (AGREES, 0, 0), ("a",), "b", reps=0)


def test_threshold_context_sets_and_restores_z():
    assert V.current_z() == V.Z
    with V.threshold(3.0):
        assert V.current_z() == 3.0
        assert V.decide_effect(2.5, 1.0, 4.0) == INCONCLUSIVE
    assert V.current_z() == V.Z and V.decide_effect(2.5, 1.0, 4.0) == AGREES
    with pytest.raises(ValueError, match="z"):
        with V.threshold(-1.0):
            pass


def test_format_never_prints_minus_zero():
    assert _fmt(-0.0001, 0.026) == "0.000 ± 0.026"
    assert _fmt(-0.162, 0.01) == "-0.162 ± 0.010"
    assert _fmt(float("nan")) == "n/a"


def test_claims_table_without_data_is_all_not_measured():
    import pandas as pd

    data = ReproData(taps=pd.DataFrame(), ramps={}, fixed={}, confs={}, burn=0)
    rows = claims_table(data, calibrate_reps=0)
    assert len(rows) == 21 and all(c.verdict == NOT_MEASURED for c in rows)
    assert all("not measured" in c.measured for c in rows)
