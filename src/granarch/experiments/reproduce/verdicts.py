"""Verdicts that can fail, the ramp's window statistics, and Monte-Carlo error rates.

The reproduction decides across beds (:mod:`.beds`) with :func:`decide_bed_effect` and
:func:`decide_bed_equivalent`, from the 95 % interval of a combined estimate: agrees,
:data:`WEAKER` (present, and significantly below the smallest effect the paper's wording
allows), disagrees, inconclusive. :func:`decide_effect` and :func:`decide_equivalent` are
the same decisions on a value and a standard error with ``z`` standard errors
(:data:`Z`, or the one in force: :func:`threshold`, :func:`current_z`);
:func:`calibrate` measures the error rates of any estimator by Monte Carlo;
:func:`poisson_ratio_interval` is the exact interval of a ratio of counts.

:class:`Ramp` holds one statistic along one branch of the Γ ramp, one row per bed: each
bed's window means with errors from its own taps (:meth:`Ramp.bed_windows`), the check of
that noise model (:meth:`Ramp.window_check`) and each bed's extremum located on the other
beds (:meth:`Ramp.extremum_by_bed`). AR(1) series (:func:`ar1`) make synthetic taps.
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
    "current_z",
    "decide_effect",
    "decide_equivalent",
    "runs_mean",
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


def runs_mean(runs: Sequence[np.ndarray]) -> tuple[float, float]:
    """Mean over independent correlated runs (weighted by length) and its error."""
    return pooled_mean([series_mean(r) for r in runs if len(r)])
