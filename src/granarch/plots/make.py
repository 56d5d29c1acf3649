"""All of the paper's figures from the data of :func:`granarch.experiments.figdata.collect`.

:func:`build_figures` only draws: every number it shows was computed in
:mod:`granarch.experiments.figdata`. A figure whose data are missing is skipped (``collect``
says why in its ``skipped`` entry).
"""

from __future__ import annotations

import matplotlib

from . import figures
from .style import RC, new_figure

__all__ = ["build_figures"]


def build_figures(collected: dict) -> dict:
    """Matplotlib figures from :func:`granarch.experiments.figdata.collect`'s output.

    Returns
    -------
    dict
        name -> Figure, among ``fig2_snapshots``, ``fig3_structure``,
        ``fig4_arches_per_disk``, ``fig5_size_distribution``, ``fig6_spans``,
        ``fig7_static_criteria``.
    """
    figs = {}
    with matplotlib.rc_context(RC):
        states = {g: st for g, st in collected["states"].items() if st}
        if states:
            fig, axes = new_figure(1, len(states), width=3.3, height=5.2, layout="constrained")
            smax = max([int(st["snapshot"]["pair_size"].max(initial=2))
                        for st in states.values()])
            # one shared colour scale: its bar beside the last panel only
            last = len(states) - 1
            for k, (ax, st) in enumerate(zip(axes[0], states.values(), strict=True)):
                figures.plot_snapshot({**st["snapshot"], "size_max": smax}, ax=ax,
                              colorbar=k == last)
            figs["fig2_snapshots"] = fig
        curves = collected["curves"]
        rev = curves.get("reversible")
        if rev is not None and rev["gamma"].size:
            fig, axes = new_figure(1, 3, width=3.2, height=2.7)
            figures.plot_coordination({**rev, "title": "(a) reversible branch"}, ax=axes[0, 0])
            figures.plot_packing_fraction({**rev, "title": "(b) reversible branch"}, ax=axes[0, 1])
            branches = {b: curves[b] for b in ("irreversible", "reversible") if b in curves}
            ax = figures.plot_branches(branches, ax=axes[0, 2], key="phi_bulk")
            ax.set_title("(c) irreversible vs reversible")
            fig.tight_layout()
            figs["fig3_structure"] = fig
            fig, axes = new_figure()
            figures.plot_arches_per_disk(rev, ax=axes[0, 0])
            fig.tight_layout()
            figs["fig4_arches_per_disk"] = fig
        if states:
            fig, axes = new_figure()
            figures.plot_size_distribution({st["label"]: st["sizes"] for st in states.values()},
                                   ax=axes[0, 0])
            fig.tight_layout()
            figs["fig5_size_distribution"] = fig
        if collected["spans"]:
            sp = collected["spans"]
            fig, axes = new_figure(1, len(sp), width=2.9, height=2.5)
            for ax, d in zip(axes[0], sp.values(), strict=True):
                figures.plot_spans(d, ax=ax)
            fig.tight_layout()
            figs["fig6_spans"] = fig
        if states:
            fig, axes = new_figure(1, len(states), width=3.2, height=2.7)
            for ax, st in zip(axes[0], states.values(), strict=True):
                figures.plot_static_comparison(st["static"], ax=ax)
            fig.tight_layout()
            figs["fig7_static_criteria"] = fig
    return figs
