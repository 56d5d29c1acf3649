"""The claims table on synthetic run data built to agree with the paper, and to contradict it.

A synthetic :class:`ReproData` mimics the standard run (4 beds, each with a bed offset, ΔΓ =
0.0134, one fixed run of 90 taps at each Γ per bed, per-configuration arch counts) with
curves and counts chosen by hand, so each verdict has a known right answer. The tallies
written for a referee are read back with pandas alone and give the claims' per-bed values.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from granarch.experiments.reproduce.claims import claims_table, consistency_checks, fig7_table
from granarch.experiments.reproduce.data import ConfStats, ReproData
from granarch.experiments.reproduce.report import write_tallies
from granarch.experiments.reproduce.verdicts import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    NOT_MEASURED,
    WEAKER,
    Ramp,
    ar1,
)

B = 4
G_REV = np.arange(0, 478) * 0.0134
G_IRR = np.arange(0, 479) * 0.0134


def _curve(g, hi, lo, gmin, rise):
    """``hi`` at Γ = 0 falling linearly to ``lo`` at ``gmin``, then rising by ``rise``."""
    f = hi + (lo - hi) * np.clip(g / gmin, 0, 1)
    return f + rise * np.clip((g - gmin) / (g[-1] - gmin), 0, None)


def _ramp(rng, g, curve, sigma):
    # each bed carries an offset (half the tap noise), as independent depositions do
    offset = 0.5 * sigma * rng.standard_normal(B)[:, None]
    return Ramp(g, curve[None] + offset + sigma * ar1(rng, g.size, 3.0, B))


def _data(rise=True, seed=0) -> ReproData:
    rng = np.random.default_rng(seed)
    r = 1.0 if rise else 0.0
    rev_curves = {
        "phi_bulk": (_curve(G_REV, 0.84, 0.80, 3.5, 0.02 * r), 0.001),
        "phi_bed": (_curve(G_REV, 0.82, 0.78, 3.5, 0.02 * r), 0.001),
        "z_mean": (_curve(G_REV, 4.3, 3.6, 3.5, 0.4 * r), 0.01),
        "z_support_eq1": (_curve(G_REV, 3.5, 3.2, 3.5, 0.09 * r), 0.005),
        "z_support_direct": (_curve(G_REV, 3.3, 3.0, 3.5, 0.09 * r), 0.005),
        "arches_per_disk": (-_curve(G_REV, -0.20, -0.26, 3.5, 0.02 * r), 0.002),
    }
    rev = {k: _ramp(rng, G_REV, c, s) for k, (c, s) in rev_curves.items()}
    irr = {k: _ramp(rng, G_IRR, np.interp(G_IRR, G_REV, c) - (0.02 * (G_IRR < 2)
                                                              if k == "phi_bulk" else 0), s)
           for k, (c, s) in rev_curves.items()}
    fixed = {}
    for g, phi, a in ((0.71, 0.835, 0.21), (4.99, 0.80, 0.25)):
        fixed[g] = {"phi_bulk": [phi + 0.003 * ar1(rng, 90, 3.0)[0] for _ in range(B)],
                    "arches_per_disk": [a + 0.01 * ar1(rng, 90, 3.0)[0] for _ in range(B)],
                    "z_support_eq1": [3.4 + 0.02 * ar1(rng, 90, 3.0)[0] for _ in range(B)],
                    "runs": [f"gamma-{g:g}-run-{k:03d}" for k in range(B)],
                    "beds": list(range(B))}
    confs = {}
    s = np.arange(2, 9)
    for g, c2 in ((0.71, -0.35), (4.99, -0.12)):
        mu = np.exp(4.5 - 0.5 * (s - 2) + c2 * (s - 2) ** 2)
        cs = ConfStats(n_disks=512)
        for crit, scale in (("dynamic", 1.0), ("random", 1.0 if g > 1 else 1.4),
                            ("lowest", 0.6)):
            runs = []
            for _ in range(B):
                arr = np.zeros((90, 9))
                arr[:, 0] = 300
                mus = mu * np.r_[1.0, np.full(s.size - 1, scale)]
                arr[:, 1:8] = rng.poisson(mus, size=(90, s.size))
                runs.append(arr)
            cs.ns[crit] = runs
        for run in cs.ns["dynamic"]:
            sp = []
            for row in run:
                sizes = np.repeat(np.arange(1, 10), row.astype(int))[int(row[0]):]
                lattice = 0.5 * rng.integers(1, 2 * np.maximum(sizes - 1, 1) + 1)
                spans = lattice + rng.normal(0, 0.03, sizes.size)
                sp.append((sizes, np.abs(spans)))
            cs.spans.append(sp)
        cs.runs = [f"gamma-{g:g}-run-{k:03d}" for k in range(B)]
        cs.beds = list(range(B))
        confs[g] = cs
    taps = pd.DataFrame({"bed": np.repeat(np.arange(B), 3), "z_mean": 4.0,
                         "z_support_direct": 3.4, "z_support_eq1": 3.5,
                         "n_without_two_supports": [0, 1, 0] * B})
    taps.loc[taps["n_without_two_supports"] == 0, "z_support_direct"] = 3.5
    return ReproData(taps=taps, ramps={"reversible": rev, "irreversible": irr},
                     fixed=fixed, confs=confs, burn=0)


@pytest.fixture(scope="module")
def agreeing():
    return {c.id: c for c in claims_table(_data(rise=True), calibrate_reps=0)}


def test_every_claim_is_there(agreeing):
    for cid in ("z_support_low", "zs_narrower", "phi_minimum", "z_minimum",
                "z_support_minimum", "arches_peak", "irreversible_below", "branches_merge",
                "phi_dense_vs_loose", "more_arches_loose", "large_arches_loose",
                "two_disk_majority_0.71", "largest_arch_4.99", "ns_concave_0.71",
                "ns_concave_4.99", "spans_discrete_0.71", "spans_discrete_4.99",
                "random_matches_4.99", "lowest_fewer_4.99", "random_over_0.71",
                "lowest_under_0.71"):
        assert cid in agreeing, cid
    # a consistency of the code is not a claim about the paper
    assert "zs_below_z" not in agreeing


def test_data_made_to_agree_agree(agreeing):
    for cid in ("phi_minimum", "z_minimum", "arches_peak", "z_support_minimum",
                "irreversible_below", "phi_dense_vs_loose", "more_arches_loose", "zs_narrower",
                "ns_concave_0.71", "ns_concave_4.99", "spans_discrete_0.71", "lowest_fewer_4.99",
                "random_over_0.71", "lowest_under_0.71", "random_matches_4.99",
                "branches_merge", "z_support_low", "two_disk_majority_0.71"):
        c = agreeing[cid]
        assert c.verdict == AGREES, (cid, c.measured)
        assert c.n_beds == B and c.err >= c.est.err_between and c.err >= c.est.err_within


def test_calibration_rates_are_reported(agreeing):
    from granarch.experiments.reproduce.claims import calibrate_claim

    c = agreeing["phi_minimum"]
    cal = calibrate_claim(c, reps=100, seed=1)
    assert set(cal["false_positive_by_null"]) == {"no_rise", "flat"}
    assert cal["false_positive"] <= 0.1  # 100 reps: loose bound on a 5 % rate
    assert cal["power"] >= 0.8
    row = c.row()
    assert row["verdict"] == AGREES and row["beds"] == B and len(row["parts"]["high"]["beds"]) == B


def test_holm_family_verdict_is_never_more_positive(agreeing):
    for c in agreeing.values():
        if c.verdict not in (AGREES, WEAKER):
            assert c.family_verdict == c.verdict
        assert c.family_verdict in (c.verdict, INCONCLUSIVE)


def test_data_without_the_rise_do_not_agree():
    rows = {c.id: c for c in claims_table(_data(rise=False, seed=1), calibrate_reps=0)}
    for cid in ("phi_minimum", "z_minimum", "arches_peak", "z_support_minimum"):
        assert rows[cid].verdict == DISAGREES, (cid, rows[cid].measured)


def test_missing_data_keep_their_rows_as_not_measured():
    d = _data()
    d.confs = {}
    d.fixed = {}
    rows = {c.id: c for c in claims_table(d, calibrate_reps=0)}
    assert len(rows) == 21
    for cid in ("phi_dense_vs_loose", "ns_concave_0.71", "random_over_0.71"):
        assert rows[cid].verdict == NOT_MEASURED and rows[cid].family_verdict == NOT_MEASURED


def test_fig7_table_size_by_size():
    rows = fig7_table(_data())
    r = {(x["gamma"], x["criterion"], x["s"]): x for x in rows}
    assert r[(4.99, "lowest", "3")]["ratio"] == pytest.approx(0.6, abs=0.05)
    assert r[(4.99, "lowest", "3")]["decision"] == "under by ≥ 15 %"
    assert r[(4.99, "random", "≥2")]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert r[(4.99, "random", "≥2")]["decision"] == "matches ±15 %"
    assert r[(0.71, "random", "≥3")]["ratio"] == pytest.approx(1.4, abs=0.1)
    assert r[(0.71, "random", "≥3")]["decision"] == "over by ≥ 15 %"
    for x in rows:
        assert x["decision"] != AGREES
        if x["count_static"] == 0 or x["count_dynamic"] == 0:
            assert x["decision"] == NOT_MEASURED  # a zero count never agrees
        else:
            assert x["ratio_lo"] <= x["ratio"] <= x["ratio_hi"]


def test_consistency_checks_are_reported_apart():
    checks = consistency_checks(_data())
    assert len(checks) == 2 and all(c["holds"] for c in checks)
    d = _data()
    d.taps.loc[0, "z_support_direct"] = 5.0  # more support contacts than contacts
    assert not consistency_checks(d)[0]["holds"]


def test_a_referee_recomputes_claims_from_the_tallies(tmp_path, agreeing):
    """Only pandas: the per-bed fraction of 2-disk arches at Γ = 0.71 and the Fig. 7 counts
    from ``confs_ns.csv`` equal what the claims table used."""
    write_tallies(tmp_path, _data())
    ns = pd.read_csv(tmp_path / "confs_ns.csv")
    dyn = ns[(ns["gamma"] == 0.71) & (ns["criterion"] == "dynamic")]
    arches = dyn[[c for c in ns.columns if c.startswith("n") and c != "n1"]].sum(axis=1)
    per_bed = (dyn.assign(a=arches).groupby("bed")
               .apply(lambda f: f["n2"].sum() / f["a"].sum(), include_groups=False))
    c = agreeing["two_disk_majority_0.71"]
    np.testing.assert_allclose(per_bed.to_numpy() - 0.5, c.est.beds, rtol=1e-12)
    rows = {(x["gamma"], x["criterion"], x["s"]): x for x in fig7_table(_data())}
    low = ns[(ns["gamma"] == 4.99) & (ns["criterion"] == "lowest")]
    assert low["n3"].sum() == rows[(4.99, "lowest", "3")]["count_static"]
    spans = pd.read_csv(tmp_path / "confs_spans.csv")
    assert set(spans["size"]) <= {2, 3, 4} and (spans["count"] > 0).all()
    assert (tmp_path / "spans_model.csv").is_file()
