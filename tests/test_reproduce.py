"""The claims verdicts (pure functions) and ``granarch reproduce`` end to end at toy size."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from granarch.cli.main import main  # noqa: E402
from granarch.experiments.reproduce import (  # noqa: E402
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    claims_table,
    combine_verdicts,
    ratio_with_error,
    verdict_close,
    verdict_extremum,
    verdict_quadratic_fit,
    verdict_sign,
)


# ----------------------------------------------------------------- verdict functions
def test_verdict_close():
    assert verdict_close(3.45, 0.02, 3.5, 0.2) == AGREES
    assert verdict_close(3.0, 0.05, 3.5, 0.2) == DISAGREES  # 0.5 - 0.1 > 0.2
    assert verdict_close(3.5, 0.5, 3.5, 0.2) == INCONCLUSIVE  # error bar too wide to tell
    assert verdict_close(float("nan"), 0.1, 3.5, 0.2) == INCONCLUSIVE
    assert verdict_close(3.5, float("nan"), 3.5, 0.2) == INCONCLUSIVE


def test_verdict_sign():
    assert verdict_sign(1.0, 0.1, +1) == AGREES
    assert verdict_sign(-1.0, 0.1, +1) == DISAGREES
    assert verdict_sign(-1.0, 0.1, -1) == AGREES
    assert verdict_sign(0.1, 0.1, +1) == INCONCLUSIVE
    assert verdict_sign(0.0, 0.0, +1) == INCONCLUSIVE
    with pytest.raises(ValueError, match="expected"):
        verdict_sign(1.0, 0.1, 0)


def test_verdict_extremum_interior_minimum():
    x = np.linspace(0, 6, 13)
    y = 0.84 - 0.05 * x + 0.007 * x**2  # minimum near x = 3.6
    v, info = verdict_extremum(x, y, np.full_like(x, 1e-3), "min")
    assert v == AGREES
    assert abs(info["x_extremum"] - 3.5) < 0.6
    assert info["change_low"] > 0 and info["change_high"] > 0


def test_verdict_extremum_monotonic_disagrees_and_noise_is_inconclusive():
    x = np.linspace(0, 6, 7)
    v, _ = verdict_extremum(x, 1 - 0.1 * x, 0.01, "min")  # minimum at the end: monotonic
    assert v == DISAGREES
    v, _ = verdict_extremum(x, 0.1 * x, 0.01, "max")  # keeps rising: no peak
    assert v == DISAGREES
    rng = np.random.default_rng(1)
    v, _ = verdict_extremum(x, rng.normal(0, 0.01, x.size), 0.5, "max")
    assert v == INCONCLUSIVE
    v, _ = verdict_extremum(x[:2], [1, 2], 0.1, "min")
    assert v == INCONCLUSIVE


def test_verdict_extremum_peak():
    x = np.linspace(0, 6, 9)
    v, info = verdict_extremum(x, 0.1 + 0.05 * x - 0.008 * x**2, 0.002, "max")
    assert v == AGREES and 2.0 < info["x_extremum"] < 4.0


def test_verdict_quadratic_fit():
    s = np.arange(1, 8, dtype=float)
    v, info = verdict_quadratic_fit(s, np.exp(5 - 0.9 * s - 0.05 * s**2))
    assert v == AGREES and info["r2"] > 0.999
    assert np.allclose(info["coefficients"], [-0.05, -0.9, 5.0])
    zigzag = np.exp(np.array([5.0, 1.0, 5.0, 1.0, 5.0, 1.0, 5.0]))
    v, info = verdict_quadratic_fit(s, zigzag)
    assert v == DISAGREES and info["r2"] < 0.8
    v, _ = verdict_quadratic_fit(s[:3], [10, 3, 1])  # three points fit exactly
    assert v == INCONCLUSIVE


def test_combine_verdicts():
    assert combine_verdicts(AGREES, AGREES) == AGREES
    assert combine_verdicts(AGREES, INCONCLUSIVE) == INCONCLUSIVE
    assert combine_verdicts(AGREES, DISAGREES, INCONCLUSIVE) == DISAGREES


def test_ratio_with_error_constant_denominator_and_monte_carlo():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    r, e = ratio_with_error(a, np.full(4, 2.0))
    assert np.isclose(r, 1.25) and np.isclose(e, a.std(ddof=1) / 2 / 2)
    # the delta-method error matches the scatter of the ratio over many repetitions
    rng = np.random.default_rng(0)
    ratios, errs = [], []
    for _ in range(400):
        b = rng.normal(50, 5, 40)
        a = 0.8 * b + rng.normal(0, 3, 40)
        rr, ee = ratio_with_error(a, b)
        ratios.append(rr)
        errs.append(ee)
    assert np.isclose(np.std(ratios), np.mean(errs), rtol=0.15)
    assert np.isnan(ratio_with_error([1.0], [0.0])[0])


def _synthetic_collected(min_phi=True):
    g = np.linspace(0, 6, 11)
    phi = 0.84 - 0.03 * g + 0.004 * g**2 if min_phi else 0.84 - 0.01 * g
    err = np.full(g.size, 1e-3)
    rev = {"gamma": g, "phi_bulk": phi, "phi_bulk_err": err, "z_mean": 4.5 - 0.2 * g +
           0.03 * g**2, "z_mean_err": err, "z_support_eq1": 3.5 - 0.1 * g + 0.015 * g**2,
           "z_support_eq1_err": err, "arches_per_disk": 0.1 + 0.03 * g - 0.004 * g**2,
           "arches_per_disk_err": err}
    irr = {k: (v - 0.02 if k == "phi_bulk" else v) for k, v in rev.items() if k != "gamma"}
    irr["gamma"] = g
    fixed = {"gamma": np.array([0.71, 4.99]), "z_support_eq1": np.array([3.48, 3.2]),
             "z_support_eq1_err": np.array([0.01, 0.01]),
             "z_support_direct": np.array([3.45, 3.1]),
             "z_support_direct_err": np.array([0.01, 0.01]),
             "phi_bulk": np.array([0.83, 0.80]), "phi_bulk_err": np.array([1e-3, 1e-3]),
             "arches_per_disk": np.array([0.10, 0.16]),
             "arches_per_disk_err": np.array([0.002, 0.002])}
    rng = np.random.default_rng(0)

    def state(scale_random, scale_lowest):
        dyn = np.array([[300, 60, 12, 3, 1]] * 20) + rng.integers(0, 2, (20, 5))
        rand = np.round(dyn * np.array([1, *[scale_random] * 4]))
        low = np.round(dyn * np.array([1, *[scale_lowest] * 4]))
        s = np.arange(1, 6, dtype=float)
        return {"n_conf": 20, "sizes": {"s": s, "n_s": dyn.mean(0)},
                "static": {"per_conf": {"dynamic": dyn, "random": rand, "lowest": low}}}

    return {"curves": {"reversible": rev, "irreversible": irr, "fixed": fixed},
            "states": {0.71: state(1.5, 0.5), 4.99: state(1.0, 0.6)}, "spans": {}}


def test_claims_table_reads_the_measurements():
    rows = {r["id"]: r for r in claims_table(_synthetic_collected())}
    assert rows["z_support_low"]["verdict"] == AGREES
    assert np.isclose(rows["z_support_low"]["value"], 3.48)
    assert rows["phi_dense_vs_loose"]["verdict"] == AGREES
    for cid in ("phi_minimum", "z_minimum", "z_support_minimum", "arches_peak",
                "more_arches_loose", "ns_quadratic_0.71", "random_matches_4.99",
                "lowest_fewer_4.99", "both_fail_0.71", "irreversible_below"):
        assert rows[cid]["verdict"] == AGREES, (cid, rows[cid])
    rows = {r["id"]: r for r in claims_table(_synthetic_collected(min_phi=False))}
    assert rows["phi_minimum"]["verdict"] == DISAGREES


def test_claims_table_without_data_is_inconclusive():
    rows = claims_table({"curves": {}, "states": {}, "spans": {}})
    assert rows and all(r["verdict"] == INCONCLUSIVE for r in rows)


# --------------------------------------------------------------- end to end (toy)
@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    rc = main(["reproduce", "--toy", "--serial", "-q", "-o", str(out)])
    return rc, out


def test_reproduce_toy_writes_report_with_every_claim(toy_run):
    rc, out = toy_run
    assert rc == 0
    text = (out / "report.md").read_text()
    for phrase in ("⟨z⟩_support ≈ 3.5 at low Γ", "φ has a minimum and rises at high Γ",
                   "arches per disk peak then fall", "random criterion",
                   "irreversible branch lies below", "2nd-order polynomial"):
        assert phrase in text
    table = [ln for ln in text.splitlines() if ln.startswith("| ") and "**" in ln]
    assert len(table) >= 12
    assert all(any(v in ln for v in (AGREES, DISAGREES, INCONCLUSIVE)) for ln in table)
    assert (out / "claims.json").is_file()
    for name in ("fig2_snapshots", "fig3_structure", "fig4_arches_per_disk",
                 "fig5_size_distribution", "fig6_spans", "fig7_static_criteria"):
        assert (out / f"{name}.png").stat().st_size > 5000
        assert (out / f"{name}.pdf").is_file()
        assert f"({name}.png)" in text


def test_reproduce_toy_figures_hold_data(toy_run):
    from granarch.plots import build_figures, collect

    rc, out = toy_run
    archives = sorted((out / "ramps").glob("*.h5")) + sorted((out / "fixed").glob("*.h5"))
    assert len(archives) == 4  # 2 ramps + fixed runs at 0.71 and 4.99
    figs = build_figures(collect(archives))
    try:
        snap = figs["fig2_snapshots"].axes
        disks = [c for ax in snap for c in ax.collections if isinstance(c, EllipseCollection)]
        assert len(disks) == 2 and all(len(d.get_offsets()) == 64 for d in disks)
        ax = figs["fig3_structure"].axes[0]
        x, y = ax.containers[0].lines[0].get_data()
        assert np.allclose(x, [0, 2, 4]) and np.all((y > 2) & (y < 6))  # ⟨z⟩ of a packing
        ax = figs["fig4_arches_per_disk"].axes[0]
        assert np.all(np.isfinite(ax.containers[0].lines[0].get_ydata()))
        ax = figs["fig5_size_distribution"].axes[0]
        assert ax.get_yscale() == "log" and len(ax.containers) == 2
        assert len(figs["fig6_spans"].axes) == 3
        assert all(len(ax.lines) == 1 for ax in figs["fig6_spans"].axes)  # the model
        for ax in figs["fig7_static_criteria"].axes:
            assert len(ax.lines) == 3
        for fig in figs.values():
            for ax in fig.axes:
                if ax.get_label() != "<colorbar>":
                    assert ax.get_xlabel() and ax.get_ylabel()
    finally:
        for fig in figs.values():
            plt.close(fig)
