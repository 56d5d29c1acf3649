"""Plot functions on small synthetic data: the right artists are drawn, axes are labelled,
and the data assembly computes what the plots are given."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection

import granarch as ga
from granarch import plots
from granarch.experiments import figdata as fd
from granarch.plots.style import save


def _labelled(ax):
    assert ax.get_xlabel() and ax.get_ylabel()


def _curve(seed=0, k=6):
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, 6.0, k)
    return {"gamma": g, "z_mean": 4 - 0.1 * g, "z_mean_err": rng.uniform(0.01, 0.02, k),
            "z_support_direct": 3.5 - 0.1 * g, "z_support_direct_err": np.full(k, 0.01),
            "z_support_eq1": 3.55 - 0.1 * g, "z_support_eq1_err": np.full(k, 0.01),
            "phi_bulk": 0.83 - 0.01 * g, "phi_bulk_err": np.full(k, 0.002),
            "arches_per_disk": 0.1 + 0.01 * g, "arches_per_disk_err": np.full(k, 0.003)}


def _hand_built_arch():
    """Two disks leaning on each other between two base disks: one arch of 2."""
    h = np.sqrt(3) / 2
    pos = np.array([[0.5, 0.5], [2.5, 0.5], [1.0, 0.5 + h], [2.0, 0.5 + h]])
    left = np.array([-1, -1, 0, 2])
    right = np.array([-1, -1, 3, 1])
    return {"positions": pos, "radii": np.full(4, 0.5), "left": left, "right": right,
            "box": ga.Box(width=3.0), "gamma": 0.71}


def test_snapshot_draws_disks_to_scale_and_one_segment_per_mutual_pair():
    conf = _hand_built_arch()
    d = fd.snapshot_data(conf, title="x")
    assert d["pairs"].tolist() == [[2, 3]]
    assert d["pair_size"].tolist() == [2]
    ax = plots.plot_snapshot(d)
    disks = [c for c in ax.collections if isinstance(c, EllipseCollection)]
    segs = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(disks) == 1 and len(disks[0].get_offsets()) == 4
    assert len(segs) == 1 and len(segs[0].get_segments()) == 1
    seg = segs[0].get_segments()[0]
    assert np.allclose(seg, conf["positions"][[2, 3]])
    assert np.allclose(segs[0].get_array(), [2])
    assert ax.get_aspect() == 1.0
    _labelled(ax)
    assert ax.get_title() == "x"


def test_snapshot_without_arches_has_no_segments():
    conf = _hand_built_arch()
    conf["right"] = np.array([-1, -1, 1, 1])  # disk 2 no longer leans on 3
    conf["left"] = np.array([-1, -1, 0, 0])
    ax = plots.plot_snapshot(fd.snapshot_data(conf))
    assert not [c for c in ax.collections if isinstance(c, LineCollection)]


def test_coordination_has_three_curves_with_error_bars():
    ax = plots.plot_coordination(_curve())
    assert len(ax.containers) == 3
    assert all(c.has_yerr for c in ax.containers)
    x, y = ax.containers[0].lines[0].get_data()
    assert np.allclose(x, np.linspace(0, 6, 6)) and np.allclose(y, 4 - 0.1 * x)
    assert len(ax.get_legend().get_texts()) == 3
    _labelled(ax)


def test_packing_fraction_and_arches_per_disk_plot_their_columns():
    c = _curve()
    ax = plots.plot_packing_fraction(c)
    assert np.allclose(ax.containers[0].lines[0].get_ydata(), c["phi_bulk"])
    _labelled(ax)
    ax = plots.plot_arches_per_disk(c)
    assert np.allclose(ax.containers[0].lines[0].get_ydata(), c["arches_per_disk"])
    _labelled(ax)


def test_plots_sort_by_gamma():
    c = {k: v[::-1] for k, v in _curve().items()}
    ax = plots.plot_packing_fraction(c)
    assert np.all(np.diff(ax.containers[0].lines[0].get_xdata()) > 0)


def test_branches_one_curve_per_branch():
    ax = plots.plot_branches({"irreversible": _curve(1), "reversible": _curve(2)}, key="phi_bulk")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["irreversible", "reversible"]
    assert len(ax.containers) == 2
    _labelled(ax)


def test_size_distribution_semilog_with_quadratic_fit_line():
    s = np.arange(1, 7, dtype=float)
    coef = np.array([-0.1, -0.8, 5.0])
    n = np.exp(np.polyval(coef, s))
    d = fd.size_distribution_data([], gamma=0.71)  # empty input gives empty curve
    assert d["fit"] is None
    ax = plots.plot_size_distribution({"a": {"s": s, "n_s": n, "fit": coef, "gamma": 0.71},
                                 "b": {"s": s, "n_s": n * 2, "fit": None, "gamma": 4.99}})
    assert ax.get_yscale() == "log"
    assert len(ax.containers) == 2
    fit_lines = [ln for ln in ax.lines if len(ln.get_xdata()) == 100]
    assert len(fit_lines) == 1
    xx, yy = fit_lines[0].get_data()
    assert np.allclose(yy, np.exp(np.polyval(coef, xx)))
    _labelled(ax)


def test_size_distribution_data_mean_over_configurations_and_fit():
    conf = _hand_built_arch()
    d = fd.size_distribution_data([conf, conf])
    # 2 disks in no arch, one arch of 2
    assert np.allclose(d["n_s"], [2, 1]) and np.allclose(d["n_s_err"], 0)
    assert d["fit"] is None  # two sizes only


def test_spans_histograms_and_model_curve():
    rng = np.random.default_rng(0)
    edges = np.linspace(0, 2, 21)
    meas = {}
    for g in (0.71, 4.99):
        dens, _ = np.histogram(rng.uniform(0, 2, 200), bins=edges, density=True)
        meas[f"G={g}"] = {"density": dens, "edges": edges, "gamma": g}
    mdens, medges = ga.span_histogram(3, bins=edges, n_samples=10_000)
    ax = plots.plot_spans({"s": 3, "measured": meas, "model": {"density": mdens, "edges": medges}})
    assert len(ax.patches) == 2  # two stairs
    assert len(ax.lines) == 1 and np.allclose(ax.lines[0].get_ydata(), mdens)
    assert ax.get_title() == "$s = 3$"
    _labelled(ax)


def test_spans_data_measures_the_arch_spans():
    conf = _hand_built_arch()
    d = fd.spans_data({"a": (0.71, [conf])}, 2, bins=10, model_samples=2000)
    m = d["measured"]["a"]
    assert m["n"] == 1 and np.allclose(m["spans"], [1.0])
    assert np.isclose(np.sum(m["density"] * np.diff(m["edges"])), 1.0)
    assert np.isclose(np.sum(d["model"]["density"] * np.diff(d["model"]["edges"])), 1.0)


def test_static_comparison_three_curves():
    s = np.arange(1, 5, dtype=float)
    ax = plots.plot_static_comparison({"s": s, "dynamic": [100, 20, 5, 1], "random": [98, 21, 6, 1],
                                 "lowest": [110, 15, 2, 0], "title": "t"})
    assert len(ax.lines) == 3
    assert len(ax.lines[2].get_xdata()) == 3  # n(s) = 0 is not drawn on a log axis
    assert ax.get_yscale() == "log"
    _labelled(ax)


def test_static_comparison_data_on_a_hand_built_arch():
    conf = _hand_built_arch()
    d = fd.static_comparison_data([conf], contact_tol=1e-9)  # exact touching
    assert np.allclose(d["dynamic"], [2, 1])
    # the two leaning disks have one stabilizing pair each: both criteria find the arch
    assert np.allclose(d["random"], [2, 1]) and np.allclose(d["lowest"], [2, 1])
    assert d["scores"]["random"]["fraction_exact"] == 1.0


def test_save_writes_png_and_pdf(tmp_path):
    ax = plots.plot_packing_fraction(_curve())
    paths = save(ax.figure, tmp_path, "f")
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_snapshot_colour_scale_can_be_shared():
    ax = plots.plot_snapshot({**fd.snapshot_data(_hand_built_arch()), "size_max": 6})
    seg = [c for c in ax.collections if isinstance(c, LineCollection)][0]
    assert seg.norm.boundaries[-1] == 6.5


def test_collect_says_which_figures_it_skips_and_why():
    """A set of archives without a ramp (fixed-Γ runs only) or without configurations at the
    paper's two Γ: each missing figure is named with its reason, none is drawn."""
    d = fd.collect([])
    assert set(d["skipped"]) == {"fig2_snapshots", "fig3_structure", "fig4_arches_per_disk",
                                 "fig5_size_distribution", "fig6_spans",
                                 "fig7_static_criteria"}
    assert "granarch anneal" in d["skipped"]["fig3_structure"]
    assert "0.71" in d["skipped"]["fig5_size_distribution"]
    assert plots.build_figures(d) == {}
