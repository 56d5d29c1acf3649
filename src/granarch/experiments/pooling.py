"""Averages over runs and taps: mean and standard error per Γ and branch.

A pure function of the archives' tap tables (:func:`granarch.io.archive.read_taps`). Errors
follow :mod:`granarch.analysis.stats`: taps of one run at one Γ (a fixed-Γ run) are a
correlated series, so their error uses the run's statistical inefficiency; runs are
independent. A point with a single sample has a NaN error, never 0.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.stats import mean_err, pooled_mean, series_mean
from ..io.archive import read_taps

__all__ = ["STATISTICS", "aggregate", "aggregate_tables", "tap_frame"]

#: per-tap statistics that are averaged
STATISTICS = ("z_mean", "z_mean_disk_disk", "z_support_direct", "z_support_eq1", "phi_bulk",
              "phi_bed", "bed_top", "arches_per_disk", "n_arches", "n_without_two_supports",
              "settle_time")


def tap_frame(tables: Iterable[Mapping], *, labels: Iterable | None = None,
              decimals: int = 9) -> pd.DataFrame:
    """All taps of several tap tables in one DataFrame, with a ``run`` column.

    Parameters
    ----------
    tables : iterable of mapping or DataFrame
        :func:`granarch.io.archive.read_taps` outputs.
    labels : iterable, optional
        The ``run`` label of each table (default 0, 1, ...).
    decimals : int
        Γ is rounded to this many decimals (k ΔΓ computed in floating point), so that taps
        at the same Γ of different runs group together.
    """
    frames = []
    tables = list(tables)
    labels = list(range(len(tables))) if labels is None else list(labels)
    if len(labels) != len(tables):
        raise ValueError("labels must give one label per table")
    for lab, t in zip(labels, tables, strict=True):
        f = pd.DataFrame({k: np.asarray(v) for k, v in dict(t).items()
                          if np.ndim(np.asarray(v)) == 1})
        f.insert(0, "run", lab)
        frames.append(f)
    if not frames:
        raise ValueError("aggregate needs at least one tap table")
    out = pd.concat(frames, ignore_index=True)
    out["gamma"] = np.round(out["gamma"].astype(float), decimals)
    out["branch"] = out["branch"].astype(str)
    return out


def aggregate_tables(tables: Iterable[Mapping], *, decimals: int = 9) -> pd.DataFrame:
    """Group the rows of several tap tables by (branch, Γ) and average each statistic.

    Parameters
    ----------
    tables : iterable of mapping or DataFrame
        Tap tables (``read_taps`` output); each needs ``gamma``, ``branch`` and the
        :data:`STATISTICS` columns it has in common with the others.
    decimals : int
        Γ values are grouped after rounding to this many decimals.

    Returns
    -------
    pandas.DataFrame
        One row per (branch, Γ), sorted by branch then Γ: ``gamma`` [g], ``branch``,
        ``n_taps`` (taps pooled), ``n_runs`` (runs contributing) and, for each statistic
        ``X`` (units of the tap table), ``X_mean`` and ``X_err``. With one tap per run at
        that Γ (ramps) the error is the standard error over runs; with several (fixed-Γ
        runs) each run's mean carries ``std sqrt(g/n)`` and the runs are combined as
        independent (:func:`granarch.analysis.stats.pooled_mean`). NaN when it cannot be
        estimated.
    """
    f = tap_frame(tables, decimals=decimals)
    stats = [s for s in STATISTICS if s in f.columns]
    if "tap" in f.columns:
        f = f.sort_values(["run", "tap"], kind="stable")
    rows = []
    for (br, gam), grp in f.groupby(["branch", "gamma"], sort=True):
        row = {"gamma": float(gam), "branch": br, "n_taps": len(grp),
               "n_runs": grp["run"].nunique()}
        runs = [r for _, r in grp.groupby("run", sort=True)]
        single = all(len(r) == 1 for r in runs)
        for s in stats:
            if single:
                m, e = mean_err(grp[s].to_numpy(float))
            else:
                m, e = pooled_mean([series_mean(r[s].to_numpy(float)) for r in runs])
            row[f"{s}_mean"], row[f"{s}_err"] = float(m), float(e)
        rows.append(row)
    columns = ["gamma", "branch", "n_taps", "n_runs",
               *(f"{s}_{part}" for s in stats for part in ("mean", "err"))]
    return pd.DataFrame(rows, columns=columns)  # the columns also when no tap is finished


def aggregate(paths: Iterable[str | Path]) -> pd.DataFrame:
    """Mean and standard error of each tap statistic per Γ and branch, over the finished
    taps of all the archives in ``paths`` (see :func:`!aggregate_tables` for the columns)."""
    return aggregate_tables(read_taps(p) for p in paths)
