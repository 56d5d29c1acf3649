"""The overlay of a photograph: detected disks outlined, each arch's chain drawn (dashed
when its confidence, if given, is under 0.95), and a silo's blocking chain, the one that
closes the outlet, under them in magenta."""

from __future__ import annotations

import os

import numpy as np

__all__ = ["draw_overlay"]


def draw_overlay(grey: np.ndarray, result, path: str | os.PathLike, *,
                 max_px: int = 1600, confidence=None) -> str:
    """Write a PNG of the photograph with the detected disks and the arches.

    Parameters
    ----------
    grey : ndarray, shape (H, W)
        The photograph, grey, any range.
    result : ImageArches
        :func:`~granarch.imaging.arches.image_arches` of that photograph.
    path : path-like
        The PNG written.
    max_px : int
        [px] Longest side of the PNG (the photograph is shown whole, scaled down if larger).
    confidence : array_like, optional
        Each arch's confidence (:meth:`!ImageArches.confidence`, in the order of its table):
        the arches under 0.95 are drawn dashed.

    Returns
    -------
    str
        ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.figure import Figure

    grey = np.asarray(grey, float)
    if grey.ndim != 2:
        raise ValueError(f"grey must be a 2-D image, got shape {grey.shape}")
    if not isinstance(max_px, int) or max_px < 64:
        raise ValueError(f"max_px must be an integer >= 64, got {max_px!r}")
    H, W = grey.shape
    scale = min(1.0, max_px / max(H, W))
    dpi = 100.0
    fig = Figure(figsize=(W * scale / dpi, H * scale / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.imshow(grey, cmap="gray", interpolation="antialiased")
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    ax.set_axis_off()
    d = result.disks
    xy = d[["x_px", "y_px"]].to_numpy()
    diam = 2.0 * d["r_px"].to_numpy()
    lw = max(0.4, 1.2 * scale)
    ax.add_collection(EllipseCollection(diam, diam, 0.0, units="xy", offsets=xy,
                                        offset_transform=ax.transData, facecolors="none",
                                        edgecolors="#00bfff", linewidths=lw))
    x0, x1, yb = d.attrs["box_px"]
    outlet = d.attrs.get("outlet_px")
    if outlet is None:
        ax.plot([x0, x0, x1, x1], [0, yb, yb, 0], color="#ffb000", lw=lw)
    else:  # the base's two segments and the outlet's sides, down to the image's bottom
        a, b = outlet
        ax.plot([x0, x0, a, a], [0, yb, yb, H - 0.5], color="#ffb000", lw=lw)
        ax.plot([b, b, x1, x1], [H - 0.5, yb, yb, 0], color="#ffb000", lw=lw)
    block = result.blocking_arch()
    if block.size > 1:  # a silo's clog: the chain that closes the outlet, under the arches
        ax.plot(xy[block, 0], xy[block, 1], color="#ff00ff", lw=7 * lw, alpha=0.6,
                solid_capstyle="round")
    chains = [xy[np.asarray(ds, np.int64)] for ds in result.table["disks"]]
    if confidence is not None:
        confidence = np.asarray(confidence, float)
        if confidence.shape != (len(chains),):
            raise ValueError(f"confidence must have one value per arch ({len(chains)}), got "
                             f"shape {confidence.shape}")
    if chains:
        import matplotlib as mpl

        cmap = mpl.colormaps["tab10"]
        colors = [cmap(k % 10) for k in range(len(chains))]
        styles = (["solid"] * len(chains) if confidence is None else
                  ["solid" if c >= 0.95 else (0, (1.5, 1.0)) for c in confidence])
        ax.add_collection(LineCollection(chains, colors=colors, linewidths=3 * lw,
                                         linestyles=styles))
        sizes = np.concatenate([np.asarray(ds) for ds in result.table["disks"]])
        ax.scatter(xy[sizes, 0], xy[sizes, 1], s=(4 * lw) ** 2, c="#ff3030", zorder=3,
                   linewidths=0)
    fig.savefig(path, dpi=dpi)
    return str(path)
