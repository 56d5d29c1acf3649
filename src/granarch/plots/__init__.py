"""Plots layer: the paper's figures (Figs. 2-7) and the silo's (:mod:`.silo`) drawn from dicts
of arrays and DataFrames; computes nothing (the figure data are in
:mod:`granarch.experiments.figdata` and :mod:`granarch.experiments.silo_figdata`)."""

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
from .silo import (
    build_silo_figures,
    plot_arch_shapes,
    plot_avalanche_distribution,
    plot_breaking,
    plot_clog,
    plot_discharge,
    plot_mean_avalanche,
)

__all__ = [
    "build_figures",
    "build_silo_figures",
    "plot_arch_shapes",
    "plot_avalanche_distribution",
    "plot_breaking",
    "plot_clog",
    "plot_discharge",
    "plot_mean_avalanche",
    "plot_arches_per_disk",
    "plot_branches",
    "plot_coordination",
    "plot_packing_fraction",
    "plot_size_distribution",
    "plot_snapshot",
    "plot_spans",
    "plot_static_comparison",
]
