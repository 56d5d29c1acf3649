"""Verdicts that can fail, and their error rates by Monte Carlo.

Every claim of the paper is reduced to an *effect* ``theta`` (positive when the claim holds),
its standard error ``err`` and the *smallest effect the paper's wording allows*, ``delta``
(or, for "≈" claims, a target and a tolerance). Two decisions, both pure functions:

:func:`decide_effect`
    ``agrees`` when ``theta > z err`` (the effect is there); ``disagrees`` when
    ``theta < delta - z err`` (this run excludes an effect as large as the smallest one the
    paper's wording allows); else ``inconclusive``.
:func:`decide_equivalent`
    ``agrees`` when ``|value - target| + z err <= tol``; ``disagrees`` when
    ``|value - target| - z err > tol``; else ``inconclusive``.

Their false-positive rate and power are not assumed from normal theory: :func:`calibrate`
reruns the claim's whole estimator (error bars and all) on synthetic data that carry the
noise measured in the run (amplitude and autocorrelation), with no effect (``agrees`` must
be rare) and with the smallest allowed effect (``agrees`` is the power).

The number of standard errors ``z`` is :data:`Z` unless that lets a claim's estimator say
``agrees`` on more than its allowed share of null data sets (an estimator whose error bar
is a little small, or whose statistic is not normal): :func:`calibrate_threshold` then
raises it, in steps of :data:`Z_STEP`, until the rate on a selection sample is at most
:data:`FPR_SELECT`, and reports the rates at that ``z`` from an independent sample (raising
``z`` further while that sample's rate exceeds :data:`FPR_MAX`). Every decision reads the
``z`` in force (:func:`threshold`, :func:`current_z`).

The synthetic models are :class:`Ramp` (one noisy series per bed along the Γ ramp) and
AR(1) series (:func:`ar1`) for fixed-Γ runs and per-configuration counts.
"""

from __future__ import annotations

import contextvars
import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy import signal

from ...analysis.stats import inefficiency, pooled_mean, series_mean

__all__ = [
    "AGREES",
    "DISAGREES",
    "INCONCLUSIVE",
    "NOT_MEASURED",
    "WEAKER",
    "decide_bed_effect",
    "decide_bed_equivalent",
    "poisson_ratio_interval",
    "Ramp",
    "ar1",
    "calibrate",
    "calibrate_threshold",
    "current_z",
    "decide_effect",
    "decide_equivalent",
    "fixed_series_noise",
    "runs_mean",
    "synthetic_runs",
    "threshold",
]

AGREES, DISAGREES, INCONCLUSIVE = "agrees", "disagrees", "inconclusive"
#: the effect is there but significantly smaller than the paper's wording allows
WEAKER = "weaker than the paper's wording"
#: a claim whose data are missing keeps its row with this verdict
NOT_MEASURED = "not measured"

#: z of every decision unless calibration raises it: two standard errors.
Z = 2.0
#: the largest false-positive rate a verdict may have
FPR_MAX = 0.05
#: the rate the threshold search aims at on its selection sample (800 data sets: a margin
#: of about 1.5 Monte-Carlo standard errors below FPR_MAX)
FPR_SELECT = 0.04
Z_STEP = 0.25
Z_CAP = 4.0

_Z = contextvars.ContextVar("granarch_verdict_z", default=Z)


def current_z() -> float:
    """The number of standard errors every decision requires now (:func:`threshold`)."""
    return _Z.get()


@contextmanager
def threshold(z: float) -> Iterator[float]:
    """Decide with ``z`` standard errors inside the ``with`` block."""
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"z must be a positive number, got {z!r}")
    token = _Z.set(float(z))
    try:
        yield float(z)
    finally:
        _Z.reset(token)


def _finite(*xs) -> bool:
    return all(x is not None and math.isfinite(float(x)) for x in xs)


def decide_effect(theta: float, err: float, delta: float, z: float | None = None) -> str:
    """Three-way decision on a claim "the effect ``theta`` is positive".

    Parameters
    ----------
    theta, err : float
        The measured effect and its standard error (same units).
    delta : float
        The smallest effect the paper's wording allows (> 0).
    z : float, optional
        Standard errors required (default: :func:`current_z`).

    Returns
    -------
    str
        ``agrees`` (``theta > z err``, and an effect of size ``delta`` is not excluded),
        :data:`WEAKER` (``theta > z err`` but ``theta < delta - z err``: present, and
        significantly smaller than ``delta``), ``disagrees`` (``theta < delta - z err`` with
        no significant effect), else ``inconclusive``; ``inconclusive`` for non-finite input.
    """
    if not _finite(theta, err, delta) or err < 0:
        return INCONCLUSIVE
    z = current_z() if z is None else z
    if delta <= 0:
        raise ValueError(f"delta must be > 0, got {delta!r}")
    if theta > z * err:
        return WEAKER if theta < delta - z * err else AGREES
    if theta < delta - z * err:
        return DISAGREES
    return INCONCLUSIVE


def decide_equivalent(value: float, err: float, target: float, tol: float,
                      z: float | None = None) -> str:
    """Three-way decision on a claim "``value`` ≈ ``target`` within ``tol``".

    Returns
    -------
    str
        ``agrees`` when the whole ``z``-sigma interval lies within ``target ± tol``,
        ``disagrees`` when it lies wholly outside, else ``inconclusive`` (also for
        non-finite input).
    """
    if not _finite(value, err, target, tol) or err < 0:
        return INCONCLUSIVE
    z = current_z() if z is None else z
    if tol <= 0:
        raise ValueError(f"tol must be > 0, got {tol!r}")
    d = abs(value - target)
    if d + z * err <= tol:
        return AGREES
    if d - z * err > tol:
        return DISAGREES
    return INCONCLUSIVE


def decide_bed_effect(est, delta: float) -> str:
    """The decision of an effect across beds (:class:`~.beds.BedEstimate`), from its
    two-sided 95 % interval ``[L, U]`` (Student's t on B − 1 degrees of freedom).

    ``agrees``: ``L > 0`` and ``U ≥ delta``; :data:`WEAKER`: ``L > 0`` and ``U < delta``;
    ``disagrees``: ``U < delta`` and ``L ≤ 0`` (an effect of size ``delta`` is excluded and
    none is seen); ``inconclusive`` otherwise, and with fewer than two beds.
    """
    if not (math.isfinite(delta) and delta > 0):
        raise ValueError(f"delta must be a positive number, got {delta!r}")
    lo, hi = est.interval()
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return INCONCLUSIVE
    if lo > 0:
        return AGREES if hi >= delta else WEAKER
    return DISAGREES if hi < delta else INCONCLUSIVE


def decide_bed_equivalent(est, target: float, tol: float) -> str:
    """The decision of "value ≈ target ± tol" across beds: ``agrees`` when the 95 % interval
    lies within ``[target − tol, target + tol]``, ``disagrees`` when it lies wholly outside,
    ``inconclusive`` otherwise (and with fewer than two beds)."""
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a positive number, got {tol!r}")
    lo, hi = est.interval()
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return INCONCLUSIVE
    if lo >= target - tol and hi <= target + tol:
        return AGREES
    if hi < target - tol or lo > target + tol:
        return DISAGREES
    return INCONCLUSIVE


def poisson_ratio_interval(a: float, b: float, level: float = 0.95) -> tuple[float, float]:
    """Exact interval of the ratio of two Poisson means from counts ``a`` and ``b``:
    conditionally on ``a + b``, ``a`` is binomial with ``p = r / (1 + r)``; the
    Clopper-Pearson interval of ``p`` maps to ``r = p / (1 − p)``. ``(0, U)`` for ``a = 0``,
    ``(L, inf)`` for ``b = 0``."""
    from scipy.stats import binomtest

    a, b = int(round(a)), int(round(b))
    if a < 0 or b < 0 or a + b == 0:
        raise ValueError(f"counts must be >= 0 and not both zero, got {a!r}, {b!r}")
    ci = binomtest(a, a + b).proportion_ci(confidence_level=level, method="exact")
    lo = ci.low / (1 - ci.low) if ci.low < 1 else math.inf
    hi = ci.high / (1 - ci.high) if ci.high < 1 else math.inf
    return float(lo), float(hi)


def ar1(rng: np.random.Generator, n: int, g: float, size: int = 1) -> np.ndarray:
    """``size`` AR(1) series of length ``n``, unit variance, statistical inefficiency ``g``
    (``rho = (g - 1) / (g + 1)``), started in the stationary state. Shape ``(size, n)``."""
    g = max(float(g), 1.0) if math.isfinite(g) else 1.0
    rho = (g - 1.0) / (g + 1.0)
    e = rng.standard_normal((size, n))
    e[:, 1:] *= math.sqrt(1.0 - rho * rho)
    return signal.lfilter([1.0], [1.0, -rho], e, axis=1)


# ------------------------------------------------------------------------ ramp model
def _running_mean(y: np.ndarray, w: int) -> np.ndarray:
    """Centred running mean over ``2 w + 1`` points (shorter at the ends)."""
    c = np.concatenate([[0.0], np.cumsum(y)])
    i = np.arange(y.size)
    lo, hi = np.maximum(i - w, 0), np.minimum(i + w + 1, y.size)
    return (c[hi] - c[lo]) / (hi - lo)


@dataclass
class Ramp:
    """One statistic along one branch of the Γ ramp, one row per independent bed.

    Noise is measured from differences of beds: two beds run the same schedule, so
    ``D = y_a - y_b`` carries no trend, and its variance is twice the noise variance at
    each Γ; its statistical inefficiency is that of the noise along the ramp (consecutive
    taps are correlated).

    Attributes
    ----------
    gamma : ndarray, shape (K,)
        Γ of each tap [g], increasing.
    y : ndarray, shape (B, K)
        The statistic per bed (B >= 2).
    """

    gamma: np.ndarray
    y: np.ndarray
    smooth: float = 0.3

    def __post_init__(self) -> None:
        self.gamma = np.asarray(self.gamma, float)
        self.y = np.atleast_2d(np.asarray(self.y, float))
        if self.y.shape[1] != self.gamma.size:
            raise ValueError("y must have one column per Γ value")
        if self.y.shape[0] < 2:
            raise ValueError("a Ramp needs at least two independent beds")
        order = np.argsort(self.gamma, kind="stable")
        self.gamma, self.y = self.gamma[order], self.y[:, order]
        step = np.median(np.diff(self.gamma)) if self.gamma.size > 1 else 1.0
        self._w = max(int(round(self.smooth / step)), 1)
        d = self.y[0::2][: self.y.shape[0] // 2] - self.y[1::2][: self.y.shape[0] // 2]
        gs = [inefficiency(r) for r in d]
        self.g = float(np.nanmean(gs)) if np.any(np.isfinite(gs)) else float("nan")
        self.sigma = np.sqrt(_running_mean((d**2).mean(axis=0) / 2.0, self._w))

    @property
    def mean_curve(self) -> np.ndarray:
        """The bed-averaged statistic, smoothed over ±``smooth`` in Γ."""
        return _running_mean(self.y.mean(axis=0), self._w)

    def window(self, lo: float, hi: float, beds=None) -> tuple[float, float, int]:
        """Mean over the taps with ``lo <= Γ <= hi`` of the given beds (default all), its
        standard error (noise ``sigma``, inefficiency ``g``, beds independent) and the
        number of taps per bed."""
        rows = self.y if beds is None else self.y[beds]
        m = (self.gamma >= lo - 1e-9) & (self.gamma <= hi + 1e-9)
        n = int(m.sum())
        if n == 0:
            return float("nan"), float("nan"), 0
        s2 = float(np.mean(self.sigma[m] ** 2))
        neff = max(n / self.g, 1.0) if math.isfinite(self.g) else 1.0
        return float(rows[:, m].mean()), math.sqrt(s2 / neff / rows.shape[0]), n

    def _mask(self, lo: float, hi: float) -> np.ndarray:
        return (self.gamma >= lo - 1e-9) & (self.gamma <= hi + 1e-9)

    def bed_windows(self, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
        """Each bed's mean over the taps with ``lo <= Γ <= hi`` and its within-bed error.

        The error comes from the bed's own taps in the window: its residual about the
        bed-averaged curve (which removes the common trend; scaled by √(B/(B−1)) for the
        bed's share in that average), with the statistical inefficiency of those taps
        (:func:`granarch.analysis.stats.series_mean`), so that the noise and its
        correlation are local to the window. A persistent offset of the bed (a frozen or
        crystallised bed) is not in this error: it is the bed effect, which the spread
        between beds measures.

        Returns
        -------
        means, errs : ndarray, shape (B,)
        """
        m = self._mask(lo, hi)
        if not m.any():
            raise ValueError(f"no tap with Γ in [{lo:g}, {hi:g}]")
        y = self.y[:, m]
        B = y.shape[0]
        resid = (y - y.mean(axis=0)) * math.sqrt(B / (B - 1))
        errs = np.array([series_mean(r).err for r in resid])
        return y.mean(axis=1), errs

    def window_check(self, lo: float, hi: float) -> dict:
        """The noise model of one window: per-bed window means and errors, the between-bed
        standard deviation, the bed effect τ, and the rms of every pair's difference of
        window means divided by its error (≈ 1 when the beds differ by their tap noise
        alone; larger when the beds carry a persistent offset)."""
        from .beds import combine_beds

        means, errs = self.bed_windows(lo, hi)
        est = combine_beds(means, errs)
        z = [(means[i] - means[j]) / math.hypot(errs[i], errs[j])
             for i in range(means.size) for j in range(i + 1, means.size)
             if math.hypot(errs[i], errs[j]) > 0]
        return {"lo": lo, "hi": hi, "n_taps": int(self._mask(lo, hi).sum()),
                "err_within_median": float(np.median(errs)),
                "sd_between": float(np.std(means, ddof=1)), "tau": est.tau,
                "rms_pair_z": float(np.sqrt(np.mean(np.square(z)))) if z else float("nan")}

    def extremum_by_bed(self, kind: str = "min", *, edge: float = 0.6,
                        half: float = 0.3) -> dict:
        """How far each bed's curve rises (``kind="min"``) or falls (``"max"``) from an
        interior extremum towards both ends, the extremum located for each bed on the
        smoothed mean of the *other* beds (never on the data that measure it: the minimum
        of noise is low).

        Γ* is searched among the Γ whose window ``Γ* ± half`` stays clear of the end windows
        ``[Γ_min, Γ_min + edge]`` and ``[Γ_max − edge, Γ_max]``.

        Returns
        -------
        dict
            Lists over the beds: ``high``/``high_err`` (end window at high Γ minus the
            extremum window, sign flipped for a maximum so that a rise towards the end is
            positive), ``low``/``low_err`` (the same at low Γ), ``gamma_star``.
        """
        if kind not in ("min", "max"):
            raise ValueError(f"kind must be 'min' or 'max', got {kind!r}")
        sgn = 1.0 if kind == "min" else -1.0
        g0, g1 = self.gamma[0], self.gamma[-1]
        idx = np.flatnonzero((self.gamma >= g0 + edge + half) & (self.gamma <= g1 - edge - half))
        if not idx.size:
            raise ValueError("the ramp is too short for its end windows and extremum window")
        B = self.y.shape[0]
        top_m, top_e = self.bed_windows(g1 - edge, g1)
        low_m, low_e = self.bed_windows(g0, g0 + edge)
        out = {"high": [], "high_err": [], "low": [], "low_err": [], "gamma_star": []}
        for b in range(B):
            others = np.delete(np.arange(B), b)
            curve = _running_mean(self.y[others].mean(axis=0), self._w)
            gs = float(self.gamma[idx[np.argmin(sgn * curve[idx])]])
            ext_m, ext_e = self.bed_windows(gs - half, gs + half)
            out["high"].append(sgn * (top_m[b] - ext_m[b]))
            out["high_err"].append(math.hypot(top_e[b], ext_e[b]))
            out["low"].append(sgn * (low_m[b] - ext_m[b]))
            out["low_err"].append(math.hypot(low_e[b], ext_e[b]))
            out["gamma_star"].append(gs)
        return out

    def synthetic(self, rng: np.random.Generator, curve: np.ndarray) -> Ramp:
        """A ramp with the same Γ grid and beds whose mean is ``curve`` (K,) and whose
        noise has this ramp's ``sigma(Γ)`` and ``g``."""
        noise = ar1(rng, self.gamma.size, self.g, self.y.shape[0]) * self.sigma
        return Ramp(self.gamma, np.asarray(curve)[None, :] + noise, self.smooth)


# ------------------------------------------------------------------------ calibration
def calibrate(estimate: Callable[[np.random.Generator, str], tuple[str, float, float]],
              nulls: Sequence[str], effect: str | None, *, reps: int = 400,
              seed: int = 0, z: float | None = None) -> dict:
    """Error rates of a verdict by Monte Carlo.

    Parameters
    ----------
    estimate : callable
        ``estimate(rng, truth) -> (verdict, theta, err)``: draws one synthetic data set of
        the named truth and runs the claim's estimator and decision on it.
    nulls : sequence of str
        Truths under which the claim is false (``agrees`` is a false positive).
    effect : str or None
        The truth with the smallest effect the paper's wording allows (None: not run).
    reps : int
        Synthetic data sets per truth.
    z : float, optional
        Standard errors of the decisions (default :func:`current_z`).

    Returns
    -------
    dict
        ``false_positive`` (largest rate of ``agrees`` over the nulls),
        ``false_positive_by_null``, ``power`` (rate of ``agrees`` under ``effect``),
        ``false_disagree`` (rate of ``disagrees`` under ``effect``), ``reps``, ``z``.
    """
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps!r}")
    z = current_z() if z is None else z
    rng = np.random.default_rng(seed)

    def rates(truth):
        with threshold(z):
            v = [estimate(rng, truth)[0] for _ in range(reps)]
        # "weaker" also says the effect is there: a false positive under a null
        return (v.count(AGREES) + v.count(WEAKER)) / reps, v.count(DISAGREES) / reps

    by_null = {t: rates(t)[0] for t in nulls}
    power, fd = rates(effect) if effect is not None else (float("nan"), float("nan"))
    return {"false_positive": max(by_null.values()) if by_null else float("nan"),
            "false_positive_by_null": by_null, "power": power, "false_disagree": fd,
            "reps": reps, "z": z}


def calibrate_threshold(estimate: Callable[[np.random.Generator, str], tuple[str, float, float]],
                        nulls: Sequence[str], effect: str, *, reps: int = 400,
                        seed: int = 0) -> dict:
    """The threshold ``z`` of a verdict and its error rates at that ``z``.

    Selection: from :data:`Z` up in steps of :data:`Z_STEP` (at most :data:`Z_CAP`), the
    first ``z`` whose false-positive rate is at most :data:`FPR_SELECT` on a selection
    sample of ``2 reps`` data sets per null. Check: the rates at that ``z`` on an independent
    sample of ``reps`` data sets per truth (:func:`calibrate`); if its false-positive rate
    is above :data:`FPR_MAX` (the selection stopped on a low fluctuation), ``z`` rises one
    more step and a new independent sample checks it, until one passes. The rates returned
    are those of the last check, never of the sample that chose ``z``.

    Returns
    -------
    dict
        :func:`calibrate`'s rates at the chosen ``z``, plus ``z_search`` (the selection
        sample's false-positive rate at each ``z`` tried) and ``z_checks`` (independent
        samples drawn).
    """
    z = Z
    search = {}
    while True:
        fp = calibrate(estimate, nulls, None, reps=2 * reps, seed=seed, z=z)["false_positive"]
        search[z] = fp
        if not fp > FPR_SELECT or z >= Z_CAP:
            break
        z = min(z + Z_STEP, Z_CAP)
    checks = 0
    while True:
        checks += 1
        out = calibrate(estimate, nulls, effect, reps=reps, seed=seed + 7919 * checks, z=z)
        if not out["false_positive"] > FPR_MAX or z >= Z_CAP:
            break
        z = min(z + Z_STEP, Z_CAP)
    out["z_search"] = search
    out["z_checks"] = checks
    return out


def fixed_series_noise(runs: Sequence[np.ndarray]) -> tuple[float, float, list[int]]:
    """Noise of a statistic over independent fixed-Γ runs: pooled standard deviation,
    mean statistical inefficiency and the run lengths (for :func:`synthetic_runs`)."""
    runs = [np.asarray(r, float) for r in runs if len(r) > 1]
    if not runs:
        return float("nan"), float("nan"), []
    sd = math.sqrt(np.mean([r.var(ddof=1) for r in runs]))
    gs = [inefficiency(r) for r in runs]
    g = float(np.nanmean(gs)) if np.any(np.isfinite(gs)) else 1.0
    return sd, g, [r.size for r in runs]


def synthetic_runs(rng: np.random.Generator, mean: float, sd: float, g: float,
                   lengths: Sequence[int]) -> list[np.ndarray]:
    """Independent AR(1) runs of the given lengths with this mean, sd and inefficiency."""
    return [mean + sd * ar1(rng, n, g)[0] for n in lengths]


def runs_mean(runs: Sequence[np.ndarray]) -> tuple[float, float]:
    """Mean over independent correlated runs (weighted by length) and its error."""
    return pooled_mean([series_mean(r) for r in runs if len(r)])
