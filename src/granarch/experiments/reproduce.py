"""Reproduce the paper from one command: runs, figures, and a report of claims vs measurements.

:func:`reproduce` runs

1. annealing ramps (``runs`` independent beds, :func:`granarch.experiments.ensemble.run_ensemble`
   on Dask): the irreversible and reversible branches of Figs. 3-4;
2. fixed-Γ runs at Γ = 0.71 and 4.99 started from the final state of the first ramps (the
   paper's "intermediate configurations ... tapped at constant Γ"), on the same Dask
   scheduler;
3. the static criteria on the stored fixed-Γ configurations (Fig. 7);

then writes the figures (:func:`granarch.plots.make_figures`), ``claims.json`` and
``report.md``, which lists each claim of the paper next to the measured value with its
standard error and a verdict (``agrees`` / ``disagrees`` / ``inconclusive``) from the small
pure functions :func:`verdict_close`, :func:`verdict_sign`, :func:`verdict_extremum` and
:func:`verdict_quadratic_fit`.

Error bars are standard errors of the mean over taps and runs, treating the taps as
independent (consecutive taps are correlated, so they are a lower bound). "Significant" means
beyond ``nsigma = 2`` standard errors.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

__all__ = [
    "AGREES",
    "DISAGREES",
    "INCONCLUSIVE",
    "PRESETS",
    "ReproducePlan",
    "claims_table",
    "combine_verdicts",
    "ratio_with_error",
    "reproduce",
    "verdict_close",
    "verdict_extremum",
    "verdict_quadratic_fit",
    "verdict_sign",
    "write_report",
]

AGREES, DISAGREES, INCONCLUSIVE = "agrees", "disagrees", "inconclusive"


# --------------------------------------------------------------------------- verdicts
def _finite(*xs) -> bool:
    return all(x is not None and np.all(np.isfinite(np.asarray(x, dtype=float))) for x in xs)


def verdict_close(value: float, err: float, target: float, tol: float,
                  nsigma: float = 2.0) -> str:
    """Is ``value ± err`` equal to ``target`` within ``tol``?

    ``disagrees`` when ``|value - target| - nsigma err > tol`` (off by more than the tolerance
    even at the edge of the error bar); otherwise ``agrees`` when the error bar is small
    enough to decide (``nsigma err <= tol``), else ``inconclusive``. Non-finite input:
    ``inconclusive``.
    """
    if not _finite(value, target, tol) or err is None or not math.isfinite(err):
        return INCONCLUSIVE
    d = abs(value - target)
    if d - nsigma * err > tol:
        return DISAGREES
    if nsigma * err <= tol:
        return AGREES
    return INCONCLUSIVE


def verdict_sign(value: float, err: float, expected: int, nsigma: float = 2.0) -> str:
    """Does ``value ± err`` have the ``expected`` sign (+1 or -1) significantly?

    ``agrees`` when ``expected * value > nsigma err``, ``disagrees`` when
    ``-expected * value > nsigma err``, else (or for non-finite input) ``inconclusive``.
    """
    if expected not in (1, -1):
        raise ValueError(f"expected must be +1 or -1, got {expected!r}")
    if not _finite(value, err):
        return INCONCLUSIVE
    if expected * value > nsigma * err:
        return AGREES
    if -expected * value > nsigma * err:
        return DISAGREES
    return INCONCLUSIVE


def verdict_extremum(x, y, err, kind: str = "min", nsigma: float = 2.0) -> tuple[str, dict]:
    """Does ``y(x)`` have an interior minimum (``kind="min"``) or maximum (``"max"``) from which
    it rises (falls) significantly towards *both* ends?

    Let ``i`` be the extreme point. With ``i`` interior: ``agrees`` when both
    ``|y[0] - y[i]|`` and ``|y[-1] - y[i]|`` exceed ``nsigma`` times their combined standard
    error, else ``inconclusive``. With ``i`` at an end (monotonic data): ``disagrees`` when
    the other end differs significantly (a significant monotonic trend), else
    ``inconclusive``. Fewer than 3 finite points: ``inconclusive``.

    Returns
    -------
    verdict : str
    info : dict
        ``x_extremum``, ``y_extremum``, ``change_low`` and ``change_high`` (y at the first and
        last point minus the extreme value, sign flipped for a maximum, so both are >= 0) and
        their standard errors ``change_low_err``, ``change_high_err``.
    """
    if kind not in ("min", "max"):
        raise ValueError(f"kind must be 'min' or 'max', got {kind!r}")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    e = np.nan_to_num(np.asarray(err, dtype=float) * np.ones_like(y), nan=0.0)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y, e = x[ok], y[ok], e[ok]
    order = np.argsort(x, kind="stable")
    x, y, e = x[order], y[order], e[order]
    info: dict = {}
    if x.size < 3:
        return INCONCLUSIVE, info
    sgn = 1.0 if kind == "min" else -1.0
    i = int(np.argmin(sgn * y))
    lo, hi = sgn * (y[0] - y[i]), sgn * (y[-1] - y[i])
    elo, ehi = math.hypot(e[0], e[i]), math.hypot(e[-1], e[i])
    info = {"x_extremum": float(x[i]), "y_extremum": float(y[i]), "change_low": float(lo),
            "change_low_err": float(elo), "change_high": float(hi),
            "change_high_err": float(ehi)}
    if 0 < i < x.size - 1:
        if lo > nsigma * elo and hi > nsigma * ehi:
            return AGREES, info
        return INCONCLUSIVE, info
    other, eother = (hi, ehi) if i == 0 else (lo, elo)
    if other > nsigma * eother:
        return DISAGREES, info
    return INCONCLUSIVE, info


def verdict_quadratic_fit(s, n, *, min_points: int = 4, r2_agree: float = 0.95,
                          r2_disagree: float = 0.8) -> tuple[str, dict]:
    """Is ``ln n(s)`` described by a second-order polynomial in ``s`` (paper Fig. 5)?

    Least-squares fit over the ``s`` with ``n(s) > 0``; the coefficient of determination
    ``R^2`` of ``ln n``. ``agrees`` for ``R^2 >= r2_agree``, ``disagrees`` for
    ``R^2 < r2_disagree``, ``inconclusive`` in between or with fewer than ``min_points`` sizes
    (three points always fit exactly).

    Returns
    -------
    verdict : str
    info : dict
        ``coefficients`` (3,) highest power first, ``r2``, ``n_points``.
    """
    s = np.asarray(s, dtype=float)
    n = np.asarray(n, dtype=float)
    ok = np.isfinite(n) & (n > 0)
    info: dict = {"n_points": int(ok.sum())}
    if ok.sum() < 3:
        return INCONCLUSIVE, info
    ln = np.log(n[ok])
    c = np.polyfit(s[ok], ln, 2)
    res = ln - np.polyval(c, s[ok])
    tot = np.sum((ln - ln.mean()) ** 2)
    r2 = 1.0 - np.sum(res**2) / tot if tot > 0 else 1.0
    info.update({"coefficients": c.tolist(), "r2": float(r2)})
    if ok.sum() < min_points:
        return INCONCLUSIVE, info
    if r2 >= r2_agree:
        return AGREES, info
    if r2 < r2_disagree:
        return DISAGREES, info
    return INCONCLUSIVE, info


def combine_verdicts(*verdicts: str) -> str:
    """All must agree: ``disagrees`` if any disagrees, ``agrees`` if all agree, else
    ``inconclusive``."""
    if any(v == DISAGREES for v in verdicts):
        return DISAGREES
    if verdicts and all(v == AGREES for v in verdicts):
        return AGREES
    return INCONCLUSIVE


def ratio_with_error(a, b) -> tuple[float, float]:
    """Ratio of means ``mean(a) / mean(b)`` of paired samples and its standard error (delta
    method, covariance included). nan when ``mean(b) == 0`` or no samples."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = a.size
    if n == 0 or b.size != n:
        return float("nan"), float("nan")
    ma, mb = a.mean(), b.mean()
    if mb == 0:
        return float("nan"), float("nan")
    r = ma / mb
    if n < 2:
        return float(r), float("nan")
    va, vb = a.var(ddof=1), b.var(ddof=1)
    cov = np.cov(a, b, ddof=1)[0, 1]
    var = (va - 2 * r * cov + r * r * vb) / (mb * mb * n)
    return float(r), float(math.sqrt(max(var, 0.0)))


# --------------------------------------------------------------------------- claims
def _state_value(curves: dict, gamma: float, key: str) -> tuple[float, float, str]:
    """Mean, sem and source of ``key`` at ``gamma``: the fixed-Γ runs, else the nearest
    reversible-branch point."""
    for branch in ("fixed", "reversible"):
        c = curves.get(branch)
        if c is None or not c["gamma"].size or key not in c:
            continue
        j = int(np.argmin(np.abs(c["gamma"] - gamma)))
        if branch == "fixed" and abs(c["gamma"][j] - gamma) > 1e-6:
            continue
        err = c.get(f"{key}_err", np.full(c["gamma"].size, np.nan))[j]
        src = "fixed-Γ runs" if branch == "fixed" else f"reversible branch at Γ={c['gamma'][j]:g}"
        return float(c[key][j]), float(err), src
    return float("nan"), float("nan"), "no data"


def _fmt(v: float, e: float | None = None, digits: int = 3) -> str:
    if v is None or not math.isfinite(v):
        return "n/a"
    if e is None or not math.isfinite(e):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} ± {e:.2g}"


def _diff(a: tuple, b: tuple) -> tuple[float, float]:
    return a[0] - b[0], math.hypot(np.nan_to_num(a[1]), np.nan_to_num(b[1]))


def _branch_gap(curves: dict, key: str, gamma_below: float) -> tuple[float, float, int]:
    """Mean over common Γ < ``gamma_below`` of (irreversible - reversible) ``key`` and its
    standard error."""
    irr, rev = curves.get("irreversible"), curves.get("reversible")
    if irr is None or rev is None:
        return float("nan"), float("nan"), 0
    d, e = [], []
    for j, g in enumerate(irr["gamma"]):
        if g >= gamma_below:
            continue
        k = np.flatnonzero(np.abs(rev["gamma"] - g) < 1e-9)
        if not k.size:
            continue
        k = int(k[0])
        d.append(irr[key][j] - rev[key][k])
        e.append(math.hypot(np.nan_to_num(irr.get(f"{key}_err", [0] * (j + 1))[j]),
                            np.nan_to_num(rev.get(f"{key}_err", [0] * (k + 1))[k])))
    if not d:
        return float("nan"), float("nan"), 0
    return float(np.mean(d)), float(math.sqrt(np.sum(np.square(e))) / len(d)), len(d)


def _reversible_with_top(curves: dict) -> tuple[dict | None, str]:
    """The reversible branch, extended by the irreversible points above its largest Γ.

    With one cycle the top of the ramp (Γ_max) is tapped only once, as the last tap of the
    first increasing ramp, so it belongs to the irreversible branch; the paper's branches
    coincide above Γ_0 (Fig. 3b inset), so these points stand in for the reversible branch
    there. Without them the high-Γ rise of φ could not be seen in a one-cycle run.
    """
    rev, irr = curves.get("reversible"), curves.get("irreversible")
    if rev is None or not rev["gamma"].size:
        return rev, "reversible branch"
    if irr is None or not irr["gamma"].size:
        return rev, "reversible branch"
    top = irr["gamma"] > rev["gamma"].max() + 1e-9
    if not top.any():
        return rev, "reversible branch"
    out = {}
    for k, v in rev.items():
        if k in irr:
            out[k] = np.concatenate([np.asarray(v), np.asarray(irr[k])[top]])
    gs = ", ".join(f"{g:g}" for g in irr["gamma"][top])
    return out, f"reversible branch + top of the first ramp (Γ = {gs})"


def _arches(per_conf: np.ndarray, s_min: int) -> np.ndarray:
    """Number of arches with ``s >= s_min`` in each configuration (rows of n(s))."""
    return per_conf[:, s_min - 1:].sum(axis=1) if per_conf.shape[1] >= s_min else \
        np.zeros(per_conf.shape[0])


def claims_table(collected: dict, *, nsigma: float = 2.0) -> list[dict]:
    """Each claim of the paper with the measured value, its error and a verdict.

    Parameters
    ----------
    collected : dict
        :func:`granarch.plots.make.collect` output.

    Returns
    -------
    list of dict
        ``id``, ``claim``, ``paper`` (what the paper says), ``measured`` (text), ``value``,
        ``err``, ``verdict``, ``source``.
    """
    curves = collected["curves"]
    states = collected["states"]
    rows: list[dict] = []

    def add(cid, claim, paper, measured, verdict, value=float("nan"), err=float("nan"),
            source=""):
        rows.append({"id": cid, "claim": claim, "paper": paper, "measured": measured,
                     "value": value, "err": err, "verdict": verdict, "source": source})

    lo, hi = 0.71, 4.99
    zs = _state_value(curves, lo, "z_support_eq1")
    zd = _state_value(curves, lo, "z_support_direct")
    add("z_support_low", "⟨z⟩_support ≈ 3.5 at low Γ", "≈ 3.5 (4 is the 2D maximum)",
        f"Eq. (1): {_fmt(*zs[:2])}; direct count: {_fmt(*zd[:2])} at Γ = {lo}",
        verdict_close(zs[0], zs[1], 3.5, 0.2, nsigma), zs[0], zs[1], zs[2])

    phi_lo, phi_hi = _state_value(curves, lo, "phi_bulk"), _state_value(curves, hi, "phi_bulk")
    d, e = _diff(phi_lo, phi_hi)
    add("phi_dense_vs_loose", "Γ = 0.71 is a high-density state, Γ = 4.99 a low-density one",
        "φ(0.71) > φ(4.99)",
        f"φ(0.71) = {_fmt(*phi_lo[:2], 4)}, φ(4.99) = {_fmt(*phi_hi[:2], 4)}; "
        f"difference {_fmt(d, e)}", verdict_sign(d, e, +1, nsigma), d, e, phi_lo[2])

    rev, rev_source = _reversible_with_top(curves)
    for cid, key, kind, claim, paper in (
        ("phi_minimum", "phi_bulk", "min", "φ has a minimum and rises at high Γ",
         "slow decrease, minimum, slight increase at high Γ (Fig. 3b)"),
        ("z_minimum", "z_mean", "min", "⟨z⟩ has a minimum and rises at high Γ",
         "same trend as φ (Fig. 3a)"),
        ("z_support_minimum", "z_support_eq1", "min",
         "⟨z⟩_support decreases with Γ except at very high Γ", "decreases, then rises (Fig. 3a)"),
        ("arches_peak", "arches_per_disk", "max", "arches per disk peak then fall",
         "increase, maximum, slight decrease at high Γ (Fig. 4)"),
    ):
        if rev is None or key not in rev:
            add(cid, claim, paper, "no reversible-branch data", INCONCLUSIVE)
            continue
        v, info = verdict_extremum(rev["gamma"], rev[key], rev.get(f"{key}_err", 0.0), kind,
                                   nsigma)
        if info:
            word = "minimum" if kind == "min" else "maximum"
            meas = (f"{word} {info['y_extremum']:.4g} at Γ = {info['x_extremum']:.3g}; "
                    f"change to lowest Γ {_fmt(info['change_low'], info['change_low_err'])}, "
                    f"to highest Γ {_fmt(info['change_high'], info['change_high_err'])}")
            val, err = info["change_high"], info["change_high_err"]
        else:
            meas, val, err = "fewer than 3 Γ values", float("nan"), float("nan")
        add(cid, claim, paper, meas, v, val, err, rev_source)

    a_lo = _state_value(curves, lo, "arches_per_disk")
    a_hi = _state_value(curves, hi, "arches_per_disk")
    d, e = _diff(a_hi, a_lo)
    add("more_arches_loose", "more arches at Γ = 4.99 than at Γ = 0.71", "Fig. 2, Fig. 5",
        f"arches per disk {_fmt(*a_hi[:2])} vs {_fmt(*a_lo[:2])}; difference {_fmt(d, e)}",
        verdict_sign(d, e, +1, nsigma), d, e, a_hi[2])

    for g in (lo, hi):
        st = states.get(g) or {}
        if not st:
            add(f"ns_quadratic_{g}", f"ln n(s) is a 2nd-order polynomial in s at Γ = {g}",
                "Fig. 5 fits", "no configurations", INCONCLUSIVE)
            continue
        sz = st["sizes"]
        v, info = verdict_quadratic_fit(sz["s"], sz["n_s"])
        coeffs = info.get("coefficients")
        meas = (f"R² = {info['r2']:.3f} over {info['n_points']} sizes, ln n = "
                f"{coeffs[0]:.3g} s² + {coeffs[1]:.3g} s + {coeffs[2]:.3g}"
                if coeffs is not None else f"only {info['n_points']} sizes with n(s) > 0")
        add(f"ns_quadratic_{g}", f"ln n(s) is a 2nd-order polynomial in s at Γ = {g}",
            "Fig. 5 fits", meas, v, info.get("r2", float("nan")), float("nan"),
            f"{st['n_conf']} configurations")

    st_hi = states.get(hi) or {}
    if st_hi:
        per = st_hi["static"]["per_conf"]
        dyn = _arches(per["dynamic"], 2)
        r_rand = ratio_with_error(_arches(per["random"], 2), dyn)
        r_low = ratio_with_error(_arches(per["lowest"], 2), dyn)
        add("random_matches_4.99", "the random criterion identifies arches well at Γ = 4.99",
            "random ≈ dynamic n(s) (Fig. 7)",
            f"arches found / true arches = {_fmt(*r_rand)}",
            verdict_close(r_rand[0], r_rand[1], 1.0, 0.15, nsigma), *r_rand,
            f"{st_hi['n_conf']} configurations")
        add("lowest_fewer_4.99", "the lowest criterion detects fewer arches at Γ = 4.99",
            "lowest < dynamic (Fig. 7)", f"arches found / true arches = {_fmt(*r_low)}",
            verdict_sign(r_low[0] - 1.0, r_low[1], -1, nsigma), *r_low,
            f"{st_hi['n_conf']} configurations")
    else:
        for cid in ("random_matches_4.99", "lowest_fewer_4.99"):
            add(cid, cid, "Fig. 7", "no configurations at Γ = 4.99", INCONCLUSIVE)
    st_lo = states.get(lo) or {}
    if st_lo:
        per = st_lo["static"]["per_conf"]
        dyn = _arches(per["dynamic"], 3)
        r_rand = ratio_with_error(_arches(per["random"], 3), dyn)
        r_low = ratio_with_error(_arches(per["lowest"], 3), dyn)
        v = combine_verdicts(verdict_sign(r_rand[0] - 1.0, r_rand[1], +1, nsigma),
                             verdict_sign(r_low[0] - 1.0, r_low[1], -1, nsigma))
        add("both_fail_0.71",
            "both static criteria fail at Γ = 0.71 (random over-, lowest underestimates s > 2)",
            "Fig. 7 inset",
            f"arches with s ≥ 3 found / true: random {_fmt(*r_rand)}, lowest {_fmt(*r_low)}",
            v, r_rand[0], r_rand[1], f"{st_lo['n_conf']} configurations")
    else:
        add("both_fail_0.71", "both static criteria fail at Γ = 0.71", "Fig. 7 inset",
            "no configurations at Γ = 0.71", INCONCLUSIVE)

    gap, gap_err, npts = _branch_gap(curves, "phi_bulk", 3.0)
    add("irreversible_below", "the irreversible branch lies below the reversible one at low Γ",
        "Fig. 3b inset (lower curve)",
        f"mean φ(irreversible) − φ(reversible) over {npts} Γ < 3: {_fmt(gap, gap_err)}",
        verdict_sign(gap, gap_err, -1, nsigma), gap, gap_err, "ramps")
    return rows


# --------------------------------------------------------------------------- report
def write_report(outdir: str | os.PathLike, claims: list[dict], figures: Sequence[Path],
                 settings: dict) -> Path:
    """Write ``report.md`` (claims table, settings, figures) into ``outdir``."""
    outdir = Path(outdir)
    counts = {v: sum(c["verdict"] == v for c in claims) for v in (AGREES, DISAGREES,
                                                                   INCONCLUSIVE)}
    lines = [
        "# granarch: reproduction of Arévalo, Maza & Pugnaloni, PRE 74, 021303 (2006)",
        "",
        f"Preset **{settings.get('preset', '?')}**: {settings.get('description', '')}",
        "",
        f"Verdicts: {counts[AGREES]} agree, {counts[DISAGREES]} disagree, "
        f"{counts[INCONCLUSIVE]} inconclusive. Error bars: standard error of the mean over "
        "taps and runs (taps treated as independent, so a lower bound); a difference is "
        "significant beyond 2 standard errors.",
        "",
        "## Claims",
        "",
        "| claim | paper | measured | data | verdict |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c['claim']} | {c['paper']} | {c['measured']} | {c['source']} | "
                     f"**{c['verdict']}** |")
    lines += ["", "## Settings", ""]
    for k, v in settings.items():
        lines.append(f"- `{k}`: {v}")
    pngs = [Path(p) for p in figures if Path(p).suffix == ".png"]
    if pngs:
        lines += ["", "## Figures", ""]
        for p in pngs:
            lines += [f"### {p.stem}", "", f"![{p.stem}]({p.name})", ""]
    path = outdir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------- the runs
@dataclass(frozen=True)
class ReproducePlan:
    """What :func:`reproduce` runs. Lengths in d, Γ in g."""

    description: str
    n: int = 512
    width: float = 13.91
    gamma_max: float = 6.41
    dgamma: float = 0.0134
    cycles: int = 2
    runs: int = 8
    fixed_gammas: tuple[float, ...] = (0.71, 4.99)
    fixed_taps: int = 1000
    fixed_runs: int = 2
    seed: int = 1


PRESETS: dict[str, ReproducePlan] = {
    "toy": ReproducePlan("CI size: 64 disks, 4 Γ values, a few taps", n=64, width=5.0,
                         gamma_max=6.0, dgamma=2.0, cycles=1, runs=2, fixed_taps=3,
                         fixed_runs=1),
    "quick": ReproducePlan("the paper's 512-disk bed, coarse ΔΓ = 0.6, one up-and-down ramp "
                           "on each of 2 beds, 12 taps at each fixed Γ", dgamma=0.6, cycles=1,
                           runs=2, fixed_taps=12, fixed_runs=1),
    "full": ReproducePlan("the paper's statistics: ΔΓ = 0.0134, 2 cycles on 8 beds, 1000 "
                          "taps at Γ = 0.71 and 4.99 from 2 ramps", dgamma=0.0134, cycles=2,
                          runs=8, fixed_taps=1000, fixed_runs=2),
}


def reproduce(outdir: str | os.PathLike, preset: str | ReproducePlan = "quick", *,
              scheduler: str | None = None, n_workers: int | None = None,
              serial: bool = False, progress: bool = True, **overrides) -> dict:
    """Run the paper's experiments, make the figures and write ``report.md``.

    Parameters
    ----------
    outdir : path-like
        Output folder: ``ramps/run-XXX.h5``, ``fixed/gamma-G-run-XXX.h5``, the figures,
        ``claims.json``, ``report.md``. Existing archives of the same config are resumed
        or kept, so an interrupted reproduction continues where it stopped.
    preset : {"toy", "quick", "full"} or ReproducePlan
    scheduler : str, optional
        Dask scheduler address (``tcp://host:port``); default a LocalCluster.
    n_workers : int, optional
        Workers of the LocalCluster.
    serial : bool
        No Dask: run everything in this process.
    progress : bool
        tqdm bars.
    **overrides
        Fields of :class:`ReproducePlan` to change (e.g. ``runs=1``).

    Returns
    -------
    dict
        ``report`` (Path), ``claims`` (list of dict), ``figures`` (list of Path),
        ``archives`` (list of Path), ``wall_seconds``, ``plan``.
    """
    from ..io.config import RunConfig
    from ..plots.make import build_figures, collect
    from ..plots.style import save
    from .ensemble import apply, run_ensemble, run_one

    t0 = time.perf_counter()
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; allowed: {', '.join(PRESETS)}")
        plan = PRESETS[preset]
        name = preset
    else:
        plan, name = preset, "custom"
    plan = replace(plan, **overrides) if overrides else plan
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)

    base = RunConfig().replace(**{
        "bed.n": plan.n, "bed.width": plan.width, "seed": plan.seed,
        "protocol.kind": "anneal", "protocol.gamma_max": plan.gamma_max,
        "protocol.dgamma": plan.dgamma, "protocol.cycles": plan.cycles,
    })
    present = len(list((outdir / "ramps").glob("run-*.h5"))) + len(
        list((outdir / "fixed").glob("gamma-*.h5")))
    ramp_sum = run_ensemble(base, outdir / "ramps", plan.runs, scheduler=scheduler,
                            n_workers=n_workers, serial=serial, progress=progress)
    ramps = [Path(r["path"]) for r in ramp_sum]
    t_ramps = time.perf_counter() - t0

    tasks = []
    fixed_dir = outdir / "fixed"
    fixed_dir.mkdir(exist_ok=True)
    for j, ramp in enumerate(ramps[: plan.fixed_runs]):
        for g in plan.fixed_gammas:
            cfg = base.replace(**{"protocol.kind": "fixed", "protocol.gamma": g,
                                  "protocol.taps": plan.fixed_taps,
                                  "protocol.start": str(ramp.resolve()),
                                  "seed": int(ramp_sum[j]["seed"])})
            tasks.append((cfg, fixed_dir / f"gamma-{g:g}-run-{j:03d}.h5", len(tasks)))
    fixed_sum = apply(run_one, tasks, scheduler=scheduler, n_workers=n_workers, serial=serial,
                      progress=progress, desc="fixed-Γ runs") if tasks else []
    fixed = [Path(r["path"]) for r in fixed_sum]
    t_runs = time.perf_counter() - t0

    import matplotlib.pyplot as plt

    collected = collect(ramps + fixed, gammas=plan.fixed_gammas)
    claims = claims_table(collected)
    figs = build_figures(collected)
    fig_paths: list[Path] = []
    for fname, fig in figs.items():
        fig_paths += save(fig, outdir, fname)
        plt.close(fig)
    wall = time.perf_counter() - t0
    settings = {"preset": name, **asdict(plan),
                "archives": ", ".join(str(p.relative_to(outdir)) for p in ramps + fixed),
                "archives_present_at_start": f"{present} (resumed or kept, not rerun)",
                "wall_seconds_ramps": round(t_ramps, 1),
                "wall_seconds_runs": round(t_runs, 1), "wall_seconds_total": round(wall, 1),
                "scheduler": scheduler or ("serial" if serial else "LocalCluster"),
                "cpu_count": os.cpu_count()}
    report = write_report(outdir, claims, fig_paths, settings)
    from .static_file import to_jsonable

    (outdir / "claims.json").write_text(json.dumps(to_jsonable(
        {"settings": settings, "claims": claims}), indent=2))
    return {"report": report, "claims": claims, "figures": fig_paths,
            "archives": ramps + fixed, "wall_seconds": wall, "plan": plan,
            "collected": collected}
