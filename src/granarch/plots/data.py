"""Figure data: calls the library on archives and returns the dicts the plot functions take.

This is the only place the figures touch the science: each function here is a short chain of
library calls (:mod:`granarch.io.archive`, :func:`granarch.experiments.ensemble.aggregate`,
:func:`granarch.arch_labels`, :func:`granarch.static_supports`, ...). The plot functions in
:mod:`granarch.plots.figures` then only draw.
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

__all__ = [
    "STATS",
    "branch_curves",
    "select_taps",
    "load_configurations",
    "snapshot_data",
    "size_distribution_data",
    "spans_data",
    "static_comparison_data",
    "mean_sem",
    "pad_counts",
]

#: Per-tap statistics of the archive's tap table that the figures and the report use.
STATS = ("z_mean", "z_support_direct", "z_support_eq1", "phi_bulk", "phi_bed",
         "arches_per_disk")

PathLike = str | os.PathLike


def mean_sem(values, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of the mean along ``axis`` (sem 0 for one sample, nan for
    none)."""
    v = np.asarray(values, dtype=float)
    n = v.shape[axis] if v.ndim else 1
    if n == 0:
        shape = np.delete(np.array(v.shape), axis)
        return np.full(shape, np.nan), np.full(shape, np.nan)
    m = v.mean(axis=axis)
    se = v.std(axis=axis, ddof=1) / np.sqrt(n) if n > 1 else np.zeros_like(m)
    return m, se


def pad_counts(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Stack n(s) vectors of different lengths into one ``(len(rows), s_max)`` array padded
    with zeros."""
    smax = max((len(r) for r in rows), default=1)
    out = np.zeros((len(rows), smax))
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _aggregate_columns(agg: dict, branch: str) -> dict:
    """Columns of :func:`aggregate` for one branch, renamed to ``stat`` and ``stat_err``."""
    br = np.asarray(agg["branch"]).astype(str)
    keep = br == branch
    out: dict = {"gamma": np.asarray(agg["gamma"], dtype=float)[keep]}
    if "n_taps" in agg:
        out["n_taps"] = np.asarray(agg["n_taps"])[keep]
    for stat in STATS:
        for mean_key in (f"{stat}_mean", stat):
            if mean_key in agg:
                out[stat] = np.asarray(agg[mean_key], dtype=float)[keep]
                break
        for err_key in (f"{stat}_sem", f"{stat}_se", f"{stat}_err", f"{stat}_stderr"):
            if err_key in agg:
                out[f"{stat}_err"] = np.asarray(agg[err_key], dtype=float)[keep]
                break
    order = np.argsort(out["gamma"], kind="stable")
    return {k: v[order] for k, v in out.items()}


def branch_curves(archives: Sequence[PathLike]) -> dict[str, dict]:
    """Mean and standard error of each statistic per Γ, per branch, over the given archives.

    Returns
    -------
    dict
        branch (``"irreversible"``, ``"reversible"``, ``"fixed"``; only those present) ->
        dict with ``gamma`` (K,) [g], ``n_taps`` (K,), and for each name in :data:`STATS`
        the mean and ``<name>_err`` (standard error over the taps at that Γ and branch).
    """
    from ..experiments.ensemble import aggregate

    agg = aggregate([Path(p) for p in archives])
    branches = sorted(set(np.asarray(agg["branch"]).astype(str).tolist()))
    return {b: _aggregate_columns(agg, b) for b in branches}


def select_taps(archives: Sequence[PathLike], gamma: float) -> list[tuple[Path, int]]:
    """Taps that represent the state at ``gamma`` [g].

    The fixed-Γ taps at exactly ``gamma`` when some archive has them (the paper's long
    runs); otherwise the reversible-branch taps whose Γ is nearest to ``gamma``.

    Returns
    -------
    list of (archive path, tap index)
    """
    from ..io.archive import read_taps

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
    return [(p, k) for d, p, k in ramp if d <= best + 1e-9]


def load_configurations(archives: Sequence[PathLike], gamma: float) -> list[dict]:
    """The stored configurations at ``gamma`` (see :func:`select_taps`), each the dict of
    :func:`granarch.io.archive.load_tap`."""
    from ..io.archive import load_tap

    return [load_tap(p, k) for p, k in select_taps(archives, gamma)]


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


def _nanmean(values) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _fit(s: np.ndarray, n: np.ndarray):
    ok = n > 0
    if np.count_nonzero(ok) < 3:
        return None
    return np.polyfit(s[ok], np.log(n[ok]), 2)


def size_distribution_data(confs: Sequence[dict], gamma: float | None = None) -> dict:
    """n(s) per configuration (mean and standard error over ``confs``) and the
    least-squares fit of ln n(s) to a second-order polynomial in s (paper Fig. 5).

    Returns
    -------
    dict
        ``s`` (K,), ``n_s`` (K,), ``n_s_err`` (K,), ``per_conf`` (M, K), ``fit`` (3,) or
        None, ``gamma``.
    """
    rows = [size_distribution(arch_labels(c["left"], c["right"])) for c in confs]
    per = pad_counts(rows)
    m, e = mean_sem(per)
    s = np.arange(1, per.shape[1] + 1, dtype=float)
    return {"s": s, "n_s": m, "n_s_err": e, "per_conf": per, "fit": _fit(s, m),
            "gamma": gamma}


def _spans(confs: Sequence[dict], s: int) -> np.ndarray:
    out = []
    for c in confs:
        labels = arch_labels(c["left"], c["right"])
        t = arch_table(labels, c["positions"], c["left"], c["right"])
        out.append(t["span"][t["size"] == s])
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
        ``s`` (K,); ``dynamic``, ``random``, ``lowest`` (K,) mean n(s) per configuration;
        ``per_conf``: criterion -> (M, K) counts; ``scores``: criterion -> dict of the mean
        ``fraction_exact``, ``precision``, ``recall`` over configurations.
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
    out: dict = {"s": np.arange(1, allrows.shape[1] + 1, dtype=float), "per_conf": per}
    for k, v in per.items():
        out[k] = v.mean(axis=0) if M else np.zeros(v.shape[1])
    out["scores"] = {c: {k: _nanmean(v) for k, v in d.items()} for c, d in scores.items()}
    if title is not None:
        out["title"] = title
    return out
