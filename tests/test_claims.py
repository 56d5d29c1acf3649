"""The claims table on synthetic run data built to agree with the paper, and to contradict it.

A synthetic :class:`ReproData` mimics the standard run (2 beds, ΔΓ = 0.0134, 2 fixed runs of
90 taps at each Γ, per-configuration arch counts) with curves and counts chosen by hand, so
each verdict has a known right answer.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from granarch.experiments.reproduce.claims import claims_table, fig7_table
from granarch.experiments.reproduce.data import ConfStats, ReproData
from granarch.experiments.reproduce.verdicts import AGREES, DISAGREES, INCONCLUSIVE, Ramp, ar1

G_REV = np.arange(0, 478) * 0.0134
G_IRR = np.arange(0, 479) * 0.0134


def _curve(g, hi, lo, gmin, rise):
    """``hi`` at Γ = 0 falling linearly to ``lo`` at ``gmin``, then rising by ``rise``."""
    f = hi + (lo - hi) * np.clip(g / gmin, 0, 1)
    return f + rise * np.clip((g - gmin) / (g[-1] - gmin), 0, None)


def _ramp(rng, g, curve, sigma):
    return Ramp(g, curve[None] + sigma * ar1(rng, g.size, 3.0, 2))


def _data(rise=True, seed=0) -> ReproData:
    rng = np.random.default_rng(seed)
    r = 1.0 if rise else 0.0
    rev_curves = {
        "phi_bulk": (_curve(G_REV, 0.84, 0.80, 3.5, 0.006 * r), 0.002),
        "phi_bed": (_curve(G_REV, 0.82, 0.78, 3.5, 0.006 * r), 0.002),
        "z_mean": (_curve(G_REV, 4.3, 3.6, 3.5, 0.08 * r), 0.02),
        "z_support_eq1": (_curve(G_REV, 3.5, 3.2, 3.5, 0.04 * r), 0.01),
        "z_support_direct": (_curve(G_REV, 3.3, 3.0, 3.5, 0.04 * r), 0.01),
        "arches_per_disk": (-_curve(G_REV, -0.20, -0.26, 3.5, 0.01 * r), 0.004),
    }
    rev = {k: _ramp(rng, G_REV, c, s) for k, (c, s) in rev_curves.items()}
    irr = {k: _ramp(rng, G_IRR, np.interp(G_IRR, G_REV, c) - (0.01 * (G_IRR < 2)
                                                              if k == "phi_bulk" else 0), s)
           for k, (c, s) in rev_curves.items()}
    fixed = {}
    for g, phi, a in ((0.71, 0.835, 0.21), (4.99, 0.80, 0.25)):
        fixed[g] = {"phi_bulk": [phi + 0.003 * ar1(rng, 90, 3.0)[0] for _ in range(2)],
                    "arches_per_disk": [a + 0.01 * ar1(rng, 90, 3.0)[0] for _ in range(2)],
                    "z_support_eq1": [3.4 + 0.02 * ar1(rng, 90, 3.0)[0] for _ in range(2)]}
    confs = {}
    s = np.arange(2, 9)
    for g, c2 in ((0.71, -0.35), (4.99, -0.12)):
        mu = np.exp(4.5 - 0.5 * (s - 2) + c2 * (s - 2) ** 2)
        cs = ConfStats(n_disks=512)
        for crit, scale in (("dynamic", 1.0), ("random", 1.0 if g > 1 else 1.4),
                            ("lowest", 0.6)):
            runs = []
            for _ in range(2):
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
        cs.runs = ["a", "b"]
        confs[g] = cs
    return ReproData(taps=pd.DataFrame(), ramps={"reversible": rev, "irreversible": irr},
                     fixed=fixed, confs=confs, burn=0)


@pytest.fixture(scope="module")
def agreeing():
    return {c.id: c for c in claims_table(_data(rise=True), calibrate_reps=0)}


def test_every_claim_is_there(agreeing):
    for cid in ("z_support_low", "zs_below_z", "zs_narrower", "phi_minimum", "z_minimum",
                "z_support_minimum", "arches_peak", "irreversible_below", "branches_merge",
                "phi_dense_vs_loose", "more_arches_loose", "large_arches_loose",
                "two_disk_majority_0.71", "largest_arch_4.99", "ns_concave_0.71",
                "ns_concave_4.99", "spans_discrete_0.71", "spans_discrete_4.99",
                "random_matches_4.99", "lowest_fewer_4.99", "random_over_0.71",
                "lowest_under_0.71"):
        assert cid in agreeing, cid


def test_data_made_to_agree_agree(agreeing):
    for cid in ("phi_minimum", "z_minimum", "arches_peak", "irreversible_below",
                "phi_dense_vs_loose", "more_arches_loose", "zs_below_z", "zs_narrower",
                "ns_concave_0.71", "spans_discrete_0.71", "lowest_fewer_4.99",
                "random_over_0.71", "lowest_under_0.71", "random_matches_4.99",
                "branches_merge", "z_support_low"):
        assert agreeing[cid].verdict == AGREES, (cid, agreeing[cid].measured)


def test_calibration_rates_are_reported(agreeing):
    c = agreeing["phi_minimum"]
    c.calibrate(reps=40, seed=1)
    assert set(c.calibration["false_positive_by_null"]) == {"flat", "falls_then_flat"}
    assert c.calibration["false_positive"] <= 0.1  # 40 reps: loose bound
    assert 0 <= c.calibration["power"] <= 1
    row = c.row()
    assert row["verdict"] == AGREES and np.isfinite(row["false_positive"])


def test_data_without_the_rise_do_not_agree():
    rows = {c.id: c for c in claims_table(_data(rise=False, seed=1), calibrate_reps=0)}
    for cid in ("phi_minimum", "z_minimum", "arches_peak", "z_support_minimum"):
        assert rows[cid].verdict == DISAGREES, (cid, rows[cid].measured)


def test_fig7_table_size_by_size():
    rows = fig7_table(_data())
    r = {(x["gamma"], x["criterion"], x["s"]): x for x in rows}
    assert r[(4.99, "lowest", "3")]["ratio"] == pytest.approx(0.6, abs=0.05)
    assert r[(4.99, "lowest", "3")]["over_or_under"] == AGREES
    assert r[(4.99, "lowest", "2")]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert r[(4.99, "random", "≥2")]["ratio"] == pytest.approx(1.0, abs=0.05)
    assert r[(4.99, "random", "≥2")]["over_or_under"] != AGREES
    assert r[(0.71, "random", "≥3")]["ratio"] == pytest.approx(1.4, abs=0.1)
    assert all(x["over_or_under"] in (AGREES, DISAGREES, INCONCLUSIVE) for x in rows)
