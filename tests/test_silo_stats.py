"""The silo's checks against the literature (``granarch.analysis.silo_stats``), on synthetic
data with a known truth: every fit must recover its parameter within its error at the
advertised rate, and every test must reject data that break its law. The general fits and
tests they call are checked in ``tests/test_stats.py``; what an avalanche is, and that every
consumer counts it the same, in ``tests/test_silo_consistency.py``.

Reduced units: lengths [d], time [sqrt(d/g)], rates [disks per sqrt(d/g)], angles [deg].
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from granarch.analysis.silo_stats import (
    angle_breaking_correlation,
    avalanche_distribution_fit,
    beverloo_fit,
    discharge_rate,
    mean_avalanche_growth,
    pooled_rate,
    silo_summary,
    stretch_rates,
)
from granarch.analysis.stats import geometric_fit, mean_err
from granarch.experiments.reproduce.verdicts import ar1

CHUNK = 0.1  # [sqrt(d/g)]: 1000 steps of 1e-4, the default chunk


def _chunked_exits(rng, rates_per_chunk, t_start=0.0):
    """Exit times at chunk resolution: chunk j ends at ``t_start + (j + 1) CHUNK`` and lets
    out Poisson(rate_j CHUNK) disks, each recorded at the chunk's end."""
    k = rng.poisson(np.asarray(rates_per_chunk) * CHUNK)
    ends = t_start + CHUNK * np.arange(1, k.size + 1)
    return np.repeat(ends, k)


# ------------------------------------------------------------------ discharge rate
def test_discharge_rate_recovers_a_poisson_rate_and_leaves_the_transient_out():
    """A start-up at a sixth of the rate for 40 time units, then Q = 12 for 400: the window
    from t0 = 40 recovers 12 within its error; the whole record is biased low (and its
    trend shows as correlated bins)."""
    rng = np.random.default_rng(3)
    r = np.r_[np.full(400, 2.0), np.full(4000, 12.0)]
    t = _chunked_exits(rng, r)
    q = discharge_rate(t, t0=40.0, t1=440.0)
    assert q.exits == np.count_nonzero(t > 40.0)
    assert q.rate == pytest.approx(q.exits / 400.0)
    assert abs(q.rate - 12.0) < 3 * q.err
    assert q.err == pytest.approx(math.sqrt(12.0 / 400.0), rel=0.3)  # Poisson, g ~ 1
    whole = discharge_rate(t, t0=0.0, t1=440.0)
    assert whole.rate < q.rate - 4 * q.err and whole.g > 2
    # default window: from the first exit plus a fifth of the span, to the last exit
    d = discharge_rate(t)
    assert d.t0 == pytest.approx(t.min() + 0.2 * (t.max() - t.min())) and d.t1 == t.max()
    assert abs(d.rate - 12.0) < 3 * d.err


def test_discharge_rate_error_covers_the_truth_for_independent_exits():
    rng = np.random.default_rng(5)
    z = []
    for _ in range(300):
        t = _chunked_exits(rng, np.full(2000, 8.0))
        q = discharge_rate(t, t0=0.0, t1=200.0)
        z.append((q.rate - 8.0) / q.err)
    cover = np.mean(np.abs(z) < 1)
    assert 0.6 < cover < 0.78


def test_discharge_rate_error_allows_for_a_slowly_fluctuating_flow():
    """The rate wanders (AR(1), 40% of the mean, correlation time ~5 time units): exits are
    then correlated over many bins. The error from the binned series covers the truth at
    about the advertised rate; the Poisson error sqrt(N) / T, which counts every exit as
    independent, is far too small (what this test would catch)."""
    rng = np.random.default_rng(7)
    ours, naive, g = [], [], []
    for _ in range(200):
        lam = 10.0 * (1.0 + 0.4 * ar1(rng, 4000, 100.0)[0])  # g = 100 chunks = 10 units
        t = _chunked_exits(rng, np.clip(lam, 0.0, None))
        q = discharge_rate(t, t0=0.0, t1=400.0)
        ours.append(abs(q.rate - 10.0) < q.err)
        naive.append(abs(q.rate - 10.0) < math.sqrt(q.exits) / 400.0)
        g.append(q.g)
    assert np.mean(g) > 3  # the bins are seen to be correlated
    assert 0.55 < np.mean(ours) < 0.85
    assert np.mean(naive) < 0.35


def test_discharge_rate_bad_input():
    with pytest.raises(ValueError, match="at least one"):
        discharge_rate([])
    with pytest.raises(ValueError, match="t1 > t0"):
        discharge_rate([1.0, 2.0], t0=3.0)
    with pytest.raises(ValueError, match="bin_width"):
        discharge_rate([1.0, 2.0], bin_width=0.0)
    # too short a window to estimate the error: NaN, never 0
    assert math.isnan(discharge_rate([1.0, 1.5, 2.0], t0=0.0, t1=2.0).err)


def test_pooled_rate_weights_stretches_by_their_length():
    rng = np.random.default_rng(2)
    a = discharge_rate(_chunked_exits(rng, np.full(1000, 10.0)), 0.0, 100.0)
    b = discharge_rate(_chunked_exits(rng, np.full(3000, 10.0), 500.0), 500.0, 800.0)
    q, e = pooled_rate([a, b])
    assert q == pytest.approx((100 * a.rate + 300 * b.rate) / 400)
    assert e == pytest.approx(math.hypot(0.25 * a.err, 0.75 * b.err))
    assert all(math.isnan(v) for v in pooled_rate([]))


def test_stretch_rates_cut_the_archive_at_clogs():
    """Records 0 and 1 did not clog, 2 clogged: one stretch (0-2) from the opening; record 3
    clogged right after its restart (too short); record 4 is flowing when the archive ends.
    Windows: (start_0 + transient, last_exit_2] and (start_4 + transient, end_4]."""
    clogs = pd.DataFrame({
        "clog": [0, 1, 2, 3, 4],
        "start": [10.0, 60.0, 110.0, 150.0, 160.0],
        "last_exit": [60.0, 110.0, 140.0, 151.0, 210.0],
        "end": [60.0, 110.0, 145.2, 156.2, 210.0],
        "clogged": [False, False, True, True, False]})
    rng = np.random.default_rng(0)
    parts = []
    for r in clogs.itertuples():
        t = _chunked_exits(rng, np.full(round((r.last_exit - r.start) / CHUNK), 6.0), r.start)
        parts.append(pd.DataFrame({"clog": r.clog, "time": t}))
    exits = pd.concat(parts, ignore_index=True)
    rates = stretch_rates(clogs, exits, transient=5.0)
    assert [(q.t0, q.t1) for q in rates] == [(15.0, 140.0), (165.0, 210.0)]
    t = exits["time"].to_numpy()
    assert rates[0].exits == np.count_nonzero((t > 15) & (t <= 140))
    for q in rates:
        assert abs(q.rate - 6.0) < 4 * q.err
    with pytest.raises(ValueError, match="lacks"):
        stretch_rates(clogs.drop(columns="end"), exits)


# ------------------------------------------------------------------ Beverloo
D5 = np.array([5.0, 6.0, 7.0, 8.0, 10.0])


def _beverloo(D, C=1.1, k=1.4, b=1.5):
    return C * (D - k) ** b


def test_beverloo_fit_errors_are_right_over_replicates():
    """With k fixed, the pulls (b - 3/2) / b_err of 400 noisy data sets (2% errors) have
    mean 0 and spread 1, and the chi-square p-value is below 5% about 5% of the time."""
    rng = np.random.default_rng(11)
    q0 = _beverloo(D5)
    pulls, ps = [], []
    for _ in range(400):
        e = 0.02 * q0
        f = beverloo_fit(D5, q0 + e * rng.standard_normal(5), e, k=1.4)
        pulls.append(f.b_pull)
        ps.append(f.p_value)
        assert f.k_fixed and f.dof == 3 and math.isnan(f.k_err)
    assert abs(np.mean(pulls)) < 0.15 and 0.85 < np.std(pulls) < 1.15
    assert 0.02 < np.mean(np.array(ps) < 0.05) < 0.09


def test_beverloo_fit_with_k_free_recovers_the_law():
    rng = np.random.default_rng(4)
    D = np.array([4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0])
    q0 = _beverloo(D)
    e = 0.01 * q0
    f = beverloo_fit(D, q0 + e * rng.standard_normal(D.size), e)
    assert not f.k_fixed and f.dof == 4 and f.cov.shape == (3, 3)
    assert abs(f.b - 1.5) < 3 * f.b_err and abs(f.k - 1.4) < 3 * f.k_err
    assert abs(f.C - 1.1) < 3 * f.C_err
    assert f.p_value > 0.01
    exact = beverloo_fit(D, q0, e)  # no noise: the truth itself
    assert exact.b == pytest.approx(1.5, abs=1e-5) and exact.chi2 < 1e-8


def test_beverloo_fit_rejects_another_exponent_and_another_law():
    rng = np.random.default_rng(8)
    q3 = _beverloo(D5, b=2.5)  # the 3D exponent
    e = 0.02 * q3
    f = beverloo_fit(D5, q3 + e * rng.standard_normal(5), e, k=1.4)
    assert f.b_pull > 10
    qe = 2.0 * np.exp(0.45 * D5)  # not a power law of D - k
    e = 0.01 * qe
    g = beverloo_fit(D5, qe + e * rng.standard_normal(5), e, k=1.4)
    assert g.p_value < 1e-3


def test_beverloo_fit_bad_input():
    with pytest.raises(ValueError, match="same length"):
        beverloo_fit([5, 6, 7], [1, 2], [0.1, 0.1])
    with pytest.raises(ValueError, match="> 0"):
        beverloo_fit([5, 6, 7], [1, 2, 3], [0.1, 0.0, 0.1])
    with pytest.raises(ValueError, match="at least 3"):
        beverloo_fit([5, 6], [1, 2], [0.1, 0.1])
    with pytest.raises(ValueError, match="smallest width"):
        beverloo_fit([5, 6, 7], [1, 2, 3], [0.1, 0.1, 0.1], k=5.0)


# ------------------------------------------------------------------ avalanche sizes
def test_avalanche_fit_is_the_mean_and_the_geometric_fit():
    """The mean and its error are mean_err of all the sizes; the law's numbers are
    geometric_fit's on the tail."""
    rng = np.random.default_rng(21)
    s = np.r_[rng.integers(0, 3, size=20), 5 + rng.geometric(1 / 21, size=100) - 1]
    f = avalanche_distribution_fit(s, s_min=5, n_boot=99, seed=3)
    g = geometric_fit(s, 5, n_boot=99, seed=3)
    assert (f.mean, f.mean_err) == pytest.approx(mean_err(s))
    assert f.n == 120 and f.n_tail == g.n_tail == 100
    assert (f.p, f.p_err, f.scale, f.scale_err, f.ks, f.p_value) == (
        g.p, g.p_err, g.scale, g.scale_err, g.ks, g.p_value)


def test_avalanche_fit_bad_input():
    with pytest.raises(ValueError, match="integers"):
        avalanche_distribution_fit([1.5, 2, 3])
    with pytest.raises(ValueError, match="integers"):
        avalanche_distribution_fit([-1, 2, 3])
    with pytest.raises(ValueError, match="at least 2"):
        avalanche_distribution_fit([1, 2, 30], s_min=10)


# ------------------------------------------------------------------ growth
DW = np.array([3.0, 3.5, 4.0, 4.5, 5.0])


def test_mean_avalanche_growth_recovers_c_and_its_error():
    """<s> = exp(a + c D^2) with 10% errors (a hundred exponential avalanches): c is within
    its error at about the advertised rate over replicates."""
    rng = np.random.default_rng(31)
    a, c = -1.0, 0.35
    m0 = np.exp(a + c * DW**2)
    hits = []
    for _ in range(300):
        m = m0 * (1 + 0.1 * rng.standard_normal(DW.size))
        f = mean_avalanche_growth(DW, m, 0.1 * m0)
        hits.append(abs(f.c - c) < f.c_err)
    assert 0.6 < np.mean(hits) < 0.78
    assert f.d2.dof == 3 and f.d.slope > 0


def test_mean_avalanche_growth_tells_the_forms_apart():
    """ln<s> linear in D (small errors): the D^2 form is rejected and the plain slope is
    recovered; and the reverse for a true D^2 law over a wide range."""
    rng = np.random.default_rng(33)
    D = np.linspace(2.0, 6.0, 9)
    m = np.exp(0.5 + 1.2 * D) * (1 + 0.03 * rng.standard_normal(D.size))
    f = mean_avalanche_growth(D, m, 0.03 * m)
    assert f.d2.p_value < 1e-3 and f.d.p_value > 0.01
    assert abs(f.d.slope - 1.2) < 3 * f.d.slope_err
    m2 = np.exp(0.5 + 0.3 * D**2) * (1 + 0.03 * rng.standard_normal(D.size))
    g = mean_avalanche_growth(D, m2, 0.03 * m2)
    assert g.d.p_value < 1e-3 and g.d2.p_value > 0.01
    with pytest.raises(ValueError, match="> 0"):
        mean_avalanche_growth([3, 4], [0.0, 10.0], [1.0, 1.0])


# ------------------------------------------------------------------ breaking
def _arches(rng, n, slope):
    """Largest angles uniform in 140-240 deg; breaking times exponential with a mean
    ``exp(-slope (angle - 190) / 50)`` times 20 (slope > 0: larger angles break sooner)."""
    ang = rng.uniform(140.0, 240.0, n)
    t = rng.exponential(20.0 * np.exp(-slope * (ang - 190.0) / 50.0))
    return ang, t


def test_breaking_correlation_keeps_censored_arches_apart():
    """A vibration of 30 time units: arches that needed longer are censored. rho is the
    Spearman correlation of the broken ones only (not of times cut at 30), the censored
    arches are counted, and their angles are seen to be smaller."""
    rng = np.random.default_rng(47)
    ang, t = _arches(rng, 200, 1.5)
    broken = t <= 30.0
    rec = np.where(broken, t, 30.0)  # as the archive records them
    ang[:3] = np.nan  # arches of two disks: no largest angle
    r = angle_breaking_correlation(ang, rec, broken)
    ok = np.isfinite(ang)
    ref = sps.spearmanr(ang[ok & broken], t[ok & broken])
    assert r.rho == pytest.approx(ref.statistic) and r.p_value == pytest.approx(ref.pvalue)
    assert r.n_broken == np.count_nonzero(ok & broken)
    assert r.n_censored == np.count_nonzero(ok & ~broken) > 10
    assert r.mean_angle_censored < r.mean_angle_broken and r.p_censored_smaller < 1e-3
    # the same through NaN breaking times
    r2 = angle_breaking_correlation(ang, np.where(broken, t, np.nan))
    assert (r2.rho, r2.n_censored) == (r.rho, r.n_censored)


# ------------------------------------------------------------------ arches
def test_arch_statistics_by_hand():
    """Records 1-4 clogged (0, the first flow, is left out): 1 and 2 with arches of 3 and 5
    disks, 3 without an arch, 4 with an arch of 4; angles: 1 -> (150), 2 -> (170, 190, 160),
    4 -> (200, 175)."""
    clogs = pd.DataFrame({"clog": [0, 1, 2, 3, 4], "size": [9, 1, 2, 3, 4],
                          "clogged": [True] * 5, "arch_size": [3, 3, 5, 0, 4],
                          "aspect_ratio": [9.0, 0.4, 0.6, np.nan, 0.8],
                          "max_angle": [100.0, 150.0, 190.0, np.nan, 200.0],
                          "n_defects": [0, 0, 1, 0, 1], "restart": "remove", "broken": True,
                          "break_time": np.nan, "outlet_width": 3.0})
    angles = pd.DataFrame({"clog": [0, 1, 2, 2, 2, 4, 4],
                           "angle": [100.0, 150.0, 170.0, 190.0, 160.0, 200.0, 175.0]})
    st = silo_summary(clogs, angles).iloc[0]
    assert st["arches"] == 3 and st["angles"] == 6
    assert st["mean_arch_size"] == pytest.approx(4.0)
    assert st["mean_aspect_ratio"] == pytest.approx(0.6)
    assert st["mean_aspect_ratio_err"] == pytest.approx(0.2 / math.sqrt(3))
    assert st["with_defect"] == pytest.approx(2 / 3)
    assert st["with_defect_err"] == pytest.approx(mean_err([0, 1, 1])[1])
    assert st["arch_found"] == pytest.approx(3 / 4)
    assert st["below_180"] == pytest.approx(4 / 6)
    # the arches are the samples: u = below - r n = (1 - 2/3, 2 - 2, 1 - 4/3) over n = 2
    u = np.array([1 / 3, 0.0, -1 / 3])
    assert st["below_180_err"] == pytest.approx(u.std(ddof=1) / math.sqrt(3) / 2.0)
    assert (st["mean_avalanche"], st["mean_avalanche_err"]) == pytest.approx(
        mean_err([1, 2, 3, 4]))


# ------------------------------------------------------------------ the studies
def test_study_configs_and_seeds():
    from granarch.experiments.silo_study import study_config, width_seed

    cfg = study_config(4.5, n=300, width=15.0, records=11, seed=3,
                       options={"silo.max_flow_time": 50.0})
    assert cfg.protocol.kind == "silo" and cfg.bed.n == 300 and cfg.bed.width == 15.0
    assert cfg.bed.height == pytest.approx(2.5 * 300 / 15 + 5)
    assert cfg.silo.outlet_width == 4.5 and cfg.silo.clogs == 11
    assert cfg.silo.max_flow_time == 50.0 and cfg.seed == width_seed(3, 4.5)
    seeds = {width_seed(1, w) for w in (3.0, 3.5, 4.0, 4.5)} | {width_seed(2, 3.0)}
    assert len(seeds) == 5 and width_seed(1, 3.5) == width_seed(1, 3.5)


@pytest.mark.slow
def test_studies_run_end_to_end_and_resume(tmp_path):
    """Tiny silos: each study writes one archive per width and its JSON summary; calling
    it again continues the archives (here: they are complete) and gives the same numbers."""
    from granarch.experiments.silo_study import avalanche_study, beverloo_study
    from granarch.io.silo_archive import n_clogs

    kw = {"n": 60, "width": 10.0, "serial": True, "progress": False}
    bev = beverloo_study(tmp_path / "bev", widths=(4.0, 5.0), flow_time=8.0, records=2,
                         transient=2.0, **kw)
    assert bev["rates"]["outlet_width"].tolist() == [4.0, 5.0]
    assert (tmp_path / "bev" / "beverloo.json").is_file()
    assert [n_clogs(p) for p in bev["paths"]] == [2, 2]
    again = beverloo_study(tmp_path / "bev", widths=(4.0, 5.0), flow_time=8.0, records=2,
                           transient=2.0, **kw)
    pd.testing.assert_frame_equal(bev["rates"], again["rates"])
    av = avalanche_study(tmp_path / "av", widths=(2.5,), clogs=2, n_boot=99,
                         options={"silo.max_flow_time": 30.0}, **kw)
    row = av["widths"].iloc[0]
    assert row["outlet_width"] == 2.5 and row["clogs"] + row["censored"] >= 1
    assert n_clogs(av["paths"][0]) == 3 and av["growth"] is None
