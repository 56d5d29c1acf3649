"""Writers of the reproduction's results: ``report.md``, ``claims.json``, ``taps.csv``,
``fig7_sizes.csv``, and the per-configuration tallies ``confs_ns.csv``, ``confs_spans.csv``
and ``spans_model.csv`` from which every claim can be recomputed without granarch."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis.stats import series_mean
from ...io.tables import write_csv, write_json
from .beds import ALPHA
from .claims import (
    EDGE,
    FPR_MAX,
    MIN_POWER,
    SPAN_BIN,
    Claim,
    _fmt,
    span_bin,
    span_model_fractions,
)
from .data import TAP_COLUMNS, ReproData
from .verdicts import AGREES, DISAGREES, INCONCLUSIVE, NOT_MEASURED, WEAKER

__all__ = ["ramp_noise_frame", "write_claims_json", "write_report", "write_taps_csv",
           "write_tallies"]

VERDICTS = (AGREES, WEAKER, DISAGREES, INCONCLUSIVE, NOT_MEASURED)


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def write_taps_csv(path: str | os.PathLike, data: ReproData) -> Path:
    """One row per tap of every archive: :data:`~.data.TAP_COLUMNS`."""
    cols = [c for c in TAP_COLUMNS if c in data.taps.columns]
    return write_csv(path, data.taps[cols], float_format="%.6g")


def write_claims_json(path: str | os.PathLike, claims: Sequence[Claim], settings: dict,
                      extra: dict | None = None) -> Path:
    doc = {"settings": settings, "claims": [c.row() for c in claims], **(extra or {})}
    return write_json(path, doc, ensure_ascii=False)


def ramp_noise_frame(data: ReproData) -> pd.DataFrame:
    """The noise model of the ramps window by window: for each branch, statistic and Γ
    window of width 0.6, the median within-bed error of a bed's window mean, the
    between-bed standard deviation, the bed effect τ and the rms of the bed differences
    divided by their errors (≈ 1 where the beds differ by tap noise alone)."""
    rows = []
    for br, d in data.ramps.items():
        for k in ("phi_bulk", "z_mean", "z_support_eq1", "arches_per_disk"):
            r = d.get(k)
            if r is None:
                continue
            g1 = float(r.gamma[-1])
            for lo in np.arange(0.0, g1 - 1e-9, EDGE):
                hi = min(lo + EDGE, g1)
                if not np.any((r.gamma >= lo - 1e-9) & (r.gamma <= hi + 1e-9)):
                    continue
                rows.append({"branch": br, "statistic": k, **r.window_check(float(lo), hi)})
    return pd.DataFrame(rows)


def _noise_table(data: ReproData, ramp_noise: pd.DataFrame) -> list[str]:
    lines = ["| statistic | branch / Γ | within-bed error of a window mean (median over "
             "windows) | between-bed sd (median over windows) | rms of normalised bed "
             "differences (range over windows) | source |", "|---|---|---|---|---|---|"]
    if len(ramp_noise):
        for (br, k), grp in ramp_noise.groupby(["branch", "statistic"], sort=False):
            lines.append(f"| {k} | {br} | {_fmt(float(grp['err_within_median'].median()))} | "
                         f"{_fmt(float(grp['sd_between'].median()))} | "
                         f"{grp['rms_pair_z'].min():.2f}-{grp['rms_pair_z'].max():.2f} | "
                         f"{len(grp)} windows of {EDGE} in Γ, "
                         f"{data.ramps[br][k].y.shape[0]} beds |")
    for g, d in sorted(data.fixed.items()):
        for k in ("phi_bulk", "z_support_eq1", "arches_per_disk"):
            ms = [series_mean(x) for x in d[k]]
            means = np.array([m.mean for m in ms])
            sd = float(np.std(means, ddof=1)) if means.size > 1 else float("nan")
            within = float(np.median([m.err for m in ms]))
            gs = np.array([m.g for m in ms])
            g_med = float(np.median(gs[np.isfinite(gs)])) if np.isfinite(gs).any() else np.nan
            lines.append(f"| {k} | fixed Γ = {g:g} | {_fmt(within)} (g = "
                         f"{g_med:.1f}) | {_fmt(sd)} | — | "
                         f"{len(ms)} runs of {', '.join(str(m.n) for m in ms)} taps |")
    return lines


def write_tallies(outdir: str | os.PathLike, data: ReproData, seed: int = 0) -> list[Path]:
    """The per-configuration tallies of the fixed-Γ runs, small CSVs from which a referee
    recomputes every configuration claim and the Fig. 7 table without granarch.

    - ``confs_ns.csv``: one row per Γ, bed, run, tap and criterion (``dynamic``,
      ``random``, ``lowest``), columns ``n1 .. nK``: the n(s) of that configuration
      (``n1``: disks in no arch).
    - ``confs_spans.csv``: one row per Γ, bed, run, tap, arch size s = 2..4 and span bin:
      ``bin`` k counts the arches whose |span| lies in [k, k + 1) × 0.05 d (dynamic
      supports); bins with no arch are left out.
    - ``spans_model.csv``: the random-walk model's fraction of spans ≥ 0.25 d on lattice
      bins, per size.
    """
    outdir = Path(outdir)
    ns_rows, span_rows = [], []
    for g, cs in sorted(data.confs.items()):
        K = max((a.shape[1] for c in cs.ns for a in cs.ns[c]), default=1)
        for i, (run, bed) in enumerate(zip(cs.runs, cs.beds, strict=True)):
            T = len(cs.ns["dynamic"][i])
            for crit in ("dynamic", "random", "lowest"):
                a = np.asarray(cs.ns[crit][i])
                for t in range(T):
                    ns_rows.append([g, bed, run, data.burn + t, crit,
                                    *a[t].astype(int).tolist(), *([0] * (K - a.shape[1]))])
            for t, (size, span) in enumerate(cs.spans[i]):
                size = np.asarray(size, int)
                b = span_bin(span)
                for s in (2, 3, 4):
                    m = size == s
                    for k, n in zip(*np.unique(b[m], return_counts=True), strict=True):
                        span_rows.append([g, bed, run, data.burn + t, s, int(k), int(n)])
    K = max((len(r) - 5 for r in ns_rows), default=1)
    ns_rows = [r + [0] * (K + 5 - len(r)) for r in ns_rows]
    ns = pd.DataFrame(ns_rows, columns=["gamma", "bed", "run", "tap", "criterion",
                                        *[f"n{s}" for s in range(1, K + 1)]])
    sp = pd.DataFrame(span_rows, columns=["gamma", "bed", "run", "tap", "size", "bin", "count"])
    model = pd.DataFrame([{"size": k, "fraction_on_lattice": v, "bin_width": SPAN_BIN}
                          for k, v in span_model_fractions(seed=seed).items()])
    return [write_csv(outdir / "confs_ns.csv", ns), write_csv(outdir / "confs_spans.csv", sp),
            write_csv(outdir / "spans_model.csv", model, float_format="%.6g")]


def _counts(claims: Sequence[Claim], attr: str) -> str:
    c = {v: sum(getattr(x, attr) == v for x in claims) for v in VERDICTS}
    return ", ".join(f"{n} {v}" for v, n in c.items() if n)


def write_report(outdir: str | os.PathLike, claims: Sequence[Claim], figures: Sequence[Path],
                 settings: dict, data: ReproData, fig7: Sequence[dict],
                 explanations: Sequence[dict] = (), skipped: dict | None = None,
                 checks: Sequence[dict] = (), ramp_noise: pd.DataFrame | None = None) -> Path:
    """Write ``report.md``: verdict counts (per claim and family-wise), the claims table
    with per-bed values, error rates and beds needed, the consistency checks, Fig. 7 size
    by size, the noise measured, the explanations, settings and figures."""
    outdir = Path(outdir)
    preset = settings.get("preset", "?")
    beds = max((c.n_beds for c in claims), default=0)
    lines = [
        "# granarch: reproduction of Arévalo, Maza & Pugnaloni, PRE 74, 021303 (2006)",
        "",
        f"Preset **{preset}**: {settings.get('description', '')}",
        "",
        f"**Verdicts of the {len(claims)} claims, each on its own: {_counts(claims, 'verdict')}."
        f"** With Holm's family-wise rule over the claims: {_counts(claims, 'family_verdict')}.",
        "",
    ]
    srcs = sorted({d.get("source", "") for d in data.fixed.values()} |
                  {c.source for c in data.confs.values()})
    if data.fixed and not any(x.startswith("fixed") for x in srcs):
        lines += ["> **This run has no fixed-Γ runs.** The states at Γ = 0.71 and 4.99 are the "
                  "reversible-branch taps of the beds within ±0.2 of those Γ. Run the same "
                  "command again on this folder to add the fixed-Γ runs: "
                  + "; ".join(srcs) + ".", ""]
    if preset in ("toy", "quick"):
        lines += ["> This preset is a smoke test: with its few taps and beds it cannot decide "
                  "most claims (the power column says so). `granarch reproduce --standard` "
                  "is the run that can.", ""]
    lines += [
        "## How to read the verdicts",
        "",
        "**The bed is the unit of replication.** A bed is one independent deposition with its "
        "ramp and the fixed-Γ runs started from the end of that ramp; its taps are "
        "correlated, and at low Γ frozen, so more taps of one bed cannot replace another "
        "bed. Every claim's statistic is computed per bed (θ_b, with its within-bed error "
        "e_b from that bed's own taps and their autocorrelation), then combined: the "
        "estimate θ is the mean over the B beds and its error σ is the larger of the "
        "between-bed error sd(θ_b)/√B and the pooled within-bed error √(Σ e_b²)/B. "
        f"Decisions use the two-sided {1 - 2 * ALPHA:.0%} interval [L, U] = θ ± t σ with "
        f"Student's t on B − 1 degrees of freedom (t = 3.18 for 4 beds).",
        "",
        "- **agrees**: L > 0 and U ≥ δ (the effect is there, and not smaller than the "
        "paper's wording allows); **weaker than the paper's wording**: L > 0 but U < δ; "
        "**disagrees**: U < δ and L ≤ 0 (an effect as large as δ is excluded, and none is "
        "seen); **inconclusive**: neither. For 'X ≈ target ± tol': agrees when [L, U] lies "
        "within the tolerance, disagrees when it lies wholly outside. **not measured**: the "
        "data are missing; the claim keeps its row.",
        "- δ, the smallest effect each claim's wording allows, is fixed before the run in "
        "absolute units, in one place: `src/granarch/experiments/reproduce/deltas.py`.",
        "- Extrema are located for each bed on the mean of the other beds and measured on "
        "that bed; paired quantities (two branches, two Γ of one bed, ⟨z⟩ and "
        "⟨z⟩_support) are differenced within the bed before the beds are combined.",
        "- *False positive* and *power* are measured by Monte Carlo on synthetic beds that "
        "carry this run's bed effect: each synthetic bed is the truth plus a bed offset "
        "whose size is the measured between-bed spread, redrawn from its uncertainty "
        "(scaled-inverse-χ² on B − 1 degrees of freedom), plus the measured within-bed "
        "error; the decision is the claim's own. False positive: the largest rate of "
        "'agrees' under the claim's nulls; power: the rate of 'agrees' when the effect is "
        f"exactly δ. An 'agrees' whose false-positive rate exceeds {FPR_MAX:.0%} (beyond "
        "Monte-Carlo error) becomes inconclusive; a 'disagrees' is kept only where it is "
        f"rare (≤ 5 %) when the smallest allowed effect is true; an inconclusive verdict "
        f"with power below {MIN_POWER:.0%} says how many beds would decide it.",
        f"- *Family-wise*: Holm's step-down rule over the measured claims at level {ALPHA} "
        "on each claim's one-sided p-value of 'agrees' (an '≈' claim: the larger of its two "
        "one-sided p-values; an extremum: the larger of the fall's and the rise's). An "
        "'agrees' that does not survive it reads inconclusive there.",
        "",
        "## Claims",
        "",
        "| claim | paper | measured (per bed) | smallest effect δ | verdict | family-wise | "
        "p | false positive | power | beds for 80 % power |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        cal = c.calibration
        v = f"**{c.verdict}**" + (f" ({c.note})" if c.note else "")
        d = (f"{c.target:g} ± {_fmt(c.delta)}" if c.kind == "equivalent"
             else _fmt(c.delta))
        need = ("—" if c.beds_for_power is None else f"> {10_000}"
                if c.beds_for_power > 10_000 else str(c.beds_for_power))
        lines.append(f"| {c.claim} | {c.paper} | {c.measured} ({c.source}) | "
                     f"{d} {c.unit}: {c.delta_why} | {v} | {c.family_verdict} | "
                     f"{c.p_value:.2g} | {_pct(cal.get('false_positive', float('nan')))} | "
                     f"{_pct(cal.get('power', float('nan')))} | {need} |")
    reps = {c.calibration.get("reps") for c in claims if c.calibration}
    if reps:
        lines += ["", f"Calibration: {', '.join(map(str, sorted(reps)))} synthetic data sets "
                  "per truth per claim (a rate of 5 % is known to about ±1 %)."]
    if checks:
        lines += ["", "## Consistency checks", "",
                  "Relations that hold by construction: they test the code, not the paper, "
                  "and are not counted as agreements.", "",
                  "| check | holds | detail |", "|---|---|---|"]
        lines += [f"| {k['check']} | {'yes' if k['holds'] else '**no**'} | {k['detail']} |"
                  for k in checks]
    if fig7:
        lines += ["", "## Fig. 7 size by size", "",
                  "Arches per configuration found by each static criterion against the true "
                  "(dynamic) ones and their ratio, with the wider of two 95 % intervals: "
                  "across beds (t on B − 1 degrees of freedom) and the exact "
                  "conditional-binomial interval of the pooled counts. The question is "
                  "two-sided: over, under, within ±15 % of the truth, or undecided; a zero "
                  "count is not measured.", "",
                  "| Γ | criterion | s | true per conf. | static per conf. | counts (static / "
                  "true) | ratio | 95 % interval | decision |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in fig7:
            lines.append(f"| {r['gamma']:g} | {r['criterion']} | {r['s']} | "
                         f"{r['n_dynamic']:.3g} | {r['n_static']:.3g} | "
                         f"{r['count_static']} / {r['count_dynamic']} | {r['ratio']:.3g} | "
                         f"{r['ratio_lo']:.3g}-{r['ratio_hi']:.3g} | {r['decision']} |")
    lines += ["", "## Noise measured in this run", "",
              "Ramps, window by window (`ramp_noise.csv` has every window): the error of one "
              "bed's window mean from its own taps, the spread between beds, and the check "
              "of that error model: the bed differences divided by their errors have rms ≈ 1 "
              "where the beds differ by tap noise alone; an rms well above 1 is a bed effect "
              "(a bed frozen in its own structure), which the between-bed error carries.", ""]
    lines += _noise_table(data, ramp_noise if ramp_noise is not None else pd.DataFrame())
    if explanations:
        lines += ["", "## What disagrees or stays inconclusive, and why", ""]
        for ex in explanations:
            lines += [f"### {ex['title']}", "", ex["text"], ""]
            if ex.get("table"):
                lines += ex["table"] + [""]
    lines += ["", "## Recomputing the claims", "",
              "Every claim is recomputable from the CSV files beside this report, without "
              "granarch: `taps.csv` (one row per tap of every ramp and fixed-Γ run, with its "
              "bed), `confs_ns.csv` (n(s) of each fixed-Γ configuration under the dynamic "
              "supports and both static criteria), `confs_spans.csv` (span histograms per "
              "configuration and arch size, bins of 0.05 d), `spans_model.csv` (the "
              "random-walk model's lattice fraction), `fig7_sizes.csv`, `ramp_noise.csv`; "
              f"`claims.json` holds every claim's per-bed values and errors. The beds "
              f"({beds} here) are the independent samples."]
    lines += ["", "## Settings", ""]
    for k, v in settings.items():
        lines.append(f"- `{k}`: {v}")
    if skipped:
        lines += ["", "## Figures not drawn", ""]
        lines += [f"- `{k}`: {v}" for k, v in skipped.items()]
    pngs = [Path(p) for p in figures if Path(p).suffix == ".png"]
    if pngs:
        lines += ["", "## Figures", ""]
        for p in pngs:
            lines += [f"### {p.stem}", "", f"![{p.stem}]({p.name})", ""]
    path = outdir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def fig7_frame(rows: Sequence[dict]) -> pd.DataFrame:
    """The Fig. 7 size-by-size table as a DataFrame."""
    return pd.DataFrame(list(rows))
