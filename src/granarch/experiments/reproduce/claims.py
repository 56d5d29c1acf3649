"""Every claim of Secs. IV-V of the paper as a statistical test with known error rates.

Each claim is a :class:`Claim`: an effect ``theta`` with its error (or a value to compare
with a target), the smallest effect the paper's wording allows and why, a verdict from
:mod:`.verdicts`, and a Monte-Carlo estimator that reruns the same computation on
synthetic data carrying the noise measured in this run, so that the false-positive rate and
the power of the verdict are measured, not assumed. :func:`claims_table` builds them all
from a :class:`~.data.ReproData`.

Declared choices (the same for every run, fixed before looking at the data):

- End windows of the ramp: Γ in [0, 0.6] (low) and [Γ_max - 0.6, Γ_max] (high); the
  extremum window is Γ* ± 0.3, located on the other half of the beds.
- "Slight" rise/fall at high Γ (Figs. 3-4): the smallest allowed is 10 % of the measured
  drop from low Γ to the extremum.
- A difference between two states (φ, arches per disk) must be at least 10 % of the range
  of that statistic along the reversible branch.
- "≈ 3.5": within ±0.1. "Random criterion ≈ dynamic": within ±15 % for each size; "fewer",
  "over-/underestimates": by at least 15 %.
- ln n(s) "second order": concave, with a curvature that bends the curve by at least a
  factor 2 over the sizes seen (|c| (s_max - 2)^2 / 4 >= ln 2).
- Spans "discretised": at least 10 points more of the spans (span >= 0.25 d) within
  ±0.1 d of a multiple of 0.5 d than the random-walk model puts there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...analysis.randomwalk import sample_spans
from ...analysis.stats import poisson_polyfit, ratio_of_means
from .data import ReproData
from .verdicts import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    Ramp,
    Z,
    ar1,
    calibrate_threshold,
    current_z,
    decide_effect,
    decide_equivalent,
    extremum_contrast,
    extremum_shapes,
    fixed_series_noise,
    runs_mean,
    synthetic_runs,
    threshold,
)

__all__ = ["Claim", "claims_table", "fig7_table", "MIN_POWER"]

#: Below this power a verdict other than "agrees" is reported as inconclusive.
MIN_POWER = 0.8

LOW, HIGH = 0.71, 4.99
EDGE, HALF = 0.6, 0.3
SLIGHT = 0.10
STATIC_TOL = 0.15


@dataclass
class Claim:
    """One claim of the paper, measured and decided.

    ``theta``/``err``: the effect (or value, for an equivalence) and its standard error;
    ``delta``: the smallest effect the wording allows (``target``/``tol`` for an
    equivalence); ``estimate(rng, truth) -> (verdict, theta, err)`` reruns the estimator on
    synthetic data of the named truth (``nulls``: the claim is false; ``effect``: the
    smallest allowed effect); ``redecide()`` decides the measured data again under the ``z``
    in force (:func:`.verdicts.threshold`); ``z``: the standard errors the verdict required.
    """

    id: str
    claim: str
    paper: str
    measured: str
    theta: float = float("nan")
    err: float = float("nan")
    delta: float = float("nan")
    delta_why: str = ""
    verdict: str = INCONCLUSIVE
    source: str = ""
    estimate: Callable | None = None
    nulls: tuple[str, ...] = ()
    effect: str = ""
    calibration: dict = field(default_factory=dict)
    note: str = ""
    redecide: Callable[[], str] | None = None
    z: float = Z

    def calibrate(self, reps: int = 400, seed: int = 0) -> dict:
        """Choose the threshold and measure this verdict's error rates (see
        :func:`.verdicts.calibrate_threshold`), decide again if the threshold rose, and
        apply the power rule: an ``inconclusive`` from a run with power below
        :data:`MIN_POWER` says so; a ``disagrees`` is kept only if it is rare (<= 5 %) when
        the smallest allowed effect is true, else it becomes ``inconclusive``."""
        if self.estimate is None:
            self.calibration = {}
            return {}
        self.calibration = calibrate_threshold(self.estimate, self.nulls, self.effect,
                                               reps=reps, seed=seed)
        self.z = self.calibration["z"]
        if self.z != Z:
            if self.redecide is None:
                raise RuntimeError(f"claim {self.id}: the threshold rose to z = {self.z:g} "
                                   "but the claim cannot decide its data again")
            with threshold(self.z):
                self.verdict = self.redecide()
        p = self.calibration["power"]
        if self.verdict == DISAGREES and self.calibration["false_disagree"] > 0.05:
            self.note = (f"the estimate disagrees, but this run says 'disagrees' "
                         f"{self.calibration['false_disagree']:.0%} of the time when the "
                         f"smallest allowed effect is true (power {p:.2f})")
            self.verdict = INCONCLUSIVE
        elif self.verdict == INCONCLUSIVE and p < MIN_POWER:
            self.note = f"this run has power {p:.2f} to see the smallest allowed effect"
        return self.calibration

    def row(self) -> dict:
        c = self.calibration
        return {"id": self.id, "claim": self.claim, "paper": self.paper,
                "measured": self.measured, "value": self.theta, "err": self.err,
                "smallest_effect": self.delta, "smallest_effect_why": self.delta_why,
                "verdict": self.verdict, "note": self.note, "source": self.source,
                "false_positive": c.get("false_positive", float("nan")),
                "false_positive_by_null": c.get("false_positive_by_null", {}),
                "power": c.get("power", float("nan")),
                "false_disagree": c.get("false_disagree", float("nan")),
                "z": self.z, "z_search": {f"{k:g}": v for k, v in c.get("z_search", {}).items()},
                "z_checks": c.get("z_checks", 0),
                "calibration_reps": c.get("reps", 0)}


def _fmt(v: float, e: float | None = None, digits: int = 3) -> str:
    """``v ± e`` with the error to 2 significant digits and the value to the same decimal
    place; never "-0"."""
    if v is None or not math.isfinite(v):
        return "n/a"
    if e is None or not math.isfinite(e) or e <= 0:
        s = f"{v:.{digits}g}"
        return s[1:] if s.startswith("-") and float(s) == 0 else s
    dec = max(0, 1 - int(math.floor(math.log10(e))))
    sv = f"{v:.{dec}f}"
    if float(sv) == 0:
        sv = sv.lstrip("-")
    return f"{sv} ± {e:.{dec}f}"


def _missing(cid: str, claim: str, paper: str, why: str) -> Claim:
    return Claim(cid, claim, paper, f"not measured: {why}", verdict=INCONCLUSIVE,
                 note=why)


# ------------------------------------------------------------------ ramp-based claims
def _ramp_claim(cid: str, claim: str, paper: str, ramps: dict[str, Ramp],
                stat: Callable[[dict[str, Ramp]], tuple[str, float, float]],
                curves: dict[str, dict[str, np.ndarray]], nulls: tuple[str, ...],
                effect: str, **kw) -> Claim:
    """A claim computed from ramps; ``curves[truth][name]`` gives the synthetic mean curve
    of each ramp under each truth."""
    verdict, theta, err = stat(ramps)

    def estimate(rng, truth):
        syn = {k: r.synthetic(rng, curves[truth][k]) for k, r in ramps.items()}
        return stat(syn)

    return Claim(cid, claim, paper, "", theta=theta, err=err, verdict=verdict,
                 estimate=estimate, nulls=nulls, effect=effect,
                 redecide=lambda: stat(ramps)[0], **kw)


def _range(r: Ramp) -> float:
    c = r.mean_curve
    return float(c.max() - c.min())


def _extremum_claim(cid, claim, paper, ramp: Ramp, kind: str) -> Claim:
    info = extremum_contrast(ramp, kind, edge=EDGE, half=HALF)
    delta = SLIGHT * abs(info["low"])

    def stat(R):
        i = extremum_contrast(R["y"], kind, edge=EDGE, half=HALF)
        z = current_z()
        if i["low"] < -z * i["low_err"]:
            v = DISAGREES  # no fall from low Γ at all
        elif i["high"] > z * i["high_err"] and i["low"] > z * i["low_err"]:
            v = AGREES
        else:
            v = decide_effect(i["high"], i["high_err"], delta)
            v = INCONCLUSIVE if v == AGREES else v
        return v, i["high"], i["high_err"]

    shapes = extremum_shapes(ramp, kind, delta, edge=EDGE, half=HALF)
    curves = {k: {"y": v} for k, v in shapes.items()}
    word, back = ("minimum", "rise") if kind == "min" else ("maximum", "fall")
    g1 = ramp.gamma[-1]
    c = _ramp_claim(cid, claim, paper, {"y": ramp}, stat, curves, ("flat", "falls_then_flat"),
                    "smallest_rise", delta=delta,
                    delta_why=f"a 'slight' {back}: {SLIGHT:.0%} of the measured change from "
                              f"low Γ to the {word} ({_fmt(abs(info['low']))})",
                    source=f"reversible branch, {ramp.y.shape[0]} beds")
    c.measured = (f"{word} near Γ* = {info['gamma_star']:.2f} (located on the other beds); "
                  f"{back} from there to Γ ∈ [{g1 - EDGE:.2f}, {g1:.2f}]: "
                  f"{_fmt(info['high'], info['high_err'])}; change from Γ ∈ [0, {EDGE}]: "
                  f"{_fmt(info['low'], info['low_err'])}")
    return c


def _shifted(curve: np.ndarray, gamma: np.ndarray, lo: float, hi: float,
             target: float) -> np.ndarray:
    m = (gamma >= lo - 1e-9) & (gamma <= hi + 1e-9)
    return curve + (target - curve[m].mean())


def _z_support_low(ramp: Ramp) -> Claim:
    target, tol = 3.5, 0.1

    def stat(R):
        m, e, _ = R["y"].window(0.0, EDGE)
        return decide_equivalent(m, e, target, tol), m, e

    f = ramp.mean_curve
    curves = {name: {"y": _shifted(f, ramp.gamma, 0.0, EDGE, t)}
              for name, t in (("below", target - tol), ("above", target + tol),
                              ("at_3.5", target))}
    c = _ramp_claim("z_support_low", "⟨z⟩_support ≈ 3.5 at very low Γ (Eq. 1)",
                    "≈ 3.5 at very low tapping amplitude, 4 being the 2D maximum (Sec. IV)",
                    {"y": ramp}, stat, curves, ("below", "above"), "at_3.5", delta=tol,
                    delta_why="'≈ 3.5' read as 3.5 ± 0.1",
                    source=f"reversible branch, Γ ∈ [0, {EDGE}], {ramp.y.shape[0]} beds")
    c.measured = f"{_fmt(c.theta, c.err)} by Eq. (1) over Γ ∈ [0, {EDGE}]"
    return c


def _branch_claims(irr: Ramp, rev: Ramp, key_range: float) -> list[Claim]:
    delta = SLIGHT * key_range
    f_irr = np.interp(rev.gamma, irr.gamma, irr.mean_curve)
    out = []

    def gap(R, lo, hi):
        a, ea, _ = R["rev"].window(lo, hi)
        b, eb, _ = R["irr"].window(lo, hi)
        return a - b, math.hypot(ea, eb)

    def below(R):
        d, e = gap(R, 0.0, 1.5)
        return decide_effect(d, e, delta), d, e

    curves = {name: {"irr": irr.mean_curve, "rev": f_irr + s}
              for name, s in (("same", 0.0), ("smallest", delta))}
    c = _ramp_claim("irreversible_below", "the irreversible branch lies below the reversible "
                    "one at low Γ (φ)", "Fig. 3(b) inset: the first ramp is the lower curve "
                    "below Γ_0", {"irr": irr, "rev": rev}, below, curves, ("same",),
                    "smallest", delta=delta, delta_why=f"{SLIGHT:.0%} of the range of φ along "
                    "the reversible branch", source="both branches, Γ ∈ [0, 1.5]")
    c.measured = f"φ(reversible) − φ(irreversible) over Γ ∈ [0, 1.5]: {_fmt(c.theta, c.err)}"
    out.append(c)

    tol = delta

    def merge(R):
        d, e = gap(R, 4.0, rev.gamma[-1])
        return decide_equivalent(d, e, 0.0, tol), d, e

    curves = {name: {"irr": irr.mean_curve, "rev": f_irr + s}
              for name, s in (("apart_up", tol), ("apart_down", -tol), ("merged", 0.0))}
    c = _ramp_claim("branches_merge", "above Γ_0 the two branches coincide (φ)",
                    "Fig. 3(b) inset and Sec. IV: the ramps do not match only below Γ_0",
                    {"irr": irr, "rev": rev}, merge, curves, ("apart_up", "apart_down"),
                    "merged", delta=tol, delta_why=f"within {SLIGHT:.0%} of the range of φ",
                    source=f"both branches, Γ ∈ [4, {rev.gamma[-1]:.2f}]")
    c.measured = (f"φ(reversible) − φ(irreversible) over Γ ∈ [4, {rev.gamma[-1]:.2f}]: "
                  f"{_fmt(c.theta, c.err)}")
    out.append(c)
    return out


def _zs_vs_z(z: Ramp, zs: Ramp) -> list[Claim]:
    out = []
    edges = np.arange(0.0, z.gamma[-1] + 1e-9, EDGE)
    wins = [(a, min(a + EDGE, z.gamma[-1])) for a in edges if a < z.gamma[-1] - 1e-9]
    # only windows that hold taps (a coarse ramp leaves some empty)
    wins = [(lo, hi) for lo, hi in wins
            if np.any((z.gamma >= lo - 1e-9) & (z.gamma <= hi + 1e-9))]
    if not wins:
        raise ValueError("no Γ window holds a tap")
    gap_curve = z.mean_curve - zs.mean_curve

    def gaps(R):
        vals = []
        for lo, hi in wins:
            a, ea, _ = R["z"].window(lo, hi)
            b, eb, _ = R["zs"].window(lo, hi)
            vals.append((a - b, math.hypot(ea, eb)))
        return vals

    g0 = gaps({"z": z, "zs": zs})
    mean_gap = float(np.mean([v for v, _ in g0]))
    delta = SLIGHT * abs(mean_gap) if mean_gap else 0.1

    def below(R):
        vals = gaps(R)
        j = int(np.argmin([v for v, _ in vals]))
        return decide_effect(vals[j][0], vals[j][1], delta), vals[j][0], vals[j][1]

    def win_min(curve):
        return min(curve[(z.gamma >= lo - 1e-9) & (z.gamma <= hi + 1e-9)].mean()
                   for lo, hi in wins)

    base = gap_curve - win_min(gap_curve)
    curves = {"touching": {"z": z.mean_curve, "zs": z.mean_curve - base},
              "smallest": {"z": z.mean_curve, "zs": z.mean_curve - base - delta}}
    c = _ramp_claim("zs_below_z", "⟨z⟩_support runs below ⟨z⟩ at every Γ",
                    "Fig. 3(a): the support number (solid) lies below the coordination "
                    "number (dashed)", {"z": z, "zs": zs}, below, curves, ("touching",),
                    "smallest", delta=delta, delta_why=f"{SLIGHT:.0%} of the mean gap",
                    source=f"reversible branch, {len(wins)} windows of {EDGE} in Γ")
    c.measured = (f"smallest gap ⟨z⟩ − ⟨z⟩_support(Eq. 1) over the windows: "
                  f"{_fmt(c.theta, c.err)}; mean gap {_fmt(mean_gap)}")
    out.append(c)

    iz = extremum_contrast(z, "min", edge=EDGE, half=HALF)
    izs = extremum_contrast(zs, "min", edge=EDGE, half=HALF)
    delta2 = SLIGHT * abs(iz["low"])

    def narrower(R):
        a = extremum_contrast(R["z"], "min", edge=EDGE, half=HALF)
        b = extremum_contrast(R["zs"], "min", edge=EDGE, half=HALF)
        d, e = a["low"] - b["low"], math.hypot(a["low_err"], b["low_err"])
        return decide_effect(d, e, delta2), d, e

    fz = zs.mean_curve
    ce = float(np.interp(izs["gamma_star"], zs.gamma, fz))

    def scaled(drop):
        k = drop / izs["low"] if izs["low"] else 1.0
        return ce + (fz - ce) * k

    curves = {"same": {"z": z.mean_curve, "zs": scaled(iz["low"])},
              "smallest": {"z": z.mean_curve, "zs": scaled(iz["low"] - delta2)}}
    c = _ramp_claim("zs_narrower", "⟨z⟩_support varies over a narrower range than ⟨z⟩",
                    "Fig. 3(a)", {"z": z, "zs": zs}, narrower, curves, ("same",), "smallest",
                    delta=delta2, delta_why=f"{SLIGHT:.0%} of the fall of ⟨z⟩",
                    source="reversible branch")
    c.measured = (f"fall from Γ ∈ [0, {EDGE}] to the minimum: ⟨z⟩ {_fmt(iz['low'], iz['low_err'])}"
                  f", ⟨z⟩_support {_fmt(izs['low'], izs['low_err'])}; difference "
                  f"{_fmt(c.theta, c.err)}")
    out.append(c)
    return out


# ------------------------------------------------------------------ fixed-Γ claims
def _contrast_claim(cid, claim, paper, a_runs, b_runs, delta, delta_why, what,
                    src: str = "fixed-Γ runs") -> Claim:
    """``mean(a) - mean(b) > 0`` over independent correlated runs."""
    sa, ga, la = fixed_series_noise(a_runs)
    sb, gb, lb = fixed_series_noise(b_runs)
    ma, ea = runs_mean(a_runs)
    mb, eb = runs_mean(b_runs)
    d, e = ma - mb, math.hypot(ea, eb)

    def estimate(rng, truth):
        shift = 0.0 if truth == "equal" else delta
        A = synthetic_runs(rng, shift, sa, ga, la)
        B = synthetic_runs(rng, 0.0, sb, gb, lb)
        (x, ex), (y, ey) = runs_mean(A), runs_mean(B)
        th, er = x - y, math.hypot(ex, ey)
        return decide_effect(th, er, delta), th, er

    ok = len(la) > 0 and len(lb) > 0 and math.isfinite(e)
    return Claim(cid, claim, paper, f"{what[0]} {_fmt(ma, ea)} vs {what[1]} {_fmt(mb, eb)}; "
                 f"difference {_fmt(d, e)}", theta=d, err=e, delta=delta, delta_why=delta_why,
                 verdict=decide_effect(d, e, delta), estimate=estimate if ok else None,
                 nulls=("equal",), effect="smallest", redecide=lambda: decide_effect(d, e, delta),
                 source=f"{src}: {len(la)} and {len(lb)} independent series, "
                        f"g = {ga:.1f} and {gb:.1f}")


def _ratio_claim(cid, claim, paper, a_runs, b_runs, *, r0: float, sign: int, delta: float,
                 delta_why: str, what: str, kind: str = "effect",
                 src: str = "fixed-Γ configurations") -> Claim:
    """``sign (r - r0) > 0`` (effect) or ``r ≈ r0 ± delta`` (equivalence), with
    ``r = sum a / sum b`` over paired per-configuration series of independent runs."""
    r, e = ratio_of_means(a_runs, b_runs)
    sb, gb, lb = fixed_series_noise(b_runs)
    mb = float(np.mean(np.concatenate(b_runs))) if lb else float("nan")
    u = [np.asarray(a, float) - r * np.asarray(b, float) for a, b in zip(a_runs, b_runs,
                                                                         strict=True)]
    su, gu, _ = fixed_series_noise(u)

    def decide(rr, ee):
        if kind == "equivalent":
            return decide_equivalent(rr, ee, r0, delta)
        return decide_effect(sign * (rr - r0), ee, delta)

    truths = ({"below": r0 - delta, "above": r0 + delta, "equal": r0} if kind == "equivalent"
              else {"none": r0, "smallest": r0 + sign * delta})

    def estimate(rng, truth):
        rt = truths[truth]
        B = [np.clip(mb + sb * ar1(rng, n, gb)[0], 0.0, None) for n in lb]
        A = [rt * b + su * ar1(rng, n, gu)[0] for b, n in zip(B, lb, strict=True)]
        rr, ee = ratio_of_means(A, B)
        return decide(rr, ee), rr, ee

    ok = bool(lb) and math.isfinite(e) and mb > 0
    theta = r if kind == "equivalent" else sign * (r - r0)
    nulls = ("below", "above") if kind == "equivalent" else ("none",)
    effect = "equal" if kind == "equivalent" else "smallest"
    return Claim(cid, claim, paper, f"{what} {_fmt(r, e)}", theta=theta, err=e, delta=delta,
                 delta_why=delta_why, verdict=decide(r, e) if ok else INCONCLUSIVE,
                 estimate=estimate if ok else None, nulls=nulls, effect=effect,
                 redecide=lambda: decide(r, e),
                 source=f"{src}, {len(lb)} independent series, g = {gb:.1f}")


def _curvature_claim(g: float, cs) -> Claim:
    """ln n(s) concave-quadratic in s (s >= 2): Poisson fit, error by block jackknife over
    configurations (blocks longer than the correlation of consecutive taps)."""
    dyn = cs.ns["dynamic"]
    tot = sum(a.sum(axis=0) for a in dyn)
    sizes = np.arange(1, tot.size + 1)
    seen = np.flatnonzero((tot > 0) & (sizes >= 2))
    cid = f"ns_concave_{g:g}"
    claim = f"ln n(s) is a 2nd-order polynomial in s (concave) at Γ = {g:g}"
    paper = "Fig. 5: the lines are fits of a second-order polynomial; not the 3D power law"
    if seen.size < 4:
        return _missing(cid, claim, paper, f"only {seen.size} arch sizes seen")
    smax = int(sizes[seen[-1]])
    s = np.arange(2, smax + 1)
    delta = 4 * math.log(2) / (smax - 2) ** 2
    tot_arch = [a[:, 1:].sum(axis=1) for a in dyn]
    _, g_n, _ = fixed_series_noise(tot_arch)
    # blocks longer than the correlation of consecutive taps; at most ~10 per run
    block = max(int(math.ceil(2 * g_n)) if math.isfinite(g_n) else 5, 5,
                int(math.ceil(max(len(a) for a in dyn) / 10)))

    def fit(runs):
        # the runs share one n(s) width K >= smax (ConfStats), so no padding is needed
        counts = sum(a.sum(axis=0) for a in runs)[1:smax]
        M = sum(len(a) for a in runs)
        return poisson_polyfit(s, counts, 2, exposure=M)["coef"][0]

    def jackknife(runs):
        blocks = []
        for r, a in enumerate(runs):
            for b0 in range(0, len(a), block):
                blocks.append((r, b0))
        full = fit(runs)
        if len(blocks) < 3:
            return full, float("nan")
        vals = []
        for r, b0 in blocks:
            rr = [np.delete(a, np.s_[b0:b0 + block], axis=0) if i == r else a
                  for i, a in enumerate(runs)]
            vals.append(fit(rr))
        vals = np.asarray(vals)
        nb = len(vals)
        return full, float(math.sqrt((nb - 1) / nb * np.sum((vals - vals.mean()) ** 2)))

    c2, e2 = jackknife(dyn)
    theta = -c2
    lin = poisson_polyfit(s, tot[1:smax], 1, exposure=sum(len(a) for a in dyn))
    mean_counts = tot[1:smax] / sum(len(a) for a in dyn)
    lengths = [len(a) for a in dyn]
    n_tot = float(mean_counts.sum())

    def shape(truth):
        if truth == "exponential":
            mu = np.exp(np.polyval(lin["coef"], s))
        elif truth == "power_law":
            mu = 1.0 / s.astype(float)
        else:  # the smallest allowed concave curvature on the measured straight line
            mu = np.exp(np.polyval(lin["coef"], s) - delta * (s - s.mean()) ** 2)
        return mu * n_tot / mu.sum()

    def estimate(rng, truth):
        mu = shape(truth)
        runs = []
        rep = max(int(round(g_n)), 1) if math.isfinite(g_n) else 1
        for n in lengths:
            k = int(math.ceil(n / rep))
            draws = rng.poisson(mu, size=(k, mu.size))
            a = np.repeat(draws, rep, axis=0)[:n]
            runs.append(np.hstack([np.zeros((n, 1)), a]))
        cc, ee = jackknife(runs)
        return decide_effect(-cc, ee, delta), -cc, ee

    return Claim(cid, claim, paper, f"curvature c of ln n = c s² + b s + a over s = 2..{smax}: "
                 f"{_fmt(c2, e2)} (concave when c < 0)", theta=theta, err=e2, delta=delta,
                 delta_why=f"bends the curve by a factor 2 over s = 2..{smax}: |c| ≥ "
                 f"{delta:.3f}", verdict=decide_effect(theta, e2, delta), estimate=estimate,
                 nulls=("exponential", "power_law"), effect="smallest",
                 redecide=lambda: decide_effect(theta, e2, delta),
                 source=f"{cs.source}: {sum(lengths)} configurations in {len(lengths)} "
                        f"series, Poisson fit, block jackknife (blocks of {block} taps)")


def _spans_claim(g: float, cs, *, band: float = 0.1, seed: int = 0) -> Claim:
    cid = f"spans_discrete_{g:g}"
    claim = f"arch spans are peaked at lattice values at Γ = {g:g}, unlike the random walk"
    paper = "Fig. 6: discretised extensions (and characteristic peaks at high Γ); the " \
            "random-walk model is smooth"
    a_runs, b_runs, counts = [], [], {2: 0, 3: 0, 4: 0}

    def near(x):
        return np.abs(x / 0.5 - np.round(x / 0.5)) * 0.5 <= band

    for run in cs.spans:
        a, b = [], []
        for size, span in run:
            m = (size >= 2) & (size <= 4) & (span >= 0.25)
            a.append(int(near(span[m]).sum()))
            b.append(int(m.sum()))
            for k in counts:
                counts[k] += int(((size == k) & (span >= 0.25)).sum())
        a_runs.append(np.asarray(a, float))
        b_runs.append(np.asarray(b, float))
    total = sum(counts.values())
    if total < 20:
        return _missing(cid, claim, paper, f"only {total} arches of 2-4 disks")
    fm = 0.0
    for k, nk in counts.items():
        if nk:
            sp = np.abs(sample_spans(k, 50_000, seed=seed + k))
            sp = sp[sp >= 0.25]
            fm += nk / total * float(near(sp).mean())
    c = _ratio_claim(cid, claim, paper, a_runs, b_runs, r0=fm, sign=+1, delta=0.10,
                     delta_why="10 points more of the spans on lattice values than the model",
                     src=cs.source,
                     what=f"fraction of spans (≥ 0.25 d, s = 2-4) within ±{band} d of a "
                          f"multiple of 0.5 d, against {fm:.3f} for the random walk:")
    return c


def _smax_claim(cs) -> Claim:
    runs = []
    for a in cs.ns["dynamic"]:
        nz = a[:, 1:] > 0
        runs.append(np.where(nz.any(axis=1), nz.shape[1] - np.argmax(nz[:, ::-1], axis=1),
                             0).astype(float) + 1.0)
    target, tol = 6.0, 1.0
    m, e = runs_mean(runs)
    sd, gg, lengths = fixed_series_noise(runs)

    def estimate(rng, truth):
        mu = {"below": target - tol, "above": target + tol, "at_6": target}[truth]
        syn = synthetic_runs(rng, mu, sd, gg, lengths)
        mm, ee = runs_mean(syn)
        return decide_equivalent(mm, ee, target, tol), mm, ee

    ok = bool(lengths) and math.isfinite(e)
    return Claim("largest_arch_4.99", "at Γ = 4.99 the largest arch of a configuration has "
                 "about 6 disks", "Fig. 2(b): 'larger arches consisting of up to six disks'",
                 f"mean size of the largest arch per configuration {_fmt(m, e)}", theta=m,
                 err=e, delta=tol, delta_why="'up to six' read as 6 ± 1",
                 verdict=decide_equivalent(m, e, target, tol) if ok else INCONCLUSIVE,
                 estimate=estimate if ok else None, nulls=("below", "above"), effect="at_6",
                 redecide=lambda: decide_equivalent(m, e, target, tol),
                 source=f"{cs.source}, {len(lengths)} independent series, g = {gg:.1f}")


# ------------------------------------------------------------------ the table
def fig7_table(data: ReproData, s_values=range(2, 7)) -> list[dict]:
    """Fig. 7 size by size: for each Γ, static criterion and s, the ratio of arches found
    to true (dynamic) arches per configuration, with its error (runs independent,
    consecutive taps correlated)."""
    rows = []
    for g, cs in sorted(data.confs.items()):
        for crit in ("random", "lowest"):
            for s in list(s_values) + ["≥2", "≥3"]:
                if isinstance(s, str):
                    lo = int(s[1:])
                    a, b = cs.count(crit, lo), cs.count("dynamic", lo)
                else:
                    a, b = cs.count(crit, s, s), cs.count("dynamic", s, s)
                nd = float(sum(x.sum() for x in b)) / max(sum(len(x) for x in b), 1)
                nc = float(sum(x.sum() for x in a)) / max(sum(len(x) for x in a), 1)
                r, e = ratio_of_means(a, b) if nd > 0 else (float("nan"), float("nan"))
                rows.append({"gamma": g, "criterion": crit, "s": str(s), "n_dynamic": nd,
                             "n_static": nc, "ratio": r, "ratio_err": e,
                             "over_or_under": decide_effect(abs(r - 1), e, STATIC_TOL)
                             if math.isfinite(r) else INCONCLUSIVE,
                             "n_configurations": sum(len(x) for x in b)})
    return rows


def claims_table(data: ReproData, *, calibrate_reps: int = 400, seed: int = 0) -> list[Claim]:
    """Every claim, measured, decided and calibrated (``calibrate_reps = 0``: not
    calibrated)."""
    out: list[Claim] = []

    def add(cid: str, build: Callable[[], Claim | list[Claim]]) -> None:
        # a claim whose data are too few for its estimator is reported, not fatal
        try:
            got = build()
        except (ValueError, ZeroDivisionError, IndexError, FloatingPointError) as exc:
            got = _missing(cid, cid, "", f"too few data ({exc})")
        out.extend(got if isinstance(got, list) else [got])

    rev = data.ramps.get("reversible", {})
    irr = data.ramps.get("irreversible", {})
    no_ramp = "no pair of finished ramps on the same schedule"
    extrema = (
        ("phi_minimum", "phi_bulk", "min", "φ decreases, has a minimum and rises slightly at "
         "high Γ", "Fig. 3(b) and Sec. IV"),
        ("z_minimum", "z_mean", "min", "⟨z⟩ decreases, has a minimum and rises slightly at "
         "high Γ", "Fig. 3(a): same trend as φ"),
        ("z_support_minimum", "z_support_eq1", "min", "⟨z⟩_support decreases with Γ except "
         "at very high Γ", "Fig. 3(a) and Sec. VI"),
        ("arches_peak", "arches_per_disk", "max", "arches per disk increase, peak and fall "
         "slightly at high Γ", "Fig. 4"),
    )
    if rev:
        add("z_support_low", lambda: _z_support_low(rev["z_support_eq1"]))
        add("zs_below_z", lambda: _zs_vs_z(rev["z_mean"], rev["z_support_eq1"]))
        for cid, key, kind, claim, paper in extrema:
            add(cid, lambda cid=cid, key=key, kind=kind, claim=claim, paper=paper:
                _extremum_claim(cid, claim, paper, rev[key], kind))
    else:
        for cid in ("z_support_low", "zs_below_z", "zs_narrower") + tuple(e[0] for e in extrema):
            out.append(_missing(cid, cid, "Figs. 3-4", no_ramp))
    if rev and irr:
        add("irreversible_below", lambda: _branch_claims(irr["phi_bulk"], rev["phi_bulk"],
                                                         _range(rev["phi_bulk"])))
    else:
        for cid in ("irreversible_below", "branches_merge"):
            out.append(_missing(cid, cid, "Fig. 3(b) inset", no_ramp))

    fl, fh = data.fixed.get(LOW), data.fixed.get(HIGH)
    if fl and fh:
        rng_phi = _range(rev["phi_bulk"]) if rev else float("nan")
        rng_a = _range(rev["arches_per_disk"]) if rev else float("nan")
        d_phi = SLIGHT * rng_phi if math.isfinite(rng_phi) and rng_phi > 0 else 0.01
        d_a = SLIGHT * rng_a if math.isfinite(rng_a) and rng_a > 0 else 0.005
        src_l = fl.get("source", "fixed-Γ runs")
        src_h = fh.get("source", "fixed-Γ runs")
        add("phi_dense_vs_loose", lambda: _contrast_claim(
            "phi_dense_vs_loose", "Γ = 0.71 is a high-density state, Γ = 4.99 a low-density "
            "one", "Sec. IV", fl["phi_bulk"], fh["phi_bulk"], d_phi,
            f"{SLIGHT:.0%} of the range of φ along the reversible branch",
            ("φ(0.71)", "φ(4.99)"), src=f"{src_l}; {src_h}"))
        add("more_arches_loose", lambda: _contrast_claim(
            "more_arches_loose", "more arches per disk at Γ = 4.99 than at 0.71",
            "Fig. 2 and Sec. IV", fh["arches_per_disk"], fl["arches_per_disk"], d_a,
            f"{SLIGHT:.0%} of the range of arches per disk along the reversible branch",
            ("arches per disk at 4.99", "at 0.71"), src=f"{src_h}; {src_l}"))
    else:
        for cid in ("phi_dense_vs_loose", "more_arches_loose"):
            out.append(_missing(cid, cid, "Sec. IV", "no fixed-Γ runs at 0.71 and 4.99"))

    cl, ch = data.confs.get(LOW), data.confs.get(HIGH)
    if cl and ch:
        def large():
            n = cl.n_disks
            big_h = [x / n for x in ch.count("dynamic", 3)]
            big_l = [x / n for x in cl.count("dynamic", 3)]
            mh = float(np.mean(np.concatenate(big_h)))
            return _contrast_claim(
                "large_arches_loose", "more large arches (s ≥ 3) at Γ = 4.99, more small "
                "ones at 0.71", "Fig. 5", big_h, big_l, SLIGHT * mh if mh > 0 else 0.001,
                f"{SLIGHT:.0%} of the value at 4.99", ("arches with s ≥ 3 per disk at 4.99",
                                                       "at 0.71"),
                src=f"{ch.source}; {cl.source}")
        add("large_arches_loose", large)
    if cl:
        add("two_disk_majority_0.71", lambda: _ratio_claim(
            "two_disk_majority_0.71", "at Γ = 0.71 most arches have 2 disks (a few 3)",
            "Fig. 2(a): 'most arches consist of only two particles'",
            cl.count("dynamic", 2, 2), cl.count("dynamic", 2), r0=0.5, sign=+1, delta=0.1,
            delta_why="'most': at least 60 % for the power", what="fraction of arches with "
            "s = 2:", src=cl.source))
    if ch:
        add("largest_arch_4.99", lambda: _smax_claim(ch))
    for g, cs in ((LOW, cl), (HIGH, ch)):
        if cs:
            add(f"ns_concave_{g:g}", lambda g=g, cs=cs: _curvature_claim(g, cs))
            add(f"spans_discrete_{g:g}", lambda g=g, cs=cs: _spans_claim(g, cs, seed=seed))
        else:
            out.append(_missing(f"ns_concave_{g:g}", f"ln n(s) quadratic at Γ = {g:g}",
                                "Fig. 5", f"no configurations at Γ = {g:g}"))
    if ch:
        add("random_matches_4.99", lambda: _ratio_claim(
            "random_matches_4.99", "the random criterion identifies arches well at Γ = 4.99",
            "Fig. 7: random ≈ dynamic n(s)", ch.count("random", 2), ch.count("dynamic", 2),
            r0=1.0, sign=+1, delta=STATIC_TOL, kind="equivalent",
            delta_why=f"±{STATIC_TOL:.0%}; size by size in the Fig. 7 table",
            what="arches (s ≥ 2) found / true:", src=ch.source))
        add("lowest_fewer_4.99", lambda: _ratio_claim(
            "lowest_fewer_4.99", "the lowest criterion detects fewer arches at Γ = 4.99",
            "Fig. 7: lowest < dynamic", ch.count("lowest", 2), ch.count("dynamic", 2),
            r0=1.0, sign=-1, delta=STATIC_TOL, delta_why=f"at least {STATIC_TOL:.0%} fewer",
            what="arches (s ≥ 2) found / true:", src=ch.source))
    if cl:
        add("random_over_0.71", lambda: _ratio_claim(
            "random_over_0.71", "at Γ = 0.71 the random criterion overestimates arches "
            "beyond s = 2", "Fig. 7 inset", cl.count("random", 3), cl.count("dynamic", 3),
            r0=1.0, sign=+1, delta=STATIC_TOL, delta_why=f"by at least {STATIC_TOL:.0%}",
            what="arches (s ≥ 3) found / true:", src=cl.source))
        add("lowest_under_0.71", lambda: _ratio_claim(
            "lowest_under_0.71", "at Γ = 0.71 the lowest criterion underestimates arches "
            "beyond s = 2", "Fig. 7 inset", cl.count("lowest", 3), cl.count("dynamic", 3),
            r0=1.0, sign=-1, delta=STATIC_TOL, delta_why=f"by at least {STATIC_TOL:.0%}",
            what="arches (s ≥ 3) found / true:", src=cl.source))
    if calibrate_reps:
        for k, c in enumerate(out):
            c.calibrate(calibrate_reps, seed=seed + k)
    return out
