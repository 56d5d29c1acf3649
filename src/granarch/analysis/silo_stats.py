"""The physics of silo discharges checked against the literature: the discharge rate and
Beverloo's law, what an avalanche is and the distribution of its sizes and their growth with
the outlet, the clogging arches' statistics, and the breaking of arches against their
largest vertex angle.

Pure functions over arrays and the tables of :mod:`granarch.io.silo_archive`; the general
fits and tests they call (weighted lines, chi-square p-values, the geometric law and its
bootstrap KS test, censored rank correlation, means and errors) are in
:mod:`granarch.analysis.stats`. Reduced units: lengths [d], time [sqrt(d/g)], rates [disks
per sqrt(d/g)], angles [deg].

**One avalanche** (:func:`avalanches`, used by every summary, figure and fit): a record
that did not clog (``silo.max_flow_time`` ran out) is continued by the next record without
a restart, so an avalanche is the sum of the records from one restart to the next clog. The
first flow of an archive (from record 0: the flow from the filled silo, not from a broken
clog) is not an avalanche, and the clog that ends it is not counted. A flow that is still
going when the archive ends is censored (its size only a lower bound): left out of the sizes
and counted apart. The clogs counted (:func:`counted_clogs`) are those that end the
avalanches counted, one per avalanche.

Independence, the rule of every error bar here:

- Each avalanche is an independent sample (the flow restarted from a broken clog), so the
  avalanche sizes of one outlet width are i.i.d. and their mean has the error
  ``std / sqrt(n)``.
- The exits of one stretch of flow are *not* independent (the flow rate fluctuates slowly,
  and exits are recorded per chunk): :func:`discharge_rate` bins the counting process and
  takes the error of the mean rate with the statistical inefficiency of the bins
  (:func:`granarch.analysis.stats.series_mean`), never ``sqrt(N) / T``.
- Stretches of flow separated by a clog are independent; :func:`pooled_rate` combines them.

References: Beverloo et al., Chem. Eng. Sci. 15, 260 (1961) (in 2D, ``Q ∝ (D - k d)^{3/2}``);
Zuriguel et al., PRE 71, 051303 (2005) and Janda et al., PRL 101, 248001 (2008)
(exponential avalanche sizes, a mean size growing steeply with D); Lozano et al., PRE 86,
031306 (2012) (arches with a larger maximum vertex angle break sooner under vibration).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import optimize

from .stats import (
    GeometricFit,
    LineFit,
    SeriesMean,
    censored_rank_correlation,
    checked_points,
    chi2_p,
    geometric_fit,
    line_fit,
    mean_err,
    pooled_mean,
    series_mean,
)

__all__ = [
    "AvalancheFit",
    "BeverlooFit",
    "BreakingCorrelation",
    "DischargeRate",
    "GrowthFit",
    "angle_breaking_correlation",
    "avalanche_distribution_fit",
    "avalanches",
    "beverloo_fit",
    "counted_clogs",
    "discharge_rate",
    "mean_avalanche_growth",
    "pooled_rate",
    "silo_summary",
    "stretch_rates",
]

#: Beverloo's exponent in two dimensions
BEVERLOO_2D = 1.5


# ------------------------------------------------------------------ discharge rate
@dataclass(frozen=True)
class DischargeRate:
    """The steady discharge rate of one stretch of flow (:func:`discharge_rate`).

    Attributes
    ----------
    rate : float
        Q [disks per sqrt(d/g)]: exits in the window over its length.
    err : float
        Standard error of Q, from the binned counts with their statistical inefficiency
        (NaN with fewer than 4 bins).
    t0, t1 : float
        The window ``(t0, t1]`` [sqrt(d/g)].
    exits : int
        Exits in the window.
    bins : int
        Bins of the window.
    bin_width : float
        Their width [sqrt(d/g)].
    g : float
        Statistical inefficiency of the binned rate [bins] (1: uncorrelated bins).
    """

    rate: float
    err: float
    t0: float
    t1: float
    exits: int
    bins: int
    bin_width: float
    g: float

    @property
    def series(self) -> SeriesMean:
        """The rate as a :class:`~granarch.analysis.stats.SeriesMean` over the bins (for
        :func:`~granarch.analysis.stats.pooled_mean`)."""
        return SeriesMean(self.rate, self.err, self.bins, self.g)


def discharge_rate(times, t0: float | None = None, t1: float | None = None, *,
                   bin_width: float = 1.0, transient: float = 0.2) -> DischargeRate:
    """The steady discharge rate of one stretch of flow, with an error that allows for
    correlated exits.

    Method: the exits with ``t0 < t <= t1`` are counted in ``B = round((t1 - t0) /
    bin_width)`` equal bins (at least one); ``Q`` is their total over ``t1 - t0`` (the mean
    of the binned rates), and its error is that of the mean of the binned rates as a
    correlated series, ``std sqrt(g / B)`` with ``g`` the statistical inefficiency
    summed up to Sokal's automatic window (:func:`~granarch.analysis.stats.series_mean`).
    So slow fluctuations of the flow (and the chunk resolution of the exit times) widen the
    error instead of being counted as independent exits. Bins should span several chunks
    (an exit time falls on a chunk's end; a bin edge that splits the chunks unevenly moves
    one chunk's exits into the next bin, noise that the error then includes).

    Parameters
    ----------
    times : array_like, shape (K,)
        One time per disk that left [sqrt(d/g)], as
        :func:`granarch.io.silo_archive.read_exit_times` gives them (the end of the chunk in
        which it left), of one stretch of flow (no clog inside the window).
    t0 : float, optional
        Start of the window [sqrt(d/g)]: the start-up transient before it is left out. By
        default the first exit plus ``transient`` times the span of the exit times.
    t1 : float, optional
        End of the window [sqrt(d/g)]; the last exit by default.
    bin_width : float
        Approximate width of the bins [sqrt(d/g)] (> 0); the window is cut into whole bins.
    transient : float
        Fraction of the span of the exits left out when ``t0`` is not given, in ``[0, 1)``.

    Returns
    -------
    DischargeRate

    Raises
    ------
    ValueError
        No exit times, a window with ``t1 <= t0``, a bad ``bin_width`` or ``transient``.
    """
    t = np.asarray(times, dtype=float).ravel()
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("times must hold at least one finite exit time")
    if not bin_width > 0:
        raise ValueError(f"bin_width must be > 0, got {bin_width!r}")
    if not 0 <= transient < 1:
        raise ValueError(f"transient must be in [0, 1), got {transient!r}")
    lo, hi = float(t.min()), float(t.max())
    t0 = lo + transient * (hi - lo) if t0 is None else float(t0)
    t1 = hi if t1 is None else float(t1)
    if not t1 > t0:
        raise ValueError(f"the window needs t1 > t0, got t0 = {t0!r}, t1 = {t1!r}")
    nb = max(1, round((t1 - t0) / bin_width))
    w = (t1 - t0) / nb
    inside = t[(t > t0) & (t <= t1)]
    k = np.minimum(np.ceil((inside - t0) / w).astype(np.int64) - 1, nb - 1)
    counts = np.bincount(np.maximum(k, 0), minlength=nb)
    sm = series_mean(counts / w)
    return DischargeRate(rate=inside.size / (t1 - t0), err=sm.err, t0=t0, t1=t1,
                         exits=int(inside.size), bins=nb, bin_width=w, g=sm.g)


def pooled_rate(rates: Sequence[DischargeRate]) -> tuple[float, float]:
    """The rate of several independent stretches of flow (separated by clogs), weighted by
    their number of bins (about their durations), and its error
    (:func:`~granarch.analysis.stats.pooled_mean`).

    Returns
    -------
    (float, float)
        Q and its standard error [disks per sqrt(d/g)]; NaN for no stretch.
    """
    return pooled_mean([r.series for r in rates])


def stretch_rates(clogs: pd.DataFrame, exits: pd.DataFrame, *, transient: float = 10.0,
                  bin_width: float = 1.0, min_bins: int = 4) -> list[DischargeRate]:
    """The discharge rate of each stretch of uninterrupted flow of one silo archive.

    A stretch starts with record 0 (the opening) and with each record after a clog (the
    restart); it goes on through records that did not clog (``silo.max_flow_time`` ran out
    and the next record continued the same flow) and ends with the record that clogged, or
    with the archive. Its window is ``(start + transient, t1]``, with ``t1`` the last exit
    of a stretch that clogged and the end of the last record of one that did not. Stretches
    are independent of each other (a clog and a restart lie between them); the exits inside
    one are not, :func:`discharge_rate` takes care of that.

    Parameters
    ----------
    clogs : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_clogs` of one archive (``clog``, ``start``,
        ``last_exit``, ``end``, ``clogged``).
    exits : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_exit_times` of the same archive.
    transient : float
        Start-up time left out at the start of each stretch [sqrt(d/g)] (>= 0).
    bin_width : float
        Bins of :func:`discharge_rate` [sqrt(d/g)].
    min_bins : int
        Stretches whose window holds fewer bins are left out (their error cannot be
        estimated).

    Returns
    -------
    list of DischargeRate
        In record order; combine them with :func:`pooled_rate`.
    """
    need = {"clog", "start", "last_exit", "end", "clogged"}
    if missing := sorted(need - set(clogs.columns)):
        raise ValueError(f"clogs lacks the columns {missing}")
    if missing := sorted({"clog", "time"} - set(exits.columns)):
        raise ValueError(f"exits lacks the columns {missing}")
    if not transient >= 0:
        raise ValueError(f"transient must be >= 0, got {transient!r}")
    by = {int(k): g.to_numpy(float) for k, g in exits.groupby("clog")["time"]}
    groups: list[list] = [[]]
    for row in clogs.sort_values("clog").itertuples(index=False):
        groups[-1].append(row)
        if bool(row.clogged):
            groups.append([])
    out = []
    for g in groups:
        if not g:
            continue
        t0 = float(g[0].start) + transient
        t1 = float(g[-1].last_exit if bool(g[-1].clogged) else g[-1].end)
        times = np.concatenate([by.get(int(r.clog), np.zeros(0)) for r in g])
        if t1 - t0 < min_bins * bin_width or not np.any((times > t0) & (times <= t1)):
            continue
        out.append(discharge_rate(times, t0, t1, bin_width=bin_width))
    return out


# ------------------------------------------------------------------ Beverloo
@dataclass(frozen=True)
class BeverlooFit:
    """``Q = C (D - k d)^b`` fitted to discharge rates (:func:`beverloo_fit`).

    Attributes
    ----------
    C, C_err : float
        Prefactor [disks sqrt(g/d) / d^b] and its error.
    b, b_err : float
        Exponent and its error (2D Beverloo: 3/2).
    k, k_err : float
        The empty-annulus constant k [1] and its error (NaN when ``k`` was fixed).
    k_fixed : bool
        ``k`` was given, not fitted.
    chi2 : float
        Sum of squared normalised residuals.
    dof : int
        Widths minus fitted parameters.
    p_value : float
        ``P(chi2_dof >= chi2)``: a small value rejects the law with these errors (NaN for
        ``dof = 0``).
    cov : numpy.ndarray
        Covariance of the fitted parameters, in the order (C, b[, k]).
    """

    C: float
    C_err: float
    b: float
    b_err: float
    k: float
    k_err: float
    k_fixed: bool
    chi2: float
    dof: int
    p_value: float
    cov: np.ndarray

    @property
    def b_pull(self) -> float:
        """``(b - 3/2) / b_err``: the distance of the fitted exponent from the 2D one, in
        errors."""
        return (self.b - BEVERLOO_2D) / self.b_err


def beverloo_fit(D, Q, Q_err, k: float | None = None) -> BeverlooFit:
    """Fit Beverloo's law ``Q = C (D - k d)^b`` to the discharge rates of several widths.

    Weighted least squares (:func:`scipy.optimize.curve_fit` with ``absolute_sigma``: the
    errors are taken as the standard errors they are), parameters bounded to ``C > 0``,
    ``0 < b < 10`` and ``k < min(D)``. The errors come from the covariance at the optimum
    (linearised); a ``k`` at its bound, or a free ``k`` with few widths, gives large and
    strongly correlated errors of ``b`` and ``k``, which is the honest answer.

    Parameters
    ----------
    D : array_like, shape (n,)
        Outlet widths [d].
    Q, Q_err : array_like, shape (n,)
        Discharge rates and their standard errors [disks per sqrt(d/g)]
        (:func:`discharge_rate`), ``Q_err > 0``.
    k : float, optional
        Fix k [1] (e.g. 1.5); fitted by default.

    Returns
    -------
    BeverlooFit

    Raises
    ------
    ValueError
        Mismatched or non-finite inputs, fewer widths than parameters, ``D`` or ``Q``
        not > 0, or a
        fixed ``k >= min(D)``.
    """
    D, Q, Q_err = checked_points(D, Q, Q_err, ("D", "Q", "Q_err"))
    npar = 2 if k is not None else 3
    if D.size < npar:
        raise ValueError(f"need at least {npar} widths to fit {npar} parameters, got "
                         f"{D.size}")
    if np.any(Q <= 0) or np.any(D <= 0):
        raise ValueError("D and Q must be > 0")
    dmin = float(D.min())
    if k is not None and not float(k) < dmin:
        raise ValueError(f"k must be < the smallest width {dmin:g}, got {k!r}")
    k0 = float(k) if k is not None else min(1.0, 0.5 * dmin)
    # start from the straight line of ln Q against ln(D - k0)
    b0, lnc0 = np.polyfit(np.log(D - k0), np.log(Q), 1)
    b0 = float(np.clip(b0, 0.1, 9.0))
    p0 = [math.exp(lnc0), b0]
    lo, hi = [0.0, 0.0], [np.inf, 10.0]
    if k is None:
        def model(x, C, b, kk):
            return C * np.clip(x - kk, 1e-300, None) ** b
        p0.append(k0)
        lo.append(-np.inf)
        hi.append(dmin * (1 - 1e-9))
    else:
        def model(x, C, b):
            return C * (x - k0) ** b
    popt, pcov = optimize.curve_fit(model, D, Q, p0=p0, sigma=Q_err, absolute_sigma=True,
                                    bounds=(lo, hi), max_nfev=10_000)
    resid = (Q - model(D, *popt)) / Q_err
    chi2 = float(resid @ resid)
    dof = int(D.size - npar)
    perr = np.sqrt(np.diag(pcov))
    return BeverlooFit(C=float(popt[0]), C_err=float(perr[0]), b=float(popt[1]),
                       b_err=float(perr[1]),
                       k=float(popt[2]) if k is None else k0,
                       k_err=float(perr[2]) if k is None else math.nan,
                       k_fixed=k is not None, chi2=chi2, dof=dof,
                       p_value=chi2_p(chi2, dof), cov=np.asarray(pcov))


# ------------------------------------------------------------------ avalanche sizes
@dataclass(frozen=True)
class AvalancheFit(GeometricFit):
    """The avalanche sizes of one outlet width and their geometric (discrete exponential)
    fit (:func:`avalanche_distribution_fit`). Sizes in disks.

    Attributes
    ----------
    s_min, n_tail, p, p_err, scale, scale_err, ks, p_value, n_boot
        The geometric law fitted to the tail ``s >= s_min`` of the sizes and its bootstrap
        KS test, as in :class:`~granarch.analysis.stats.GeometricFit` (``scale`` [disks]:
        the mean excess ``<s - s_min>``, the exponential's decay size).
    n : int
        Avalanches (all sizes).
    mean, mean_err : float
        Mean size and its standard error ``std / sqrt(n)`` over all avalanches (model-free:
        each avalanche is an independent sample).
    """

    n: int
    mean: float
    mean_err: float


def avalanche_distribution_fit(sizes, s_min: int = 0, *, n_boot: int = 999,
                               seed: int = 0) -> AvalancheFit:
    """Fit the geometric law (the discrete exponential) to the avalanche sizes of one outlet
    width, and test it.

    The law is on the integers ``s >= s_min`` (``s_min = 0`` by default: an avalanche of
    size 0, a clog right after the restart, is a value of the law), ``P(s) = p (1 -
    p)^(s - s_min)``, fitted by maximum likelihood on the tail ``s >= s_min`` (a larger
    ``s_min`` fits the exponential tail alone, as Janda et al. 2008 do) and tested by the KS
    distance with a parametric bootstrap (:func:`~granarch.analysis.stats.geometric_fit`).
    The mean and its error are :func:`~granarch.analysis.stats.mean_err` of all the sizes,
    the numbers :func:`silo_summary` reports.

    Parameters
    ----------
    sizes : array_like of int, shape (n,)
        Avalanche sizes [disks], >= 0, each from its own avalanche (independent): the
        ``size`` column of :func:`avalanches`.
    s_min : int
        Smallest size of the fitted tail.
    n_boot : int
        Bootstrap samples (>= 1); the p-value's resolution is ``1 / (n_boot + 1)``.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    AvalancheFit

    Raises
    ------
    ValueError
        Sizes that are not non-negative integers, or fewer than 2 in the tail.
    """
    s = np.asarray(sizes, dtype=float).ravel()
    g = geometric_fit(s, s_min, n_boot=n_boot, seed=seed)
    mean, err = mean_err(s)
    return AvalancheFit(**asdict(g), n=int(s.size), mean=float(mean), mean_err=float(err))


def _archive_keys(clogs: pd.DataFrame) -> list[str]:
    """``["archive"]`` for a table of several archives, ``[]`` for one; a table whose
    record numbers repeat without that column is refused."""
    if "archive" in clogs.columns:
        return ["archive"]
    if clogs["clog"].duplicated().any():
        raise ValueError("clogs holds a record number twice: a table of several archives "
                         "needs the column 'archive'")
    return []


def avalanches(clogs: pd.DataFrame, *, censored: bool = False) -> pd.DataFrame:
    """The avalanches of silo archives: the one definition every summary, figure and fit
    uses.

    - **Records joined**: a record that did not clog (``silo.max_flow_time`` ran out) is
      continued by the next record without a restart; an avalanche is the sum of the
      records from one restart to the record that clogged, in record order within each
      archive.
    - **The first flow is not an avalanche**: the flow from record 0 is the flow from the
      filled silo, not from a broken clog; it is left out, with every record it spans (all
      of them up to its clog when record 0 ran out of time).
    - **A censored end**: a flow still going when the archive ends is unfinished, its size
      only a lower bound. It is left out by default; with ``censored=True`` it is kept as a
      row with ``censored = True`` (for statistics that take censored samples).

    Parameters
    ----------
    clogs : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_clogs` of one archive (``clog``, ``size``,
        ``clogged``), or of several with the column ``archive`` naming each record's
        archive. ``outlet_width`` [d] is carried over when present.
    censored : bool
        Keep the unfinished flows at the ends of the archives.

    Returns
    -------
    pandas.DataFrame
        One row per avalanche, archives in the order they first appear, records in order:
        ``archive`` (when given), ``outlet_width`` (when given), ``first``, ``last`` (its
        records; ``last`` is the record whose clog ended it), ``records``, ``size``
        [disks], ``censored``.

    Raises
    ------
    ValueError
        A missing column, or record numbers that repeat without ``archive``.
    """
    if missing := sorted({"clog", "size", "clogged"} - set(clogs.columns)):
        raise ValueError(f"clogs lacks the columns {missing}")
    keys = _archive_keys(clogs)
    carry = keys + (["outlet_width"] if "outlet_width" in clogs.columns else [])
    groups = clogs.groupby(keys, sort=False) if keys else [((), clogs)]
    rows = []
    for _, g in groups:
        cur = None
        for r in g.sort_values("clog").to_dict("records"):
            if cur is None:
                cur = {**{k: r[k] for k in carry}, "first": int(r["clog"]), "records": 0,
                       "size": 0}
            cur["last"] = int(r["clog"])
            cur["records"] += 1
            cur["size"] += int(r["size"])
            if bool(r["clogged"]):
                rows.append({**cur, "censored": False})
                cur = None
        if cur is not None:
            rows.append({**cur, "censored": True})
    cols = [*carry, "first", "last", "records", "size", "censored"]
    av = pd.DataFrame(rows, columns=cols).astype(
        {"first": np.int64, "last": np.int64, "records": np.int64, "size": np.int64,
         "censored": bool})
    keep = av["first"] > 0
    if not censored:
        keep &= ~av["censored"]
    return av[keep].reset_index(drop=True)


def counted_clogs(clogs: pd.DataFrame) -> pd.DataFrame:
    """The records whose clogs the statistics count: those that end an avalanche of
    :func:`avalanches`, one per avalanche (the clog that ends the first flow is not one).

    Parameters
    ----------
    clogs : pandas.DataFrame
        As :func:`avalanches` takes it.

    Returns
    -------
    pandas.DataFrame
        Those rows of ``clogs``, in the order of :func:`avalanches`, with a new index.
    """
    keys = _archive_keys(clogs)
    ends = avalanches(clogs)[[*keys, "last"]].rename(columns={"last": "clog"})
    c = clogs.assign(clog=clogs["clog"].astype(np.int64))
    return ends.merge(c, on=[*keys, "clog"], how="inner")[list(clogs.columns)]


def _fraction_below(arch: pd.DataFrame, angles: pd.DataFrame, keys: list[str]
                    ) -> tuple[int, float, float]:
    """Vertex angles of these arches, the fraction below 180° and its error with the
    arches as the samples."""
    a = angles.merge(arch[[*keys, "clog"]], on=[*keys, "clog"], how="inner")
    per = a.assign(b=a["angle"] < 180.0).groupby([*keys, "clog"])["b"].agg(["sum", "size"])
    nb, na = per["sum"].to_numpy(float), per["size"].to_numpy(float)
    if not na.size:
        return int(len(a)), math.nan, math.nan
    fb = float(nb.sum() / na.sum())
    # the ratio's error, linearised (u = below - f n has mean 0), the arches independent
    return int(len(a)), fb, float(mean_err(nb - fb * na)[1] / na.mean())


def silo_summary(clogs: pd.DataFrame, angles: pd.DataFrame | None = None) -> pd.DataFrame:
    """Avalanche and clogging-arch statistics by outlet width, each mean with its standard
    error (:func:`~granarch.analysis.stats.mean_err`, named ``*_err``): the table
    ``granarch analyze`` prints and writes, the figures draw and the studies report.

    The avalanches are those of :func:`avalanches` (records that did not clog joined, the
    first flow left out, an unfinished flow at an archive's end left out and counted in
    ``censored``); the arches are those of their clogs (:func:`counted_clogs`). Each
    avalanche, each clog, is an independent sample; a fraction is the mean of a 0/1
    indicator over them.

    Parameters
    ----------
    clogs : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_clogs` of one or more archives (with the column
        ``archive`` for several): ``clog``, ``size``, ``clogged``, ``arch_size``,
        ``aspect_ratio``, ``max_angle``, ``n_defects``, ``restart``, ``broken``,
        ``break_time``, ``outlet_width``.
    angles : pandas.DataFrame, optional
        :func:`granarch.io.silo_archive.read_angles` of the same archives (``clog``,
        ``angle``, and ``archive`` when ``clogs`` has it); without it ``angles`` and
        ``below_180`` are NaN.

    Returns
    -------
    pandas.DataFrame
        One row per ``outlet_width`` [d], ascending: ``records``; ``clogs`` (the clogs
        counted, one per avalanche); ``censored`` (unfinished flows); ``mean_avalanche`` ±
        ``mean_avalanche_err`` [disks]; ``arch_found`` ± ``arch_found_err`` (fraction of
        clogs with an arch over the outlet); ``arches``; over those arches,
        ``mean_arch_size`` ± ``mean_arch_size_err`` [disks], ``mean_aspect_ratio`` ±
        ``mean_aspect_ratio_err`` [1], ``mean_max_angle`` ± ``mean_max_angle_err`` [deg]
        (arches of 3 disks or more), ``with_defect`` ± ``with_defect_err`` (fraction with an
        angle above 180°); ``angles`` (their vertex angles), ``below_180`` ±
        ``below_180_err`` (the fraction of those below 180°; the angles of one arch are not
        independent, so the error takes the arches as the samples: the linearised error of
        a ratio of sums, ``err(mean(u)) / mean(n)`` with ``u = below - f n``); of the
        vibrated clogs (restart ``vibrate`` or ``ramp``), ``broken`` ± ``broken_err``
        (fraction broken) and ``mean_break_time`` ± ``mean_break_time_err`` [sqrt(d/g)]
        (those that broke).
    """
    need = {"clog", "size", "clogged", "arch_size", "aspect_ratio", "max_angle", "n_defects",
            "broken", "break_time", "outlet_width", "restart"}
    if missing := sorted(need - set(clogs.columns)):
        raise ValueError(f"clogs lacks the columns {missing}")
    keys = ["archive"] if "archive" in clogs.columns else []  # checked by width below
    if angles is not None and (missing := sorted({*keys, "clog", "angle"}
                                                 - set(angles.columns))):
        raise ValueError(f"angles lacks the columns {missing}")

    def me(name, values):
        m, e = mean_err(np.asarray(values, dtype=float))
        return {name: float(m), f"{name}_err": float(e)}

    def finite(v):
        v = v.to_numpy(float)
        return v[np.isfinite(v)]

    rows = []
    for width, g in clogs.groupby("outlet_width", sort=True):
        av = avalanches(g, censored=True)
        done = av[~av["censored"]]
        c = counted_clogs(g)
        arch = c[c["arch_size"] > 0]
        vib = c[c["restart"].isin(["vibrate", "ramp"])]
        broken = vib["broken"].astype(bool)
        n_ang, below, below_e = (_fraction_below(arch, angles, keys) if angles is not None
                                 else (math.nan, math.nan, math.nan))
        rows.append({
            "outlet_width": float(width), "records": len(g), "clogs": len(c),
            "censored": int(av["censored"].sum()),
            **me("mean_avalanche", done["size"]),
            **me("arch_found", c["arch_size"] > 0), "arches": len(arch),
            **me("mean_arch_size", arch["arch_size"]),
            **me("mean_aspect_ratio", finite(arch["aspect_ratio"])),
            **me("mean_max_angle", finite(arch["max_angle"])),
            **me("with_defect", arch["n_defects"] > 0),
            "angles": n_ang, "below_180": below, "below_180_err": below_e,
            **me("broken", broken), **me("mean_break_time", vib.loc[broken, "break_time"])})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ growth with D
@dataclass(frozen=True)
class GrowthFit:
    """How ln⟨s⟩ grows with the outlet width (:func:`mean_avalanche_growth`).

    Attributes
    ----------
    d2 : granarch.analysis.stats.LineFit
        ``ln<s> = a + c D^2``: ``d2.slope`` is c [1/d^2] (Janda et al. 2008's form).
    d : granarch.analysis.stats.LineFit
        ``ln<s> = a' + c' D``: ``d.slope`` is c' [1/d], the plain slope.
    """

    d2: LineFit
    d: LineFit

    @property
    def c(self) -> float:
        """c [1/d^2] of ``ln<s> = a + c D^2``."""
        return self.d2.slope

    @property
    def c_err(self) -> float:
        """Its standard error [1/d^2]."""
        return self.d2.slope_err


def mean_avalanche_growth(D, mean, err) -> GrowthFit:
    """Fit the growth of the mean avalanche with the outlet width: ``ln<s> = a + c D^2`` and
    ``ln<s> = a' + c' D``, so that "the mean avalanche grows steeply with D" is a number
    with an error.

    Weighted least squares of ``y = ln<s>`` with the error ``err / mean`` (first order in the
    relative error, fine for the ~10% of a hundred avalanches)
    (:func:`~granarch.analysis.stats.line_fit`). The two fits' chi-squares compare the
    forms: a curvature in ``ln<s>`` against D that ``D^2`` captures shows up as a bad ``d``
    fit and a good ``d2`` one.

    Parameters
    ----------
    D : array_like, shape (n,)
        Outlet widths [d], at least 2.
    mean, err : array_like, shape (n,)
        Mean avalanche size and its standard error [disks] (:func:`silo_summary`'s
        ``mean_avalanche`` and ``mean_avalanche_err``), ``mean > 0``, ``err > 0``.

    Returns
    -------
    GrowthFit
    """
    D, m, e = checked_points(D, mean, err, ("D", "mean", "err"))
    if D.size < 2:
        raise ValueError(f"need at least 2 widths, got {D.size}")
    if np.any(m <= 0):
        raise ValueError("mean must be > 0 (ln<s>)")
    y, ey = np.log(m), e / m
    return GrowthFit(d2=line_fit(D**2, y, ey), d=line_fit(D, y, ey))


# ------------------------------------------------------------------ breaking
@dataclass(frozen=True)
class BreakingCorrelation:
    """Breaking time against the largest vertex angle of the arch
    (:func:`angle_breaking_correlation`).

    Attributes
    ----------
    rho : float
        Spearman's rank correlation of the largest angle and the breaking time over the arches
        that broke (negative: larger angles break sooner, Lozano et al. 2012).
    p_value : float
        Two-sided p-value of ``rho = 0``.
    p_negative : float
        One-sided p-value against a negative correlation (the literature's direction).
    n_broken : int
        Arches that broke (the ones correlated).
    n_censored : int
        Arches that had not broken when the vibration stopped (censored: their breaking time
        is only known to exceed the vibration's length; left out of ``rho``).
    mean_angle_broken, mean_angle_censored : float
        Mean largest angle [deg] of each group.
    p_censored_smaller : float
        Mann-Whitney U p-value against "the censored arches have smaller largest angles"
        (the same claim seen through the arches that never broke; NaN when a group is
        empty).
    """

    rho: float
    p_value: float
    p_negative: float
    n_broken: int
    n_censored: int
    mean_angle_broken: float
    mean_angle_censored: float
    p_censored_smaller: float


def angle_breaking_correlation(max_angle, break_time, broken=None) -> BreakingCorrelation:
    """Spearman's rank correlation between the largest vertex angle of a clogging arch and the
    time the vibration took to break it, with the unbroken arches kept apart
    (:func:`~granarch.analysis.stats.censored_rank_correlation`).

    An arch that did not break within the vibration is censored: its breaking time is only
    known to be longer than the vibration. It is left out of the correlation and reported
    with its own count, mean angle and a Mann-Whitney test of its angles against the broken
    ones', never given the vibration's length as a breaking time. Arches without a largest
    angle (fewer than three disks, NaN) are left out.

    Parameters
    ----------
    max_angle : array_like, shape (n,)
        Largest vertex angle of each arch [deg] (``max_angle`` of
        :func:`granarch.io.silo_archive.read_clogs`; the clogs of :func:`counted_clogs`).
    break_time : array_like, shape (n,)
        Vibration time until the arch broke [sqrt(d/g)] (``break_time``).
    broken : array_like of bool, shape (n,), optional
        Which arches broke (``broken``); by default the finite ``break_time``.

    Returns
    -------
    BreakingCorrelation
    """
    a = np.asarray(max_angle, dtype=float).ravel()
    t = np.asarray(break_time, dtype=float).ravel()
    if a.size != t.size:
        raise ValueError(f"max_angle and break_time must have the same length, got {a.size} "
                         f"and {t.size}")
    if broken is not None and np.size(broken) != a.size:
        raise ValueError(f"broken must have the length of max_angle ({a.size}), got "
                         f"{np.size(broken)}")
    r = censored_rank_correlation(a, t, broken)
    return BreakingCorrelation(rho=r.rho, p_value=r.p_value, p_negative=r.p_negative,
                               n_broken=r.n_events, n_censored=r.n_censored,
                               mean_angle_broken=r.mean_x_events,
                               mean_angle_censored=r.mean_x_censored,
                               p_censored_smaller=r.p_censored_smaller)
