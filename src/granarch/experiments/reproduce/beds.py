"""Statistics across beds: the bed is the unit of replication.

A bed is one independent deposition with its ramp and the fixed-Γ runs started from the end
of that ramp. Taps of one bed are correlated (and at low Γ frozen: more taps cannot make a
frozen bed forget its structure), beds are independent. So every claim's statistic is
computed *per bed* (``θ_b`` with its within-bed error ``e_b``), and the beds are combined
as independent samples:

- the estimate is the mean over the B beds, ``θ = mean(θ_b)``;
- its standard error is the larger of the between-bed error ``sd(θ_b) / √B`` and the pooled
  within-bed error ``√(Σ e_b²) / B`` (the first alone can be small by chance with few
  beds; the second alone ignores the bed effect);
- decisions use Student's t with ``B − 1`` degrees of freedom at the one-sided level
  :data:`ALPHA` (:func:`t_crit`).

The bed effect ``τ`` (the spread of the beds beyond their within-bed noise) is estimated
by moments, ``τ² = max(0, var(θ_b) − mean(e_b²))``; the calibration draws synthetic beds
with that spread, including its uncertainty (:func:`synthetic_beds`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

__all__ = [
    "ALPHA",
    "BedEstimate",
    "beds_needed",
    "combine_beds",
    "holm",
    "jackknife_beds",
    "pooled_estimate",
    "synthetic_beds",
    "t_crit",
]

#: one-sided level of every decision: a 95 % two-sided interval
ALPHA = 0.025


def t_crit(dof: int, alpha: float = ALPHA) -> float:
    """Student's t quantile ``t_{dof, 1 - alpha}`` (the normal one for ``dof`` ≥ 10^6)."""
    if not (isinstance(dof, int | np.integer) and dof >= 1):
        raise ValueError(f"dof must be a positive integer, got {dof!r}")
    if not 0 < alpha < 0.5:
        raise ValueError(f"alpha must be in (0, 0.5), got {alpha!r}")
    return float(sps.t.ppf(1.0 - alpha, dof))


@dataclass(frozen=True)
class BedEstimate:
    """A statistic combined over independent beds.

    Attributes
    ----------
    value : float
        Mean of the per-bed values.
    err : float
        Its standard error: ``max(err_between, err_within)`` (NaN with fewer than 2 beds).
    dof : int
        Degrees of freedom of the t decision, ``B − 1``.
    beds : ndarray, shape (B,)
        The per-bed values ``θ_b``.
    bed_errs : ndarray, shape (B,)
        Their within-bed standard errors ``e_b`` (NaN where not estimated).
    err_between, err_within : float
        ``sd(θ_b) / √B`` and ``√(Σ e_b²) / B``.
    tau : float
        The bed effect: the standard deviation of the beds beyond their within-bed noise.
    """

    value: float
    err: float
    dof: int
    beds: np.ndarray
    bed_errs: np.ndarray
    err_between: float
    err_within: float
    tau: float

    @property
    def n_beds(self) -> int:
        return int(self.beds.size)

    def interval(self, alpha: float = ALPHA) -> tuple[float, float]:
        """The two-sided ``1 − 2 alpha`` interval ``value ± t err`` (NaN if not finite)."""
        if self.dof < 1 or not math.isfinite(self.err):
            return float("nan"), float("nan")
        h = t_crit(self.dof, alpha) * self.err
        return self.value - h, self.value + h

    def t(self, x0: float = 0.0) -> float:
        """``(value − x0) / err``."""
        return (self.value - x0) / self.err if self.err > 0 else float("nan")

    def p_above(self, x0: float) -> float:
        """One-sided p-value of ``value > x0`` on ``dof`` degrees of freedom."""
        t = self.t(x0)
        return float(sps.t.sf(t, self.dof)) if math.isfinite(t) and self.dof >= 1 else 1.0

    def p_below(self, x0: float) -> float:
        """One-sided p-value of ``value < x0``."""
        t = self.t(x0)
        return float(sps.t.cdf(t, self.dof)) if math.isfinite(t) and self.dof >= 1 else 1.0

    def row(self) -> dict:
        """JSON-ready fields."""
        return {"value": self.value, "err": self.err, "dof": self.dof,
                "err_between": self.err_between, "err_within": self.err_within,
                "tau": self.tau, "beds": [float(x) for x in self.beds],
                "bed_errs": [float(x) for x in self.bed_errs]}


def combine_beds(values: Sequence[float], errs: Sequence[float] | None = None) -> BedEstimate:
    """Combine per-bed values (and their within-bed errors) into a :class:`BedEstimate`.

    Parameters
    ----------
    values : sequence of float, length B
        One value per independent bed (non-finite values are dropped with their errors).
    errs : sequence of float, optional
        Within-bed standard errors of the values (NaN or None: unknown, counted as 0 in the
        pooled within-bed error).
    """
    v = np.asarray(values, dtype=float).ravel()
    e = (np.full(v.shape, np.nan) if errs is None
         else np.asarray(errs, dtype=float).ravel())
    if e.shape != v.shape:
        raise ValueError(f"errs has {e.size} entries for {v.size} values")
    keep = np.isfinite(v)
    v, e = v[keep], e[keep]
    B = v.size
    if B == 0:
        nan = float("nan")
        return BedEstimate(nan, nan, 0, v, e, nan, nan, nan)
    m = float(v.mean())
    e0 = np.where(np.isfinite(e), e, 0.0)
    within = float(math.sqrt(np.sum(e0**2)) / B) if np.isfinite(e).any() else float("nan")
    if B < 2:
        return BedEstimate(m, float("nan"), 0, v, e, float("nan"), within, float("nan"))
    var = float(v.var(ddof=1))
    between = math.sqrt(var / B)
    tau = math.sqrt(max(0.0, var - float(np.mean(e0**2))))
    err = max(between, within) if math.isfinite(within) else between
    return BedEstimate(m, err, B - 1, v, e, between, within, tau)


def pooled_estimate(values: Sequence[float], errs: Sequence[float],
                    weights: Sequence[float] | None = None) -> tuple[float, float]:
    """The estimator that treats every bed as a sample of one distribution: the weighted
    mean and the within-bed errors added in quadrature, with no between-bed term.

    Kept as the negative control of the calibration tests: under a bed effect its error is
    too small and it agrees with false claims far more often than its nominal rate.
    """
    v = np.asarray(values, float)
    e = np.asarray(errs, float)
    w = np.ones_like(v) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    return float(w @ v), float(math.sqrt(np.sum(w**2 * e**2)))


def jackknife_beds(fit, beds: Sequence, within: float = float("nan")) -> BedEstimate:
    """A statistic of the pooled beds with its error from leaving one bed out at a time.

    ``fit(list_of_beds) -> float`` computes the statistic from any subset of the beds; the
    per-bed values of the result are the jackknife pseudo-values
    ``B θ(all) − (B − 1) θ(all but b)``, whose mean and ``sd/√B`` are the jackknife estimate
    and error (so a pooled fit is decided, like every other claim, on B − 1 degrees of
    freedom). ``within``, the pooled fit's own error (e.g. from its likelihood, corrected
    for correlated taps), is the floor of the error, as for every other claim.
    """
    beds = list(beds)
    B = len(beds)
    full = float(fit(beds))
    if B < 2:
        return combine_beds([full])
    loo = np.array([float(fit(beds[:b] + beds[b + 1:])) for b in range(B)])
    pseudo = B * full - (B - 1) * loo
    est = combine_beds(pseudo)
    err = max(est.err, within) if math.isfinite(within) else est.err
    return BedEstimate(full, err, est.dof, pseudo, est.bed_errs, est.err_between,
                       float(within), est.tau)


def synthetic_beds(rng: np.random.Generator, est: BedEstimate, truth: float) -> BedEstimate:
    """A synthetic :class:`BedEstimate` of the same beds whose true value is ``truth``.

    Each synthetic bed is ``truth + τ* η_b + e_b ε_b`` (η, ε standard normal), with ``e_b``
    the measured within-bed errors and ``τ*`` a draw of the bed effect *with its
    uncertainty*: the between-bed variance ``s²`` is redrawn as ``s² (B−1) / χ²_{B−1}`` (its
    scaled-inverse-χ² law given the measured one), less the within-bed part. The result
    is combined exactly as the real beds (:func:`combine_beds`).
    """
    B = est.n_beds
    if B < 2:
        raise ValueError("a calibration needs at least 2 beds")
    e = np.where(np.isfinite(est.bed_errs), est.bed_errs, 0.0)
    s2 = float(np.var(est.beds, ddof=1))
    s2_draw = s2 * (B - 1) / rng.chisquare(B - 1)
    tau2 = max(0.0, s2_draw - float(np.mean(e**2)))
    v = truth + math.sqrt(tau2) * rng.standard_normal(B) + e * rng.standard_normal(B)
    return combine_beds(v, est.bed_errs if np.isfinite(est.bed_errs).any() else None)


def holm(pvalues: Sequence[float], alpha: float = ALPHA) -> np.ndarray:
    """Holm's step-down rule: which hypotheses are rejected with family-wise error
    ``alpha`` (a boolean array in the input's order; NaN p-values are never rejected)."""
    p = np.asarray(pvalues, float)
    p = np.where(np.isfinite(p), p, 1.0)
    order = np.argsort(p, kind="stable")
    m = p.size
    rejected = np.zeros(m, bool)
    for k, i in enumerate(order):
        if p[i] <= alpha / (m - k):
            rejected[i] = True
        else:
            break
    return rejected


def beds_needed(est: BedEstimate, delta: float, power: float = 0.8, alpha: float = ALPHA,
                b_max: int = 10_000) -> int | None:
    """Beds for a t decision to see an effect ``delta`` with the given power: the smallest
    B' with ``delta / (err √(B/B')) ≥ t_{B'−1, 1−α} + t_{B'−1, power}``; None when the error
    is not known, ``b_max + 1`` when even ``b_max`` beds are not enough."""
    B = est.n_beds
    if B < 2 or not (math.isfinite(est.err) and est.err > 0 and delta > 0):
        return None
    sd = est.err * math.sqrt(B)  # the error of one bed
    for b in range(2, b_max + 1):
        if delta / (sd / math.sqrt(b)) >= t_crit(b - 1, alpha) + t_crit(b - 1, 1 - power):
            return b
    return b_max + 1
