"""Figures of the paper (Figs. 2-7): plot functions that only draw, the data assembly that
calls the library, and :func:`make_figures` for a set of archives."""

from .figures import (
    plot_arches_per_disk,
    plot_branches,
    plot_coordination,
    plot_packing_fraction,
    plot_size_distribution,
    plot_snapshot,
    plot_spans,
    plot_static_comparison,
)
from .make import PAPER_GAMMAS, build_figures, collect, make_figures

__all__ = [
    "PAPER_GAMMAS",
    "build_figures",
    "collect",
    "make_figures",
    "plot_arches_per_disk",
    "plot_branches",
    "plot_coordination",
    "plot_packing_fraction",
    "plot_size_distribution",
    "plot_snapshot",
    "plot_spans",
    "plot_static_comparison",
]
