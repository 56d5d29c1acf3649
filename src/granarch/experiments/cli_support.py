"""The library work behind the ``granarch`` commands, callable from Python.

Each function here returns a DataFrame, a path, a list of paths or a formatted text; the
command line (:mod:`granarch.cli`) only checks its options, calls them and prints. Nothing
the CLI computes or writes is unavailable here:

- ``granarch deposit``: :func:`deposit_config`, :func:`write_deposit`;
- ``granarch tap``: :func:`format_taps`;
- ``granarch silo``: :func:`silo_run_summary`, :func:`format_silo_run`;
- ``granarch ensemble``: :func:`ensemble_outputs`, :func:`pool_silo_clogs`,
  :func:`ensemble_tables`, :func:`write_ensemble_tables`;
- ``granarch analyze``: :func:`analyze_outputs`, :func:`tap_analysis`,
  :func:`silo_analysis`, :func:`silo_sizes`, :func:`format_tap_statistics`,
  :func:`format_silo_summary` (their columns :data:`TAP_COLUMNS`, :data:`SILO_COLUMNS`),
  and :func:`granarch.io.tables.write_tables` to write them;
- ``granarch export``: :func:`export_targets`;
- ``granarch figures``: :data:`PAPER_FIGURES`, :func:`figure_files`;
- ``granarch reproduce``: :func:`reproduce_estimate`, :data:`QUICK_NOTE`;
- an output that exists: :func:`granarch.experiments.driver.archive_progress`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the imports are lazy: `granarch --help` imports none of them
    import pandas as pd

    from ..io.config import RunConfig

__all__ = [
    "ANALYZE_RUN_TABLES",
    "ANALYZE_SILO_TABLES",
    "PAPER_FIGURES",
    "QUICK_NOTE",
    "SILO_COLUMNS",
    "TAP_COLUMNS",
    "analyze_outputs",
    "deposit_config",
    "ensemble_outputs",
    "ensemble_tables",
    "export_targets",
    "figure_files",
    "format_silo_run",
    "format_silo_summary",
    "format_tap_statistics",
    "format_taps",
    "pool_silo_clogs",
    "reproduce_estimate",
    "silo_analysis",
    "silo_run_summary",
    "silo_sizes",
    "tap_analysis",
    "write_deposit",
    "write_ensemble_tables",
]

PathLike = str | os.PathLike


# -------------------------------------------------------------------------- archives
# --------------------------------------------------------------------------- deposit
def deposit_config(n: int = 512, width: float = 13.91, seed: int = 1) -> RunConfig:
    """The config of ``granarch deposit``: a bed of ``n`` disks in a box ``width`` [d] wide,
    one planned fixed-Γ tap (so that its archive is a start for ``tap`` and ``fixed``)."""
    from ..io.config import RunConfig

    return RunConfig().replace(**{"bed.n": n, "bed.width": width, "seed": seed,
                                  "protocol.kind": "fixed", "protocol.taps": 1})


def write_deposit(path: PathLike, sim, cfg: RunConfig) -> Path:
    """Write a deposited bed ``sim`` (of ``cfg``) as ``granarch deposit`` does.

    Parameters
    ----------
    path : path-like
        ``.h5``: a run archive with the bed as its start state and no taps; ``.npz``: all
        state arrays; ``.csv``: columns x, y, radius [d].
    sim : granarch.engine.simulation.Simulation
        The bed, e.g. from :func:`granarch.experiments.runner.start_state`.
    cfg : RunConfig
        Its config (stored in the archive), e.g. :func:`deposit_config`.

    Returns
    -------
    pathlib.Path
    """
    out = Path(path)
    if out.suffix == ".h5":
        from .. import __version__
        from ..io import archive

        initial = {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(),
                   "omega": sim.omega.copy(), "left": sim.left.copy(),
                   "right": sim.right.copy()}
        archive.create_archive(out, cfg, [], sim.radii, initial, sim.state_dict(),
                         version=__version__)
    elif out.suffix == ".npz":
        from ..io.archive import write_state

        write_state(out, sim.state_dict())
    elif out.suffix == ".csv":
        from ..io.tables import write_csv

        write_csv(out, {"x": sim.positions[:, 0], "y": sim.positions[:, 1],
                        "radius": sim.radii})
    else:
        raise ValueError(f"{out}: a deposit is written as .h5, .npz or .csv")
    return out


# ------------------------------------------------------------------------------- tap
def format_taps(taps: pd.DataFrame) -> str:
    """The table ``granarch tap`` prints: one row per tap of
    :func:`granarch.io.archive.read_taps`."""
    lines = [f"{'tap':>5} {'Γ [g]':>7} {'branch':>12} {'⟨z⟩':>6} {'zs(dir)':>7} "
             f"{'zs(Eq1)':>7} {'φ bulk':>7} {'arch/N':>7}"]
    for r in taps.itertuples(index=False):
        lines.append(f"{r.tap:5d} {r.gamma:7.4g} {r.branch:>12} {r.z_mean:6.3f} "
                     f"{r.z_support_direct:7.3f} {r.z_support_eq1:7.3f} {r.phi_bulk:7.4f} "
                     f"{r.arches_per_disk:7.4f}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------ silo
def silo_run_summary(path: PathLike) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(records, summary)`` of a silo archive: :func:`granarch.io.silo_archive.read_clogs`
    and its :func:`granarch.analysis.silo_stats.silo_summary`."""
    from ..analysis.silo_stats import silo_summary
    from ..io import silo_archive

    t = silo_archive.read_clogs(path)
    return t, silo_summary(t)


def format_silo_run(records: pd.DataFrame, summary: pd.DataFrame) -> str:
    """The lines ``granarch silo`` prints after a run (of :func:`silo_run_summary`)."""
    lines = [f"{len(records)} records, {int(records['clogged'].sum())} clogs, "
             f"{int(records['size'].sum())} disks out"]
    for r in summary.itertuples(index=False):  # the first avalanche, from the fill, left out
        lines.append(f"after the first avalanche: {r.clogs} clogs, mean avalanche "
                     f"{r.mean_avalanche:.1f} ± {r.mean_avalanche_err:.1f} disks, clogging "
                     f"arches of {r.mean_arch_size:.2f} disks on average")
    return "\n".join(lines)


# -------------------------------------------------------------------------- ensemble
def ensemble_outputs(outdir: PathLike, cfg: RunConfig) -> list[Path]:
    """The tables ``granarch ensemble`` writes in ``outdir`` for members of ``cfg``:
    ``clogs.csv`` (a silo config) or ``aggregate.csv``, then ``summaries.json``."""
    out = Path(outdir)
    table = "clogs.csv" if cfg.protocol.kind == "silo" else "aggregate.csv"
    return [out / table, out / "summaries.json"]


def pool_silo_clogs(results: Sequence[dict]) -> pd.DataFrame:
    """The records of every silo archive of an ensemble in one table, with a column
    ``run`` (``results``: :func:`granarch.experiments.ensemble.run_ensemble`'s)."""
    import pandas as pd

    from ..io import silo_archive

    return pd.concat([silo_archive.read_clogs(r["path"]).assign(run=r["run"]) for r in results],
                     ignore_index=True)


def ensemble_tables(results: Sequence[dict], silo: bool) -> dict[str, object]:
    """The files of an ensemble, ``{file name: table}``: the pooled clogs
    (:func:`pool_silo_clogs`) or :func:`granarch.experiments.ensemble.aggregate` of the
    archives, and the members' summaries."""
    if silo:
        return {"clogs.csv": pool_silo_clogs(results), "summaries.json": list(results)}
    from .ensemble import aggregate

    return {"aggregate.csv": aggregate([r["path"] for r in results]),
            "summaries.json": list(results)}


def write_ensemble_tables(outdir: PathLike, results: Sequence[dict],
                          silo: bool) -> list[Path]:
    """Write :func:`ensemble_tables` in ``outdir``; the paths written."""
    from ..io.tables import write_tables

    return write_tables(outdir, ensemble_tables(results, silo))


# --------------------------------------------------------------------------- analyze
#: the files ``granarch analyze -o DIR`` writes for run archives and for silo archives
ANALYZE_RUN_TABLES = ("taps.csv", "aggregate.csv", "aggregate.json")
ANALYZE_SILO_TABLES = ("clogs.csv", "angles.csv", "exit_times.csv", "summary.csv",
                       "summary.json")


def analyze_outputs(outdir: PathLike, silo: bool) -> list[Path]:
    """The files ``granarch analyze -o outdir`` writes."""
    return [Path(outdir) / n for n in (ANALYZE_SILO_TABLES if silo else ANALYZE_RUN_TABLES)]


def tap_analysis(paths: Sequence[PathLike],
                 tables: Sequence[pd.DataFrame] | None = None) -> dict[str, pd.DataFrame]:
    """``granarch analyze`` of run archives, ``{file name: table}``.

    Parameters
    ----------
    paths : sequence of path-like
        Run archives; taps at the same (branch, Γ) are pooled.
    tables : sequence of DataFrame, optional
        Their :func:`granarch.io.archive.read_taps`, if already read.

    Returns
    -------
    dict
        ``taps.csv``: every tap with its archive; ``aggregate.csv`` and ``aggregate.json``:
        :func:`granarch.experiments.ensemble.aggregate` (print it with
        :func:`format_tap_statistics`).
    """
    import pandas as pd

    from ..io.archive import read_taps
    from .ensemble import aggregate

    if tables is None:
        tables = [read_taps(p) for p in paths]
    agg = pd.DataFrame(aggregate(paths))
    taps = pd.concat([t.assign(archive=str(p))[["archive", *t.columns]]
                      for p, t in zip(paths, tables, strict=True)], ignore_index=True)
    return {"taps.csv": taps, "aggregate.csv": agg, "aggregate.json": agg}


def silo_sizes(paths: Sequence[PathLike]) -> dict:
    """``{path: bed.n}`` of silo archives (``granarch analyze`` pools only one size)."""
    from ..io import silo_archive

    return {p: silo_archive.read_silo_config(p).bed.n for p in paths}


def silo_analysis(paths: Sequence[PathLike], *,
                  exit_times: bool = True) -> dict[str, pd.DataFrame]:
    """``granarch analyze`` of silo archives, ``{file name: table}``: ``clogs.csv``,
    ``angles.csv``, ``exit_times.csv`` (unless ``exit_times`` is false), each with a column
    ``archive``, and ``summary.csv``, ``summary.json``:
    :func:`granarch.analysis.silo_stats.silo_summary` by outlet width (print it with
    :func:`format_silo_summary`)."""
    import pandas as pd

    from ..analysis.silo_stats import silo_summary
    from ..io import silo_archive

    def joined(read):
        return pd.concat([read(p).assign(archive=str(p)) for p in paths], ignore_index=True)

    clogs = joined(silo_archive.read_clogs)
    angles = joined(silo_archive.read_angles)
    summary = silo_summary(clogs, angles)
    out = {"clogs.csv": clogs, "angles.csv": angles}
    if exit_times:
        out["exit_times.csv"] = joined(silo_archive.read_exit_times)
    out["summary.csv"] = summary
    out["summary.json"] = summary
    return out


#: the columns of ``granarch analyze``'s table of run archives: (column stem in
#: :func:`granarch.experiments.ensemble.aggregate`, header, what it is)
TAP_COLUMNS = (
    ("z_mean", "⟨z⟩", "mean contacts per disk (a base contact counts twice)"),
    ("z_support_direct", "⟨z⟩_support (counted)",
     "supporting contacts per disk, counted from the two supports of each disk"),
    ("z_support_eq1", "⟨z⟩_support (Eq. 1)",
     "the same from the arch sizes by the paper's Eq. (1); the two agree when every disk "
     "has two supports"),
    ("phi_bulk", "φ bulk", "packing fraction of the slab away from the base and the free "
     "surface"),
    ("arches_per_disk", "arches per disk", "number of arches / number of disks"),
)

#: the columns of ``granarch analyze``'s table of silo archives that it names in words:
#: (column of :func:`granarch.analysis.silo_stats.silo_summary`, header, unit and meaning); any
#: other column is printed under its own name
SILO_COLUMNS = (
    ("outlet_width", "D [d]", "outlet width, in disk diameters d"),
    ("records", "records", "records pooled (each archive's first flow left out)"),
    ("clogs", "clogs", "clogs counted, one per avalanche"),
    ("censored", "censored", "flows that had not clogged when the record ended"),
    ("mean_avalanche", "avalanche [disks]", "mean avalanche size: disks out per clog"),
    ("arch_found", "arch found", "fraction of clogs with an arch over the outlet"),
    ("arches", "arches", "clogging arches found"),
    ("mean_arch_size", "arch [disks]", "mean size of the clogging arch"),
    ("mean_aspect_ratio", "aspect ratio", "mean height / half-span of the clogging arch"),
    ("mean_max_angle", "max angle [°]", "mean largest vertex angle of the arch, in degrees"),
    ("with_defect", "with defect", "fraction of arches with a vertex angle above 180°"),
    ("angles", "angles", "vertex angles of the arches"),
    ("below_180", "below 180°", "fraction of the vertex angles below 180°"),
    ("broken", "broken", "fraction of vibrated clogs that broke"),
    ("mean_break_time", "break time [√(d/g)]", "mean time to break a clog by vibration"),
)


def format_tap_statistics(agg) -> str:
    """The table ``granarch analyze`` prints for run archives, with its legend.

    Parameters
    ----------
    agg : pandas.DataFrame
        :func:`granarch.experiments.ensemble.aggregate` of the archives.

    Returns
    -------
    str
        One row per (branch, Γ): each statistic as mean ± standard error, the headers in
        words, then a legend of the columns.
    """
    import numpy as np

    heads = [h for _, h, _ in TAP_COLUMNS]
    widths = [max(len(h), 19) for h in heads]
    lines = [f"{'branch':>12} {'Γ [g]':>7} {'taps':>5} "
             + " ".join(f"{h:>{w}}" for h, w in zip(heads, widths, strict=True))]
    lines.append("-" * len(lines[0]))
    for _, r in agg.iterrows():
        cells = []
        for (s, _, _), w in zip(TAP_COLUMNS, widths, strict=True):
            m, e = r[f"{s}_mean"], r[f"{s}_err"]
            cell = f"{m:.4f} ± {e:.4f}" if np.isfinite(e) else f"{m:.4f} (no error)"
            cells.append(f"{cell:>{w}}")
        lines.append(f"{r['branch']:>12} {r['gamma']:7.4g} {int(r['n_taps']):5d} "
                     + " ".join(cells))
    lines += ["",
              "Each cell: mean ± standard error over the taps at that branch and Γ (the taps "
              "of one fixed-Γ run",
              "are correlated: their error uses the run's statistical inefficiency; runs are "
              "independent); \"(no error)\": too few taps to estimate one.",
              "All the statistics are dimensionless. Γ: peak acceleration of the tap, in g; "
              "taps: taps pooled."]
    lines += [f"  {h}: {what}" for _, h, what in TAP_COLUMNS]
    return "\n".join(lines)


def format_silo_summary(summary) -> str:
    """The table ``granarch analyze`` prints for silo archives, with its legend.

    Parameters
    ----------
    summary : pandas.DataFrame
        :func:`granarch.analysis.silo_stats.silo_summary` of the records (one row per outlet
        width); its numbers are printed as they are.

    Returns
    -------
    str
        The table with its headers in words and units, a line saying that each silo's first
        flow is left out, and a legend of the columns.
    """
    import pandas as pd

    names = {c: (h, what) for c, h, what in SILO_COLUMNS}

    def cell(v) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    def err_of(c):
        for e in (f"{c}_err", "avalanche_err" if c == "mean_avalanche" else None):
            if e in summary.columns:
                return e
        return None

    shown, paired = {}, set()
    for c in summary.columns:
        if c in paired:
            continue
        e = err_of(c)
        head = names.get(c, (c, ""))[0]
        if e is None:
            shown[head] = [cell(v) for v in summary[c]]
            continue
        paired.add(e)
        shown[head] = [cell(m) + (f" ± {s:.2g}" if isinstance(s, float) and math.isfinite(s)
                                  else "") for m, s in zip(summary[c], summary[e],
                                                           strict=True)]
    lines = [pd.DataFrame(shown).to_string(index=False), "",
             "Each silo's first flow (record 0, from the filled silo, not from a broken clog) "
             "is left out.",
             "Each ± is the standard error of the mean. Lengths in disk diameters d, angles "
             "in degrees, times in √(d/g)."]
    lines += [f"  {names[c][0]}: {names[c][1]}" for c in summary.columns if c in names]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- export
def export_targets(outdir: PathLike, k: int, n: int, silo: bool) -> list[Path]:
    """The files ``granarch export`` writes in ``outdir`` for record ``k`` (negative counted
    from the end) of an archive of ``n`` taps (``silo``: records): ``tap-XXXXX`` or
    ``clog-XXXXX`` ``.dump``, ``.bonds`` and ``.vtu``."""
    stem = Path(outdir) / f"{'clog' if silo else 'tap'}-{k % n:05d}"
    return [stem.with_suffix(s) for s in (".dump", ".bonds", ".vtu")]


# --------------------------------------------------------------------------- figures
#: the names of the paper's figures that ``granarch figures`` writes (``NAME.png``, ``.pdf``)
PAPER_FIGURES = ("fig2_snapshots", "fig3_structure", "fig4_arches_per_disk",
                 "fig5_size_distribution", "fig6_spans", "fig7_static_criteria")


def figure_files(outdir: PathLike, names: Sequence[str]) -> list[Path]:
    """``outdir/NAME.png`` and ``outdir/NAME.pdf`` of each figure name."""
    return [Path(outdir) / f"{name}.{ext}" for name in names for ext in ("png", "pdf")]


# ------------------------------------------------------------------------- reproduce
#: what ``reproduce --quick`` says last
QUICK_NOTE = ("reproduce --quick is a smoke test: it checks that the whole chain runs, and its "
              "small statistics decide little (most verdicts are inconclusive by design); "
              "`granarch reproduce --standard` decides the claims.")


def reproduce_estimate(preset: str, plan, workers: int | None = None) -> str:
    """The line ``granarch reproduce`` prints before it starts: the plan's core-hours and
    the wall time on the cores free now.

    Parameters
    ----------
    preset : str
        The preset's name.
    plan : granarch.experiments.reproduce.ReproducePlan
        The plan (the preset's, with the command's changes).
    workers : int, optional
        ``--workers`` (default: one per bed, at most the usable cores).

    Returns
    -------
    str
        One line; every number comes from
        :func:`granarch.experiments.reproduce.estimate_core_hours` (the measured rate of each
        tap at its own Γ) and :func:`granarch.experiments.estimate.run_seconds`.
    """
    from .estimate import format_duration, run_seconds
    from .reproduce import estimate_core_hours

    hours = estimate_core_hours(plan)
    wall, usable, free = run_seconds(hours * 3600, workers or plan.runs)
    return (f"reproduce --{preset}: about {hours:.2g} core-hours of taps, about "
            f"{format_duration(wall)} here ({free:.1f} of {usable} cores free now; plus the "
            "first compilation and the analysis; up to twice that on a slow machine)")
