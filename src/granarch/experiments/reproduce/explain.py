"""Experiments that explain the claims a run cannot confirm, written into the report.

Each function returns ``{"title", "text", "table"}`` (``table``: markdown lines) or None when
its data are missing:

- :func:`power_needed`: for every claim that is not confirmed, how much more data would
  give the verdict 80 % power (errors shrink as one over the square root of the number of
  independent beds or taps).
- :func:`slab_choice`: the φ minimum with other choices of the bulk slab (the paper does
  not say which part of the bed its φ measures).
- :func:`vertical_pairs`: the 2-disk arches of span ≈ 0 (Fig. 6): where they are and which
  rule makes them mutually stable.
- :func:`ramp_rate`: ⟨z⟩_support at low Γ against the ramp rate ΔΓ and the number of
  cycles, from extra ramps under ``outdir/extra`` when present.
- :func:`tap_law`: the fixed-Γ state under the smooth tap law ``A (1 - cos w t)`` against
  the paper's half sine, from extra fixed-Γ runs under ``outdir/extra`` when present.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ...analysis.arches import arch_labels, arch_table
from ...analysis.packing import packing_fractions
from ...analysis.stats import mean_err
from ...io.archive import load_tap, read_taps
from .beds import combine_beds
from .claims import EDGE, HALF, Claim, _curvature_claim, _decide_extremum, _fmt
from .data import ConfStats, ReproData
from .deltas import delta
from .verdicts import AGREES, Ramp, runs_mean

__all__ = ["explanations", "ns_shape", "power_needed", "ramp_rate", "slab_choice", "tap_law",
           "vertical_pairs"]


def power_needed(claims: Sequence[Claim]) -> dict | None:
    """Beds needed for 80 % power, for each claim not confirmed."""
    rows = ["| claim | verdict | beds | error σ | δ | power | beds for 80 % power |",
            "|---|---|---|---|---|---|---|"]
    n = 0
    for c in claims:
        if c.verdict == AGREES or not c.calibration:
            continue
        if not (math.isfinite(c.err) and math.isfinite(c.delta) and c.err > 0):
            continue
        need = c.beds_for_power
        txt = ("unknown" if need is None else
               "this run" if need <= c.n_beds else
               f"more than {need - 1}" if need > 10_000 else f"{need}")
        rows.append(f"| {c.claim} | {c.verdict} | {c.n_beds} | {_fmt(c.err)} | "
                    f"{_fmt(c.delta)} | {100 * c.calibration['power']:.0f} % | {txt} |")
        n += 1
    if not n:
        return None
    return {"title": "How many beds each open claim needs",
            "text": "Beds are the independent samples: the error of a claim falls as 1/√B "
                    "with the number of beds B, and its decision uses Student's t on B − 1 "
                    "degrees of freedom. The column gives the smallest B whose error δ / "
                    "(t_{B−1, 0.975} + t_{B−1, 0.8}) or less reaches 80 % power for an effect "
                    "of size δ (an '≈' claim: for the distance from its interval's edge), "
                    "the error of one bed taken from this run.", "table": rows}


def _ramp_configs(data: ReproData, paths: Sequence[Path]):
    """Positions of every reversible-branch tap of each bed: (gamma, list of confs)."""
    out = []
    for p in paths:
        t = read_taps(p)
        br = np.asarray(t["branch"]).astype(str)
        idx = np.flatnonzero(br == "reversible")
        gam = np.asarray(t["gamma"], float)[idx]
        confs = [load_tap(p, int(k)) for k in np.asarray(t["tap"])[idx]]
        order = np.argsort(gam, kind="stable")
        out.append((gam[order], [confs[i] for i in order]))
    return out


def slab_choice(data: ReproData, ramp_paths: Sequence[Path],
                slabs=((2.0, 2.0), (1.0, 4.0), (4.0, 4.0), (0.0, 0.0))) -> dict | None:
    """The φ-minimum contrast for several bulk slabs (distance from the base, from the top
    [d]); (0, 0) is the whole bed to the top of the highest disk."""
    if "reversible" not in data.ramps or len(ramp_paths) < 2:
        return None
    beds = _ramp_configs(data, ramp_paths)
    if any(not np.array_equal(beds[0][0], b[0]) for b in beds):
        return None
    rows = ["| slab (from base, from top) [d] | fall from low Γ | rise at high Γ | decision |",
            "|---|---|---|---|"]
    for lo, hi in slabs:
        y = []
        for _, confs in beds:
            y.append([packing_fractions(c["positions"], c["radii"], c["box"], bulk=(lo, hi))[
                "phi_bed" if (lo, hi) == (0.0, 0.0) else "phi_bulk"] for c in confs])
        r = Ramp(beds[0][0], np.asarray(y))
        i = r.extremum_by_bed("min", edge=EDGE, half=HALF)
        parts = {"low": combine_beds(i["low"], i["low_err"]),
                 "high": combine_beds(i["high"], i["high_err"])}
        v = _decide_extremum(parts, float(delta("phi_minimum")["value"]))
        rows.append(f"| {lo:g}, {hi:g} | {_fmt(parts['low'].value, parts['low'].err)} | "
                    f"{_fmt(parts['high'].value, parts['high'].err)} | {v} |")
    return {"title": "φ: the choice of slab",
            "text": "The paper does not say which part of the bed φ measures. The same "
                    "cross-fitted minimum test on φ measured in other slabs of the same "
                    "configurations (reversible branch) shows whether the verdict on the "
                    "slight rise at high Γ depends on that choice.", "table": rows}


def vertical_pairs(data: ReproData, collected: dict, *, span_max: float = 0.1) -> dict | None:
    """Where the near-vertical 2-disk arches are, and the chord that makes the lower disk
    count the upper one as a support."""
    rows = ["| Γ | 2-disk arches | span < 0.1 d | of those within 1 d of a side wall | "
            "lower disk's chord within 10° of vertical | three disks in a vertical line |",
            "|---|---|---|---|---|---|"]
    found = False
    for g, st in sorted((collected.get("states") or {}).items()):
        if not st or not st.get("confs"):
            continue
        n2 = nv = nwall = nchord = ncol = 0
        for c in st["confs"][data.burn:]:
            pos, rad = np.asarray(c["positions"]), np.asarray(c["radii"])
            left, right = np.asarray(c["left"]), np.asarray(c["right"])
            t = arch_table(arch_labels(left, right), pos, left, right)
            size = np.asarray(t["size"])
            span = np.asarray(t["span"])
            n2 += int((size == 2).sum())
            for a in np.flatnonzero((size == 2) & (span < span_max)):
                members = np.asarray(t["disks"].iloc[a])
                nv += 1
                lo_d, up_d = members[np.argsort(pos[members, 1])]
                x = pos[lo_d, 0]
                if min(x - rad[lo_d], c["box"].width - x - rad[lo_d]) < 1.0:
                    nwall += 1
                other = right[lo_d] if left[lo_d] == up_d else left[lo_d]
                if other >= 0:
                    v_up = pos[up_d] - pos[lo_d]
                    v_dn = pos[other] - pos[lo_d]
                    p_up = pos[lo_d] + v_up * rad[lo_d] / np.hypot(*v_up)
                    p_dn = pos[lo_d] + v_dn * rad[lo_d] / np.hypot(*v_dn)
                    ch = p_up - p_dn
                    ang = math.degrees(math.atan2(abs(ch[0]), abs(ch[1])))
                    if ang < 10.0:
                        nchord += 1
                    if abs(v_dn[0]) < 0.1 and v_dn[1] < 0:
                        ncol += 1
        if n2:
            found = True
            rows.append(f"| {g:g} | {n2} | {nv} ({100 * nv / n2:.1f} %) | "
                        f"{nwall} ({100 * nwall / max(nv, 1):.0f} %) | "
                        f"{nchord} ({100 * nchord / max(nv, 1):.0f} %) | "
                        f"{ncol} ({100 * ncol / max(nv, 1):.0f} %) |")
    if not found:
        return None
    return {"title": "The spike at span ≈ 0 for s = 2 (Fig. 6): near-vertical mutual pairs",
            "text": "A disk i counts a disk j above it as a support when the chord between "
                    "its two contact points passes below its centre. With its other support "
                    "nearly straight below and j nearly straight above, the chord is almost "
                    "vertical and crosses x = x_i far below the centre whenever the lower "
                    "contact is a hair to one side and the upper one a hair to the other: the "
                    "chord test passes and i and j become mutually stable. The paper's rules "
                    "as written do this: the chord test (Sec. III) has no condition on the "
                    "slope of the chord, and the side rule (x_k <= x_i is 'left') only decides "
                    "which slot j takes. The table counts these pairs in the stored "
                    "configurations, where they are (side walls or bulk), and how many have "
                    "the nearly vertical chord and a third disk straight below.",
            "table": rows}


def ramp_rate(outdir: Path, data: ReproData) -> dict | None:
    """⟨z⟩_support by Eq. (1) at Γ <= 0.6 on each ramp under ``outdir/extra`` (and on the
    standard ramps), per ΔΓ and cycle."""
    extra = sorted((Path(outdir) / "extra").glob("*.h5"))
    if not extra:
        return None
    from ...io.archive import read_config
    from ..pooling import tap_frame

    rows = ["| ramps | ΔΓ | cycle | branch | ⟨z⟩_support (Eq. 1), Γ ≤ 0.6 | taps |",
            "|---|---|---|---|---|---|"]
    frames = [("standard ramps", data.taps[data.taps["kind"] == "ramp"], 0.0134)]
    for p in extra:
        cfg = read_config(p)
        if cfg.protocol.kind != "anneal":
            continue
        frames.append((p.stem, tap_frame([read_taps(p)]), cfg.protocol.dgamma))
    for name, f, dg in frames:
        low = f[f["gamma"] <= EDGE + 1e-9]
        for (cyc, br), grp in low.groupby(["cycle", "branch"]):
            v = grp["z_support_eq1"].to_numpy(float)
            m, e = mean_err(v)
            rows.append(f"| {name} | {dg:g} | {cyc} | {br} | {_fmt(m, e)} | {v.size} |")
    return {"title": "⟨z⟩_support at low Γ against the ramp rate and the number of cycles",
            "text": "The paper reads ⟨z⟩_support ≈ 3.5 after a slow anneal. Faster ramps "
                    "(larger ΔΓ) and more cycles show how far the low-Γ state of this run is "
                    "from an annealed limit (errors here treat the taps as independent).",
            "table": rows}


def _arch_counts(path: Path, burn: int) -> np.ndarray:
    """n(s) of every tap of an archive after the first ``burn``: (T, K), index 0 is s = 1."""
    from ...io.archive import n_taps

    rows = []
    for k in range(burn, n_taps(path)):
        c = load_tap(path, k)
        t = arch_table(arch_labels(c["left"], c["right"]), c["positions"], c["left"],
                       c["right"])
        rows.append(np.bincount(np.asarray(t["size"], int), minlength=2)[1:])
    K = max((r.size for r in rows), default=1)
    return np.array([np.pad(r, (0, K - r.size)) for r in rows], float).reshape(-1, K)


def tap_law(outdir: Path, data: ReproData) -> dict | None:
    """The state at fixed Γ under the tap law ``A (1 - cos w t)`` (extra fixed-Γ runs under
    ``outdir/extra`` whose config says ``protocol.tap_law = "cosine"``) against the
    paper's half sine (this run's fixed-Γ runs at the same Γ): ⟨z⟩_support, φ, arches per
    disk, the share of 2-disk arches and the curvature of ln n(s), with errors over the
    independent runs (consecutive taps correlated)."""
    from ...io.archive import read_config

    extra = [p for p in sorted((Path(outdir) / "extra").glob("*.h5"))
             if read_config(p).protocol.tap_law != "sine"]
    if not extra:
        return None
    by_gamma: dict[float, list[Path]] = {}
    for p in extra:
        by_gamma.setdefault(float(read_config(p).protocol.gamma), []).append(p)
    stats = ("z_support_eq1", "phi_bulk", "arches_per_disk")
    rows = ["| Γ | tap law | runs × taps | ⟨z⟩_support (Eq. 1) | φ_bulk | arches per disk | "
            "share of s = 2 | curvature c of ln n(s) |", "|---|---|---|---|---|---|---|---|"]
    diffs: list[str] = []
    for g, paths in sorted(by_gamma.items()):
        law = read_config(paths[0]).protocol.tap_law
        cosine = {s: [read_taps(p)[s].to_numpy(float)[data.burn:] for p in paths]
                  for s in stats}
        cs = ConfStats(runs=[p.stem for p in paths], beds=list(range(len(paths))),
                       ns={"dynamic": [_arch_counts(p, data.burn) for p in paths]},
                       source=f"{law} law")
        K = max(a.shape[1] for a in cs.ns["dynamic"])
        cs.ns["dynamic"] = [np.pad(a, ((0, 0), (0, K - a.shape[1]))) for a in cs.ns["dynamic"]]
        sine = data.fixed.get(g)
        sine_cs = data.confs.get(g)
        if sine:
            for s_ in stats:
                (a, ea), (b, eb) = runs_mean(cosine[s_]), runs_mean(sine[s_])
                d, e = a - b, math.hypot(ea, eb)
                diffs.append(f"{s_} at Γ = {g:g}: {law} − sine = {_fmt(d, e)}"
                             f"{' (differs by more than 2σ)' if abs(d) > 2 * e else ''}")
        for name, series, conf in (("sine (paper)", sine, sine_cs), (law, cosine, cs)):
            if not series or conf is None:
                continue
            cells = [_fmt(*runs_mean(series[s])) for s in stats]
            two = sum(a[:, 1].sum() for a in conf.ns["dynamic"])
            tot = sum(a[:, 1:].sum() for a in conf.ns["dynamic"])
            curv = _curvature_claim(g, conf)
            c = _fmt(-curv.theta, curv.err) if math.isfinite(curv.theta) else "n/a"
            ntap = sum(len(a) for a in conf.ns["dynamic"])
            rows.append(f"| {g:g} | {name} | {len(conf.ns['dynamic'])} × "
                        f"{ntap // max(len(conf.ns['dynamic']), 1)} | {' | '.join(cells)} | "
                        f"{two / tot if tot else float('nan'):.3f} | {c} |")
    return {"title": "The tap law: half sine against A (1 − cos ωt)",
            "text": "The paper's lift y = A sin ωt starts with a jump of the base's velocity "
                    "to Aω, a blow to the bed; y = A (1 − cos ωt) over one period has the same "
                    "peak acceleration Γ = Aω² but starts and ends at rest. Both runs start "
                    "from the end of the same ramps, with the same seeds; the first "
                    f"{data.burn} taps of each run are left out. A state that does not depend "
                    "on the tap law shows the same numbers within their errors. Differences: "
                    + "; ".join(diffs) + ".",
            "table": rows}


def ns_shape(data: ReproData, claims: Sequence[Claim]) -> dict | None:
    """n(s) per configuration, ln n(s) and its successive slopes at each Γ whose curvature
    claim is not confirmed: a straight ln n(s) is an exponential, a concave one bends."""
    open_ids = {c.id for c in claims if c.id.startswith("ns_concave") and c.verdict != AGREES}
    rows = ["| Γ | s | n(s) per configuration | ln n(s) | slope to s + 1 |",
            "|---|---|---|---|---|"]
    found = False
    for g, cs in sorted(data.confs.items()):
        if f"ns_concave_{g:g}" not in open_ids:
            continue
        dyn = cs.ns["dynamic"]
        m = sum(a.sum(axis=0) for a in dyn) / max(sum(len(a) for a in dyn), 1)
        for s in range(2, m.size + 1):
            v = m[s - 1]
            if v <= 0:
                break
            nxt = m[s] if s < m.size else 0.0
            slope = f"{math.log(nxt) - math.log(v):.2f}" if nxt > 0 else "—"
            rows.append(f"| {g:g} | {s} | {v:.4g} | {math.log(v):.2f} | {slope} |")
            found = True
    if not found:
        return None
    return {"title": "The shape of n(s) where the second-order claim is not confirmed",
            "text": "At Γ = 0.71 arches of more than a few disks are rare, so ln n(s) is "
                    "measured over few sizes. Equal slopes from size to size mean a straight "
                    "ln n(s) (an exponential n(s)); the paper's fit lines bend down. The "
                    "smallest bend the claim allows (a factor 2 over the sizes seen) is large "
                    "when the sizes are few, and this run excludes it.", "table": rows}


def explanations(data: ReproData, collected: dict, claims: Sequence[Claim],
                 outdir: Path | None = None) -> list[dict]:
    """All explanations whose data are present."""
    ramp_paths = sorted({Path(a) for a in collected.get("archives", [])
                         if "ramps" in Path(a).parts})
    out = [power_needed(claims), ns_shape(data, claims), vertical_pairs(data, collected),
           slab_choice(data, ramp_paths)]
    if outdir is not None:
        out += [ramp_rate(outdir, data), tap_law(outdir, data)]
    return [e for e in out if e]
