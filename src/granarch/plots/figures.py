"""Plot functions for the paper's Figs. 2-7: ``plot_*(data, ax=None) -> Axes``.

No science happens here: every function takes arrays or dicts of arrays that library
functions computed (:mod:`granarch.experiments.figdata` assembles them from archives) and
only draws. :func:`plot_bed` labels the arches of given support arrays (one library call) to
draw a bed; :func:`place_legend` keeps legends off the data.
Units: lengths in disk diameters d, Γ in units of g.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from .style import BRANCH_STYLE, gamma_color

__all__ = [
    "place_legend",
    "plot_bed",
    "plot_snapshot",
    "largest_arch",
    "plot_coordination",
    "plot_packing_fraction",
    "plot_branches",
    "plot_arches_per_disk",
    "plot_size_distribution",
    "plot_spans",
    "plot_static_comparison",
]

GAMMA_LABEL = r"$\Gamma$ [$g$]"
SIZE_LABEL = "arch size $s$ [disks]"
NS_LABEL = r"$n(s)$ [per configuration]"
_LABELS = {
    "z_mean": r"$\langle z\rangle$",
    "z_support_direct": r"$\langle z\rangle_{\rm support}$ (contacts)",
    "z_support_eq1": r"$\langle z\rangle_{\rm support}$ (Eq. 1)",
    "phi_bulk": r"$\phi$ (bulk)",
    "phi_bed": r"$\phi$ (whole bed)",
    "arches_per_disk": "arches per disk",
}


def _ax(ax: Axes | None) -> Axes:
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    return ax


def _sample_display_points(ax: Axes) -> np.ndarray:
    """Display coordinates of the drawn data: the vertices of every line, error bar and
    step outline of ``ax``, with points along each straight piece between them."""
    pts = []
    artists = [*ax.lines, *ax.collections, *ax.patches]
    for a in artists:
        if not a.get_visible() or a.get_label() == "_legend_proxy":
            continue
        if isinstance(a, EllipseCollection):  # disks fill the axes on purpose
            continue
        paths = a.get_paths() if hasattr(a, "get_paths") else [a.get_path()]
        trans = a.get_transform()
        for path in paths:
            v = trans.transform(path.vertices)
            if v.shape[0] > 1 and not (isinstance(a, Line2D) and a.get_linestyle() in
                                       ("None", "none", " ", "")):
                t = np.linspace(0.0, 1.0, 8)[:, None, None]
                v = (v[:-1] + t * (v[1:] - v[:-1])).reshape(-1, 2)
            pts.append(v)
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def _legend_hits_data(ax: Axes, legend) -> bool:
    canvas = ax.figure.canvas
    if not hasattr(canvas, "get_renderer"):  # a backend without a renderer: trust "best"
        return False
    ax.get_ylim()  # settles pending autoscaling, so transData maps the data as drawn
    # a margin of a fifth of the legend's size: the layout (tight_layout, constrained)
    # shrinks the axes after this check, and the legend keeps its size in points
    box = legend.get_window_extent(canvas.get_renderer()).expanded(1.2, 1.4).padded(3.0)
    pts = _sample_display_points(ax)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    inside = ((pts[:, 0] > box.x0) & (pts[:, 0] < box.x1) & (pts[:, 1] > box.y0)
              & (pts[:, 1] < box.y1))
    return bool(inside.any())


def _add_headroom(ax: Axes, fraction: float) -> None:
    """Raise the top of the y axis by ``fraction`` of its span (in decades on a log axis)."""
    lo, hi = ax.get_ylim()
    if ax.get_yscale() == "log":
        ax.set_ylim(lo, hi * (hi / lo) ** fraction)
    else:
        ax.set_ylim(lo, hi + fraction * (hi - lo))


#: Where :func:`place_legend` tries the legend, in order (the upper corners first: room is
#: made at the top when all are taken).
_LEGEND_PLACES = ("upper right", "upper left", "lower left", "lower right", "center right",
                  "center left", "upper center", "lower center")


def place_legend(ax: Axes, **kwargs):
    """A legend that covers no data.

    The first of the upper and lower corners, then the middles of the sides, where no data
    point, line or error bar lies under the legend (with a margin for the layout that comes
    after); when none is free, the top of the y axis is raised to make room, and as the
    last resort the legend goes outside the axes on the right. The place is fixed, so a later
    layout change does not move the legend onto the data.

    Parameters
    ----------
    ax : Axes
    **kwargs
        Passed to :meth:`Axes.legend` (default ``frameon=False``).

    Returns
    -------
    matplotlib.legend.Legend
    """
    kwargs.setdefault("frameon", False)
    legend = ax.legend(loc=_LEGEND_PLACES[0], **kwargs)
    for attempt in range(7):
        places = _LEGEND_PLACES if attempt == 0 else _LEGEND_PLACES[:2]
        for loc in places:
            legend.set_loc(loc)
            if not _legend_hits_data(ax, legend):
                return legend
        _add_headroom(ax, 0.15)
    legend.remove()
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                     **kwargs)


def _finish(ax: Axes, xlabel: str, ylabel: str, title: str | None = None,
            **legend) -> Axes:
    """The last step of every plot of a statistic: axis labels, the title when given, and a
    legend off the data (``legend`` goes to :func:`place_legend`)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title)
    place_legend(ax, **legend)
    return ax


def _err(data: Mapping, key: str):
    e = data.get(key + "_err")
    return None if e is None else np.asarray(e, dtype=float)


def _errorbar(ax: Axes, data: Mapping, key: str, **kw):
    x = np.asarray(data["gamma"], dtype=float)
    y = np.asarray(data[key], dtype=float)
    order = np.argsort(x)
    e = _err(data, key)
    return ax.errorbar(x[order], y[order], yerr=None if e is None else e[order], capsize=2,
                       **kw)


def plot_snapshot(data: Mapping, ax: Axes | None = None, *, cmap: str = "viridis",
                  colorbar: bool = True) -> Axes:
    """Fig. 2: a packing with its disks to scale and segments joining mutually stable disks.

    Parameters
    ----------
    data : mapping
        ``positions`` (N, 2) [d]; ``radii`` (N,) [d]; ``pairs`` (M, 2) int, the mutually
        stable pairs (:func:`granarch.mutual_pairs`); ``pair_size`` (M,) int, the size of
        the arch each pair belongs to; optional ``width`` [d] (side walls drawn at 0 and
        ``width``), ``title``, ``size_max`` (top of the colour scale, to share it between
        panels).
    ax : Axes, optional
    cmap : str
        Colour map of the arch sizes.
    colorbar : bool
        Draw the colour scale of the arch sizes: a thin bar on the right of the panel, 70 %
        of its height. Panels that share ``size_max`` need it only once.

    Returns
    -------
    Axes
    """
    import matplotlib as mpl

    ax = _ax(ax)
    pos = np.asarray(data["positions"], dtype=float).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(data["radii"], dtype=float), (pos.shape[0],))
    disks = EllipseCollection(2 * r, 2 * r, np.zeros_like(r), units="xy", offsets=pos,
                              offset_transform=ax.transData, facecolors="0.88",
                              edgecolors="0.45", linewidths=0.3)
    ax.add_collection(disks)
    pairs = np.asarray(data.get("pairs", np.zeros((0, 2))), dtype=np.int64).reshape(-1, 2)
    sizes = np.asarray(data.get("pair_size", np.full(pairs.shape[0], 2)), dtype=float)
    if pairs.shape[0] or "size_max" in data:
        smax = max(int(data.get("size_max", sizes.max(initial=2))), 3)
        norm = mpl.colors.BoundaryNorm(np.arange(1.5, smax + 1.5), mpl.colormaps[cmap].N)
        segs = LineCollection(pos[pairs], array=sizes, cmap=cmap, norm=norm, linewidths=1.6)
        ax.add_collection(segs)
        if colorbar:  # also for a panel without arches whose scale is shared
            # in the panel's own coordinates: as tall as 70 % of the drawn bed whatever its
            # aspect, thin, and counted by the layout so it does not crowd the next panel
            cax = ax.inset_axes((1.03, 0.15, 0.04, 0.7))
            cb = ax.figure.colorbar(segs, cax=cax)
            cb.set_ticks(np.arange(2, smax + 1, max(1, (smax - 1) // 8)))
            cb.minorticks_off()
            cb.set_label(SIZE_LABEL)
    width = data.get("width")
    top = float(np.max(pos[:, 1] + r)) if pos.size else 1.0
    if width is not None:
        ax.plot([0, 0, width, width], [top + 1, 0, 0, top + 1], color="k", lw=1.0)
        ax.set_xlim(-0.5, float(width) + 0.5)
    else:
        ax.set_xlim(float(np.min(pos[:, 0] - r)) - 0.5, float(np.max(pos[:, 0] + r)) + 0.5)
    ax.set_ylim(-0.5, top + 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x$ [$d$]")
    ax.set_ylabel(r"$y$ [$d$]")
    if "title" in data:
        ax.set_title(data["title"])
    return ax


def plot_bed(positions, radii, left=None, right=None, *, width: float | None = None,
             arches: bool = True, ax: Axes | None = None, title: str | None = None,
             colorbar: bool = True, size_max: int | None = None) -> Axes:
    """A bed with the arches found from its support arrays, Fig. 2 style.

    The drawing behind :meth:`granarch.Simulation.plot`; it serves any supports, those of
    the dynamics (``sim.left``, ``sim.right``) or of a static criterion
    (:func:`granarch.static_supports`).

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d].
    radii : float or array_like, shape (N,)
        Disk radii [d].
    left, right : array_like of int, shape (N,), optional
        Support arrays (-1 wall or base, -2 undefined); needed when ``arches`` is true.
    width : float, optional
        Box width [d]: side walls drawn at x = 0 and ``width`` and the base at y = 0.
    arches : bool
        Draw a segment between every two mutually stable disks, coloured by arch size.
    ax : Axes, optional
    title : str, optional
    colorbar : bool
        The colour scale of the arch sizes.
    size_max : int, optional
        Top of the colour scale of the arch sizes (default: the largest arch drawn). Panels
        side by side that give the same ``size_max`` (:func:`largest_arch` of all of them)
        share one scale, and one of them needs the colour bar.

    Returns
    -------
    Axes
    """
    from ..analysis.arches import arch_labels, mutual_pairs

    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    data: dict = {"positions": pos,
                  "radii": np.broadcast_to(np.asarray(radii, dtype=float), (pos.shape[0],))}
    if arches:
        if left is None or right is None:
            raise ValueError("plot_bed(arches=True) needs the support arrays left and right")
        labels = arch_labels(left, right)
        pairs = mutual_pairs(left, right)
        data["pairs"] = pairs
        data["pair_size"] = np.bincount(labels)[labels[pairs[:, 0]]] if pairs.size else (
            np.zeros(0, dtype=np.int64))
    if width is not None:
        data["width"] = float(width)
    if title is not None:
        data["title"] = title
    if size_max is not None:
        data["size_max"] = int(size_max)
    return plot_snapshot(data, ax=ax, colorbar=colorbar)


def largest_arch(*supports) -> int:
    """The largest arch of several beds: the shared top of their colour scales.

    Parameters
    ----------
    *supports : tuple of (left, right)
        The support arrays of each bed.

    Returns
    -------
    int
        The largest arch size, at least 2.
    """
    from ..analysis.arches import arch_labels

    sizes = [np.bincount(arch_labels(lft, rgt))[1:] for lft, rgt in supports]
    return max([2] + [int(c.max()) for c in sizes if c.size])


def plot_coordination(data: Mapping, ax: Axes | None = None) -> Axes:
    """Fig. 3(a): ⟨z⟩ (dashed) and ⟨z⟩_support (solid, counted directly; open symbols by
    Eq. 1) against Γ.

    Parameters
    ----------
    data : mapping
        ``gamma`` (K,) [g]; ``z_mean``, ``z_support_direct``, ``z_support_eq1`` (K,) and
        optional ``<key>_err`` standard errors; optional ``title``.
    """
    ax = _ax(ax)
    _errorbar(ax, data, "z_mean", color="k", linestyle="--", marker="o", mfc="white",
              label=_LABELS["z_mean"])
    if "z_support_direct" in data:
        _errorbar(ax, data, "z_support_direct", color="tab:blue", linestyle="-", marker="s",
                  label=_LABELS["z_support_direct"])
    if "z_support_eq1" in data:
        _errorbar(ax, data, "z_support_eq1", color="tab:blue", linestyle=":", marker="^",
                  mfc="white", label=_LABELS["z_support_eq1"])
    return _finish(ax, GAMMA_LABEL, r"$\langle z\rangle$, $\langle z\rangle_{\rm support}$",
                   data.get("title"))


def plot_packing_fraction(data: Mapping, ax: Axes | None = None, *,
                          key: str = "phi_bulk") -> Axes:
    """Fig. 3(b): packing fraction against Γ with error bars.

    Parameters
    ----------
    data : mapping
        ``gamma`` (K,) [g], ``key`` (K,) and optional ``key + '_err'``; optional ``title``.
    key : str
        ``"phi_bulk"`` or ``"phi_bed"``.
    """
    ax = _ax(ax)
    _errorbar(ax, data, key, color="k", marker="o", linestyle="-", label=_LABELS.get(key, key))
    return _finish(ax, GAMMA_LABEL, r"packing fraction $\phi$", data.get("title"))


def plot_branches(data: Mapping[str, Mapping], ax: Axes | None = None, *,
                  key: str = "phi_bulk") -> Axes:
    """Fig. 3(b) inset: one statistic against Γ on each branch (irreversible vs reversible).

    Parameters
    ----------
    data : mapping
        branch name -> mapping with ``gamma``, ``key`` and optional ``key + '_err'``.
    key : str
        The statistic (a column name of the tap table).
    """
    ax = _ax(ax)
    for branch, d in data.items():
        style = dict(BRANCH_STYLE.get(branch, {"marker": "o"}))
        _errorbar(ax, d, key, label=branch, markersize=3, **style)
    return _finish(ax, GAMMA_LABEL, _LABELS.get(key, key))


def plot_arches_per_disk(data: Mapping, ax: Axes | None = None) -> Axes:
    """Fig. 4: arches per disk against Γ.

    Parameters
    ----------
    data : mapping
        ``gamma`` (K,) [g], ``arches_per_disk`` (K,), optional ``arches_per_disk_err``.
    """
    ax = _ax(ax)
    _errorbar(ax, data, "arches_per_disk", color="k", marker="o", linestyle="-",
              label="reversible branch" if "label" not in data else data["label"])
    return _finish(ax, GAMMA_LABEL, _LABELS["arches_per_disk"], data.get("title"))


def plot_size_distribution(data: Mapping[str, Mapping], ax: Axes | None = None) -> Axes:
    """Fig. 5: n(s) on a semilog scale with the second-order polynomial fits of ln n(s).

    On the log axis a lower error bar that would reach zero or below (a size seen in few
    configurations) stops at the bottom of the axis, which is set a factor 3 below the
    smallest mean, so the axis keeps the decades of the data. Each fit has its own legend
    entry.

    Parameters
    ----------
    data : mapping
        label -> mapping with ``s`` (K,), ``n_s`` (K,) (mean number per configuration),
        optional ``n_s_err`` (K,), ``fit`` (3,) coefficients of ln n(s) in s (highest power
        first, or None), ``gamma`` (for the colour).
    """
    ax = _ax(ax)
    markers = ["^", "v", "o", "s", "D"]
    positive = [np.asarray(d["n_s"], dtype=float) for d in data.values()]
    positive = np.concatenate([n[n > 0] for n in positive]) if positive else np.zeros(0)
    floor = positive.min() / 3.0 if positive.size else None
    handles = []  # each state's points, then its fit
    for i, (label, d) in enumerate(data.items()):
        s = np.asarray(d["s"], dtype=float)
        n = np.asarray(d["n_s"], dtype=float)
        color = gamma_color(d.get("gamma", np.nan), i)
        ok = n > 0
        e = d.get("n_s_err")
        yerr = None
        if e is not None:
            e = np.nan_to_num(np.asarray(e, dtype=float)[ok])
            # clip the lower bar at the axis floor: log(0) would stretch the axis to 1e-17
            yerr = np.vstack([np.minimum(e, n[ok] - floor), e])
        handles.append(ax.errorbar(s[ok], n[ok], yerr=yerr, marker=markers[i % len(markers)],
                                   linestyle="none", color=color, capsize=2, label=label))
        fit = d.get("fit")
        if fit is not None and np.all(np.isfinite(fit)) and ok.any():
            ss = np.linspace(1, s[ok].max(), 100)
            handles += ax.plot(ss, np.exp(np.polyval(fit, ss)), color=color, lw=1.0,
                               label=f"fit, {label}")
    ax.set_yscale("log")
    if floor is not None:
        ax.set_ylim(bottom=floor)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # s counts disks
    return _finish(ax, SIZE_LABEL, NS_LABEL, handles=handles,
                   labels=[h.get_label() for h in handles])


def plot_spans(data: Mapping, ax: Axes | None = None) -> Axes:
    """Fig. 6 (one panel): horizontal span distribution of s-disk arches.

    Parameters
    ----------
    data : mapping
        ``s`` (int); ``measured``: label -> mapping with ``density`` (B,) [1/d] and
        ``edges`` (B+1,) [d] (and optional ``gamma``); ``model``: mapping with ``density``
        and ``edges`` of the restricted random-walk model (:func:`granarch.span_histogram`)
        or None.
    """
    ax = _ax(ax)
    styles = [":", "--", "-."]
    for i, (label, d) in enumerate(data["measured"].items()):
        ax.stairs(d["density"], d["edges"], color=gamma_color(d.get("gamma", np.nan), i),
                  linestyle=styles[i % len(styles)], lw=1.3, label=label)
    model = data.get("model")
    if model is not None:
        e = np.asarray(model["edges"], dtype=float)
        ax.plot(0.5 * (e[1:] + e[:-1]), model["density"], color="k", lw=1.2,
                label="random-walk model")
    ax.set_ylim(bottom=0.0)
    return _finish(ax, "horizontal span [$d$]", "probability density [$d^{-1}$]",
                   f"$s = {int(data['s'])}$")


def plot_static_comparison(data: Mapping, ax: Axes | None = None) -> Axes:
    """Fig. 7: n(s) from the dynamics against the random and lowest static criteria.

    Parameters
    ----------
    data : mapping
        ``s`` (K,); ``dynamic``, ``random``, ``lowest`` (K,) mean n(s) per configuration;
        optional ``title``.
    """
    ax = _ax(ax)
    s = np.asarray(data["s"], dtype=float)
    for key, marker, label in (("dynamic", "o", "dynamic (history)"),
                               ("random", "^", "static: random pair"),
                               ("lowest", "v", "static: lowest pair")):
        if key not in data:
            continue
        n = np.asarray(data[key], dtype=float)
        ok = n > 0
        ax.plot(s[ok], n[ok], marker=marker, linestyle="-" if key == "dynamic" else "--",
                mfc="white" if key != "dynamic" else None, label=label)
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # s counts disks
    return _finish(ax, SIZE_LABEL, NS_LABEL, data.get("title"))
