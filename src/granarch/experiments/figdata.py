"""Figure data: everything the paper's figures show, computed from archives.

Each function is a short chain of library calls (:mod:`granarch.io.archive`,
:func:`granarch.experiments.pooling.aggregate`, :func:`granarch.arch_labels`,
:func:`granarch.static_supports`, :mod:`granarch.analysis.stats`) and returns plain dicts of
arrays; :mod:`granarch.plots` draws them and computes nothing.

Which archive feeds which figure:

- Figs. 3 and 4: the annealing-ramp archives (branches ``irreversible`` and ``reversible``),
  mean and standard error per Γ (:func:`branch_curves`).
- Figs. 2, 5, 6, 7: the configurations at Γ = 0.71 and 4.99: the fixed-Γ runs at exactly that
  Γ when present, else the reversible-branch taps nearest to it (:func:`select_taps`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..analysis.arches import arch_labels, arch_table, mutual_pairs, size_distribution
from ..analysis.compare import compare_supports
from ..analysis.randomwalk import span_histogram
from ..analysis.static import static_supports
from ..analysis.stats import mean_err, ns_polyfit, pad_counts
from ..io.archive import load_tap, read_taps
from .pooling import aggregate

__all__ = [
    "PAPER_GAMMAS",
    "STATE_WINDOW",
    "STATS",
    "branch_curves",
    "collect",
    "load_configurations",
    "make_figures",
    "select_taps",
    "size_distribution_data",
    "snapshot_data",
    "spans_data",
    "static_comparison_data",
]

#: The paper's two states: dense, ordered (0.71) and loose, disordered (4.99) [g].
PAPER_GAMMAS = (0.71, 4.99)

#: Half-width [g] of the Γ window of reversible-branch taps that stands for a state when no
#: fixed-Γ run is there (:func:`select_taps`).
STATE_WINDOW = 0.2

#: Per-tap statistics of the archive's tap table that the figures and the report use.
STATS = ("z_mean", "z_support_direct", "z_support_eq1", "phi_bulk", "phi_bed",
         "arches_per_disk")

PathLike = str | os.PathLike


def branch_curves(archives: Sequence[PathLike]) -> dict[str, dict]:
    """Mean and standard error of each statistic per Γ, per branch, over the given archives.

    Returns
    -------
    dict
        branch (``"irreversible"``, ``"reversible"``, ``"fixed"``; only those present) ->
        dict with ``gamma`` (K,) [g], ``n_taps`` (K,), and for each name in :data:`STATS`
        the mean ``<name>`` and ``<name>_err`` (see :func:`aggregate`).
    """
    agg = aggregate([Path(p) for p in archives])
    out = {}
    for br, grp in agg.groupby("branch", sort=True):
        grp = grp.sort_values("gamma", kind="stable")
        cols = {"gamma": grp["gamma"].to_numpy(float), "n_taps": grp["n_taps"].to_numpy()}
        for s in STATS:
            if f"{s}_mean" in grp:
                cols[s] = grp[f"{s}_mean"].to_numpy(float)
                cols[f"{s}_err"] = grp[f"{s}_err"].to_numpy(float)
        out[str(br)] = cols
    return out


def select_taps(archives: Sequence[PathLike], gamma: float, *,
                window: float = STATE_WINDOW) -> list[tuple[Path, int]]:
    """Taps that represent the state at ``gamma`` [g].

    The fixed-Γ taps at exactly ``gamma`` when some archive has them (the paper's long
    runs); otherwise the reversible-branch taps with ``|Γ - gamma| <= window`` (the paper:
    the states along the anneal are the same as in the long runs, only noisier), or the
    nearest one when none is that close.

    Returns
    -------
    list of (archive path, tap index), in archive then tap order
    """
    fixed: list[tuple[Path, int]] = []
    ramp: list[tuple[float, Path, int]] = []
    for p in archives:
        p = Path(p)
        t = read_taps(p)
        g = np.asarray(t["gamma"], dtype=float)
        br = np.asarray(t["branch"]).astype(str)
        taps = np.asarray(t["tap"], dtype=int)
        for gi, bi, ki in zip(g, br, taps, strict=True):
            if bi == "fixed" and abs(gi - gamma) < 1e-6:
                fixed.append((p, int(ki)))
            elif bi == "reversible":
                ramp.append((abs(gi - gamma), p, int(ki)))
    if fixed:
        return fixed
    if not ramp:
        return []
    best = min(d for d, _, _ in ramp)
    lim = max(window, best) + 1e-9
    return [(p, k) for d, p, k in ramp if d <= lim]


def load_configurations(archives: Sequence[PathLike], gamma: float) -> list[dict]:
    """The stored configurations at ``gamma`` (see :func:`select_taps`), each the dict of
    :func:`granarch.io.archive.load_tap` plus ``archive`` (its path)."""
    return [{**load_tap(p, k), "archive": str(p)} for p, k in select_taps(archives, gamma)]


def snapshot_data(conf: dict, title: str | None = None) -> dict:
    """Data of :func:`granarch.plots.figures.plot_snapshot` for one configuration."""
    labels = arch_labels(conf["left"], conf["right"])
    pairs = mutual_pairs(conf["left"], conf["right"])
    sizes = np.bincount(labels)
    pair_size = sizes[labels[pairs[:, 0]]] if pairs.shape[0] else np.zeros(0, dtype=int)
    out = {
        "positions": np.asarray(conf["positions"]),
        "radii": np.asarray(conf["radii"]),
        "pairs": pairs,
        "pair_size": pair_size,
        "width": float(conf["box"].width),
    }
    if title is not None:
        out["title"] = title
    return out


def size_distribution_data(confs: Sequence[dict], gamma: float | None = None) -> dict:
    """n(s) per configuration (mean and standard error over ``confs``) and the Poisson fit
    of ln n(s) to a second-order polynomial in s (paper Fig. 5).

    The error treats the configurations as independent; the reproduction's verdicts use
    errors that account for the correlation of consecutive taps.

    Returns
    -------
    dict
        ``s`` (K,), ``n_s`` (K,), ``n_s_err`` (K,), ``per_conf`` (M, K), ``fit`` (3,)
        highest power first or None, ``gamma``.
    """
    rows = [size_distribution(arch_labels(c["left"], c["right"])) for c in confs]
    per = pad_counts(rows)
    m, e = mean_err(per)
    s = np.arange(1, per.shape[1] + 1, dtype=float)
    return {"s": s, "n_s": m, "n_s_err": e, "per_conf": per,
            "fit": ns_polyfit(per.sum(axis=0), per.shape[0]), "gamma": gamma}


def _spans(confs: Sequence[dict], s: int) -> np.ndarray:
    out = []
    for c in confs:
        labels = arch_labels(c["left"], c["right"])
        t = arch_table(labels, c["positions"], c["left"], c["right"])
        size = np.asarray(t["size"])
        out.append(np.asarray(t["span"])[size == s])
    return np.concatenate(out) if out else np.zeros(0)


def spans_data(confs_by_label: dict[str, tuple[float, Sequence[dict]]], s: int, *,
               bins: int = 30, model_samples: int = 100_000, seed: int = 0) -> dict:
    """Span histograms of ``s``-disk arches per state and the restricted random-walk model
    (paper Fig. 6).

    Parameters
    ----------
    confs_by_label : dict
        label -> (Γ [g], configurations).
    s : int
        Arch size.
    """
    edges = np.linspace(0.0, float(s - 1), bins + 1)
    measured = {}
    for label, (gamma, confs) in confs_by_label.items():
        spans = _spans(confs, s)
        if spans.size:
            dens, _ = np.histogram(spans, bins=edges, density=True)
        else:
            dens = np.zeros(bins)
        measured[label] = {"density": dens, "edges": edges, "gamma": gamma, "n": spans.size,
                           "spans": spans}
    dens, e = span_histogram(s, bins=edges, n_samples=model_samples, seed=seed)
    return {"s": s, "measured": measured, "model": {"density": dens, "edges": e}}


def static_comparison_data(confs: Sequence[dict], *, seed: int = 0,
                           contact_tol: float = 0.0, title: str | None = None) -> dict:
    """n(s) from the dynamic supports and from the random and lowest static criteria on the
    same configurations (paper Fig. 7), with :func:`granarch.compare_supports` scores.

    Returns
    -------
    dict
        ``s`` (K,); ``dynamic``, ``random``, ``lowest`` (K,) mean n(s) per configuration and
        ``<criterion>_err`` (standard error over configurations); ``per_conf``: criterion
        -> (M, K) counts; ``archive`` (M,) the archive of each configuration and ``tap``
        (M,); ``scores``: criterion -> mean ``fraction_exact``, ``precision``, ``recall``.
    """
    rows: dict[str, list] = {"dynamic": [], "random": [], "lowest": []}
    scores: dict[str, dict[str, list]] = {"random": {}, "lowest": {}}
    for i, c in enumerate(confs):
        rows["dynamic"].append(size_distribution(arch_labels(c["left"], c["right"])))
        for crit in ("random", "lowest"):
            gl, gr = static_supports(c["positions"], c["radii"], c["box"], criterion=crit,
                                     seed=seed + i, contact_tol=contact_tol)
            rows[crit].append(size_distribution(arch_labels(gl, gr)))
            cmp = compare_supports(c["left"], c["right"], gl, gr)
            for k in ("fraction_exact", "precision", "recall"):
                scores[crit].setdefault(k, []).append(cmp[k])
    allrows = pad_counts(rows["dynamic"] + rows["random"] + rows["lowest"])
    M = len(confs)
    per = {"dynamic": allrows[:M], "random": allrows[M:2 * M], "lowest": allrows[2 * M:]}
    out: dict = {"s": np.arange(1, allrows.shape[1] + 1, dtype=float), "per_conf": per,
                 "archive": np.array([str(c.get("archive", "")) for c in confs]),
                 "tap": np.array([int(c.get("tap", i)) for i, c in enumerate(confs)])}
    for k, v in per.items():
        out[k], out[f"{k}_err"] = mean_err(v)
    out["scores"] = {c: {k: float(np.nanmean(v)) if len(v) else float("nan")
                         for k, v in d.items()} for c, d in scores.items()}
    if title is not None:
        out["title"] = title
    return out


def _label(confs: list[dict], target: float) -> str:
    gs = sorted({round(float(c["gamma"]), 4) for c in confs})
    g = gs[0] if len(gs) == 1 else target
    return rf"$\Gamma = {g:g}$"


def collect(archives: Sequence[PathLike], gammas: Sequence[float] = PAPER_GAMMAS,
            *, span_sizes: Sequence[int] = (2, 3, 4), seed: int = 0) -> dict:
    """Compute every figure's data from the archives (library calls only).

    Returns
    -------
    dict
        ``curves`` (branch -> columns, see :func:`branch_curves`), ``states``: Γ -> dict
        with ``label``, ``n_conf``, ``snapshot``, ``sizes``, ``static``, ``confs`` (or an
        empty dict when no configuration is stored at that Γ); ``spans``: s ->
        :func:`spans_data` output; ``skipped``: figure name -> why it has no data.
    """
    archives = [Path(p) for p in archives]
    out: dict = {"archives": [str(p) for p in archives], "curves": {}, "states": {},
                 "spans": {}, "skipped": {}}
    out["curves"] = branch_curves(archives) if archives else {}
    by_label = {}
    for g in gammas:
        confs = load_configurations(archives, g)
        if not confs:
            out["states"][g] = {}
            continue
        label = _label(confs, g)
        by_label[label] = (g, confs)
        out["states"][g] = {
            "label": label,
            "gamma_used": sorted({float(c["gamma"]) for c in confs}),
            "n_conf": len(confs),
            "snapshot": snapshot_data(confs[-1], title=label),
            "sizes": size_distribution_data(confs, gamma=g),
            "static": static_comparison_data(confs, seed=seed, title=label),
            "confs": confs,
        }
    if by_label:
        for s in span_sizes:
            out["spans"][s] = spans_data(by_label, s, seed=seed)
    if "reversible" not in out["curves"]:
        why = ("no annealing ramp among the archives (figures 3 and 4 show the reversible "
               "branch of a ramp: run `granarch anneal`)")
        out["skipped"]["fig3_structure"] = why
        out["skipped"]["fig4_arches_per_disk"] = why
    if not by_label:
        why = (f"no configuration at Γ = {', '.join(f'{g:g}' for g in gammas)} (neither a "
               "fixed-Γ run there nor a reversible branch)")
        for name in ("fig2_snapshots", "fig5_size_distribution", "fig6_spans",
                     "fig7_static_criteria"):
            out["skipped"][name] = why
    return out


def make_figures(archives: Sequence[PathLike], outdir: PathLike,
                 **collect_kwargs) -> tuple[list[Path], dict[str, str]]:
    """Write the paper's figures (PNG at 200 dpi and PDF) for ``archives`` into ``outdir``.

    Returns
    -------
    written : list of Path
        The files written.
    skipped : dict
        Figure name -> why it was not drawn (its data are missing from the archives).
    """
    import matplotlib.pyplot as plt

    from ..plots import build_figures
    from ..plots.style import save

    collected = collect(archives, **collect_kwargs)
    figs = build_figures(collected)
    paths: list[Path] = []
    for name, fig in figs.items():
        paths += save(fig, outdir, name)
        plt.close(fig)
    return paths, dict(collected["skipped"])
