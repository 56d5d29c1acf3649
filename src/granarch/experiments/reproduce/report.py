"""Writers of the reproduction's results: ``report.md``, ``claims.json``, ``taps.csv``,
``fig7_sizes.csv``."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ...io.tables import write_csv, write_json
from .claims import MIN_POWER, Claim, _fmt
from .data import TAP_COLUMNS, ReproData
from .verdicts import AGREES, DISAGREES, FPR_SELECT, INCONCLUSIVE, Z_STEP, Z, fixed_series_noise

__all__ = ["write_claims_json", "write_report", "write_taps_csv"]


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


def _noise_table(data: ReproData) -> list[str]:
    lines = ["| statistic | branch / Γ | noise σ | inefficiency g | source |",
             "|---|---|---|---|---|"]
    for br, d in data.ramps.items():
        for k, r in d.items():
            lines.append(f"| {k} | {br} | {_fmt(float(np.median(r.sigma)))} (median over Γ) | "
                         f"{r.g:.2f} | difference of {r.y.shape[0]} beds along the ramp |")
    for g, d in sorted(data.fixed.items()):
        for k in ("phi_bulk", "z_support_eq1", "arches_per_disk"):
            sd, gg, ls = fixed_series_noise(d[k])
            lines.append(f"| {k} | fixed Γ = {g:g} | {_fmt(sd)} | {gg:.2f} | {len(ls)} runs of "
                         f"{', '.join(map(str, ls))} taps |")
    return lines


def write_report(outdir: str | os.PathLike, claims: Sequence[Claim], figures: Sequence[Path],
                 settings: dict, data: ReproData, fig7: Sequence[dict],
                 explanations: Sequence[dict] = (), skipped: dict | None = None) -> Path:
    """Write ``report.md``: verdict counts, the claims table with error rates, the noise
    measured, Fig. 7 size by size, the explanations of what disagrees or stays
    inconclusive, settings and figures."""
    outdir = Path(outdir)
    counts = {v: sum(c.verdict == v for c in claims) for v in (AGREES, DISAGREES,
                                                               INCONCLUSIVE)}
    preset = settings.get("preset", "?")
    lines = [
        "# granarch: reproduction of Arévalo, Maza & Pugnaloni, PRE 74, 021303 (2006)",
        "",
        f"Preset **{preset}**: {settings.get('description', '')}",
        "",
        f"**Verdicts: {counts[AGREES]} agree, {counts[DISAGREES]} disagree, "
        f"{counts[INCONCLUSIVE]} inconclusive** (of {len(claims)} claims).",
        "",
    ]
    srcs = sorted({d.get("source", "") for d in data.fixed.values()} |
                  {c.source for c in data.confs.values()})
    if data.fixed and not any(x.startswith("fixed") for x in srcs):
        lines += ["> **This run has no fixed-Γ runs.** The states at Γ = 0.71 and 4.99 are the "
                  "reversible-branch taps of the two beds within ±0.2 of those Γ (the paper: "
                  "the states along the anneal are the same as in the long runs, only "
                  "noisier). Run the same command again on this folder to add the fixed-Γ "
                  "runs: " + "; ".join(srcs) + ".", ""]
    if preset in ("toy", "quick"):
        lines += ["> This preset is a smoke test: its statistics cannot decide most claims "
                  "(the power column says so). `granarch reproduce --standard` is the run "
                  "that can.", ""]
    lines += [
        "## How to read the verdicts",
        "",
        "Each claim is an effect θ that is positive when the paper is right, measured with "
        "its standard error σ, and the smallest effect δ the paper's wording allows. "
        "**agrees**: θ > zσ. **disagrees**: θ < δ − zσ (this run excludes an effect "
        "as large as δ). **inconclusive**: neither. For a claim 'X ≈ target': agrees when "
        "the zσ interval lies within the tolerance, disagrees when it lies wholly outside.",
        "",
        f"- *z* is {Z:g} unless that lets the claim's estimator say 'agrees' on more than "
        f"{FPR_SELECT:.0%} of its null data sets (a first Monte-Carlo sample); then z rises in "
        f"steps of {Z_STEP:g} until it does not, and every rate in the table is measured at "
        "that z on a second, independent sample (z rises further while that sample says more "
        "than 5 %), so that the choice does not bias them. The "
        "verdict is the one at that z.",
        "- *False positive*: how often the verdict says 'agrees' when the claim is false "
        "(no effect: for an extremum both a flat curve and a curve that falls and then stays "
        "flat; the worst case is shown). *Power*: how often it says 'agrees' when the effect "
        "is exactly δ. Both are measured by Monte Carlo: the claim's whole estimator, error "
        "bars included, rerun on synthetic data carrying the noise measured in this run "
        "(amplitude σ and the autocorrelation of consecutive taps, as AR(1) series with the "
        f"measured inefficiency g). An inconclusive verdict from a run with power below "
        f"{MIN_POWER:.0%} says so; a 'disagrees' is kept only where it is rare (≤ 5 %) "
        "when the smallest allowed effect is true.",
        "- *Errors* come from independent runs (beds) and, within a run, from the "
        "correlation of consecutive taps: a series of n taps with inefficiency "
        "g = 1 + 2Σρ(t) has error σ√(g/n). Along a ramp, σ(Γ) and g are measured from the "
        "difference of two beds, which cancels the trend. Extrema are located on one half "
        "of the beds and measured on the other (then the halves swap), never on the data "
        "that test them.",
        "",
        "## Claims",
        "",
        "| claim | paper | measured | smallest effect δ | verdict | z | false positive | power |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        cal = c.calibration
        v = f"**{c.verdict}**" + (f" ({c.note})" if c.note else "")
        lines.append(f"| {c.claim} | {c.paper} | {c.measured} ({c.source}) | "
                     f"{_fmt(c.delta)}: {c.delta_why} | {v} | {c.z:g} | "
                     f"{_pct(cal.get('false_positive', float('nan')))} | "
                     f"{_pct(cal.get('power', float('nan')))} |")
    reps = {c.calibration.get("reps") for c in claims if c.calibration}
    if reps:
        lines += ["", f"Calibration: {', '.join(map(str, sorted(reps)))} synthetic data sets "
                  "per truth per claim (a rate of 5 % is known to about ±1 %)."]
    if fig7:
        lines += ["", "## Fig. 7 size by size", "",
                  "Arches per configuration found by each static criterion against the true "
                  "(dynamic) ones, and their ratio with its error; 'over_or_under' decides "
                  f"whether the criterion misses the truth by at least {15} %.", "",
                  "| Γ | criterion | s | true per conf. | static per conf. | ratio | decision |",
                  "|---|---|---|---|---|---|---|"]
        for r in fig7:
            lines.append(f"| {r['gamma']:g} | {r['criterion']} | {r['s']} | "
                         f"{r['n_dynamic']:.3g} | {r['n_static']:.3g} | "
                         f"{_fmt(r['ratio'], r['ratio_err'])} | {r['over_or_under']} |")
    lines += ["", "## Noise measured in this run", ""] + _noise_table(data)
    if explanations:
        lines += ["", "## What disagrees or stays inconclusive, and why", ""]
        for ex in explanations:
            lines += [f"### {ex['title']}", "", ex["text"], ""]
            if ex.get("table"):
                lines += ex["table"] + [""]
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
