"""The figures as a referee sees them: the Figure objects are inspected after drawing (axis
limits, legend entries and where the legend sits, colourbar sizes), and numbers print the
way people write them."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D

import granarch as ga
from granarch.plots.figures import (
    place_legend,
    plot_bed,
    plot_coordination,
    plot_size_distribution,
    plot_snapshot,
    plot_spans,
)
from granarch.plots.style import format_polynomial, format_value, new_figure


def _data_points(ax) -> np.ndarray:
    """Display coordinates of the data of ``ax``: every line vertex (points, caps, fits) and
    points along every error bar (an independent reading of the artists, not the helper
    under test)."""
    pts = [ln.get_transform().transform(ln.get_xydata()) for ln in ax.lines]
    t = np.linspace(0.0, 1.0, 9)[:, None, None]
    for c in ax.collections:
        if isinstance(c, LineCollection):
            for seg in c.get_segments():
                v = c.get_transform().transform(seg)
                pts.append((v[:-1] + t * (v[1:] - v[:-1])).reshape(-1, 2))
    return np.concatenate(pts)


def _inside(points: np.ndarray, box) -> np.ndarray:
    return ((points[:, 0] > box.x0) & (points[:, 0] < box.x1) & (points[:, 1] > box.y0)
            & (points[:, 1] < box.y1))


def _render(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


# ------------------------------------------------------------------------- Fig. 5


def _sizes(err_scale=1.0):
    """n(s) falling over three decades; at s = 7, 8 the error exceeds the mean (a size seen
    in one configuration of twenty), so mean - error < 0."""
    s = np.arange(1.0, 9.0)
    coef = np.array([-0.08, -0.6, 6.0])
    n = np.exp(np.polyval(coef, s))
    n[6:] = [0.05, 0.05]
    e = np.sqrt(n / 20.0) * err_scale
    e[6:] = [0.05 * 1.3, 0.05 * 1.3]
    return {"s": s, "n_s": n, "n_s_err": e, "fit": coef}


def test_fig5_log_axis_keeps_the_decades_of_the_data():
    d = _sizes()
    fig, axes = new_figure()
    ax = plot_size_distribution({r"$\Gamma = 0.71$": {**d, "gamma": 0.71}}, ax=axes[0, 0])
    fig.tight_layout()
    _render(fig)
    lo, hi = ax.get_ylim()
    smallest = d["n_s"].min()
    # the axis starts within a decade of the smallest mean, not at 1e-17
    assert smallest / 10 < lo < smallest
    assert hi > d["n_s"].max()
    # every lower error bar ends on or above the bottom of the axis, and the clipped ones
    # end exactly there
    (container,) = ax.containers
    (bars,) = container.lines[2]
    lows = np.array([min(seg[:, 1]) for seg in bars.get_segments()])
    assert np.all(lows >= lo * (1 - 1e-9))
    clipped = d["n_s"] - d["n_s_err"] <= lo
    assert clipped.sum() == 2 and np.allclose(lows[clipped], lo)
    # unclipped bars keep their length
    assert np.allclose(lows[~clipped], (d["n_s"] - d["n_s_err"])[~clipped])


def test_fig5_fit_lines_have_legend_entries():
    d = _sizes()
    ax = plot_size_distribution({"A": {**d, "gamma": 0.71},
                                 "B": {**d, "n_s": 2 * d["n_s"], "gamma": 4.99}})
    leg = ax.get_legend()
    labels = [t.get_text() for t in leg.get_texts()]
    assert labels == ["A", "fit, A", "B", "fit, B"]
    fits = [h for h in leg.legend_handles if isinstance(h, Line2D)
            and h.get_linestyle() == "-" and h.get_marker() in ("None", "", None)]
    assert len(fits) == 2
    # the fit entries have the colours of their fit lines
    drawn = [ln for ln in ax.lines if len(ln.get_xdata()) == 100]
    assert [f.get_color() for f in fits] == [ln.get_color() for ln in drawn]


# ------------------------------------------------------------------------- Fig. 3a


def _coordination_curve(k=22):
    """⟨z⟩ with a minimum in the middle, ⟨z⟩_support nearly flat below it, small error bars:
    the shape of the reversible branch, where a legend in a corner covers points."""
    g = np.linspace(0.5, 6.4, k)
    rng = np.random.default_rng(1)
    z = 3.9 + 0.25 * (g - 3) ** 2 / 9 + rng.normal(0, 0.01, k)
    zs = 3.45 - 0.1 * (g - 3) ** 2 / 9 + rng.normal(0, 0.01, k)
    err = np.full(k, 0.01)
    return {"gamma": g, "z_mean": z, "z_mean_err": err, "z_support_direct": zs,
            "z_support_direct_err": err, "z_support_eq1": zs + 0.01,
            "z_support_eq1_err": err, "title": "(a) reversible branch"}


@pytest.mark.parametrize("panel", [(3.2, 2.7), (2.4, 2.0)])
def test_fig3a_legend_covers_no_data(panel):
    fig, axes = new_figure(1, 3, width=panel[0], height=panel[1])
    ax = plot_coordination(_coordination_curve(), ax=axes[0, 0])
    fig.tight_layout()
    renderer = _render(fig)
    leg = ax.get_legend()
    assert len(leg.get_texts()) == 3
    box = leg.get_window_extent(renderer)
    assert not _inside(_data_points(ax), box).any()
    # the legend is inside the figure (readable, not cut off)
    assert fig.bbox.contains(box.x0, box.y0) and fig.bbox.contains(box.x1, box.y1)


def test_place_legend_makes_room_when_every_corner_is_taken():
    """Points along all four edges of the axes: "best" finds no free place until the helper
    raises the top of the axis."""
    fig, ax = plt.subplots(figsize=(3.0, 2.4))
    x = np.linspace(0, 1, 41)
    ax.plot(x, np.zeros_like(x), "o", label="bottom")
    ax.plot(x, np.ones_like(x), "s", label="top")
    ax.plot(np.zeros_like(x), x, "^", label="left")
    ax.plot(np.ones_like(x), x, "v", label="right")
    ax.plot(x, 0.5 + 0.4 * np.sin(9 * x), "-", label="middle")
    ylim0 = ax.get_ylim()
    leg = place_legend(ax)
    renderer = _render(fig)
    assert not _inside(_data_points(ax), leg.get_window_extent(renderer)).any()
    assert ax.get_ylim()[1] > ylim0[1] or leg.get_bbox_to_anchor().x0 > ax.bbox.x1 - 1


def test_spans_legend_covers_no_data():
    edges = np.linspace(0, 2, 21)
    c = 0.5 * (edges[1:] + edges[:-1])
    data = {"s": 3, "model": {"edges": edges, "density": 0.5 + 0.2 * np.sin(3 * c)},
            "measured": {"A": {"edges": edges, "density": 0.5 + 0.3 * np.cos(2 * c),
                               "gamma": 0.71},
                         "B": {"edges": edges, "density": np.full(20, 0.5), "gamma": 4.99}}}
    fig, axes = new_figure(1, 3, width=2.9, height=2.5)
    ax = plot_spans(data, ax=axes[0, 1])
    fig.tight_layout()
    renderer = _render(fig)
    box = ax.get_legend().get_window_extent(renderer)
    pts = []
    for p in ax.patches:  # the step outlines
        v = p.get_transform().transform(p.get_path().vertices)
        t = np.linspace(0, 1, 8)[:, None, None]
        pts.append((v[:-1] + t * (v[1:] - v[:-1])).reshape(-1, 2))
    pts.append(_data_points(ax))
    assert not _inside(np.concatenate(pts), box).any()
    assert ax.get_ylim()[0] == 0.0


# ------------------------------------------------------------------------- Fig. 2


def _bed(n_rows=12, width=10.0):
    x = np.arange(0.5, width, 1.0)
    pos = np.array([[xi + 0.5 * (r % 2) * (xi < width - 1), 0.5 + 0.87 * r]
                    for r in range(n_rows) for xi in x])
    k = len(pos)
    pairs = np.array([[i, i + 1] for i in range(0, k - 1, 7)])
    sizes = 2 + (np.arange(len(pairs)) % 7)
    return {"positions": pos, "radii": np.full(k, 0.5), "pairs": pairs, "pair_size": sizes,
            "width": width}


def test_fig2_colourbars_are_thin_and_clear_of_the_next_panel():
    fig, axes = new_figure(1, 2, width=3.3, height=5.2, layout="constrained")
    for ax in axes[0]:
        plot_snapshot({**_bed(), "size_max": 8}, ax=ax)
    renderer = _render(fig)
    cbars = [a for ax in axes[0] for a in ax.child_axes]
    assert len(cbars) == 2 and all(a.get_ylabel().startswith("arch size") for a in cbars)
    for ax, cb in zip(axes[0], cbars, strict=True):
        # thin: a few percent of the panel's width, not a panel of its own
        assert cb.get_position().width < 0.12 * ax.get_position().width
        assert cb.get_position().height < 0.8 * ax.get_position().height
    # the first colourbar with its label ends before the second panel's y label starts
    assert cbars[0].get_tightbbox(renderer).x1 < axes[0, 1].get_tightbbox(renderer).x0
    seg = [c for c in axes[0, 0].collections if isinstance(c, LineCollection)][0]
    assert seg.norm.boundaries[0] == 1.5 and seg.norm.boundaries[-1] == 8.5


def test_snapshot_colourbar_can_be_left_out():
    fig, ax = plt.subplots()
    plot_snapshot(_bed(), ax=ax, colorbar=False)
    assert fig.axes == [ax] and not ax.child_axes


# ------------------------------------------------------------------------- objects


def _hand_built_bed():
    """Two disks leaning on each other between two base disks: one arch of 2 (as in
    test_plots), as a Simulation."""
    h = np.sqrt(3) / 2
    pos = np.array([[0.5, 0.5], [2.5, 0.5], [1.0, 0.5 + h], [2.0, 0.5 + h]])
    left = np.array([-1, -1, 0, 2])
    right = np.array([-1, -1, 3, 1])
    return pos, left, right


def test_plot_bed_draws_the_arches_of_given_supports():
    pos, left, right = _hand_built_bed()
    ax = plot_bed(pos, 0.5, left, right, width=3.0, title="static")
    (seg,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert np.allclose(seg.get_segments()[0], pos[[2, 3]])
    assert np.allclose(seg.get_array(), [2])
    assert ax.get_title() == "static"
    ax = plot_bed(pos, 0.5, arches=False)
    assert not [c for c in ax.collections if isinstance(c, LineCollection)]
    with pytest.raises(ValueError, match="left and right"):
        plot_bed(pos, 0.5)


def test_plot_bed_of_a_static_criterion():
    """The static result (a tuple of support arrays) draws through plot_bed."""
    pos, _, _ = _hand_built_bed()
    box = ga.Box(width=3.0)
    left, right = ga.static_supports(pos, 0.5, box, criterion="lowest", contact_tol=0.01)
    ax = plot_bed(pos, 0.5, left, right, width=box.width)
    n_arch_pairs = len(ga.mutual_pairs(left, right))
    segs = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert sum(len(c.get_segments()) for c in segs) == n_arch_pairs


def test_simulation_plot_and_png():
    pos, left, right = _hand_built_bed()
    sim = ga.Simulation.from_arrays(pos, box=ga.Box(width=3.0))
    fig, ax = plt.subplots()
    out = sim.plot(ax=ax)
    assert out is ax
    disks = [c for c in ax.collections if c.__class__.__name__ == "EllipseCollection"]
    assert len(disks) == 1 and np.allclose(disks[0].get_offsets(), sim.positions)
    segs = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert sum(len(c.get_segments()) for c in segs) == len(ga.mutual_pairs(sim.left,
                                                                              sim.right))
    ax2 = sim.plot(arches=False)
    assert ax2 is not ax and not [c for c in ax2.collections if isinstance(c, LineCollection)]
    png = sim._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000


def test_reports_read_like_sentences():
    rep = ga.SettleReport(1200, 0.12, 0.5, np.array([3, 7]))
    text = repr(rep)
    assert "steps=1200" in text and "sqrt(d/g)" in text and "unsupported=2 disks [3, 7]" in text
    many = repr(ga.SettleReport(1, 0.0, 0.0, np.arange(40)))
    assert "unsupported=40 disks [0, 1, 2, 3, 4, ...]" in many and "39" not in many
    tap = ga.TapReport(0.71, 0.71 / 4, 15708, rep)
    assert repr(tap).startswith("TapReport(gamma=0.71 g, amplitude=0.1775 d, lift_steps=15708")
    assert "settle=SettleReport(" in repr(tap)


# ------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("value, err, text", [
    (-0.0004, 0.026, "0.000 ± 0.026"),
    (-0.0, None, "0"),
    (0.80412, 0.0021, "0.8041 ± 0.0021"),
    (-0.162, None, "\u22120.162"),
    (3.4567, 0.02, "3.457 ± 0.020"),
    (float("nan"), 0.1, "n/a"),
    (0.5, float("nan"), "0.5"),
])
def test_format_value(value, err, text):
    assert format_value(value, err) == text
    assert "-0 " not in format_value(value, err, minus="-") + " "


@pytest.mark.parametrize("coeffs, text", [
    ([-0.081, -0.162, 6.0], "\u22120.081 s\u00b2 \u2212 0.162 s + 6"),
    ([0.5, 0.0, -1.0], "0.5 s\u00b2 \u2212 1"),
    ([1.0, 2.0], "1 s + 2"),
])
def test_format_polynomial_folds_signs(coeffs, text):
    assert format_polynomial(coeffs) == text
    assert "+ -" not in format_polynomial(coeffs, minus="-")
    assert "+ \u2212" not in format_polynomial(coeffs)
