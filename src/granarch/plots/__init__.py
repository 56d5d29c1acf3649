"""Plots layer: the paper's figures (Figs. 2-7) drawn from dicts of arrays; computes nothing
(the figure data are in :mod:`granarch.experiments.figdata`)."""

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
from .make import build_figures

__all__ = [
    "build_figures",
    "plot_arches_per_disk",
    "plot_branches",
    "plot_coordination",
    "plot_packing_fraction",
    "plot_size_distribution",
    "plot_snapshot",
    "plot_spans",
    "plot_static_comparison",
]
