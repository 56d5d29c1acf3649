"""``granarch demo``: deposit a bed, tap it at the paper's two amplitudes, show the arches.

One deposition, then ``taps`` taps at each Γ in turn (default 0.71 then 4.99), each Γ a
fixed-Γ run archived by :func:`granarch.experiments.runner.run` (the second starts from the
last tap of the first). For each Γ the last configuration is exported for OVITO
(:func:`granarch.io.export.export_tap`) and drawn Fig. 2 style
(:func:`granarch.plots.plot_snapshot`) into ``snapshots.png``. With the defaults (the paper's
512-disk bed, 3 taps at each Γ) it takes about 1-2 minutes on one core.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["run_demo", "format_table"]


def _ns_text(n_s: np.ndarray, smax: int = 6) -> str:
    parts = [f"{int(v)}" for v in n_s[:smax]]
    return " ".join(parts) + (" …" if n_s.size > smax else "")


def format_table(rows: Sequence[dict]) -> str:
    """Fixed-width text table of demo rows (keys as written by :func:`run_demo`)."""
    head = (f"{'Γ [g]':>6} {'tap':>4} {'⟨z⟩':>6} {'zs(dir)':>7} {'zs(Eq1)':>7} "
            f"{'φ bulk':>7} {'arch/N':>7}  n(s), s = 1, 2, ...")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['gamma']:6.2f} {r['tap']:4d} {r['z_mean']:6.3f} "
                     f"{r['z_support_direct']:7.3f} {r['z_support_eq1']:7.3f} "
                     f"{r['phi_bulk']:7.4f} {r['arches_per_disk']:7.4f}  {r['n_s']}")
    return "\n".join(lines)


def run_demo(outdir: str | os.PathLike = "demo-output", *, n: int = 512, width: float = 13.91,
             seed: int = 1, taps: int = 3, gammas: Sequence[float] = (0.71, 4.99),
             progress: bool = True, overwrite: bool = True) -> dict:
    """Run the demo and write its files into ``outdir``.

    Parameters
    ----------
    outdir : path-like
        Output folder (created).
    n : int
        Number of disks.
    width : float
        Box width [d].
    seed : int
        Seed of the initial state.
    taps : int
        Taps at each Γ.
    gammas : sequence of float
        Tapping amplitudes [g], in the order they are applied.
    progress, overwrite : bool
        tqdm bars; replace archives already in ``outdir``.

    Returns
    -------
    dict
        ``rows`` (one per tap: gamma, tap, the statistics, n_s text), ``table`` (text),
        ``archives``, ``snapshot`` (PNG path), ``exports`` (paths), ``wall_seconds``.
    """
    import matplotlib.pyplot as plt

    from ..analysis.arches import arch_labels, size_distribution
    from ..io.archive import load_tap, read_taps
    from ..io.config import RunConfig
    from ..io.export import export_tap
    from ..plots.data import snapshot_data
    from ..plots.figures import plot_snapshot
    from ..plots.style import new_figure, save
    from .runner import run

    t0 = time.perf_counter()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    base = RunConfig().replace(**{"bed.n": n, "bed.width": width, "seed": seed,
                                  "protocol.kind": "fixed", "protocol.taps": taps})
    archives: list[Path] = []
    start = "deposit"
    for g in gammas:
        cfg = base.replace(**{"protocol.gamma": float(g), "protocol.start": start})
        path = outdir / f"demo-gamma-{g:g}.h5"
        run(cfg, path, progress=progress, overwrite=overwrite)
        archives.append(path)
        start = str(path.resolve())

    rows, exports, snaps = [], [], []
    for path in archives:
        t = read_taps(path)
        for j in range(len(t["tap"])):
            conf = load_tap(path, int(t["tap"][j]))
            n_s = size_distribution(arch_labels(conf["left"], conf["right"]))
            rows.append({"gamma": float(t["gamma"][j]), "tap": int(t["tap"][j]),
                         **{k: float(t[k][j]) for k in ("z_mean", "z_support_direct",
                                                          "z_support_eq1", "phi_bulk",
                                                          "arches_per_disk")},
                         "n_s": _ns_text(n_s)})
        last = load_tap(path, -1)
        snaps.append(snapshot_data(last, title=rf"$\Gamma = {last['gamma']:g}$"))
        exports += export_tap(path, -1, outdir / f"ovito-gamma-{last['gamma']:g}")

    fig, axes = new_figure(1, len(snaps), width=3.3, height=3.3 + 0.12 * n / width,
                           layout="constrained")
    for ax, d in zip(axes[0], snaps, strict=True):
        plot_snapshot(d, ax=ax)
    png, _ = save(fig, outdir, "snapshots")
    plt.close(fig)
    return {"rows": rows, "table": format_table(rows), "archives": archives,
            "snapshot": png, "exports": exports, "wall_seconds": time.perf_counter() - t0}
