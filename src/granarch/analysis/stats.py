"""One statistics module: means, standard errors of correlated series, n(s) tables, fits.

Conventions, used everywhere in granarch:

- A standard error is named ``*_err``. It is NaN when it cannot be estimated (fewer than two
  samples); it is never replaced by 0.
- Consecutive taps of one run are correlated. The error of the mean of such a series is
  ``std * sqrt(g / n)`` with ``g = 1 + 2 sum_t rho(t)`` the *statistical inefficiency*
  (twice Sokal's integrated autocorrelation time; ``g = 1`` for independent samples), summed
  up to Sokal's automatic window ``t <= c * g(t)``. Independent runs are combined as
  independent samples.
- n(s) vectors are indexed from s = 1 (``n[0]`` counts the disks in no arch).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.special import gammaln

__all__ = [
    "SeriesMean",
    "inefficiency",
    "ln_ns_lstsq",
    "mean_err",
    "ns_polyfit",
    "pad_counts",
    "pooled_mean",
    "poisson_polyfit",
    "ratio_of_means",
    "series_mean",
]


def mean_err(values, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of the mean of independent samples along ``axis``.

    The error is ``std(ddof=1) / sqrt(n)``: NaN for one sample; mean and error NaN for none.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim == 0:
        v = v[None]
    n = v.shape[axis]
    shape = tuple(np.delete(np.array(v.shape), axis))
    if n == 0:
        return np.full(shape, np.nan), np.full(shape, np.nan)
    m = v.mean(axis=axis)
    if n < 2:
        return m, np.full(np.shape(m), np.nan)
    return m, v.std(axis=axis, ddof=1) / math.sqrt(n)


def inefficiency(x, c: float = 5.0) -> float:
    """Statistical inefficiency ``g = 1 + 2 sum_{t>=1} rho(t)`` of a series.

    The autocorrelation ``rho`` is estimated by FFT and summed up to Sokal's automatic window
    (the first ``t`` with ``t >= c g(t)``). ``g`` is clipped to at least 1 (anticorrelated
    noise is not credited) and to at most ``n``. NaN for fewer than 4 samples; 1 for a
    constant series.

    Parameters
    ----------
    x : array_like, shape (n,)
    c : float
        Window constant (5 is Sokal's choice for roughly exponential decay).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 4 or not np.all(np.isfinite(x)):
        return float("nan")
    d = x - x.mean()
    var = float(d @ d) / n
    if var == 0.0:
        return 1.0
    m = 1 << int(2 * n - 1).bit_length()
    f = np.fft.rfft(d, m)
    acf = np.fft.irfft(f * np.conj(f), m)[:n] / (var * n)
    g = 1.0
    for t in range(1, n):
        g += 2.0 * acf[t]
        if t >= c * g:
            break
    return float(min(max(g, 1.0), n))


class SeriesMean(tuple):
    """``(mean, err, n, g)`` of a series: mean, its standard error, samples, inefficiency."""

    __slots__ = ()

    def __new__(cls, mean: float, err: float, n: int, g: float):
        return super().__new__(cls, (float(mean), float(err), int(n), float(g)))

    mean = property(lambda self: self[0])
    err = property(lambda self: self[1])
    n = property(lambda self: self[2])
    g = property(lambda self: self[3])


def series_mean(x, g: float | None = None) -> SeriesMean:
    """Mean of a correlated series and its standard error ``std sqrt(g/n)``.

    Parameters
    ----------
    x : array_like, shape (n,)
    g : float, optional
        The statistical inefficiency to use (for instance one measured on a longer series
        of the same process); by default :func:`inefficiency` of ``x``.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n == 0:
        return SeriesMean(np.nan, np.nan, 0, np.nan)
    if g is None:
        g = inefficiency(x)
    if n < 2 or not math.isfinite(g):
        return SeriesMean(x.mean(), np.nan, n, g)
    return SeriesMean(x.mean(), x.std(ddof=1) * math.sqrt(g / n), n, g)


def pooled_mean(parts: Sequence[SeriesMean]) -> tuple[float, float]:
    """Mean over independent runs, each weighted by its number of samples, and its error.

    ``parts`` are :class:`SeriesMean` of independent series (runs); the error adds the runs'
    errors in quadrature with the same weights. NaN error if any part's error is NaN.
    """
    parts = [p for p in parts if p.n > 0]
    if not parts:
        return float("nan"), float("nan")
    w = np.array([p.n for p in parts], dtype=float)
    w /= w.sum()
    m = float(np.dot(w, [p.mean for p in parts]))
    e = float(math.sqrt(np.dot(w**2, np.square([p.err for p in parts]))))
    return m, e


def ratio_of_means(a_runs: Sequence, b_runs: Sequence) -> tuple[float, float]:
    """``sum(a) / sum(b)`` over paired, correlated series of independent runs, and its error.

    The error linearises the ratio: ``u_t = a_t - r b_t`` has mean zero, and
    ``err(r) = err(mean u) / mean(b)`` with ``err(mean u)`` from :func:`series_mean` per run
    (so the correlation between consecutive samples is accounted for).

    Parameters
    ----------
    a_runs, b_runs : sequence of 1-D arrays
        One pair of equal-length series per independent run.
    """
    if len(a_runs) != len(b_runs):
        raise ValueError("a_runs and b_runs must hold the same number of runs")
    a = [np.asarray(x, float) for x in a_runs]
    b = [np.asarray(x, float) for x in b_runs]
    for x, y in zip(a, b, strict=True):
        if x.shape != y.shape:
            raise ValueError("each run's a and b series must have the same length")
    sa = sum(float(x.sum()) for x in a)
    sb = sum(float(y.sum()) for y in b)
    ntot = sum(x.size for x in a)
    if sb == 0 or ntot == 0:
        return float("nan"), float("nan")
    r = sa / sb
    parts = [series_mean(x - r * y) for x, y in zip(a, b, strict=True) if x.size]
    _, e_u = pooled_mean(parts)
    return r, e_u / (sb / ntot)


def pad_counts(rows: Sequence, width: int = 1, dtype=float) -> np.ndarray:
    """Stack n(s) vectors of different lengths into a ``(len(rows), K)`` array padded with
    zeros: the n(s) padding written once.

    Parameters
    ----------
    rows : sequence of array_like, each shape (K_i,)
        n(s) vectors (index 0 is s = 1), or the rows of a 2-D array.
    width : int
        The least ``K``: ``K = max(width, max_i K_i)``.
    dtype : numpy dtype
        Of the result (float by default; integer counts stay integers with ``np.int64``).
    """
    smax = max((len(r) for r in rows), default=1)
    out = np.zeros((len(rows), max(smax, width)), dtype=dtype)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def poisson_polyfit(s, counts, degree: int = 2, *, exposure=None) -> dict:
    """Maximum-likelihood fit of ``ln mu(s) = sum_k c_k s^k`` to Poisson counts.

    The fit of ln n(s) of every ensemble (Fig. 5, the reproduction's curvature test). Sizes with
    zero counts take part (they are data, not missing values), which a least-squares fit of
    ``ln n`` cannot do.

    Parameters
    ----------
    s : array_like, shape (K,)
        Sizes.
    counts : array_like, shape (K,)
        Counts (summed over configurations), >= 0.
    degree : int
        Polynomial degree in ``s``.
    exposure : float, optional
        Counts are divided by it in ``mu`` (e.g. the number of configurations): the fitted
        curve is then per configuration.

    Returns
    -------
    dict
        ``coef`` (degree + 1,) highest power first (``numpy.polyval`` order), ``cov``
        (their covariance from the inverse Fisher information), ``loglike``, ``deviance``,
        ``pearson_chi2``, ``dof`` (``K - degree - 1``), ``converged``.
    """
    s = np.asarray(s, dtype=float)
    y = np.asarray(counts, dtype=float)
    if s.shape != y.shape or s.ndim != 1:
        raise ValueError("s and counts must be 1-D arrays of the same length")
    if np.any(y < 0) or not np.all(np.isfinite(y)):
        raise ValueError("counts must be finite and >= 0")
    if s.size < degree + 1:
        raise ValueError(f"need at least {degree + 1} sizes for degree {degree}")
    off = math.log(exposure) if exposure else 0.0
    # centred, scaled powers keep the Hessian well conditioned
    s0, sc = s.mean(), max(s.std(), 1.0)
    X = np.vander((s - s0) / sc, degree + 1, increasing=True)
    # Newton's method on the (convex) Poisson log-likelihood: a handful of 3x3 solves. A
    # general-purpose optimiser costs orders of magnitude more, and this fit runs inside Monte-Carlo
    # calibrations; the result is the same maximum.
    b = np.zeros(degree + 1)
    b[0] = math.log(max(y.mean(), 1e-12)) - off
    converged = False
    for _ in range(100):
        mu = np.exp(np.clip(X @ b + off, -700, 700))
        H = X.T @ (X * mu[:, None])
        step = np.linalg.lstsq(H, X.T @ (y - mu), rcond=None)[0]
        # halve the step while the likelihood does not improve (overshoot from far away)
        ll0 = float(y @ (X @ b) - mu.sum())
        t = 1.0
        while t > 1e-6:
            bt = b + t * step
            mut = np.exp(np.clip(X @ bt + off, -700, 700))
            if float(y @ (X @ bt) - mut.sum()) >= ll0 - 1e-12:
                break
            t *= 0.5
        b = b + t * step
        if np.max(np.abs(t * step)) < 1e-10:
            converged = True
            break
    mu = np.exp(X @ b + off)
    with np.errstate(divide="ignore", invalid="ignore"):
        term = np.where(y > 0, y * np.log(y / mu), 0.0)
    deviance = float(2.0 * np.sum(term - (y - mu)))
    pearson = float(np.sum((y - mu) ** 2 / mu))
    cov_b = np.linalg.pinv(X.T @ (X * mu[:, None]))
    # back to powers of s: c = T b with T the map from centred-scaled to raw powers
    T = np.zeros((degree + 1, degree + 1))
    for j in range(degree + 1):  # (s - s0)^j / sc^j = sum_k binom(j,k) s^k (-s0)^(j-k) / sc^j
        for k in range(j + 1):
            T[k, j] = math.comb(j, k) * (-s0) ** (j - k) / sc**j
    c_inc = T @ b
    cov_inc = T @ cov_b @ T.T
    loglike = float(np.sum(y * np.log(np.where(mu > 0, mu, 1.0)) - mu - gammaln(y + 1)))
    return {"coef": c_inc[::-1].copy(), "cov": cov_inc[::-1, ::-1].copy(),
            "loglike": loglike, "deviance": deviance, "pearson_chi2": pearson,
            "dof": int(s.size - degree - 1), "converged": converged}


def ns_polyfit(n_s, n_conf: int = 1, degree: int = 2) -> np.ndarray | None:
    """The fit of ln n(s) of an ensemble (paper Fig. 5): :func:`poisson_polyfit` over the
    arch sizes ``s >= 2`` up to the largest one seen.

    Parameters
    ----------
    n_s : array_like, shape (K,)
        Counts of arches of each size summed over ``n_conf`` configurations; index 0 is
        s = 1 (the disks in no arch, which are not arches and are left out of the fit).
    n_conf : int
        Configurations summed: the fitted curve is then per configuration.

    Returns
    -------
    ndarray, shape (degree + 1,) or None
        Coefficients of ln n(s), highest power first; None with fewer than ``degree + 1``
        sizes.
    """
    n = np.asarray(n_s, dtype=float)
    s = np.arange(1, n.size + 1, dtype=float)
    seen = np.flatnonzero((n > 0) & (s >= 2))
    if seen.size == 0:
        return None
    keep = (s >= 2) & (s <= s[seen[-1]])
    if keep.sum() < degree + 1:
        return None
    return poisson_polyfit(s[keep], n[keep], degree, exposure=max(int(n_conf), 1))["coef"]


def ln_ns_lstsq(n_s, degree: int = 2) -> np.ndarray | None:
    """Least-squares polynomial through ln n(s) of *one* configuration, over the sizes with
    ``n(s) > 0``, s = 1 included: ``np.polyfit(s, ln n(s), degree)``.

    The curve that :func:`granarch.structure` reports as ``ln_ns_quadratic_fit`` (and
    ``granarch static`` writes to ``structure.json``): a description of one packing, exact
    through three sizes. It is not an estimator: zero counts cannot enter ``ln n``, and the
    sizes are unweighted. Ensembles (Fig. 5, the reproduction) use :func:`ns_polyfit`, the
    Poisson fit of summed counts; the two differ on purpose and this one stays so that
    the documented per-configuration output does not change.

    Parameters
    ----------
    n_s : array_like, shape (K,)
        n(s) of one configuration, index 0 is s = 1.
    degree : int
        Polynomial degree in ``s``.

    Returns
    -------
    ndarray, shape (degree + 1,) or None
        Coefficients of ln n(s), highest power first; None with fewer than ``degree + 1``
        sizes with ``n(s) > 0``.
    """
    n = np.asarray(n_s)
    s = np.arange(1, n.size + 1)
    ok = n > 0
    if np.count_nonzero(ok) < degree + 1:
        return None
    return np.polyfit(s[ok], np.log(n[ok]), degree)


# =========================================================================================
# Fits and tests with errors: weighted lines, chi-square p-values, the geometric law with
# its parametric-bootstrap KS test, rank correlation with censored samples.
# =========================================================================================

from dataclasses import dataclass  # noqa: E402

from scipy import optimize  # noqa: E402
from scipy import stats as _sps  # noqa: E402

__all__ += [
    "CensoredRankCorrelation",
    "GeometricFit",
    "LineFit",
    "censored_rank_correlation",
    "checked_points",
    "chi2_p",
    "geometric_fit",
    "geometric_ks",
    "line_fit",
]


def checked_points(x, y, err, names: tuple[str, str, str] = ("x", "y", "err")
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x``, ``y`` and their errors as flat float arrays of one length, checked for a
    weighted fit: all finite, every error > 0.

    Parameters
    ----------
    x, y, err : array_like, shape (n,)
        The points and the standard errors of ``y`` (same units as ``y``).
    names : tuple of str
        The three names the error messages use.

    Raises
    ------
    ValueError
        Different lengths, a value that is not finite, or an error <= 0.
    """
    nx, ny, ne = names
    x, y, e = (np.asarray(v, dtype=float).ravel() for v in (x, y, err))
    if not x.size == y.size == e.size:
        raise ValueError(f"{nx}, {ny} and {ne} must have the same length, got "
                         f"{x.size}, {y.size}, {e.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(e))):
        raise ValueError(f"{nx}, {ny} and {ne} must be finite")
    if np.any(e <= 0):
        raise ValueError(f"{ne} must be > 0 (an error bar of 0 cannot weight a fit)")
    return x, y, e


def chi2_p(chi2: float, dof: int) -> float:
    """``P(chi2_dof >= chi2)``, the p-value of a fit's chi-square with ``dof`` degrees of
    freedom: small rejects the model with these errors. NaN for ``dof <= 0``."""
    return float(_sps.chi2.sf(chi2, dof)) if dof > 0 else math.nan


@dataclass(frozen=True)
class LineFit:
    """A weighted straight line ``y = intercept + slope x`` (:func:`line_fit`). Units: those
    of ``y`` and ``y / x``.

    Attributes
    ----------
    slope, slope_err, intercept, intercept_err : float
        The parameters and their standard errors (from the given errors, not rescaled).
    chi2 : float
        Sum of squared normalised residuals.
    dof : int
        Points minus 2.
    p_value : float
        :func:`chi2_p` of ``chi2`` (NaN for ``dof = 0``): small rejects the line.
    cov : numpy.ndarray, shape (2, 2)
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


def line_fit(x, y, err) -> LineFit:
    """Weighted least squares of a straight line through points with standard errors.

    :func:`scipy.optimize.curve_fit` with ``absolute_sigma`` (the errors are taken as the
    standard errors they are): the parameters' errors come from the errors given, and the
    chi-square tests the line.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        At least 2 points.
    err : array_like, shape (n,)
        Standard errors of ``y`` (> 0).

    Returns
    -------
    LineFit

    Raises
    ------
    ValueError
        As :func:`checked_points`, or fewer than 2 points.
    """
    x, y, e = checked_points(x, y, err)
    if x.size < 2:
        raise ValueError(f"need at least 2 points for a line, got {x.size}")
    popt, pcov = optimize.curve_fit(lambda v, a, c: a + c * v, x, y, p0=[y.mean(), 0.0],
                                    sigma=e, absolute_sigma=True)
    r = (y - popt[0] - popt[1] * x) / e
    chi2, dof = float(r @ r), int(x.size - 2)
    perr = np.sqrt(np.diag(pcov))
    return LineFit(slope=float(popt[1]), slope_err=float(perr[1]), intercept=float(popt[0]),
                   intercept_err=float(perr[0]), chi2=chi2, dof=dof,
                   p_value=chi2_p(chi2, dof), cov=np.asarray(pcov))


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
        The law's parameter; by default the MLE of each sample (:func:`geometric_fit`).
    axis : int
        The axis of the samples.

    Returns
    -------
    float or numpy.ndarray
        The distance [1], one per sample.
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
class GeometricFit:
    """The geometric law (the discrete exponential) fitted to a sample of counts, and its
    goodness-of-fit test (:func:`geometric_fit`). Values in the sample's unit.

    Attributes
    ----------
    s_min : int
        The tail fitted: values ``s >= s_min``.
    n_tail : int
        Values in the tail.
    p, p_err : float
        MLE of ``P(s) = p (1 - p)^(s - s_min)`` on the tail and its error (inverse Fisher
        information, ``p sqrt((1 - p) / n_tail)``).
    scale, scale_err : float
        The mean excess ``<s - s_min> = (1 - p) / p`` (the exponential's decay length) and
        the error the geometric law gives it, ``sqrt(scale (1 + scale) / n_tail)``.
    ks : float
        Kolmogorov-Smirnov distance of the tail to the fitted law (:func:`geometric_ks`).
    p_value : float
        Of the KS distance under the fitted law, by parametric bootstrap with the parameter
        refitted on each synthetic sample (:func:`scipy.stats.monte_carlo_test`); small:
        the tail is not geometric.
    n_boot : int
        Bootstrap samples.
    """

    s_min: int
    n_tail: int
    p: float
    p_err: float
    scale: float
    scale_err: float
    ks: float
    p_value: float
    n_boot: int


def geometric_fit(values, s_min: int = 0, *, n_boot: int = 999, seed: int = 0
                  ) -> GeometricFit:
    """Fit the geometric law to the tail ``s >= s_min`` of a sample of non-negative
    integers, and test it.

    ``P(s) = p (1 - p)^(s - s_min)`` on the integers ``s >= s_min``, whose MLE is ``p = 1 /
    (1 + <s - s_min>)`` on the tail (memoryless: the tail of a geometric law is geometric
    with the same ``p``, so a larger ``s_min`` fits an exponential tail alone). The test is
    the KS distance of the tail to the fitted law with a parametric bootstrap: ``n_boot``
    samples of the same size drawn from the fitted law, each refitted, give the null
    distribution of the distance (a KS test with tabulated values would be wrong twice:
    the law is discrete and its parameter fitted).

    Parameters
    ----------
    values : array_like of int, shape (n,)
        Independent samples, integers >= 0.
    s_min : int
        Smallest value of the fitted tail (>= 0).
    n_boot : int
        Bootstrap samples (>= 1); the p-value's resolution is ``1 / (n_boot + 1)``.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    GeometricFit

    Raises
    ------
    ValueError
        Values that are not non-negative integers, a bad ``s_min`` or ``n_boot``, or fewer
        than 2 values in the tail.
    """
    s = np.asarray(values, dtype=float).ravel()
    if s.size and (np.any(s < 0) or np.any(s != np.round(s)) or not np.all(np.isfinite(s))):
        raise ValueError("values must be integers >= 0")
    s_min = int(s_min)
    if s_min < 0:
        raise ValueError(f"s_min must be >= 0, got {s_min}")
    n_boot = int(n_boot)
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    tail = s[s >= s_min]
    if tail.size < 2:
        raise ValueError(f"need at least 2 values >= s_min = {s_min}, got {tail.size}")
    nt = tail.size
    p = float(_geom_p(tail, s_min))
    scale = (1.0 - p) / p
    ks = float(geometric_ks(tail, s_min, p))
    rng = np.random.default_rng(seed)
    res = _sps.monte_carlo_test(
        tail, lambda size: s_min - 1 + rng.geometric(p, size=size),
        lambda x, axis: geometric_ks(x, s_min, axis=axis), vectorized=True,
        n_resamples=n_boot, batch=100, alternative="greater")
    return GeometricFit(s_min=s_min, n_tail=int(nt), p=p, p_err=p * math.sqrt((1.0 - p) / nt),
                        scale=scale, scale_err=math.sqrt(scale * (1.0 + scale) / nt),
                        ks=ks, p_value=float(res.pvalue), n_boot=n_boot)


@dataclass(frozen=True)
class CensoredRankCorrelation:
    """Spearman's rank correlation of a quantity ``x`` and a time ``t`` to an event, with
    the samples whose event was not seen kept apart (:func:`censored_rank_correlation`).

    Attributes
    ----------
    rho : float
        Spearman's correlation of ``x`` and ``t`` over the samples with an event.
    p_value : float
        Two-sided p-value of ``rho = 0``.
    p_negative : float
        One-sided p-value against a negative correlation.
    n_events : int
        Samples with an event (the ones correlated).
    n_censored : int
        Samples without one (their time is only known to exceed the observation).
    mean_x_events, mean_x_censored : float
        Mean ``x`` of each group (NaN for an empty group).
    p_censored_smaller : float
        Mann-Whitney U p-value against "the censored samples have smaller ``x``" (NaN when
        a group is empty).
    """

    rho: float
    p_value: float
    p_negative: float
    n_events: int
    n_censored: int
    mean_x_events: float
    mean_x_censored: float
    p_censored_smaller: float


def censored_rank_correlation(x, t, observed=None) -> CensoredRankCorrelation:
    """Spearman's rank correlation of ``x`` and the time ``t`` to an event, where some
    samples were censored (no event within the observation).

    A censored time is only a lower bound: putting it in at the observation's length would
    invent a time. Censored samples are left out of the correlation and reported with their
    own count, mean ``x`` and a Mann-Whitney test of their ``x`` against the others'.
    Samples with a NaN ``x`` are left out; with fewer than 3 events, or ``x`` or ``t``
    constant over them, the correlation is NaN.

    Parameters
    ----------
    x : array_like, shape (n,)
        The quantity (any unit).
    t : array_like, shape (n,)
        Time to the event (any unit).
    observed : array_like of bool, shape (n,), optional
        Which samples had their event; by default the finite ``t``.

    Returns
    -------
    CensoredRankCorrelation

    Raises
    ------
    ValueError
        Arrays of different lengths.
    """
    a = np.asarray(x, dtype=float).ravel()
    tt = np.asarray(t, dtype=float).ravel()
    if a.size != tt.size:
        raise ValueError(f"x and t must have the same length, got {a.size} and {tt.size}")
    b = np.isfinite(tt) if observed is None else np.asarray(observed, dtype=bool).ravel()
    if b.size != a.size:
        raise ValueError(f"observed must have the length of x ({a.size}), got {b.size}")
    ok = np.isfinite(a)
    yes = ok & b & np.isfinite(tt)
    cen = ok & ~b
    ab, tb, ac = a[yes], tt[yes], a[cen]
    nan = math.nan
    if ab.size >= 3 and np.ptp(ab) > 0 and np.ptp(tb) > 0:
        rho, p2 = _sps.spearmanr(ab, tb)
        _, pl = _sps.spearmanr(ab, tb, alternative="less")
        rho, p2, pl = float(rho), float(p2), float(pl)
    else:
        rho = p2 = pl = nan
    pmw = (float(_sps.mannwhitneyu(ac, ab, alternative="less").pvalue)
           if ac.size and ab.size else nan)
    return CensoredRankCorrelation(
        rho=rho, p_value=p2, p_negative=pl, n_events=int(ab.size), n_censored=int(ac.size),
        mean_x_events=float(ab.mean()) if ab.size else nan,
        mean_x_censored=float(ac.mean()) if ac.size else nan, p_censored_smaller=pmw)
