"""Averages over runs and taps: mean and standard error per Γ and branch.

A pure function of the archives' tap tables (:func:`granarch.io.archive.read_taps`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from ..io.archive import read_taps

__all__ = ["STATISTICS", "aggregate", "aggregate_tables"]

#: per-tap statistics that are averaged
STATISTICS = ("z_mean", "z_mean_disk_disk", "z_support_direct", "z_support_eq1", "phi_bulk",
              "phi_bed", "bed_top", "arches_per_disk", "n_arches", "n_without_two_supports",
              "settle_time")


def aggregate_tables(tables: Iterable[Mapping[str, np.ndarray]], *,
                     decimals: int = 9) -> dict[str, np.ndarray]:
    """Group the rows of several tap tables by (Γ, branch) and average each statistic.

    Parameters
    ----------
    tables : iterable of dict
        Tap tables (``read_taps`` output); each needs ``gamma``, ``branch`` and the
        :data:`STATISTICS` columns it has in common with the others.
    decimals : int
        Γ values are grouped after rounding to this many decimals (k ΔΓ computed in
        floating point).

    Returns
    -------
    dict of 1-D arrays, one row per (Γ, branch), sorted by branch then Γ:
        ``gamma`` [g], ``branch`` (str), ``n_taps`` (rows pooled: runs × taps at that Γ),
        ``n_runs`` (tables contributing), and for each statistic ``X``: ``X_mean`` and
        ``X_sem``, the standard error of the mean ``std(ddof=1)/sqrt(n_taps)`` (NaN for a
        single row). Taps of one run at one Γ are pooled as if independent.
    """
    tables = list(tables)
    if not tables:
        raise ValueError("aggregate needs at least one tap table")
    stats = [s for s in STATISTICS if all(s in t for t in tables)]
    g = np.concatenate([np.round(np.asarray(t["gamma"], float), decimals) for t in tables])
    b = np.concatenate([np.asarray(t["branch"]).astype(str) for t in tables])
    run = np.concatenate([np.full(len(t["gamma"]), i) for i, t in enumerate(tables)])
    vals = {s: np.concatenate([np.asarray(t[s], float) for t in tables]) for s in stats}
    keys = sorted(set(zip(b.tolist(), g.tolist(), strict=True)))
    out: dict[str, list] = {"gamma": [], "branch": [], "n_taps": [], "n_runs": []}
    for s in stats:
        out[f"{s}_mean"] = []
        out[f"{s}_sem"] = []
    for br, gam in keys:
        m = (b == br) & (g == gam)
        n = int(m.sum())
        out["gamma"].append(gam)
        out["branch"].append(br)
        out["n_taps"].append(n)
        out["n_runs"].append(len(np.unique(run[m])))
        for s in stats:
            x = vals[s][m]
            out[f"{s}_mean"].append(float(x.mean()))
            out[f"{s}_sem"].append(float(x.std(ddof=1) / np.sqrt(n)) if n > 1 else np.nan)
    res = {k: np.asarray(v) for k, v in out.items()}
    res["branch"] = res["branch"].astype(str)
    return res


def aggregate(paths: Iterable[str | Path]) -> dict[str, np.ndarray]:
    """Mean and standard error of each tap statistic per Γ and branch, over the finished
    taps of all the archives in ``paths`` (see :func:`aggregate_tables` for the columns)."""
    return aggregate_tables(read_taps(p) for p in paths)
