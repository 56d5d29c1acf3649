"""Every claim of Secs. IV-V of the paper as a statistical test across independent beds.

Each claim's statistic is computed *per bed* (a bed: one deposition, its ramp and the
fixed-Γ runs started from the end of that ramp), then combined across the B beds
(:func:`.beds.combine_beds`: the mean, an error that is the larger of the between-bed and
the pooled within-bed error, Student's t on B − 1 degrees of freedom). The verdicts are
:mod:`.verdicts`' (agrees / weaker than the paper's wording / disagrees / inconclusive, or
an "≈" decision), their false-positive rate and power are measured by Monte Carlo on
synthetic beds that carry the bed effect measured in this run (:func:`calibrate_claim`), and
Holm's rule over the claims gives the family-wise verdict beside each one.

Declared choices, the same for every run (the smallest effects are in :mod:`.deltas`):

- End windows of the ramp: Γ in [0, 0.6] (low) and [Γ_max − 0.6, Γ_max] (high); the
  extremum window is Γ* ± 0.3, located for each bed on the mean of the *other* beds.
- Window means along a ramp: each bed's mean over the taps in the window; its within-bed
  error from that bed's residual about the bed-averaged curve, with the inefficiency g of
  the window's own taps (:meth:`.verdicts.Ramp.bed_windows`).
- Spans: binned in 0.05 d; a span is on a lattice value when its bin lies within ±0.1 d of
  a multiple of 0.5 d; spans ≥ 0.25 d of arches with s = 2-4.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ...analysis.randomwalk import sample_spans
from ...analysis.stats import inefficiency, poisson_polyfit, ratio_of_means, series_mean
from .beds import (
    ALPHA,
    BedEstimate,
    beds_needed,
    combine_beds,
    holm,
    jackknife_beds,
    synthetic_beds,
)
from .data import ReproData
from .deltas import delta as _delta
from .verdicts import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    NOT_MEASURED,
    WEAKER,
    Ramp,
    decide_bed_effect,
    decide_bed_equivalent,
    poisson_ratio_interval,
)

__all__ = ["Claim", "MIN_POWER", "SPAN_BIN", "calibrate_claim", "claims_table",
           "consistency_checks", "fig7_table", "lattice_bins", "span_model_fractions"]

#: Below this power an inconclusive verdict says how many beds would decide it.
MIN_POWER = 0.8
#: the largest false-positive rate a verdict may have (measured by the calibration)
FPR_MAX = 0.05

LOW, HIGH = 0.71, 4.99
EDGE, HALF = 0.6, 0.3
#: span bins [d]
SPAN_BIN = 0.05
SPAN_MIN = 0.25
SPAN_BAND = 0.1


@dataclass
class Claim:
    """One claim of the paper, measured per bed and decided across beds.

    ``parts`` holds the :class:`~.beds.BedEstimate` of each quantity the decision reads
    (``theta`` for most claims; ``low`` and ``high`` for an extremum); ``decide(parts)``
    is the decision, rerun unchanged on synthetic beds by the calibration; ``truths``
    gives the true value of each part under each synthetic truth (``nulls``: the claim is
    false; ``effect``: the smallest effect allowed); ``pvalue(parts)`` is the one-sided
    p-value of "agrees" that Holm's rule reads.
    """

    id: str
    claim: str
    paper: str
    measured: str = ""
    kind: str = "effect"
    parts: dict[str, BedEstimate] = field(default_factory=dict)
    delta: float = float("nan")
    target: float = float("nan")
    delta_why: str = ""
    unit: str = ""
    verdict: str = NOT_MEASURED
    family_verdict: str = NOT_MEASURED
    p_value: float = float("nan")
    source: str = ""
    decide: Callable[[dict], str] | None = None
    pvalue: Callable[[dict], float] | None = None
    truths: dict[str, dict[str, float]] = field(default_factory=dict)
    nulls: tuple[str, ...] = ()
    effect: str = ""
    calibration: dict = field(default_factory=dict)
    note: str = ""
    beds_for_power: int | None = None

    @property
    def est(self) -> BedEstimate | None:
        return self.parts.get("theta", self.parts.get("high"))

    @property
    def theta(self) -> float:
        return self.est.value if self.est is not None else float("nan")

    @property
    def err(self) -> float:
        return self.est.err if self.est is not None else float("nan")

    @property
    def n_beds(self) -> int:
        return self.est.n_beds if self.est is not None else 0

    def row(self) -> dict:
        c = self.calibration
        return {"id": self.id, "claim": self.claim, "paper": self.paper, "kind": self.kind,
                "measured": self.measured, "value": self.theta, "err": self.err,
                "beds": self.n_beds, "parts": {k: v.row() for k, v in self.parts.items()},
                "smallest_effect": self.delta, "target": self.target, "unit": self.unit,
                "smallest_effect_why": self.delta_why, "verdict": self.verdict,
                "family_verdict": self.family_verdict, "p_value": self.p_value,
                "note": self.note, "source": self.source,
                "false_positive": c.get("false_positive", float("nan")),
                "false_positive_by_null": c.get("false_positive_by_null", {}),
                "power": c.get("power", float("nan")),
                "false_disagree": c.get("false_disagree", float("nan")),
                "calibration_reps": c.get("reps", 0),
                "beds_for_80pct_power": self.beds_for_power}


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


def _beds_txt(est: BedEstimate, digits: int = 4) -> str:
    return "[" + ", ".join(f"{x:.{digits}g}" for x in est.beds) + "]"


def _describe(est: BedEstimate) -> str:
    return (f"{_fmt(est.value, est.err)} ({est.n_beds} beds: {_beds_txt(est)}; between-bed "
            f"error {_fmt(est.err_between)}, within {_fmt(est.err_within)})")


def _missing(cid: str, claim: str, paper: str, why: str) -> Claim:
    return Claim(cid, claim, paper, f"not measured: {why}", verdict=NOT_MEASURED,
                 family_verdict=NOT_MEASURED, note=why)


# ------------------------------------------------------------------ the three kinds
def _effect_claim(cid, claim, paper, est: BedEstimate, measured: str, source: str) -> Claim:
    d = _delta(cid)
    dv = float(d["value"])

    def decide(p):
        return decide_bed_effect(p["theta"], dv)

    return Claim(cid, claim, paper, measured, "effect", {"theta": est}, dv, float("nan"),
                 d["why"], d["unit"], decide({"theta": est}), source=source, decide=decide,
                 pvalue=lambda p: p["theta"].p_above(0.0),
                 truths={"none": {"theta": 0.0}, "smallest": {"theta": dv}},
                 nulls=("none",), effect="smallest")


def _equivalent_claim(cid, claim, paper, est: BedEstimate, measured: str,
                      source: str) -> Claim:
    d = _delta(cid)
    tol, target = float(d["value"]), float(d["target"])

    def decide(p):
        return decide_bed_equivalent(p["theta"], target, tol)

    def pvalue(p):
        return max(p["theta"].p_above(target - tol), p["theta"].p_below(target + tol))

    return Claim(cid, claim, paper, measured, "equivalent", {"theta": est}, tol, target,
                 d["why"], d["unit"], decide({"theta": est}), source=source, decide=decide,
                 pvalue=pvalue, truths={"below": {"theta": target - tol},
                                        "above": {"theta": target + tol},
                                        "at_target": {"theta": target}},
                 nulls=("below", "above"), effect="at_target")


def _decide_extremum(p: dict, dv: float) -> str:
    lo = p["low"].interval()
    if lo[1] < 0:
        return DISAGREES  # it rises from low Γ: no fall at all
    v = decide_bed_effect(p["high"], dv)
    if lo[0] > 0:
        return v
    return INCONCLUSIVE if v in (AGREES, WEAKER) else v


def _extremum_claim(cid, claim, paper, ramp: Ramp, kind: str) -> Claim:
    d = _delta(cid)
    dv = float(d["value"])
    info = ramp.extremum_by_bed(kind, edge=EDGE, half=HALF)
    parts = {"low": combine_beds(info["low"], info["low_err"]),
             "high": combine_beds(info["high"], info["high_err"])}
    word, back = ("minimum", "rise") if kind == "min" else ("maximum", "fall")
    g1 = ramp.gamma[-1]
    measured = (f"{word} near Γ* = {np.mean(info['gamma_star']):.2f} (per bed, located on the "
                f"other beds: {', '.join(f'{x:.2f}' for x in info['gamma_star'])}); {back} "
                f"from there to Γ ∈ [{g1 - EDGE:.2f}, {g1:.2f}]: {_describe(parts['high'])}; "
                f"change from Γ ∈ [0, {EDGE}] to the {word}: "
                f"{_fmt(parts['low'].value, parts['low'].err)}")
    low_true = parts["low"].value
    return Claim(cid, claim, paper, measured, "extremum", parts, dv, float("nan"), d["why"],
                 d["unit"], _decide_extremum(parts, dv),
                 source=f"reversible branch, {ramp.y.shape[0]} beds",
                 decide=lambda p: _decide_extremum(p, dv),
                 pvalue=lambda p: max(p["low"].p_above(0.0), p["high"].p_above(0.0)),
                 truths={"no_rise": {"low": low_true, "high": 0.0},
                         "flat": {"low": 0.0, "high": 0.0},
                         "smallest": {"low": low_true, "high": dv}},
                 nulls=("no_rise", "flat"), effect="smallest")


# ------------------------------------------------------------------ calibration
def calibrate_claim(c: Claim, reps: int = 400, seed: int = 0) -> dict:
    """The claim's error rates on synthetic beds that carry this run's bed effect.

    Each synthetic data set redraws every part's beds (:func:`.beds.synthetic_beds`: the
    truth's value, the measured within-bed errors, a bed effect drawn from its measured
    size and uncertainty) and decides them with the claim's own decision. ``false_positive``
    is the largest rate of "agrees" (or "weaker") over the nulls, ``power`` the rate of
    "agrees" under the smallest allowed effect, ``false_disagree`` the rate of "disagrees"
    there.
    """
    if c.decide is None or not c.parts or any(p.n_beds < 2 for p in c.parts.values()):
        return {}
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps!r}")
    rng = np.random.default_rng(seed)

    def rates(truth: str) -> dict[str, float]:
        tv = c.truths[truth]
        got = [c.decide({k: synthetic_beds(rng, est, tv[k]) for k, est in c.parts.items()})
               for _ in range(reps)]
        return {v: got.count(v) / reps for v in (AGREES, WEAKER, DISAGREES)}

    by_null = {t: (lambda r: r[AGREES] + r[WEAKER])(rates(t)) for t in c.nulls}
    eff = rates(c.effect)
    return {"false_positive": max(by_null.values()), "false_positive_by_null": by_null,
            "power": eff[AGREES], "false_disagree": eff[DISAGREES], "reps": reps}


def _apply_calibration(c: Claim, reps: int, seed: int) -> None:
    c.calibration = calibrate_claim(c, reps, seed)
    cal = c.calibration
    if not cal:
        return
    # a rate above FPR_MAX by more than two Monte-Carlo errors is not a fluctuation
    fp_lim = FPR_MAX + 2 * math.sqrt(FPR_MAX * (1 - FPR_MAX) / cal["reps"])
    if c.verdict in (AGREES, WEAKER) and cal["false_positive"] > fp_lim:
        c.note = (f"the estimate says '{c.verdict}', but on synthetic beds without the "
                  f"effect it says so {cal['false_positive']:.0%} of the time")
        c.verdict = INCONCLUSIVE
    elif c.verdict == DISAGREES and cal["false_disagree"] > 0.05:
        c.note = (f"the estimate disagrees, but this run says 'disagrees' "
                  f"{cal['false_disagree']:.0%} of the time when the smallest allowed "
                  f"effect is true")
        c.verdict = INCONCLUSIVE
    if c.verdict == INCONCLUSIVE and cal["power"] < MIN_POWER:
        extra = (f"; about {c.beds_for_power} beds would give 80 % power"
                 if c.beds_for_power else "")
        c.note = (c.note + "; " if c.note else "") + (
            f"power {cal['power']:.2f} with {c.n_beds} beds{extra}")


# ------------------------------------------------------------------ ramp-based claims
def _z_support_low(rev: dict) -> Claim:
    m, e = rev["z_support_eq1"].bed_windows(0.0, EDGE)
    est = combine_beds(m, e)
    return _equivalent_claim(
        "z_support_low", "⟨z⟩_support ≈ 3.5 at very low Γ (Eq. 1)",
        "≈ 3.5 at very low tapping amplitude, 4 being the 2D maximum (Sec. IV)", est,
        f"⟨z⟩_support by Eq. (1) over Γ ∈ [0, {EDGE}]: {_describe(est)}",
        f"reversible branch, Γ ∈ [0, {EDGE}]")


def _branch_claims(irr: Ramp, rev: Ramp) -> list[Claim]:
    def gap(lo, hi):
        a, ea = rev.bed_windows(lo, hi)
        b, eb = irr.bed_windows(lo, hi)
        return combine_beds(a - b, np.hypot(ea, eb))

    low = gap(0.0, 1.5)
    g1 = float(rev.gamma[-1])
    high = gap(4.0, g1)
    return [
        _effect_claim("irreversible_below", "the irreversible branch lies below the "
                      "reversible one at low Γ (φ)", "Fig. 3(b) inset: the first ramp is the "
                      "lower curve below Γ_0", low, "φ(reversible) − φ(irreversible) over "
                      f"Γ ∈ [0, 1.5], paired within each bed: {_describe(low)}",
                      "both branches of each bed, Γ ∈ [0, 1.5]"),
        _equivalent_claim("branches_merge", "above Γ_0 the two branches coincide (φ)",
                          "Fig. 3(b) inset and Sec. IV: the ramps do not match only below "
                          "Γ_0", high, f"φ(reversible) − φ(irreversible) over Γ ∈ [4, "
                          f"{g1:.2f}], paired within each bed: {_describe(high)}",
                          f"both branches of each bed, Γ ∈ [4, {g1:.2f}]"),
    ]


def _zs_narrower(z: Ramp, zs: Ramp) -> Claim:
    a = z.extremum_by_bed("min", edge=EDGE, half=HALF)
    b = zs.extremum_by_bed("min", edge=EDGE, half=HALF)
    est = combine_beds(np.asarray(a["low"]) - np.asarray(b["low"]),
                       np.hypot(a["low_err"], b["low_err"]))
    fz, fzs = combine_beds(a["low"], a["low_err"]), combine_beds(b["low"], b["low_err"])
    return _effect_claim(
        "zs_narrower", "⟨z⟩_support varies over a narrower range than ⟨z⟩", "Fig. 3(a)", est,
        f"fall from Γ ∈ [0, {EDGE}] to the minimum: ⟨z⟩ {_fmt(fz.value, fz.err)}, "
        f"⟨z⟩_support {_fmt(fzs.value, fzs.err)}; difference, paired within each bed: "
        f"{_describe(est)}", "reversible branch")


# ------------------------------------------------------------------ per-bed series helpers
def _by_bed(series: Sequence[np.ndarray], beds: Sequence[int]) -> dict[int, np.ndarray]:
    """The runs of each bed joined in tap order (1-D series, or the rows of 2-D arrays)."""
    out: dict[int, list] = {}
    for b, x in zip(beds, series, strict=True):
        out.setdefault(int(b), []).append(np.asarray(x, float))
    return {b: np.concatenate(v) for b, v in sorted(out.items())}


def _bed_means(series: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    ms = [series_mean(x) for x in series.values()]
    return np.array([m.mean for m in ms]), np.array([m.err for m in ms])


def _contrast(a: dict[int, np.ndarray], b: dict[int, np.ndarray]) -> BedEstimate:
    """Per bed ``mean(a_b) − mean(b_b)`` over the beds present in both (paired)."""
    common = sorted(set(a) & set(b))
    ma, ea = _bed_means({k: a[k] for k in common})
    mb, eb = _bed_means({k: b[k] for k in common})
    return combine_beds(ma - mb, np.hypot(ea, eb))


def _ratio_beds(a: dict[int, np.ndarray], b: dict[int, np.ndarray], r0: float = 0.0,
                sign: float = 1.0) -> BedEstimate:
    """Per bed ``sign (Σ a_b / Σ b_b − r0)`` with the linearised within-bed error."""
    vals, errs = [], []
    for k in sorted(set(a) & set(b)):
        r, e = ratio_of_means([a[k]], [b[k]])
        vals.append(sign * (r - r0))
        errs.append(e)
    return combine_beds(vals, errs)


def _fixed_claims(data: ReproData) -> list[Claim]:
    fl, fh = data.fixed.get(LOW), data.fixed.get(HIGH)
    if not (fl and fh):
        return [_missing(cid, cid, "Sec. IV", "no fixed-Γ runs at 0.71 and 4.99")
                for cid in ("phi_dense_vs_loose", "more_arches_loose")]
    src = f"{fl.get('source', 'fixed-Γ runs')}; {fh.get('source', 'fixed-Γ runs')}"
    phi = _contrast(_by_bed(fl["phi_bulk"], fl["beds"]), _by_bed(fh["phi_bulk"], fh["beds"]))
    arc = _contrast(_by_bed(fh["arches_per_disk"], fh["beds"]),
                    _by_bed(fl["arches_per_disk"], fl["beds"]))
    return [
        _effect_claim("phi_dense_vs_loose", "Γ = 0.71 is a high-density state, Γ = 4.99 a "
                      "low-density one", "Sec. IV", phi, "φ(0.71) − φ(4.99), paired within "
                      f"each bed: {_describe(phi)}", src),
        _effect_claim("more_arches_loose", "more arches per disk at Γ = 4.99 than at 0.71",
                      "Fig. 2 and Sec. IV", arc, "arches per disk at 4.99 − at 0.71, paired "
                      f"within each bed: {_describe(arc)}", src),
    ]


def _count_by_bed(cs, crit: str, lo: int, hi: int | None = None) -> dict[int, np.ndarray]:
    return _by_bed(cs.count(crit, lo, hi), cs.beds)


def _smax_by_bed(cs) -> dict[int, np.ndarray]:
    runs = []
    for a in cs.ns["dynamic"]:
        nz = a[:, 1:] > 0
        runs.append(np.where(nz.any(axis=1), nz.shape[1] - np.argmax(nz[:, ::-1], axis=1),
                             0).astype(float) + 1.0)
    return _by_bed(runs, cs.beds)


def _curvature_claim(g: float, cs) -> Claim:
    """ln n(s) concave-quadratic in s over the fixed sizes 2..s_max: a Poisson fit of the
    counts of all beds, its error by leaving one bed out."""
    cid = f"ns_concave_{g:g}"
    claim = f"ln n(s) is a 2nd-order polynomial in s (concave) at Γ = {g:g}"
    paper = "Fig. 5: the lines are fits of a second-order polynomial; not the 3D power law"
    d = _delta(cid)
    smax = int(d["s_max"])
    s = np.arange(2, smax + 1)
    beds = list(_by_bed(cs.ns["dynamic"], cs.beds).values())
    if len(beds) < 2:
        return _missing(cid, claim, paper, f"{len(beds)} bed(s) with configurations")

    def counts(bs):
        tot = sum(np.asarray(a, float).sum(axis=0) for a in bs)
        return np.pad(tot, (0, max(0, smax - tot.size)))[1:smax]

    if np.count_nonzero(counts(beds)) < 3:
        return _missing(cid, claim, paper, f"fewer than 3 of the sizes 2..{smax} seen")

    def fit(bs, full=False):
        f = poisson_polyfit(s, counts(bs), 2, exposure=sum(len(a) for a in bs))
        return (-f["coef"][0], math.sqrt(f["cov"][0, 0])) if full else -f["coef"][0]

    # the pooled fit's Poisson error, inflated by the correlation of consecutive taps
    gs = np.array([inefficiency(a[:, 1:].sum(axis=1)) for a in beds])
    g = float(gs[np.isfinite(gs)].mean()) if np.isfinite(gs).any() else float("nan")
    _, e_fit = fit(beds, full=True)
    est = jackknife_beds(fit, beds, within=e_fit * math.sqrt(max(g, 1.0) if math.isfinite(g)
                                                             else 1.0))
    c = _effect_claim(cid, claim, paper, est, "", f"{cs.source}: {sum(len(a) for a in beds)} "
                      f"configurations in {len(beds)} beds, Poisson fit of the summed counts, "
                      "error by leaving one bed out")
    c.measured = (f"−c of ln n = c s² + b s + a over s = 2..{smax} (concave when > 0): "
                  f"{_describe(est)}")
    return c


def lattice_bins(n_bins: int) -> np.ndarray:
    """Which span bins (width :data:`SPAN_BIN`, from 0) count: ``(n_bins,)`` int array, 1 for
    a bin at or above :data:`SPAN_MIN` lying within ±:data:`SPAN_BAND` of a multiple of
    0.5 d, 0 for one at or above :data:`SPAN_MIN` off the lattice, −1 below it."""
    lo = np.arange(n_bins) * SPAN_BIN
    hi = lo + SPAN_BIN
    k = np.round((lo + hi) / 2 / 0.5) * 0.5
    on = (lo >= k - SPAN_BAND - 1e-9) & (hi <= k + SPAN_BAND + 1e-9)
    return np.where(lo < SPAN_MIN - 1e-9, -1, on.astype(int))


def span_bin(span) -> np.ndarray:
    """The bin index of each span's absolute value [d]."""
    return np.floor(np.abs(np.asarray(span, float)) / SPAN_BIN + 1e-9).astype(int)


def span_model_fractions(sizes=(2, 3, 4), samples: int = 50_000, seed: int = 0) -> dict:
    """Fraction of the random-walk model's spans (≥ :data:`SPAN_MIN`) on lattice bins, per
    arch size (the model of Fig. 6, :func:`granarch.sample_spans`)."""
    out = {}
    for k in sizes:
        b = span_bin(sample_spans(k, samples, seed=seed + k))
        lat = lattice_bins(int(b.max()) + 1)[b]
        out[int(k)] = float((lat == 1).sum() / max((lat >= 0).sum(), 1))
    return out


def _spans_claim(g: float, cs, model: dict) -> Claim:
    cid = f"spans_discrete_{g:g}"
    claim = f"arch spans are peaked at lattice values at Γ = {g:g}, unlike the random walk"
    paper = ("Fig. 6: discretised extensions (and characteristic peaks at high Γ); the "
             "random-walk model is smooth")
    a_runs, b_runs, counts = [], [], {2: 0, 3: 0, 4: 0}
    for run in cs.spans:
        a, b = [], []
        for size, span in run:
            bi = span_bin(span)
            lat = lattice_bins(int(bi.max()) + 1 if bi.size else 1)[bi] if bi.size else bi
            m = (size >= 2) & (size <= 4) & (lat >= 0)
            a.append(int((m & (lat == 1)).sum()))
            b.append(int(m.sum()))
            for k in counts:
                counts[k] += int(((size == k) & (lat >= 0)).sum())
        a_runs.append(np.asarray(a, float))
        b_runs.append(np.asarray(b, float))
    total = sum(counts.values())
    if total < 20:
        return _missing(cid, claim, paper, f"only {total} arches of 2-4 disks")
    fm = sum(nk / total * model[k] for k, nk in counts.items())
    est = _ratio_beds(_by_bed(a_runs, cs.beds), _by_bed(b_runs, cs.beds), r0=fm)
    return _effect_claim(cid, claim, paper, est, f"fraction of spans (≥ {SPAN_MIN} d, s = 2-4)"
                         f" on lattice bins minus the random walk's {fm:.3f}: {_describe(est)}",
                         cs.source)


def _conf_claims(data: ReproData, seed: int) -> list[Claim]:
    out = []
    cl, ch = data.confs.get(LOW), data.confs.get(HIGH)
    if cl and ch:
        n = cl.n_disks
        big_h = {k: v / n for k, v in _count_by_bed(ch, "dynamic", 3).items()}
        big_l = {k: v / n for k, v in _count_by_bed(cl, "dynamic", 3).items()}
        est = _contrast(big_h, big_l)
        out.append(_effect_claim("large_arches_loose", "more large arches (s ≥ 3) at Γ = 4.99, "
                                 "more small ones at 0.71", "Fig. 5", est, "arches with s ≥ 3 "
                                 "per disk at 4.99 − at 0.71, paired within each bed: "
                                 f"{_describe(est)}", f"{ch.source}; {cl.source}"))
    else:
        out.append(_missing("large_arches_loose", "more large arches (s ≥ 3) at Γ = 4.99",
                            "Fig. 5", "no configurations at both Γ"))
    if cl:
        est = _ratio_beds(_count_by_bed(cl, "dynamic", 2, 2), _count_by_bed(cl, "dynamic", 2),
                          r0=0.5)
        out.append(_effect_claim("two_disk_majority_0.71", "at Γ = 0.71 most arches have 2 "
                                 "disks (a few 3)", "Fig. 2(a): 'most arches consist of only "
                                 "two particles'", est, "fraction of arches with s = 2 minus "
                                 f"one half: {_describe(est)}", cl.source))
    else:
        out.append(_missing("two_disk_majority_0.71", "at Γ = 0.71 most arches have 2 disks",
                            "Fig. 2(a)", "no configurations at Γ = 0.71"))
    if not ch:
        out.append(_missing("largest_arch_4.99", "at Γ = 4.99 the largest arch has about 6 "
                            "disks", "Fig. 2(b)", "no configurations at Γ = 4.99"))
    else:
        m, e = _bed_means(_smax_by_bed(ch))
        est = combine_beds(m, e)
        out.append(_equivalent_claim("largest_arch_4.99", "at Γ = 4.99 the largest arch of a "
                                     "configuration has about 6 disks", "Fig. 2(b): 'larger "
                                     "arches consisting of up to six disks'", est,
                                     f"mean size of the largest arch per configuration: "
                                     f"{_describe(est)}", ch.source))
    model = span_model_fractions(seed=seed)
    for g, cs in ((LOW, cl), (HIGH, ch)):
        if cs:
            out.append(_curvature_claim(g, cs))
            out.append(_spans_claim(g, cs, model))
        else:
            out += [_missing(f"ns_concave_{g:g}", f"ln n(s) quadratic at Γ = {g:g}", "Fig. 5",
                             f"no configurations at Γ = {g:g}"),
                    _missing(f"spans_discrete_{g:g}", f"spans on lattice values at Γ = {g:g}",
                             "Fig. 6", f"no configurations at Γ = {g:g}")]
    static = (
        ("random_matches_4.99", ch, "random", 2, 0.0, 1.0, "the random criterion identifies "
         "arches well at Γ = 4.99", "Fig. 7: random ≈ dynamic n(s)", "found / true (s ≥ 2)"),
        ("lowest_fewer_4.99", ch, "lowest", 2, 1.0, -1.0, "the lowest criterion detects "
         "fewer arches at Γ = 4.99", "Fig. 7: lowest < dynamic", "1 − found / true (s ≥ 2)"),
        ("random_over_0.71", cl, "random", 3, 1.0, 1.0, "at Γ = 0.71 the random criterion "
         "overestimates arches beyond s = 2", "Fig. 7 inset", "found / true − 1 (s ≥ 3)"),
        ("lowest_under_0.71", cl, "lowest", 3, 1.0, -1.0, "at Γ = 0.71 the lowest criterion "
         "underestimates arches beyond s = 2", "Fig. 7 inset", "1 − found / true (s ≥ 3)"),
    )
    for cid, cs, crit, lo, r0, sign, claim, paper, what in static:
        if not cs:
            out.append(_missing(cid, claim, paper, "no configurations at this Γ"))
            continue
        a, b = _count_by_bed(cs, crit, lo), _count_by_bed(cs, "dynamic", lo)
        A, D = sum(x.sum() for x in a.values()), sum(x.sum() for x in b.values())
        if A == 0 or D == 0:
            out.append(_missing(cid, claim, paper, f"a zero count ({A:g} found, {D:g} true)"))
            continue
        est = _ratio_beds(a, b, r0=r0, sign=sign)
        build = _equivalent_claim if cid == "random_matches_4.99" else _effect_claim
        out.append(build(cid, claim, paper, est, f"{what}: {_describe(est)}", cs.source))
    return out


# ------------------------------------------------------------------ consistency checks
def consistency_checks(data: ReproData) -> list[dict]:
    """Relations that hold by construction or by a theorem of the code: they test the code,
    not the paper, and are reported apart from the claims.

    Returns rows with ``check``, ``holds`` (bool) and ``detail``.
    """
    t = data.taps
    out = []
    if not len(t):
        return out
    if "z_support_direct" in t:
        bad = int((t["z_support_direct"] > t["z_mean"] + 1e-9).sum())
        out.append({"check": "⟨z⟩_support (counted) ≤ ⟨z⟩ in every tap (support contacts "
                             "are a subset of all contacts)", "holds": bad == 0,
                    "detail": f"{bad} of {len(t)} taps violate it"})
    if {"z_support_eq1", "z_support_direct", "n_without_two_supports"} <= set(t.columns):
        d = (t["z_support_eq1"] - t["z_support_direct"]).to_numpy(float)
        full = t["n_without_two_supports"].to_numpy() == 0
        worst = float(np.abs(d[full]).max()) if full.any() else float("nan")
        out.append({"check": "Eq. (1) equals the direct count in every tap where every disk "
                             "has two supports, and is never below it (a disk with fewer "
                             "supports lowers only the direct count)",
                    "holds": bool((not full.any() or worst < 1e-4) and np.all(d >= -1e-4)),
                    "detail": f"{int(full.sum())} of {len(t)} taps with every disk supported "
                              f"twice: largest |Eq. 1 − counted| {worst:.2g} (taps.csv keeps 6 "
                              f"digits); over all taps Eq. 1 − counted lies in "
                              f"[{d.min():.4g}, {d.max():.4g}]"})
    return out


# ------------------------------------------------------------------ Fig. 7 size by size
def fig7_table(data: ReproData, s_values=range(2, 7)) -> list[dict]:
    """Fig. 7 size by size: for each Γ, static criterion and s, arches found against true
    (dynamic) arches per configuration and their ratio.

    The ratio's interval is the wider of two 95 % intervals: across beds (Student's t on the
    per-bed ratios) and the exact conditional-binomial interval of the pooled counts (the
    right one when counts are small). The question is two-sided: ``decision`` is
    ``over`` / ``under`` (the interval lies above / below 1; "by ≥ 15 %" when it lies beyond
    1 ± 0.15), ``matches ±15 %`` (within 0.85-1.15), ``undecided`` otherwise, and
    ``not measured`` when either count is zero.
    """
    tol = float(_delta("fig7")["value"])
    rows = []
    for g, cs in sorted(data.confs.items()):
        for crit in ("random", "lowest"):
            for s in list(s_values) + ["≥2", "≥3"]:
                lo, hi = (int(s[1:]), None) if isinstance(s, str) else (s, s)
                a, b = _count_by_bed(cs, crit, lo, hi), _count_by_bed(cs, "dynamic", lo, hi)
                A = float(sum(x.sum() for x in a.values()))
                D = float(sum(x.sum() for x in b.values()))
                M = sum(len(x) for x in b.values())
                row = {"gamma": g, "criterion": crit, "s": str(s), "n_dynamic": D / max(M, 1),
                       "n_static": A / max(M, 1), "count_dynamic": int(D),
                       "count_static": int(A), "n_configurations": M, "beds": len(b)}
                if A == 0 or D == 0:
                    rows.append({**row, "ratio": A / D if D else float("nan"),
                                 "ratio_err": float("nan"), "ratio_lo": float("nan"),
                                 "ratio_hi": float("nan"), "decision": NOT_MEASURED})
                    continue
                est = _ratio_beds(a, b)
                pl, ph = poisson_ratio_interval(A, D)
                tl, th = est.interval()
                lo_i = min(pl, tl) if math.isfinite(tl) else pl
                hi_i = max(ph, th) if math.isfinite(th) else ph
                r = A / D
                if lo_i > 1 + tol:
                    dec = "over by ≥ 15 %"
                elif hi_i < 1 - tol:
                    dec = "under by ≥ 15 %"
                elif lo_i > 1:
                    dec = "over"
                elif hi_i < 1:
                    dec = "under"
                elif lo_i >= 1 - tol and hi_i <= 1 + tol:
                    dec = "matches ±15 %"
                else:
                    dec = "undecided"
                rows.append({**row, "ratio": r, "ratio_err": est.err, "ratio_lo": lo_i,
                             "ratio_hi": hi_i, "decision": dec})
    return rows


# ------------------------------------------------------------------ the table
def claims_table(data: ReproData, *, calibrate_reps: int = 400, seed: int = 0) -> list[Claim]:
    """Every claim, measured per bed, decided across beds, calibrated on synthetic beds with
    this run's bed effect (``calibrate_reps = 0``: not calibrated), with Holm's family-wise
    verdict over the claims. Every claim keeps its row; one whose data are missing says
    "not measured"."""
    out: list[Claim] = []

    def add(cid: str, build: Callable[[], Claim | list[Claim]]) -> None:
        try:
            got = build()
        except (ValueError, ZeroDivisionError, IndexError, FloatingPointError) as exc:
            got = _missing(cid, cid, "", f"too few data ({exc})")
        out.extend(got if isinstance(got, list) else [got])

    rev = data.ramps.get("reversible", {})
    irr = data.ramps.get("irreversible", {})
    no_ramp = "fewer than two finished ramps on the same schedule"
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
        add("z_support_low", lambda: _z_support_low(rev))
        add("zs_narrower", lambda: _zs_narrower(rev["z_mean"], rev["z_support_eq1"]))
        for cid, key, kind, claim, paper in extrema:
            add(cid, lambda cid=cid, key=key, kind=kind, claim=claim, paper=paper:
                _extremum_claim(cid, claim, paper, rev[key], kind))
    else:
        for cid in ("z_support_low", "zs_narrower") + tuple(e[0] for e in extrema):
            out.append(_missing(cid, cid, "Figs. 3-4", no_ramp))
    if rev and irr:
        add("irreversible_below", lambda: _branch_claims(irr["phi_bulk"], rev["phi_bulk"]))
    else:
        for cid in ("irreversible_below", "branches_merge"):
            out.append(_missing(cid, cid, "Fig. 3(b) inset", no_ramp))
    add("phi_dense_vs_loose", lambda: _fixed_claims(data))
    add("large_arches_loose", lambda: _conf_claims(data, seed))
    for c in out:
        if c.est is None or not math.isfinite(c.delta):
            continue
        room = c.delta if c.kind != "equivalent" else c.delta - abs(c.theta - c.target)
        if room > 0:  # an "≈" value outside its tolerance: no number of beds brings it in
            c.beds_for_power = beds_needed(c.est, room)
    if calibrate_reps:
        for k, c in enumerate(out):
            _apply_calibration(c, calibrate_reps, seed + k)
    family(out)
    return out


def family(claims: Sequence[Claim], alpha: float = ALPHA) -> None:
    """Holm's rule over the measured claims: ``family_verdict`` keeps an "agrees" (or
    "weaker") only where the claim's p-value survives Holm's step-down at family-wise level
    ``alpha``; other verdicts are kept as they are."""
    measured = [c for c in claims if c.pvalue is not None and c.parts]
    for c in measured:
        c.p_value = float(c.pvalue(c.parts))
    rej = holm([c.p_value for c in measured], alpha)
    for c, r in zip(measured, rej, strict=True):
        c.family_verdict = c.verdict if (r or c.verdict not in (AGREES, WEAKER)) \
            else INCONCLUSIVE
    for c in claims:
        if c not in measured:
            c.family_verdict = c.verdict
