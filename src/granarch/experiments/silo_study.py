"""The silo studies against the literature: Beverloo's law from wide outlets,
and the avalanche sizes and clogging arches of narrow ones (``docs/silo.md``, "Checks
against the literature").

Each study runs one silo archive per outlet width with :func:`~granarch.experiments.silo.run_silo`
in a folder (``<outdir>/<study>-D<width>.h5``) and summarises them with
:mod:`granarch.analysis.silo_stats`. Re-running a study continues its archives (each one is
resumed from its last record, :func:`~granarch.experiments.ensemble.run_one`), so an
interrupted study is finished by calling it again with the same arguments; other
arguments for an existing archive are refused (its config differs). The widths run as
independent tasks, in parallel on a local Dask cluster or one after the other
(``serial=True``), with the same archives either way.

Each width gets its own seed, ``SeedSequence((seed, round(1000 D)))``: the same whatever
the other widths are, and different fillings for different widths.

Reduced units: lengths [d], time [sqrt(d/g)], rates [disks per sqrt(d/g)].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.silo_stats import (
    angle_breaking_correlation,
    avalanche_distribution_fit,
    avalanches,
    beverloo_fit,
    counted_clogs,
    mean_avalanche_growth,
    pooled_rate,
    silo_summary,
    stretch_rates,
)
from ..io import silo_archive
from ..io.config import RunConfig
from ..io.tables import write_json
from .ensemble import apply, run_one

__all__ = ["avalanche_study", "avalanche_summary", "beverloo_study", "beverloo_summary",
           "study_config", "width_seed"]


def width_seed(seed: int, outlet_width: float) -> int:
    """The seed of the archive of one outlet width: the first 63 bits of
    ``SeedSequence((seed, round(1000 D)))``'s state."""
    ss = np.random.SeedSequence((int(seed), int(round(1000 * float(outlet_width)))))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def study_config(outlet_width: float, *, n: int, width: float, records: int,
                 height: float | None = None, seed: int = 1,
                 options: Mapping | None = None) -> RunConfig:
    """The silo config of one width of a study.

    Parameters
    ----------
    outlet_width : float
        D [d].
    n : int
        Disks.
    width : float
        Distance of the side walls [d].
    records : int
        Records to archive (``silo.clogs``).
    height : float, optional
        Top of the random initial region [d]; ``2.5 n / width + 5`` by default (as
        :meth:`granarch.Silo.fill`).
    seed : int
        The study's seed; the archive's is :func:`width_seed`.
    options : dict, optional
        More dotted keys (``"silo.max_flow_time"``, ``"silo.restart"``, ...). The radii
        spread ±10 % (``bed.polydispersity = 0.1``) unless they say otherwise.
    """
    h = 2.5 * n / width + 5.0 if height is None else float(height)
    return RunConfig().replace(**{
        "protocol.kind": "silo", "bed.n": int(n), "bed.width": float(width),
        "bed.height": h, "bed.polydispersity": 0.1, "silo.outlet_width": float(outlet_width),
        "silo.clogs": int(records), "seed": width_seed(seed, outlet_width),
        **dict(options or {})})


def _run(study: str, outdir, widths, cfg_of, serial, n_workers, progress) -> list[Path]:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    widths = [float(w) for w in widths]
    if not widths or len(set(widths)) != len(widths):
        raise ValueError(f"widths must be distinct outlet widths, got {widths!r}")
    tasks = [(cfg_of(w), outdir / f"{study}-D{w:g}.h5", i) for i, w in enumerate(widths)]
    apply(run_one, tasks, serial=serial, n_workers=n_workers, progress=progress,
          desc=study)
    return [t[1] for t in tasks]


def _fit_dict(fit) -> dict | None:
    return None if fit is None else {k: v for k, v in asdict(fit).items() if k != "cov"}


def beverloo_study(outdir, widths: Sequence[float] = (5, 6, 7, 8, 9), *, n: int = 1000,
                   width: float = 24.0, flow_time: float = 40.0, records: int = 3,
                   transient: float = 10.0, bin_width: float = 1.0, k: float | None = None,
                   seed: int = 1, serial: bool = False, n_workers: int | None = None,
                   progress: bool = True) -> dict:
    """The discharge rate of wide outlets and Beverloo's law ``Q = C (D - k d)^b``.

    Each width's silo (re-insertion at the top: a constant load) is discharged in
    ``records`` records of ``flow_time`` each (``silo.max_flow_time``): a record that does
    not clog is a stretch of flow, and the next one continues it. Its stretches of
    uninterrupted flow (a clog, if one happens, cuts them, and the restart begins a new one)
    each lose a start-up ``transient``; their rates
    (:func:`!granarch.analysis.silo_stats.stretch_rates`) are pooled per width
    (:func:`!granarch.analysis.silo_stats.pooled_rate`) and fitted
    (:func:`!granarch.analysis.silo_stats.beverloo_fit`).

    Parameters
    ----------
    outdir : path-like
        Folder of the archives ``beverloo-D<D>.h5`` (created); existing ones are continued.
    widths : sequence of float
        Outlet widths D [d]; wide enough not to clog often (in 2D, D >= 5).
    n, width : int, float
        Disks and distance of the side walls [d] (the walls should stay away from the
        outlet, ``width >= 2 max(widths)``, and the bed must be about twice as tall as it is
        wide: with a bed as tall as wide the free surface reaches the outlet's flow and the
        rate stops growing with D, ``docs/silo.md``).
    flow_time : float
        Length of a record [sqrt(d/g)].
    records : int
        Records per width: ``records * flow_time`` of flow (less the transient).
    transient : float
        Start-up left out of each stretch [sqrt(d/g)].
    bin_width : float
        Bins of the rate's error [sqrt(d/g)] (:func:`!granarch.analysis.silo_stats.discharge_rate`).
    k : float, optional
        Fix Beverloo's k [1]; fitted by default.
    seed : int
        The study's seed (:func:`!width_seed`).
    serial, n_workers, progress
        As :func:`!granarch.experiments.ensemble.apply`: one width after the other in this
        process, or that many Dask workers (one per core by default).

    Returns
    -------
    dict
        ``rates`` (DataFrame, one row per width: ``outlet_width``, ``rate``, ``rate_err``,
        ``stretches``, ``exits``, ``flow_time`` (the windows' total), ``clogs``, ``g_max``
        (the largest statistical inefficiency of a stretch, in bins)); ``fit``
        (:class:`!granarch.analysis.silo_stats.BeverlooFit` as a dict without its
        covariance, plus ``b_pull``; None with too few widths with an error); ``paths``.
        Also written to ``<outdir>/beverloo.json``.
    """
    opts = {"silo.max_flow_time": float(flow_time)}
    paths = _run("beverloo", outdir, widths,
                 lambda w: study_config(w, n=n, width=width, records=records, seed=seed,
                                        options=opts),
                 serial, n_workers, progress)
    out = beverloo_summary(paths, transient=transient, bin_width=bin_width, k=k)
    write_json(Path(outdir) / "beverloo.json", out, ensure_ascii=False)
    return out


def beverloo_summary(paths, *, transient: float = 10.0, bin_width: float = 1.0,
                     k: float | None = None) -> dict:
    """:func:`beverloo_study`'s result from its archives (one per outlet width), without
    running anything; the arguments are :func:`beverloo_study`'s."""
    rows = []
    for path in paths:
        clogs, exits = silo_archive.read_clogs(path), silo_archive.read_exit_times(path)
        rates = stretch_rates(clogs, exits, transient=transient, bin_width=bin_width)
        q, e = pooled_rate(rates)
        rows.append({"outlet_width": float(clogs["outlet_width"].iloc[0]) if len(clogs)
                     else silo_archive.read_silo_config(path).silo.outlet_width,
                     "rate": q, "rate_err": e, "stretches": len(rates),
                     "exits": sum(r.exits for r in rates),
                     "flow_time": sum(r.t1 - r.t0 for r in rates),
                     "clogs": int(clogs["clogged"].sum()),
                     "g_max": max((r.g for r in rates), default=math.nan)})
    table = pd.DataFrame(rows)
    ok = table[np.isfinite(table["rate_err"]) & (table["rate_err"] > 0)]
    fit = None
    if len(ok) >= (2 if k is not None else 3):
        f = beverloo_fit(ok["outlet_width"], ok["rate"], ok["rate_err"], k=k)
        fit = {**_fit_dict(f), "b_pull": f.b_pull}
    return {"rates": table, "fit": fit, "paths": [str(p) for p in paths]}


def avalanche_study(outdir, widths: Sequence[float] = (2.0, 2.5, 3.0), *,
                    clogs: int = 40, n: int = 200, width: float = 15.0,
                    restart: str = "remove", s_min: int = 0, n_boot: int = 999,
                    seed: int = 1, options: Mapping | None = None, serial: bool = False,
                    n_workers: int | None = None, progress: bool = True) -> dict:
    """Avalanche sizes and clogging arches of narrow outlets: the distribution of sizes
    per width and its test, the growth of the mean with D, and the arches' shape.

    Each width's silo records ``clogs + 1`` records (the first flow, from the filled silo,
    is left out); the clogs are broken by ``restart``. The avalanches are those of
    :func:`!granarch.analysis.silo_stats.avalanches`: records that ran out of
    ``silo.max_flow_time`` are joined to the avalanche they are part of, an unfinished
    last flow is counted apart.

    Parameters
    ----------
    outdir : path-like
        Folder of the archives ``avalanche-D<D>.h5`` (created); existing ones are continued.
    widths : sequence of float
        Outlet widths D [d]. With the paper's contact law and radii spread 10 %, clogs are
        frequent below about 3.5 d (at 3.5 d one avalanche ran past 4567 disks).
    clogs : int
        Avalanches per width after the first.
    n, width : int, float
        Disks and distance of the side walls [d].
    restart : {"remove", "vibrate", "ramp"}
        How clogs are broken (``silo.restart``). With a vibration, the breaking times
        are correlated with the arches' largest angles
        (:func:`!granarch.analysis.silo_stats.angle_breaking_correlation`).
    s_min : int
        Smallest size of the fitted geometric tail.
    n_boot : int
        Bootstrap samples of the goodness-of-fit test.
    seed : int
        The study's seed (:func:`!width_seed`).
    options : dict, optional
        More dotted config keys (``"silo.gamma"``, ``"silo.max_flow_time"``, ...).
    serial, n_workers, progress
        As :func:`!granarch.experiments.ensemble.apply`.

    Returns
    -------
    dict
        ``widths`` (DataFrame, one row per width): the columns of
        :func:`!granarch.analysis.silo_stats.silo_summary` (``clogs``: the avalanches
        counted, ``censored``: unfinished ones (0 or 1), ``mean_avalanche`` ±
        ``mean_avalanche_err``, the arches' means and fractions with their ``*_err``,
        ``below_180`` ± ``below_180_err``), the geometric fit (``p``, ``p_err``, ``scale``,
        ``scale_err``, ``ks``, ``ks_p``), and, with a vibration, ``rho``,
        ``rho_p_negative``, ``breaks`` (arches broken, the ones correlated),
        ``censored_breaks`` (arches not broken within the vibration);
        ``growth``: the fits of ln<s> against D² (``c`` ± ``c_err``) and D (``slope`` ±
        ``slope_err``) with their chi-square p-values (None with fewer than 2 widths);
        ``paths``. Also written to ``<outdir>/avalanche.json``.
    """
    opts = {"silo.restart": restart, **dict(options or {})}
    paths = _run("avalanche", outdir, widths,
                 lambda w: study_config(w, n=n, width=width, records=clogs + 1, seed=seed,
                                        options=opts),
                 serial, n_workers, progress)
    out = avalanche_summary(paths, s_min=s_min, n_boot=n_boot, seed=seed)
    write_json(Path(outdir) / "avalanche.json", out, ensure_ascii=False)
    return out


def avalanche_summary(paths, *, s_min: int = 0, n_boot: int = 999, seed: int = 1) -> dict:
    """:func:`avalanche_study`'s result from its archives (one per outlet width, finished
    or not), without running anything; the arguments are :func:`avalanche_study`'s. The
    breaking columns appear for the archives whose clogs were vibrated."""
    rows = []
    for path in paths:
        rec = silo_archive.read_clogs(path)
        cfg = silo_archive.read_silo_config(path)
        summ = silo_summary(rec, silo_archive.read_angles(path))
        row: dict = ({"outlet_width": cfg.silo.outlet_width} if not len(summ)
                     else summ.iloc[0].to_dict())
        sizes = avalanches(rec)["size"]
        if len(sizes) >= 2:
            f = avalanche_distribution_fit(sizes, s_min, n_boot=n_boot, seed=seed)
            row.update(p=f.p, p_err=f.p_err, scale=f.scale, scale_err=f.scale_err, ks=f.ks,
                       ks_p=f.p_value)
        if cfg.silo.restart != "remove":
            c = counted_clogs(rec)
            vib = c[c["restart"].isin(["vibrate", "ramp"])]
            bc = angle_breaking_correlation(vib["max_angle"], vib["break_time"],
                                            vib["broken"].astype(bool))
            row.update(rho=bc.rho, rho_p_negative=bc.p_negative, breaks=bc.n_broken,
                       censored_breaks=bc.n_censored)
        rows.append(row)
    table = pd.DataFrame(rows)
    growth = None
    if "mean_avalanche_err" in table:
        e = table["mean_avalanche_err"]
        ok = table[np.isfinite(e) & (e > 0) & (table["mean_avalanche"] > 0)]
        if len(ok) >= 2:
            g = mean_avalanche_growth(ok["outlet_width"], ok["mean_avalanche"],
                                      ok["mean_avalanche_err"])
            growth = {"c": g.c, "c_err": g.c_err, "c_chi2": g.d2.chi2,
                      "c_p_value": g.d2.p_value, "slope": g.d.slope,
                      "slope_err": g.d.slope_err, "slope_chi2": g.d.chi2,
                      "slope_p_value": g.d.p_value, "dof": g.d.dof,
                      "widths": ok["outlet_width"].tolist()}
    return {"widths": table, "growth": growth, "paths": [str(p) for p in paths]}
