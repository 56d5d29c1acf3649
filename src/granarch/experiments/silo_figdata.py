"""Figure data of the silo, computed from silo archives, and the figures.

:func:`silo_figure_data` reads one or more silo archives (:mod:`granarch.io.silo_archive`),
of one or several outlet widths, and chooses the records each figure shows;
:func:`granarch.plots.silo.build_silo_figures` draws them and :func:`make_silo_figures`
writes them. Which records feed which figure:

- ``silo_clog``: the last record with a clogging arch (the last archive that has one, in the
  order given), zoomed on the outlet.
- ``silo_avalanches``, ``silo_mean_avalanche``: the avalanches of
  :func:`granarch.analysis.silo_stats.avalanches` (records that did not clog joined to the
  flow they are part of, the first flow of each archive and an unfinished last flow left
  out) and their :func:`~granarch.analysis.silo_stats.silo_summary`, pooled by outlet width.
- ``silo_arch_shapes``: the clogging arches of the clogs that end those avalanches
  (:func:`~granarch.analysis.silo_stats.counted_clogs`).
- ``silo_breaking``: those clogs that were vibrated (``silo.restart`` vibrate or ramp).
- ``silo_discharge``: every exit of every record (the discharge curve is the whole run).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.silo_stats import avalanches, counted_clogs, silo_summary
from ..io import silo_archive

__all__ = ["SILO_FIGURES", "clog_window", "make_silo_figures", "silo_figure_data"]

#: The figures :func:`make_silo_figures` writes, when their data are there.
SILO_FIGURES = ("silo_clog", "silo_avalanches", "silo_mean_avalanche", "silo_arch_shapes",
                "silo_breaking", "silo_discharge")

PathLike = str | os.PathLike


def clog_window(clog: dict, margin: float = 2.0) -> float:
    """Half-width [d] of a view centred on the outlet that holds the clogging arch with
    ``margin`` [d] to spare on each side, and at least the outlet width."""
    a, b = clog["box"].outlet_edges
    x0 = 0.5 * (a + b)
    w = float(b - a)
    chain = np.asarray(clog["arch"], dtype=np.int64)
    if chain.size:
        x = np.asarray(clog["positions"], dtype=float)[chain, 0]
        r = np.asarray(clog["radii"], dtype=float)[chain]
        w = max(w, float(np.max(np.abs(x - x0) + r)) + margin)
    return w


def _joined(read, paths: Sequence[Path]) -> pd.DataFrame:
    return pd.concat([read(p).assign(archive=str(p)) for p in paths], ignore_index=True)


def silo_figure_data(paths: Sequence[PathLike]) -> dict:
    """Everything the silo figures show (library calls and record selections only).

    Parameters
    ----------
    paths : sequence of path-like
        Silo archives.

    Returns
    -------
    dict
        ``clogs``: every record of every archive (``read_clogs`` with the column
        ``archive``); ``exits``: every exit (``read_exit_times``, ``archive`` the file
        name) or None; ``clog``: the snapshot's :func:`~granarch.io.silo_archive.load_clog`
        dict (with ``title`` and ``archive``) or None; ``window`` [d] its view; ``sizes``:
        outlet width [d] -> sizes of the avalanches
        (:func:`~granarch.analysis.silo_stats.avalanches`); ``summary``:
        :func:`~granarch.analysis.silo_stats.silo_summary` or None (fewer than two widths);
        ``arches``: the records of their clogs
        (:func:`~granarch.analysis.silo_stats.counted_clogs`) with a clogging arch, and
        ``angles`` their vertex angles (``read_angles`` with ``archive`` and the record's
        ``outlet_width`` [d]), or None; ``breaking``: those records that were vibrated, and
        ``breaking_kinds`` the restarts among them (``vibrate``, ``ramp``); ``skipped``:
        figure name -> why it has no data.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("silo_figure_data: no archive given")
    clogs = _joined(silo_archive.read_clogs, paths)
    angles = _joined(silo_archive.read_angles, paths)
    exits = _joined(silo_archive.read_exit_times, paths)
    # the outlet width of each angle's record, to group the angles as the records
    angles = angles.merge(clogs[["archive", "clog", "outlet_width"]], on=["archive", "clog"],
                          how="left")
    out: dict = {"clogs": clogs, "exits": None, "clog": None, "window": None, "sizes": {},
                 "summary": None, "arches": None, "angles": None, "breaking": None,
                 "breaking_kinds": [], "skipped": {}}
    skipped = out["skipped"]
    # the snapshot: the last record with an arch, of the last archive that has one
    with_arch = clogs[clogs["clogged"].astype(bool) & (clogs["arch_size"] > 0)]
    if len(with_arch):
        row = with_arch.iloc[-1]
        clog = silo_archive.load_clog(row["archive"], int(row["clog"]))
        clog["archive"] = row["archive"]
        clog["title"] = (f"{Path(row['archive']).name}, record {int(row['clog'])}: "
                         f"D = {float(row['outlet_width']):g} d, arch of "
                         f"{int(row['arch_size'])} disks")
        out["clog"], out["window"] = clog, clog_window(clog)
    else:
        skipped["silo_clog"] = "no record has a clogging arch over the outlet"
    # the statistics: the avalanches and the clogs that end them
    for width, g in avalanches(clogs).groupby("outlet_width", sort=True):
        out["sizes"][float(width)] = g["size"].to_numpy(np.int64)
    stats = counted_clogs(clogs)
    if not out["sizes"]:
        why = ("no avalanche after the first flow of an archive (the first flow starts from "
               "the filled silo and is left out; an unfinished flow has no size yet)")
        skipped["silo_avalanches"] = why
        skipped["silo_mean_avalanche"] = why
    elif len(out["sizes"]) < 2:
        skipped["silo_mean_avalanche"] = (
            f"one outlet width only (D = {next(iter(out['sizes'])):g} d): the mean avalanche "
            "against D needs archives of at least two widths")
    else:
        out["summary"] = silo_summary(clogs, angles)
    arch = stats[stats["arch_size"] > 0]
    if len(arch):
        out["arches"] = arch
        keys = arch[["archive", "clog"]]
        out["angles"] = angles.merge(keys, on=["archive", "clog"], how="inner")
    else:
        skipped["silo_arch_shapes"] = ("no clogging arch among the clogs that end the "
                                       "avalanches (the first flow's clog left out)")
    vib = stats[stats["restart"].isin(["vibrate", "ramp"])
                & np.isfinite(stats["max_angle"].to_numpy(float))]
    if len(vib):
        out["breaking"] = vib
        out["breaking_kinds"] = [k for k in ("vibrate", "ramp") if (vib["restart"] == k).any()]
    else:
        skipped["silo_breaking"] = ("no clog was broken by vibration (silo.restart = "
                                    "\"vibrate\" or \"ramp\"; arches of 3 disks or more)")
    if len(exits):
        # the curves are labelled by file name, by path where two names are the same
        names = {str(p): p.name for p in paths}
        if len(set(names.values())) < len(names):
            names = {str(p): str(p) for p in paths}
        out["exits"] = exits.assign(archive=exits["archive"].map(names))
    else:
        skipped["silo_discharge"] = "no disk left the silo"
    return out


def make_silo_figures(paths: Sequence[PathLike], outdir: PathLike
                      ) -> tuple[list[Path], dict[str, str]]:
    """Write the silo figures (PNG at 200 dpi and PDF) for the archives ``paths`` into
    ``outdir``: ``silo_clog``, ``silo_avalanches``, ``silo_mean_avalanche``,
    ``silo_arch_shapes``, ``silo_breaking``, ``silo_discharge`` (see the module docstring).

    Returns
    -------
    written : list of Path
        The files written.
    skipped : dict
        Figure name -> why it was not drawn.
    """
    import matplotlib.pyplot as plt

    from ..plots.silo import build_silo_figures
    from ..plots.style import save

    data = silo_figure_data(paths)
    figs = build_silo_figures(data)
    written: list[Path] = []
    for name in SILO_FIGURES:
        if name in figs:
            written += save(figs[name], outdir, name)
            plt.close(figs[name])
    return written, dict(data["skipped"])
