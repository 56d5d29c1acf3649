"""All of the paper's figures from a set of archives: :func:`collect`, :func:`build_figures`,
:func:`make_figures`.

Which archive feeds which figure:

- Figs. 3 and 4: the annealing-ramp archives (branches ``irreversible`` and ``reversible``),
  mean and standard error per Γ over taps and runs (:func:`granarch.plots.data.branch_curves`).
- Figs. 2, 5, 6, 7: the configurations at Γ = 0.71 and 4.99: the fixed-Γ runs at exactly
  that Γ when present, else the reversible-branch taps nearest to it
  (:func:`granarch.plots.data.select_taps`).

A figure whose data are missing (no ramp archive, no configuration) is skipped.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

from . import data as fd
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
from .style import RC, new_figure, save

__all__ = ["PAPER_GAMMAS", "collect", "build_figures", "make_figures"]

#: The paper's two states: dense, ordered (0.71) and loose, disordered (4.99) [g].
PAPER_GAMMAS = (0.71, 4.99)


def _label(confs: list[dict], target: float) -> str:
    gs = sorted({round(float(c["gamma"]), 4) for c in confs})
    g = gs[0] if len(gs) == 1 else target
    return rf"$\Gamma = {g:g}$"


def collect(archives: Sequence[str | os.PathLike], gammas: Sequence[float] = PAPER_GAMMAS,
            *, span_sizes: Sequence[int] = (2, 3, 4), seed: int = 0) -> dict:
    """Compute every figure's data from the archives (library calls only).

    Returns
    -------
    dict
        ``curves`` (branch -> columns, see :func:`granarch.plots.data.branch_curves`),
        ``states``: Γ -> dict with ``label``, ``n_conf``, ``snapshot``, ``sizes``,
        ``static`` (or an empty dict when no configuration is stored at that Γ);
        ``spans``: s -> :func:`granarch.plots.data.spans_data` output.
    """
    archives = [Path(p) for p in archives]
    out: dict = {"archives": [str(p) for p in archives], "curves": {}, "states": {},
                 "spans": {}}
    out["curves"] = fd.branch_curves(archives) if archives else {}
    by_label = {}
    for g in gammas:
        confs = fd.load_configurations(archives, g)
        if not confs:
            out["states"][g] = {}
            continue
        label = _label(confs, g)
        by_label[label] = (g, confs)
        out["states"][g] = {
            "label": label,
            "gamma_used": sorted({float(c["gamma"]) for c in confs}),
            "n_conf": len(confs),
            "snapshot": fd.snapshot_data(confs[-1], title=label),
            "sizes": fd.size_distribution_data(confs, gamma=g),
            "static": fd.static_comparison_data(confs, seed=seed, title=label),
        }
    if by_label:
        for s in span_sizes:
            out["spans"][s] = fd.spans_data(by_label, s, seed=seed)
    return out


def build_figures(collected: dict) -> dict:
    """Matplotlib figures from :func:`collect`'s output.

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
            for ax, st in zip(axes[0], states.values(), strict=True):
                plot_snapshot({**st["snapshot"], "size_max": smax}, ax=ax)
            figs["fig2_snapshots"] = fig
        curves = collected["curves"]
        rev = curves.get("reversible")
        if rev is not None and rev["gamma"].size:
            fig, axes = new_figure(1, 3, width=3.2, height=2.7)
            plot_coordination({**rev, "title": "(a) reversible branch"}, ax=axes[0, 0])
            plot_packing_fraction({**rev, "title": "(b) reversible branch"}, ax=axes[0, 1])
            branches = {b: curves[b] for b in ("irreversible", "reversible") if b in curves}
            ax = plot_branches(branches, ax=axes[0, 2], key="phi_bulk")
            ax.set_title("(c) irreversible vs reversible")
            fig.tight_layout()
            figs["fig3_structure"] = fig
            fig, axes = new_figure()
            plot_arches_per_disk(rev, ax=axes[0, 0])
            fig.tight_layout()
            figs["fig4_arches_per_disk"] = fig
        if states:
            fig, axes = new_figure()
            plot_size_distribution({st["label"]: st["sizes"] for st in states.values()},
                                   ax=axes[0, 0])
            fig.tight_layout()
            figs["fig5_size_distribution"] = fig
        if collected["spans"]:
            sp = collected["spans"]
            fig, axes = new_figure(1, len(sp), width=2.9, height=2.5)
            for ax, d in zip(axes[0], sp.values(), strict=True):
                plot_spans(d, ax=ax)
            fig.tight_layout()
            figs["fig6_spans"] = fig
        if states:
            fig, axes = new_figure(1, len(states), width=3.2, height=2.7)
            for ax, st in zip(axes[0], states.values(), strict=True):
                plot_static_comparison(st["static"], ax=ax)
            fig.tight_layout()
            figs["fig7_static_criteria"] = fig
    return figs


def make_figures(archives: Sequence[str | os.PathLike], outdir: str | os.PathLike,
                 **collect_kwargs) -> list[Path]:
    """Write the paper's figures (PNG at 200 dpi and PDF) for ``archives`` into ``outdir``.

    Returns
    -------
    list of Path
        The files written (figures without data are skipped).
    """
    import matplotlib.pyplot as plt

    figs = build_figures(collect(archives, **collect_kwargs))
    paths: list[Path] = []
    for name, fig in figs.items():
        paths += save(fig, outdir, name)
        plt.close(fig)
    return paths


