"""Plot functions of the two-dimensional silo: ``plot_*(data, ax=None) -> Axes``.

Drawing only, from the dicts and DataFrames of :mod:`granarch.io.silo_archive`
(``load_clog``, ``read_clogs``, ``read_angles``, ``read_exit_times``) and of
:mod:`granarch.analysis.silo_stats` (``avalanches``, ``silo_summary``); which records a
figure shows is chosen in :mod:`granarch.experiments.silo_figdata`. The empirical
distributions (histograms, the complementary cumulative distribution of avalanche sizes,
the cumulative count of exits) are drawn here, as :meth:`Axes.hist` would. Units: lengths
in disk diameters d, time in sqrt(d/g), angles in degrees, Γ in g.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import EllipseCollection
from matplotlib.ticker import MaxNLocator

from .figures import _ax, _finish, place_legend, plot_bed
from .style import new_figure

__all__ = [
    "ARCH_COLOR",
    "build_silo_figures",
    "plot_arch_shapes",
    "plot_avalanche_distribution",
    "plot_breaking",
    "plot_clog",
    "plot_discharge",
    "plot_mean_avalanche",
]

#: Colour of the clogging arch in :func:`plot_clog`.
ARCH_COLOR = "tab:red"

WIDTH_LABEL = r"outlet width $D$ [$d$]"
AVALANCHE_LABEL = r"avalanche size $s$ [disks]"
TIME_LABEL = r"time $t$ [$\sqrt{d/g}$]"
ANGLE_LABEL = r"largest vertex angle of the arch [deg]"


def _width_label(width: float) -> str:
    return rf"$D = {float(width):g}\,d$"


def _width_color(index: int) -> str:
    return f"C{index % 10}"


def _groups(df: pd.DataFrame, key: str = "outlet_width"):
    """``(value, rows)`` per value of ``key`` in ascending order; one group ``(None, df)``
    when the column is absent."""
    if key not in df.columns:
        return [(None, df)]
    return list(df.groupby(key, sort=True))


# ---------------------------------------------------------------------- the clog
def plot_clog(clog: Mapping, ax: Axes | None = None, *, window: float | None = None,
              arches: bool = True, colorbar: bool = True) -> Axes:
    """A clogged silo, Fig. 2 style, with the arch that blocks the outlet on top.

    The disks are drawn to scale with every arch of the support arrays (:func:`plot_bed`,
    segments coloured by arch size); the side walls, and the base as two segments with the
    outlet gap between ``outlet_edges``; the clogging arch's disks filled in
    :data:`ARCH_COLOR` and a thick line through their centres in chain order.

    Parameters
    ----------
    clog : mapping
        :func:`granarch.io.silo_archive.load_clog`'s dict: ``positions (N, 2)`` [d],
        ``radii (N,)`` [d], ``left``, ``right (N,)``, ``arch (s,)`` (disk indices, left end
        first; empty when no arch spans the outlet) and ``box`` (a
        :class:`granarch.Box` with an outlet); optional ``title``.
    ax : Axes, optional
    window : float, optional
        Half-width [d] of the view around the outlet's centre (the view is 1.5 ``window``
        tall from 1 d below the base, taller when the arch needs it); default: the whole
        silo.
    arches : bool
        Draw the segments of every arch (the clogging arch is drawn in any case).
    colorbar : bool
        The colour scale of the arch sizes.

    Returns
    -------
    Axes
    """
    box = clog["box"]
    if not box.has_outlet:
        raise ValueError("plot_clog: the box has no outlet")
    pos = np.asarray(clog["positions"], dtype=float).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(clog["radii"], dtype=float), (pos.shape[0],))
    ax = plot_bed(pos, r, clog.get("left"), clog.get("right"), arches=arches, ax=_ax(ax),
                  title=clog.get("title"), colorbar=colorbar)
    a, b = box.outlet_edges
    y0, width = float(box.base_y), float(box.width)
    top = float(np.max(pos[:, 1] + r)) + 1.0 if pos.size else y0 + 2.0
    kw = {"color": "k", "lw": 1.2, "solid_capstyle": "butt", "label": "_silo"}
    ax.plot([0.0, 0.0, a], [top, y0, y0], **kw)  # left wall and left base segment
    ax.plot([b, width, width], [y0, y0, top], **kw)
    chain = np.asarray(clog.get("arch", ()), dtype=np.int64)
    arch_top = y0
    if chain.size:
        c, rc = pos[chain], r[chain]
        ax.add_collection(EllipseCollection(
            2 * rc, 2 * rc, np.zeros_like(rc), units="xy", offsets=c,
            offset_transform=ax.transData, facecolors=ARCH_COLOR, edgecolors="k",
            linewidths=0.5, alpha=0.55, zorder=2.5, label="clogging arch disks"))
        ax.plot(c[:, 0], c[:, 1], color=ARCH_COLOR, lw=2.5, marker="o", markersize=2.5,
                zorder=3, label="clogging arch")
        arch_top = float(np.max(c[:, 1] + rc))
    if window is None:
        bottom = min(y0, float(np.min(pos[:, 1] - r)) if pos.size else y0) - 0.5
        ax.set_xlim(-0.5, width + 0.5)
        ax.set_ylim(bottom, top)
    else:
        w = float(window)
        if not np.isfinite(w) or w <= 0:
            raise ValueError(f"window must be > 0 [d], got {window!r}")
        x0 = 0.5 * (a + b)
        ax.set_xlim(x0 - w, x0 + w)
        ax.set_ylim(y0 - 1.0, max(y0 - 1.0 + 1.5 * w, arch_top + 0.5))
    ax.set_aspect("equal")
    return ax


# ---------------------------------------------------------------------- avalanches
def plot_avalanche_distribution(sizes_by_width: Mapping[float, Sequence],
                                ax: Axes | None = None) -> Axes:
    """The complementary cumulative distribution P(S >= s) of avalanche sizes, one curve
    per outlet width, on a log y axis (an exponential distribution is a straight line).

    Parameters
    ----------
    sizes_by_width : mapping
        Outlet width D [d] -> avalanche sizes [disks] (the ``size`` column of
        :func:`granarch.analysis.silo_stats.avalanches`); a width without avalanches is
        left out.
    ax : Axes, optional

    Returns
    -------
    Axes
    """
    ax = _ax(ax)
    for i, (width, sizes) in enumerate(sorted(sizes_by_width.items())):
        s = np.sort(np.asarray(sizes, dtype=float))
        if not s.size:
            continue
        values = np.unique(s)
        # the fraction of avalanches at least this large (first index of each value)
        ccdf = 1.0 - np.searchsorted(s, values, side="left") / s.size
        ax.plot(values, ccdf, marker="o", markersize=3, linestyle="-", lw=1.0,
                color=_width_color(i), label=f"{_width_label(width)} ({s.size} avalanches)")
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return _finish(ax, AVALANCHE_LABEL, r"$P(S \geq s)$")


def plot_mean_avalanche(summary: pd.DataFrame, ax: Axes | None = None) -> Axes:
    """Mean avalanche size ± standard error against the outlet width, log y axis.

    Parameters
    ----------
    summary : pandas.DataFrame
        :func:`granarch.analysis.silo_stats.silo_summary`'s table: ``outlet_width`` [d],
        ``mean_avalanche`` and ``mean_avalanche_err`` [disks]; rows without a mean are left
        out.
    ax : Axes, optional

    Returns
    -------
    Axes
    """
    ax = _ax(ax)
    t = summary[np.isfinite(summary["mean_avalanche"].to_numpy(float))]
    t = t.sort_values("outlet_width")
    err = np.nan_to_num(t["mean_avalanche_err"].to_numpy(float))  # one avalanche: no bar
    ax.errorbar(t["outlet_width"].to_numpy(float), t["mean_avalanche"].to_numpy(float),
                yerr=err, marker="o", color="k", linestyle="-", capsize=2,
                label="mean ± s.e.")
    ax.set_yscale("log")
    return _finish(ax, WIDTH_LABEL, r"mean avalanche size $\langle s\rangle$ [disks]")


# ---------------------------------------------------------------------- arch shapes
def _hist(ax: Axes, groups, edges, label_of) -> None:
    for i, (width, values) in enumerate(groups):
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if not v.size:
            continue
        dens, _ = np.histogram(v, bins=edges, density=True)
        ax.stairs(dens, edges, color=_width_color(i), lw=1.3, label=label_of(width, v.size))


def _edges(values: np.ndarray, bins: int = 20) -> np.ndarray:
    v = values[np.isfinite(values)]
    if not v.size:
        return np.linspace(0.0, 1.0, bins + 1)
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    return np.linspace(lo, hi, bins + 1)


def plot_arch_shapes(clogs: pd.DataFrame, angles: pd.DataFrame,
                     axes: Sequence[Axes] | None = None) -> np.ndarray:
    """The shapes of the clogging arches in four panels of probability densities: size s,
    span [d], aspect ratio and vertex angle [deg], one curve per outlet width.

    The angle panel marks 180° with a vertical line: an angle above it is a defect (a disk
    that sags below its two neighbours).

    Parameters
    ----------
    clogs : pandas.DataFrame
        Records as :func:`granarch.io.silo_archive.read_clogs` gives them (``arch_size``,
        ``arch_span`` [d], ``aspect_ratio``; ``outlet_width`` [d] groups the curves when
        present); records without an arch (``arch_size`` 0) are left out.
    angles : pandas.DataFrame
        Vertex angles as :func:`granarch.io.silo_archive.read_angles` gives them
        (``angle`` [deg]; ``outlet_width`` groups them when present).
    axes : sequence of 4 Axes, optional
        Default: a new 2 x 2 figure.

    Returns
    -------
    numpy.ndarray of Axes, shape (4,)
        Size, span, aspect ratio, angle.
    """
    if axes is None:
        _, grid = new_figure(2, 2, width=3.0, height=2.4, layout="constrained")
        axes = grid.ravel()
    axes = np.asarray(axes, dtype=object).ravel()
    if axes.size != 4:
        raise ValueError(f"plot_arch_shapes needs 4 axes, got {axes.size}")
    arch = clogs[clogs["arch_size"] > 0]

    def label(width, n):
        return f"{_width_label(width)} ({n})" if width is not None else f"{n} arches"

    def angle_label(width, n):
        return f"{_width_label(width)} ({n} angles)" if width is not None else f"{n} angles"

    size = arch["arch_size"].to_numpy(float)
    smax = int(size.max()) if size.size else 3
    # the angle bins reach 5° past 180° on both sides, so that the line is inside the panel
    ang = np.concatenate([angles["angle"].to_numpy(float), [175.0, 185.0]])
    panels = (
        # unit bins centred on the sizes (an arch has two disks at least)
        ("arch_size", arch, np.arange(1.5, smax + 1.5), r"arch size $s$ [disks]",
         r"fraction of arches", label),
        ("arch_span", arch, _edges(arch["arch_span"].to_numpy(float)), r"span [$d$]",
         r"probability density [$d^{-1}$]", label),
        ("aspect_ratio", arch, _edges(arch["aspect_ratio"].to_numpy(float)),
         "aspect ratio (height / half span)", "probability density", label),
        ("angle", angles, _edges(ang),
         "vertex angle [deg]", r"probability density [deg$^{-1}$]", angle_label),
    )
    for ax, (col, df, edges, xlabel, ylabel, lab) in zip(axes, panels, strict=True):
        _hist(ax, [(w, g[col]) for w, g in _groups(df)], edges, lab)
        if col == "angle":
            ax.axvline(180.0, color="0.3", lw=1.0, linestyle="--",
                       label="180° (defects above)")
        if col == "arch_size":
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(bottom=0.0)
        _finish(ax, xlabel, ylabel)
    return axes


# ---------------------------------------------------------------------- breaking
def plot_breaking(clogs: pd.DataFrame, ax: Axes | None = None, *,
                  restart: str | None = None) -> Axes:
    """How hard each clog was to break by vibration, against the arch's largest vertex
    angle (Lozano et al. 2012): the break time (``restart = "vibrate"``, log axis) or the
    Γ at which it broke (``"ramp"``).

    Broken arches are filled markers; an arch that did not break is an open marker at the
    whole vibration time or the last Γ (a lower bound). One colour per outlet width; the
    dashed line marks 180° (an arch with a defect lies to its right).

    Parameters
    ----------
    clogs : pandas.DataFrame
        Records as :func:`granarch.io.silo_archive.read_clogs` gives them (``restart``,
        ``broken``, ``break_time`` [sqrt(d/g)], ``break_gamma`` [g], ``max_angle`` [deg],
        optional ``outlet_width`` [d]); records of the other restarts, or without an angle
        (arches of fewer than 3 disks), are left out.
    ax : Axes, optional
    restart : {"vibrate", "ramp"}, optional
        Which records to draw; default the one present.

    Returns
    -------
    Axes

    Raises
    ------
    ValueError
        ``restart`` not given while both kinds are present, or no record of that kind.
    """
    present = [k for k in ("vibrate", "ramp") if (clogs["restart"] == k).any()]
    if restart is None:
        if len(present) != 1:
            raise ValueError(f"plot_breaking: records of {present or 'no vibration'}; "
                             "give restart='vibrate' or 'ramp'")
        restart = present[0]
    if restart not in ("vibrate", "ramp"):
        raise ValueError(f"restart must be 'vibrate' or 'ramp', got {restart!r}")
    t = clogs[(clogs["restart"] == restart) & np.isfinite(clogs["max_angle"].to_numpy(float))]
    if not len(t):
        raise ValueError(f"plot_breaking: no record with restart = {restart!r} and an arch "
                         "angle")
    col, ylabel = (("break_time", r"break time [$\sqrt{d/g}$]") if restart == "vibrate"
                   else ("break_gamma", r"$\Gamma$ at breaking [$g$]"))
    ax = _ax(ax)
    for i, (width, g) in enumerate(_groups(t)):
        name = _width_label(width) + ", " if width is not None else ""
        broken = g["broken"].astype(bool).to_numpy()
        for sel, fill, what in ((broken, _width_color(i), "broken"),
                                (~broken, "white", "not broken (lower bound)")):
            if sel.any():
                ax.plot(g["max_angle"].to_numpy(float)[sel], g[col].to_numpy(float)[sel],
                        marker="o" if what == "broken" else "s", linestyle="none",
                        color=_width_color(i), mfc=fill, label=name + what)
    ax.axvline(180.0, color="0.3", lw=1.0, linestyle="--", label="_180")
    if restart == "vibrate" and (t[col] > 0).all():
        ax.set_yscale("log")
    # the points fill the axes: the legend goes under them, not over them
    ax.set_xlabel(ANGLE_LABEL)
    ax.set_ylabel(ylabel)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False,
              fontsize="small")
    return ax


# ---------------------------------------------------------------------- discharge
def plot_discharge(exit_times: pd.DataFrame, ax: Axes | None = None) -> Axes:
    """The discharge curve: disks that have left against time; the flat stretches are the
    clogs (and the vibrations that broke them).

    Parameters
    ----------
    exit_times : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_exit_times`'s table (``time`` [sqrt(d/g)], one
        row per disk that left); an ``archive`` column gives one curve per archive.
    ax : Axes, optional

    Returns
    -------
    Axes
    """
    ax = _ax(ax)
    groups = _groups(exit_times, "archive")
    for i, (name, g) in enumerate(groups):
        t = np.sort(g["time"].to_numpy(float))
        # a step up at each exit, from zero at the first
        ax.step(np.concatenate([t[:1], t]), np.arange(t.size + 1), where="post",
                color=_width_color(i), lw=1.2,
                label=str(name) if name is not None else f"{t.size} exits")
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel("disks that left (cumulative)")
    if len(groups) > 1:
        place_legend(ax)
    return ax


# ---------------------------------------------------------------------- all of them
def build_silo_figures(data: Mapping) -> dict:
    """Matplotlib figures from :func:`granarch.experiments.silo_figdata.silo_figure_data`.

    Returns
    -------
    dict
        name -> Figure, among ``silo_clog``, ``silo_avalanches``, ``silo_mean_avalanche``,
        ``silo_arch_shapes``, ``silo_breaking``, ``silo_discharge`` (those whose data are
        there).
    """
    import matplotlib

    from .style import RC

    figs = {}
    with matplotlib.rc_context(RC):
        if data.get("clog") is not None:
            fig, axes = new_figure(width=4.0, height=3.6, layout="constrained")
            plot_clog(data["clog"], ax=axes[0, 0], window=data.get("window"))
            figs["silo_clog"] = fig
        if data.get("sizes"):
            fig, axes = new_figure(layout="constrained")
            plot_avalanche_distribution(data["sizes"], ax=axes[0, 0])
            figs["silo_avalanches"] = fig
        if data.get("summary") is not None:
            fig, axes = new_figure(layout="constrained")
            plot_mean_avalanche(data["summary"], ax=axes[0, 0])
            figs["silo_mean_avalanche"] = fig
        if data.get("arches") is not None:
            fig, axes = new_figure(2, 2, width=3.0, height=2.4, layout="constrained")
            plot_arch_shapes(data["arches"], data["angles"], axes=axes.ravel())
            figs["silo_arch_shapes"] = fig
        kinds = data.get("breaking_kinds") or []
        if kinds:
            fig, axes = new_figure(1, len(kinds), width=4.2, height=3.4, layout="constrained")
            for ax, kind in zip(axes[0], kinds, strict=True):
                plot_breaking(data["breaking"], ax=ax, restart=kind)
            figs["silo_breaking"] = fig
        if data.get("exits") is not None:
            fig, axes = new_figure(width=4.0, layout="constrained")
            plot_discharge(data["exits"], ax=axes[0, 0])
            figs["silo_discharge"] = fig
    return figs
