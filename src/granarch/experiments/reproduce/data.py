"""The reproduction's data, per independent run: ramps per bed, fixed-Γ series per run, and
per-configuration arch counts of the fixed-Γ runs (dynamic and static supports).

Everything the claims need is kept *per run and in tap order*, because errors come from
independent runs and from the autocorrelation of consecutive taps, never from pooling
correlated taps as if independent.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis.arches import arch_labels, arch_table
from ...analysis.stats import pad_counts
from ...io.archive import read_taps
from ..pooling import tap_frame
from .verdicts import Ramp

__all__ = ["ReproData", "TAP_COLUMNS", "bed_of"]


def bed_of(label: str) -> int:
    """The bed of a run label: ``ramp-002`` and ``gamma-0.71-run-002`` (the fixed-Γ run
    started from the end of ramp 2) both belong to bed 2; -1 when the label names none."""
    name = Path(str(label)).name
    m = re.search(r"(?:ramp|run)-(\d+)(?:\.h5)?$", name)
    return int(m.group(1)) if m else -1

#: Columns of ``taps.csv`` (one row per tap of every archive).
TAP_COLUMNS = ("run", "kind", "bed", "tap", "gamma", "branch", "cycle", "z_mean",
               "z_support_direct", "z_support_eq1", "phi_bulk", "arches_per_disk",
               "n_arches", "n_without_two_supports", "settle_steps", "settle_time")

RAMP_STATS = ("z_mean", "z_support_direct", "z_support_eq1", "phi_bulk", "phi_bed",
              "arches_per_disk")


@dataclass
class ConfStats:
    """Per-configuration counts at one Γ (fixed-Γ runs, or the reversible-branch window
    that stands for the state), one entry per run in tap order.

    ``ns[criterion]``: list of (T_r, K) n(s) arrays (``dynamic``, ``random``, ``lowest``),
    index 0 is s = 1; ``spans``: list per run of lists of (sizes, spans) per configuration;
    ``source``: where the configurations come from; ``beds``: the bed of each run."""

    runs: list[str] = field(default_factory=list)
    beds: list[int] = field(default_factory=list)
    ns: dict[str, list[np.ndarray]] = field(default_factory=dict)
    spans: list[list[tuple[np.ndarray, np.ndarray]]] = field(default_factory=list)
    n_disks: int = 0
    source: str = "fixed-Γ runs"

    def count(self, criterion: str, s_min: int, s_max: int | None = None) -> list[np.ndarray]:
        """Arches with ``s_min <= s <= s_max`` per configuration, per run."""
        out = []
        for a in self.ns[criterion]:
            hi = a.shape[1] if s_max is None else min(s_max, a.shape[1])
            out.append(a[:, s_min - 1:hi].sum(axis=1) if hi >= s_min else np.zeros(len(a)))
        return out


@dataclass
class ReproData:
    """What the claims are computed from.

    Attributes
    ----------
    taps : pandas.DataFrame
        Every tap of every archive (:data:`TAP_COLUMNS` among its columns).
    ramps : dict
        branch (``irreversible``, ``reversible``) -> statistic -> :class:`Ramp` (one row per
        bed), when at least two beds ran the same schedule.
    fixed : dict
        Γ -> statistic -> list of per-run arrays in tap order (after ``burn`` taps), and
        ``source``: the fixed-Γ runs, or (when there are none at that Γ) the taps of the
        reversible branch in the window that stands for the state
        (:func:`granarch.experiments.figdata.select_taps`), one series per bed.
    confs : dict
        Γ -> :class:`ConfStats`.
    burn : int
        Taps dropped at the start of each fixed-Γ run (the run starts from the end of a
        ramp, at Γ = 0, and needs a few taps to reach the state at its Γ).
    """

    taps: pd.DataFrame
    ramps: dict
    fixed: dict
    confs: dict
    burn: int

    @classmethod
    def from_archives(cls, ramp_paths: Sequence, fixed_paths: Sequence, *,
                      collected: dict | None = None, burn: int = 10) -> ReproData:
        """Assemble from the archives (and, for the per-configuration counts, the
        ``states`` of :func:`granarch.experiments.figdata.collect` on the same archives)."""
        ramp_paths = [Path(p) for p in ramp_paths]
        fixed_paths = [Path(p) for p in fixed_paths]
        tables, labels = [], []
        for i, p in enumerate(ramp_paths):
            tables.append(read_taps(p))
            labels.append(f"ramp-{i:03d}")
        for p in fixed_paths:
            tables.append(read_taps(p))
            labels.append(p.stem)
        taps = tap_frame(tables, labels=labels) if tables else pd.DataFrame()
        if len(taps):
            taps.insert(1, "kind", np.where(taps["branch"] == "fixed", "fixed", "ramp"))
            taps.insert(2, "bed", [bed_of(r) for r in taps["run"]])
        ramps = cls._ramps(taps, len(ramp_paths))
        fixed: dict = {}
        if len(taps):
            for (g, run), grp in taps[taps["kind"] == "fixed"].groupby(["gamma", "run"]):
                grp = grp.sort_values("tap", kind="stable").iloc[burn:]
                d = fixed.setdefault(float(g), {"source": "fixed-Γ runs"})
                for s in RAMP_STATS + ("n_arches",):
                    d.setdefault(s, []).append(grp[s].to_numpy(float))
                d.setdefault("runs", []).append(run)
                d.setdefault("beds", []).append(bed_of(run))
        confs = {}
        for g, st in ((collected or {}).get("states") or {}).items():
            if not (st and st.get("confs")):
                continue
            from_ramps = all(c.get("branch") == "reversible" for c in st["confs"])
            confs[float(g)] = cls._conf_stats(st, 0 if from_ramps else burn)
            if from_ramps:
                gu = st["gamma_used"]
                confs[float(g)].source = (f"reversible-branch configurations with Γ ∈ "
                                          f"[{min(gu):.3f}, {max(gu):.3f}]")
            if from_ramps and float(g) not in fixed and len(taps):
                # no fixed-Γ run: the reversible-branch window that stands for the state
                lo, hi = min(st["gamma_used"]), max(st["gamma_used"])
                r = taps[(taps["branch"] == "reversible") & (taps["gamma"] >= lo - 1e-9)
                         & (taps["gamma"] <= hi + 1e-9)]
                d = fixed.setdefault(float(g), {
                    "source": f"reversible-branch taps with Γ ∈ [{lo:.3f}, {hi:.3f}]"})
                for run, grp in r.groupby("run"):
                    grp = grp.sort_values("tap", kind="stable")
                    for s in RAMP_STATS + ("n_arches",):
                        d.setdefault(s, []).append(grp[s].to_numpy(float))
                    d.setdefault("runs", []).append(run)
                    d.setdefault("beds", []).append(bed_of(run))
        return cls(taps=taps, ramps=ramps, fixed=fixed, confs=confs, burn=burn)

    @staticmethod
    def _ramps(taps: pd.DataFrame, n_beds: int) -> dict:
        out: dict = {}
        if n_beds < 2 or not len(taps):
            return out
        r = taps[taps["kind"] == "ramp"]
        for br in ("irreversible", "reversible"):
            sub = r[r["branch"] == br]
            if not len(sub):
                continue
            grids = [np.sort(g["gamma"].to_numpy(float)) for _, g in sub.groupby("bed")]
            if len(grids) < 2 or any(not np.array_equal(grids[0], g) for g in grids):
                continue  # beds not finished or on different schedules
            if np.unique(grids[0]).size != grids[0].size:
                continue  # several cycles: one tap per Γ per bed is expected here
            out[br] = {}
            for s in RAMP_STATS:
                rows = [g.sort_values("gamma")[s].to_numpy(float)
                        for _, g in sub.groupby("bed")]
                out[br][s] = Ramp(grids[0], np.vstack(rows))
        return out

    @staticmethod
    def _conf_stats(state: dict, burn: int) -> ConfStats:
        st = state["static"]
        confs = state["confs"]
        archive = np.asarray(st["archive"]).astype(str)
        tap = np.asarray(st["tap"], int)
        out = ConfStats(n_disks=int(len(confs[0]["positions"])))
        for crit in ("dynamic", "random", "lowest"):
            out.ns[crit] = []
        for run in dict.fromkeys(archive.tolist()):
            idx = np.flatnonzero(archive == run)
            idx = idx[np.argsort(tap[idx], kind="stable")][burn:]
            if not idx.size:
                continue
            out.runs.append(Path(run).stem)
            out.beds.append(bed_of(run))
            for crit in ("dynamic", "random", "lowest"):
                out.ns[crit].append(np.asarray(st["per_conf"][crit])[idx])
            sp = []
            for i in idx:
                c = confs[i]
                t = arch_table(arch_labels(c["left"], c["right"]), c["positions"], c["left"],
                               c["right"])
                sp.append((np.asarray(t["size"], int), np.asarray(t["span"], float)))
            out.spans.append(sp)
        # common width of the n(s) arrays
        allrows = [a for crit in out.ns for a in out.ns[crit]]
        if allrows:
            K = max(a.shape[1] for a in allrows)
            for crit in out.ns:
                out.ns[crit] = [pad_counts(a, K, a.dtype) for a in out.ns[crit]]
        return out
