"""Statistics of silo discharges checked against the literature (issue 15): the discharge
rate and Beverloo's law, the avalanche-size distribution and its growth with the outlet, and
the breaking of arches against their largest vertex angle.

Pure functions over arrays. Reduced units: lengths [d], time [sqrt(d/g)], rates [disks per
sqrt(d/g)], angles [deg].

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
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import optimize
from scipy import stats as sps

from .stats import SeriesMean, mean_err, pooled_mean, series_mean

__all__ = [
    "AvalancheFit",
    "BeverlooFit",
    "BreakingCorrelation",
    "DischargeRate",
    "GrowthFit",
    "LineFit",
    "angle_breaking_correlation",
    "arch_statistics",
    "avalanche_distribution_fit",
    "avalanche_sizes",
    "beverloo_fit",
    "discharge_rate",
    "geometric_ks",
    "mean_avalanche_growth",
    "pooled_rate",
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


def _checked_xy(name_x, x, name_y, y, name_e, e):
    x, y, e = (np.asarray(v, dtype=float).ravel() for v in (x, y, e))
    if not x.size == y.size == e.size:
        raise ValueError(f"{name_x}, {name_y} and {name_e} must have the same length, got "
                         f"{x.size}, {y.size}, {e.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(e))):
        raise ValueError(f"{name_x}, {name_y} and {name_e} must be finite")
    if np.any(e <= 0):
        raise ValueError(f"{name_e} must be > 0 (an error bar of 0 cannot weight a fit)")
    return x, y, e


def _chi2_p(chi2: float, dof: int) -> float:
    return float(sps.chi2.sf(chi2, dof)) if dof > 0 else math.nan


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
    D, Q, Q_err = _checked_xy("D", D, "Q", Q, "Q_err", Q_err)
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
                       p_value=_chi2_p(chi2, dof), cov=np.asarray(pcov))


# ------------------------------------------------------------------ avalanche sizes
def _geom_p(s: np.ndarray, s_min: int, axis: int = -1) -> np.ndarray:
    """MLE of the geometric success probability of ``s - s_min`` (>= 0): ``1 / (1 + m)``
    with ``m`` the mean excess."""
    return 1.0 / (1.0 + np.mean(s - s_min, axis=axis))


def geometric_ks(s, s_min: int = 0, p: float | np.ndarray | None = None, axis: int = -1):
    """The Kolmogorov-Smirnov distance between the sample ``s`` (integers ``>= s_min``) and
    the geometric law ``P(s) = p (1 - p)^(s - s_min)``, exact for a discrete law: the
    supremum over the integers, attained at a sample value ``x`` (``F_n(x) - F(x)``) or just
    below one (``F(x - 1) - F_n(x - 1)``).

    Parameters
    ----------
    s : array_like
        Samples along ``axis`` (several samples at once along the other axes).
    s_min : int
        The law's smallest value.
    p : float or array, optional
        The law's parameter; by default the MLE of each sample (:func:`avalanche_distribution_fit`).
    """
    x = np.sort(np.asarray(s, dtype=float), axis=axis)
    x = np.moveaxis(x, axis, -1)
    n = x.shape[-1]
    q = 1.0 - (_geom_p(x, s_min) if p is None else np.asarray(p, dtype=float))
    q = np.asarray(q)[..., None]
    cdf = lambda v: 1.0 - q ** (v - s_min + 1)  # noqa: E731  F(v), F(s_min - 1) = 0
    i = np.arange(1, n + 1)
    d_plus = np.max(i / n - cdf(x), axis=-1)
    d_minus = np.max(cdf(x - 1) - (i - 1) / n, axis=-1)
    return np.maximum(d_plus, d_minus)


@dataclass(frozen=True)
class AvalancheFit:
    """The avalanche sizes of one outlet width and their geometric (discrete exponential)
    fit (:func:`avalanche_distribution_fit`). Sizes in disks.

    Attributes
    ----------
    n : int
        Avalanches (all sizes).
    mean, mean_err : float
        Mean size and its standard error ``std / sqrt(n)`` over all avalanches (model-free:
        each avalanche is an independent sample).
    s_min : int
        The tail fitted: sizes ``s >= s_min``.
    n_tail : int
        Avalanches in the tail.
    p, p_err : float
        MLE of the geometric law ``P(s) = p (1 - p)^(s - s_min)`` on the tail and its error
        (inverse Fisher information, ``p sqrt((1 - p) / n_tail)``).
    scale, scale_err : float
        Its mean excess ``<s - s_min> = (1 - p) / p`` [disks] (the exponential's decay size)
        and the error the geometric law gives it, ``sqrt(scale (1 + scale) / n_tail)``.
    ks : float
        Kolmogorov-Smirnov distance of the tail to the fitted law (:func:`geometric_ks`).
    p_value : float
        Of the KS distance under the fitted law, by parametric bootstrap with the parameter
        refitted on each synthetic sample (:func:`scipy.stats.monte_carlo_test`); small:
        the tail is not geometric.
    n_boot : int
        Bootstrap samples.
    """

    n: int
    mean: float
    mean_err: float
    s_min: int
    n_tail: int
    p: float
    p_err: float
    scale: float
    scale_err: float
    ks: float
    p_value: float
    n_boot: int


def avalanche_distribution_fit(sizes, s_min: int = 0, *, n_boot: int = 999,
                               seed: int = 0) -> AvalancheFit:
    """Fit the geometric law (the discrete exponential) to the avalanche sizes of one outlet
    width, and test it.

    The law is on the integers ``s >= s_min`` (``s_min = 0`` by default: an avalanche of
    size 0, a clog right after the restart, is a value of the law), ``P(s) = p (1 -
    p)^(s - s_min)``, whose MLE is ``p = 1 / (1 + <s - s_min>)`` on the tail ``s >= s_min``
    (memoryless: the tail of a geometric law is geometric with the same ``p``, so a larger
    ``s_min`` fits the exponential tail alone, as Janda et al. 2008 do). The test is the KS
    distance of the tail to the fitted law with a parametric bootstrap: ``n_boot`` samples of
    the same size drawn from the fitted law, each refitted, give the null distribution of the
    distance (a KS test with tabulated values would be wrong twice: the law is discrete and
    its parameter fitted).

    Parameters
    ----------
    sizes : array_like of int, shape (n,)
        Avalanche sizes [disks], >= 0, each from its own avalanche (independent).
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
    if s.size and (np.any(s < 0) or np.any(s != np.round(s)) or not np.all(np.isfinite(s))):
        raise ValueError("sizes must be integers >= 0")
    s_min = int(s_min)
    if s_min < 0:
        raise ValueError(f"s_min must be >= 0, got {s_min}")
    n_boot = int(n_boot)
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    tail = s[s >= s_min]
    if tail.size < 2:
        raise ValueError(f"need at least 2 sizes >= s_min = {s_min}, got {tail.size}")
    mean, err = mean_err(s)
    nt = tail.size
    p = float(_geom_p(tail, s_min))
    scale = (1.0 - p) / p
    ks = float(geometric_ks(tail, s_min, p))
    rng = np.random.default_rng(seed)
    res = sps.monte_carlo_test(
        tail, lambda size: s_min - 1 + rng.geometric(p, size=size),
        lambda x, axis: geometric_ks(x, s_min, axis=axis), vectorized=True,
        n_resamples=n_boot, batch=100, alternative="greater")
    return AvalancheFit(n=int(s.size), mean=float(mean), mean_err=float(err), s_min=s_min,
                        n_tail=int(nt), p=p, p_err=p * math.sqrt((1.0 - p) / nt),
                        scale=scale, scale_err=math.sqrt(scale * (1.0 + scale) / nt),
                        ks=ks, p_value=float(res.pvalue), n_boot=n_boot)


def avalanche_sizes(clogs: pd.DataFrame) -> pd.DataFrame:
    """The avalanches of one silo archive, records that did not clog joined to the flow
    they are part of.

    A record that did not clog (``silo.max_flow_time`` ran out) is continued by the next
    record without a restart: the avalanche is the sum of the records up to the one that
    clogged. The last avalanche of an archive that ends without a clog is unfinished (its
    size is only a lower bound: censored).

    Parameters
    ----------
    clogs : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_clogs` of one archive (``clog``, ``size``,
        ``clogged``).

    Returns
    -------
    pandas.DataFrame
        One row per avalanche: ``first``, ``last`` (its records), ``records``, ``size``
        [disks], ``clogged`` (False: unfinished). The avalanche with ``first = 0`` starts
        from the filled silo, not from a broken clog; leave it out of the statistics of
        restarts.
    """
    if missing := sorted({"clog", "size", "clogged"} - set(clogs.columns)):
        raise ValueError(f"clogs lacks the columns {missing}")
    rows, cur = [], None
    for r in clogs.sort_values("clog").itertuples(index=False):
        if cur is None:
            cur = {"first": int(r.clog), "last": int(r.clog), "records": 0, "size": 0}
        cur["last"] = int(r.clog)
        cur["records"] += 1
        cur["size"] += int(r.size)
        if bool(r.clogged):
            rows.append({**cur, "clogged": True})
            cur = None
    if cur is not None:
        rows.append({**cur, "clogged": False})
    cols = ["first", "last", "records", "size", "clogged"]
    return pd.DataFrame(rows, columns=cols).astype(
        {"first": np.int64, "last": np.int64, "records": np.int64, "size": np.int64,
         "clogged": bool})


def arch_statistics(clogs: pd.DataFrame, angles: pd.DataFrame, *,
                    skip_first: bool = True) -> dict:
    """The clogging arches' headline numbers with their errors: the arches of the clogs
    that :func:`~granarch.analysis.clog.clog_summary` averages (each clog independent), and
    the fraction of vertex angles below 180°.

    Parameters
    ----------
    clogs : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_clogs` of one archive (``clog``, ``clogged``,
        ``arch_size``, ``aspect_ratio``, ``n_defects``).
    angles : pandas.DataFrame
        :func:`granarch.io.silo_archive.read_angles` of the same archive (``clog``,
        ``angle``).
    skip_first : bool
        Leave out record 0 (as :func:`~granarch.analysis.clog.clog_summary`).

    Returns
    -------
    dict
        ``arches`` (clogs with an arch over the outlet); ``arch_size``, ``arch_size_err``
        [disks]; ``aspect_ratio``, ``aspect_ratio_err`` [1] (arches with a span);
        ``with_defect``, ``with_defect_err`` (fraction of arches with an angle above 180°,
        binomial error); ``angles`` (vertex angles), ``below_180`` (the fraction of them
        below 180°) and its error ``below_180_err`` (the angles of one arch are not
        independent: the error treats the arches as the samples, the linearised error of
        a ratio of sums over arches, ``err(mean(u)) / mean(n)`` with ``u = below - f n``).
    """
    need = {"clog", "clogged", "arch_size", "aspect_ratio", "n_defects"}
    if missing := sorted(need - set(clogs.columns)):
        raise ValueError(f"clogs lacks the columns {missing}")
    t = clogs[clogs["clog"] > 0] if skip_first else clogs
    arch = t[t["clogged"].astype(bool) & (t["arch_size"] > 0)].sort_values("clog")
    n = len(arch)
    size_m, size_e = mean_err(arch["arch_size"].to_numpy(float))
    ar = arch["aspect_ratio"].to_numpy(float)
    ar_m, ar_e = mean_err(ar[np.isfinite(ar)])
    f = float((arch["n_defects"] > 0).mean()) if n else math.nan
    f_e = math.sqrt(f * (1 - f) / n) if n > 1 else math.nan
    a = angles[angles["clog"].isin(arch["clog"])]
    below = a.assign(b=a["angle"] < 180.0).groupby("clog")["b"].agg(["sum", "size"])
    below = below.reindex(arch["clog"]).dropna()
    below = below[below["size"] > 0]
    nb, na = below["sum"].to_numpy(float), below["size"].to_numpy(float)
    fb = float(nb.sum() / na.sum()) if na.size else math.nan
    # the ratio's error, linearised, with the arches as independent samples
    fb_e = float(mean_err(nb - fb * na)[1] / na.mean()) if na.size else math.nan
    return {"arches": n, "arch_size": float(size_m), "arch_size_err": float(size_e),
            "aspect_ratio": float(ar_m), "aspect_ratio_err": float(ar_e),
            "with_defect": f, "with_defect_err": f_e, "angles": int(len(a)),
            "below_180": float(fb), "below_180_err": float(fb_e)}


# ------------------------------------------------------------------ growth with D
@dataclass(frozen=True)
class LineFit:
    """A weighted straight line ``y = intercept + slope x`` (:func:`mean_avalanche_growth`).

    Attributes
    ----------
    slope, slope_err, intercept, intercept_err : float
        The parameters and their standard errors (from the given errors, not rescaled).
    chi2 : float
        Sum of squared normalised residuals.
    dof : int
        Points minus 2.
    p_value : float
        ``P(chi2_dof >= chi2)`` (NaN for ``dof = 0``): small rejects the line.
    cov : numpy.ndarray
        Covariance of (intercept, slope).
    """

    slope: float
    slope_err: float
    intercept: float
    intercept_err: float
    chi2: float
    dof: int
    p_value: float
    cov: np.ndarray


def _line(x, y, e) -> LineFit:
    popt, pcov = optimize.curve_fit(lambda v, a, c: a + c * v, x, y, p0=[y.mean(), 0.0],
                                    sigma=e, absolute_sigma=True)
    r = (y - popt[0] - popt[1] * x) / e
    chi2, dof = float(r @ r), int(x.size - 2)
    perr = np.sqrt(np.diag(pcov))
    return LineFit(slope=float(popt[1]), slope_err=float(perr[1]), intercept=float(popt[0]),
                   intercept_err=float(perr[0]), chi2=chi2, dof=dof,
                   p_value=_chi2_p(chi2, dof), cov=np.asarray(pcov))


@dataclass(frozen=True)
class GrowthFit:
    """How ln⟨s⟩ grows with the outlet width (:func:`mean_avalanche_growth`).

    Attributes
    ----------
    d2 : LineFit
        ``ln<s> = a + c D^2``: ``d2.slope`` is c [1/d^2] (Janda et al. 2008's form).
    d : LineFit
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
    relative error, fine for the ~10% of a hundred avalanches), with
    :func:`scipy.optimize.curve_fit` (``absolute_sigma``). The two fits' chi-squares compare
    the forms: a curvature in ``ln<s>`` against D that ``D^2`` captures shows up as a bad
    ``d`` fit and a good ``d2`` one.

    Parameters
    ----------
    D : array_like, shape (n,)
        Outlet widths [d], at least 2.
    mean, err : array_like, shape (n,)
        Mean avalanche size and its standard error [disks] (:func:`avalanche_distribution_fit`),
        ``mean > 0``, ``err > 0``.

    Returns
    -------
    GrowthFit
    """
    D, m, e = _checked_xy("D", D, "mean", mean, "err", err)
    if D.size < 2:
        raise ValueError(f"need at least 2 widths, got {D.size}")
    if np.any(m <= 0):
        raise ValueError("mean must be > 0 (ln<s>)")
    y, ey = np.log(m), e / m
    return GrowthFit(d2=_line(D**2, y, ey), d=_line(D, y, ey))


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
    time the vibration took to break it, with the unbroken arches kept apart.

    An arch that did not break within the vibration is censored: its breaking time is only
    known to be longer than the vibration. Putting it in at the vibration's length would
    invent a time; it is left out of the correlation and reported with its own count, mean
    angle and a Mann-Whitney test of its angles against the broken ones'. Arches without a
    largest angle (fewer than three disks, NaN) are left out.

    Parameters
    ----------
    max_angle : array_like, shape (n,)
        Largest vertex angle of each arch [deg] (``max_angle`` of
        :func:`granarch.io.silo_archive.read_clogs`).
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
    b = np.isfinite(t) if broken is None else np.asarray(broken, dtype=bool).ravel()
    if b.size != a.size:
        raise ValueError(f"broken must have the length of max_angle ({a.size}), got {b.size}")
    ok = np.isfinite(a)
    yes = ok & b & np.isfinite(t)
    cen = ok & ~b
    ab, tb, ac = a[yes], t[yes], a[cen]
    nan = math.nan
    if ab.size >= 3 and np.ptp(ab) > 0 and np.ptp(tb) > 0:
        rho, p2 = sps.spearmanr(ab, tb)
        _, pl = sps.spearmanr(ab, tb, alternative="less")
        rho, p2, pl = float(rho), float(p2), float(pl)
    else:
        rho = p2 = pl = nan
    pmw = (float(sps.mannwhitneyu(ac, ab, alternative="less").pvalue)
           if ac.size and ab.size else nan)
    return BreakingCorrelation(rho=rho, p_value=p2, p_negative=pl, n_broken=int(ab.size),
                               n_censored=int(ac.size),
                               mean_angle_broken=float(ab.mean()) if ab.size else nan,
                               mean_angle_censored=float(ac.mean()) if ac.size else nan,
                               p_censored_smaller=pmw)
