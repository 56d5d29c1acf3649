"""Plot functions for the paper's Figs. 2-7: ``plot_*(data, ax=None) -> Axes``.

No science happens here: every function takes arrays or dicts of arrays that library
functions computed (:mod:`granarch.plots.data` assembles them from archives) and only draws.
Units: lengths in disk diameters d, Γ in units of g.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import EllipseCollection, LineCollection

from .style import BRANCH_STYLE, gamma_color

__all__ = [
    "plot_snapshot",
    "plot_coordination",
    "plot_packing_fraction",
    "plot_branches",
    "plot_arches_per_disk",
    "plot_size_distribution",
    "plot_spans",
    "plot_static_comparison",
]

GAMMA_LABEL = r"$\Gamma$ [$g$]"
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


def plot_snapshot(data: Mapping, ax: Axes | None = None, *, cmap: str = "viridis") -> Axes:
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
    if pairs.shape[0]:
        smax = max(int(data.get("size_max", sizes.max())), 3)
        norm = mpl.colors.BoundaryNorm(np.arange(1.5, smax + 1.5), mpl.colormaps[cmap].N)
        segs = LineCollection(pos[pairs], array=sizes, cmap=cmap, norm=norm, linewidths=1.6)
        ax.add_collection(segs)
        cb = ax.figure.colorbar(segs, ax=ax, ticks=np.arange(2, smax + 1), shrink=0.8)
        cb.set_label("arch size $s$")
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
    ax.set_xlabel(GAMMA_LABEL)
    ax.set_ylabel(r"$\langle z\rangle$, $\langle z\rangle_{\rm support}$")
    ax.legend(frameon=False)
    if "title" in data:
        ax.set_title(data["title"])
    return ax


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
    ax.set_xlabel(GAMMA_LABEL)
    ax.set_ylabel(r"packing fraction $\phi$")
    ax.legend(frameon=False)
    if "title" in data:
        ax.set_title(data["title"])
    return ax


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
    ax.set_xlabel(GAMMA_LABEL)
    ax.set_ylabel(_LABELS.get(key, key))
    ax.legend(frameon=False)
    return ax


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
    ax.set_xlabel(GAMMA_LABEL)
    ax.set_ylabel("arches per disk")
    ax.legend(frameon=False)
    if "title" in data:
        ax.set_title(data["title"])
    return ax


def plot_size_distribution(data: Mapping[str, Mapping], ax: Axes | None = None) -> Axes:
    """Fig. 5: n(s) on a semilog scale with the second-order polynomial fits of ln n(s).

    Parameters
    ----------
    data : mapping
        label -> mapping with ``s`` (K,), ``n_s`` (K,) (mean number per configuration),
        optional ``n_s_err`` (K,), ``fit`` (3,) coefficients of ln n(s) in s (highest power
        first, or None), ``gamma`` (for the colour).
    """
    ax = _ax(ax)
    markers = ["^", "v", "o", "s", "D"]
    for i, (label, d) in enumerate(data.items()):
        s = np.asarray(d["s"], dtype=float)
        n = np.asarray(d["n_s"], dtype=float)
        color = gamma_color(d.get("gamma", np.nan), i)
        ok = n > 0
        e = d.get("n_s_err")
        ax.errorbar(s[ok], n[ok], yerr=None if e is None else np.asarray(e)[ok],
                    marker=markers[i % len(markers)], linestyle="none", color=color,
                    capsize=2, label=label)
        fit = d.get("fit")
        if fit is not None and np.all(np.isfinite(fit)) and ok.any():
            ss = np.linspace(1, s[ok].max(), 100)
            ax.plot(ss, np.exp(np.polyval(fit, ss)), color=color, lw=1.0)
    ax.set_yscale("log")
    ax.set_xlabel("arch size $s$ [disks]")
    ax.set_ylabel(r"$n(s)$ [per configuration]")
    ax.legend(frameon=False)
    return ax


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
    ax.set_xlabel("horizontal span [$d$]")
    ax.set_ylabel("probability density [$d^{-1}$]")
    ax.set_title(f"$s = {int(data['s'])}$")
    ax.legend(frameon=False)
    return ax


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
    ax.set_xlabel("arch size $s$ [disks]")
    ax.set_ylabel(r"$n(s)$ [per configuration]")
    if "title" in data:
        ax.set_title(data["title"])
    ax.legend(frameon=False)
    return ax
