"""One consistent look for every figure: sizes, fonts, colours and the save helper.

Figures are saved as PNG (200 dpi) and PDF. Colours: Γ = 0.71 (the dense, ordered state)
blue, Γ = 4.99 (the loose state) red, the random-walk model and fits black.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

__all__ = ["RC", "GAMMA_COLORS", "BRANCH_STYLE", "gamma_color", "save", "new_figure"]

RC = {
    "font.size": 9,
    "axes.labelsize": 9,
    "axes.titlesize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "lines.linewidth": 1.2,
    "lines.markersize": 4,
    "savefig.bbox": "tight",
    "figure.dpi": 100,
}

GAMMA_COLORS = {0.71: "tab:blue", 4.99: "tab:red"}
BRANCH_STYLE = {
    "reversible": {"color": "k", "marker": "o", "linestyle": "-"},
    "irreversible": {"color": "tab:orange", "marker": "s", "linestyle": "--"},
    "fixed": {"color": "tab:green", "marker": "D", "linestyle": "none"},
}
_CYCLE = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown", "tab:gray"]


def gamma_color(gamma: float, index: int = 0) -> str:
    """Colour of a tapping amplitude ``gamma`` [g] (the paper's two Γ get fixed colours)."""
    for g, c in GAMMA_COLORS.items():
        if abs(float(gamma) - g) < 1e-6:
            return c
    return _CYCLE[index % len(_CYCLE)]


def new_figure(nrows: int = 1, ncols: int = 1, *, width: float = 3.4, height: float = 2.6,
               **kwargs):
    """A figure with the house style; ``width``/``height`` per panel [inch]."""
    import matplotlib.pyplot as plt

    with matplotlib.rc_context(RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows),
                                 squeeze=False, **kwargs)
    return fig, axes


def save(fig, outdir: str | Path, name: str) -> list[Path]:
    """Write ``name.png`` (200 dpi) and ``name.pdf`` into ``outdir``; returns both paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    with matplotlib.rc_context(RC):
        for ext, kw in (("png", {"dpi": 200}), ("pdf", {})):
            p = outdir / f"{name}.{ext}"
            fig.savefig(p, **kw)
            paths.append(p)
    return paths
