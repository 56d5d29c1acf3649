"""``granarch demo``: deposit a bed, tap it at the paper's two amplitudes, show the arches.

One deposition, then ``taps`` taps at each Γ in turn (default 0.71 then 4.99), each Γ a
fixed-Γ run archived by :func:`granarch.experiments.runner.run` (the second starts from the
last tap of the first). For each Γ the last configuration is exported for OVITO
(:func:`granarch.io.export.export_tap`) and drawn Fig. 2 style
(:func:`granarch.plots.figures.plot_bed`) into ``snapshots.png``. With the defaults (the
paper's 512-disk bed, 3 taps at each Γ) it takes about a minute on one core.

What it prints (:func:`format_report`): one row per tap with the structure in words, a key
to the columns, the arches of every size found after each tap (disks in no arch are counted
apart, not as arches of one disk), and a plain statement that a few taps from one deposit
are not the steady state the paper measures, with the commands that are.
"""

from __future__ import annotations

import math
import os
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["run_demo", "demo_outputs", "steady_estimates", "format_table", "format_arches",
           "format_report", "STEADY_COMMANDS"]

#: Commands that run the paper's steady-state statistics (shown by the demo).
STEADY_COMMANDS = (
    ("granarch fixed examples/paper-fixed.toml -o fixed.h5",
     "1000 taps at Γ = 0.71 on the paper's bed; --gamma 4.99 for the loose state"),
    ("granarch reproduce --standard -o report/",
     "the paper's ramps (ΔΓ = 0.0134) on 4 beds, then 100 taps at Γ = 0.71 and 4.99 from "
     "each: the paper's figures and a report of each claim (hours: printed before it "
     "starts)"),
)

_COLUMNS = (
    # (header line 1, header line 2, width, key in a row, format)
    ("Γ", "[g]", 6, "gamma", "{:6.2f}"),
    ("tap", "", 4, "tap", "{:4d}"),
    ("⟨z⟩", "", 6, "z_mean", "{:6.3f}"),
    ("support", "counted", 8, "z_support_direct", "{:8.3f}"),
    ("support", "Eq. 1", 8, "z_support_eq1", "{:8.3f}"),
    ("φ", "bulk", 7, "phi_bulk", "{:7.4f}"),
    ("arches", "per disk", 8, "arches_per_disk", "{:8.4f}"),
)

_KEY = (
    "⟨z⟩: contacts per disk (a base contact counts twice). support: supporting contacts per "
    "disk, ⟨z⟩_support, counted from the contacts and from the arch sizes by the paper's "
    "Eq. (1); the two agree when every disk has two supports. φ bulk: packing fraction of "
    "the slab away from the base and the free surface. arches per disk: number of arches / "
    "number of disks."
)


def format_table(rows: Sequence[dict]) -> str:
    """Fixed-width table of demo rows, one per tap, headers in words (keys as written by
    :func:`run_demo`)."""
    head1 = " ".join(f"{c[0]:>{c[2]}}" for c in _COLUMNS)
    head2 = " ".join(f"{c[1]:>{c[2]}}" for c in _COLUMNS)
    lines = [head1, head2, "-" * len(head1)]
    for r in rows:
        lines.append(" ".join(c[4].format(r[c[3]]) for c in _COLUMNS))
    return "\n".join(lines)


def format_arches(rows: Sequence[dict]) -> str:
    """The arches after each tap as a table: the disks in no arch, then the number of arches
    of every size ``s >= 2`` up to the largest seen in any row (no size left out).

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`run_demo` (``gamma``, ``tap``, ``n_s``: n(s) with ``n_s[0]`` the
        disks in no arch and ``n_s[s - 1]`` the arches of ``s >= 2`` disks).
    """
    from ..analysis.stats import pad_counts

    # at least the column s = 2, so that a table of beds without arches still reads as one
    counts = pad_counts([r["n_s"] for r in rows], width=2, dtype=np.int64)
    smax = counts.shape[1]
    w = max(3, len(str(int(counts[:, 1:].max(initial=0)))) + 1)
    head = (f"{'Γ':>6} {'tap':>4} {'in no arch':>10} | {'arches':>6}  s = "
            + " ".join(f"{s:>{w}d}" for s in range(2, smax + 1)))
    lines = [head, "-" * len(head)]
    for r, c in zip(rows, counts, strict=True):
        lines.append(f"{r['gamma']:6.2f} {r['tap']:4d} {int(c[0]):10d} | {int(c[1:].sum()):6d}"
                     "      " + " ".join(f"{int(v):>{w}d}" for v in c[1:]))
    return "\n".join(lines)


def steady_estimates(speed: float = 1.0, own_load: float = 0.0) -> list[str]:
    """How long each of :data:`STEADY_COMMANDS` takes here, one phrase per command.

    Parameters
    ----------
    speed : float
        This machine's time over :func:`granarch.experiments.reproduce.runs.tap_seconds`'
        (:func:`granarch.experiments.estimate.machine_speed` of a tap measured here).
    own_load : float
        The demo's own part of the load average (see
        :func:`granarch.experiments.estimate.run_seconds`).

    Returns
    -------
    list of str
        For ``fixed``: 1000 taps at Γ = 0.71 of the paper's bed on one core, at the rate of
        taps at 0.71; for ``reproduce --standard``: its core-hours shared among the cores
        free now.
    """
    from .estimate import format_duration, run_seconds, taps_seconds
    from .reproduce import PRESETS, estimate_core_hours

    fixed = taps_seconds(0.71, 1000, 512, speed=speed)
    plan = PRESETS["standard"]
    wall, usable, free = run_seconds(estimate_core_hours(plan) * 3600 * speed, plan.runs,
                                     own_load=own_load)
    return [f"about {format_duration(fixed)} on one core at this machine's speed (the rate "
            "of taps at Γ = 0.71)",
            f"about {format_duration(wall)} here ({free:.1f} of {usable} cores free now)"]


def _steady_note(rows: Sequence[dict], gammas: Sequence[float], taps: int,
                 seconds_per_tap: float | None, speed: float | None = None,
                 own_load: float = 0.0) -> str:
    from ..analysis.stats import mean_err
    from ..plots.style import format_value

    parts = []
    for g in gammas:
        phi = np.array([r["phi_bulk"] for r in rows if abs(r["gamma"] - g) < 1e-9])
        if phi.size:
            m, err = mean_err(phi)
            parts.append(f"Γ = {g:g}: φ bulk = {format_value(float(m), float(err))}")
    what = "these taps" if taps != 1 else "this tap"
    lines = [
        f"Not a steady state: {taps} tap{'s' if taps != 1 else ''} at each Γ from one "
        f"deposit {'are' if taps != 1 else 'is'} far too few. The bed keeps the memory of "
        "its deposition, so the dense state at Γ = 0.71 and the loose state at Γ = 4.99 are "
        f"not reached yet ({'; '.join(parts)}, mean ± s.e. over {what}; the paper's "
        "steady states differ clearly, its Fig. 3). Steady-state statistics take hundreds "
        "of taps at each Γ:",
    ]
    text = textwrap.fill(lines[0], width=92, break_on_hyphens=False)
    cmds = [[c, why] for c, why in STEADY_COMMANDS]
    if speed is None and seconds_per_tap and rows and gammas:
        # the measured taps were those of the last Γ, on the demo's bed
        n = int(np.sum(np.arange(1, len(rows[0]["n_s"]) + 1) * rows[0]["n_s"]))
        from .estimate import machine_speed

        speed = machine_speed(seconds_per_tap, gammas[-1], n)
    if speed:
        for cmd, when in zip(cmds, steady_estimates(speed, own_load), strict=True):
            cmd[1] += f"\n      {when}"
    return text + "\n" + "\n".join(f"  {c}\n      {why}" for c, why in cmds)


def format_report(rows: Sequence[dict], *, gammas: Sequence[float], taps: int,
                  seconds_per_tap: float | None = None, speed: float | None = None,
                  own_load: float = 0.0) -> str:
    """Everything the demo prints: the table, its key, the arches after each tap and the
    note on the steady state.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`run_demo`.
    gammas : sequence of float
        The demo's Γ values [g], in order.
    taps : int
        Taps at each Γ.
    seconds_per_tap : float, optional
        Wall seconds of one tap at the last Γ, measured on the demo's bed: the machine's
        speed for the time estimates (each scaled to the Γ and bed of its command).
    speed : float, optional
        The machine's speed itself (see :func:`steady_estimates`); replaces
        ``seconds_per_tap``.
    own_load : float
        The demo's own part of the load average (see :func:`steady_estimates`).
    """
    n_disks = int(np.sum(np.arange(1, len(rows[0]["n_s"]) + 1) * rows[0]["n_s"])) if rows else 0
    parts = [format_table(rows), textwrap.fill(_KEY, width=92), "",
             textwrap.fill(f"Arches after each tap: the number of the {n_disks} disks that are "
                           "in no arch, then the number of arches of s disks for every s "
                           "(an arch is a chain of s >= 2 mutually stable disks).", width=92),
             format_arches(rows), "", _steady_note(rows, gammas, taps, seconds_per_tap, speed,
                                                     own_load)]
    return "\n".join(parts)


def demo_outputs(outdir: str | os.PathLike, gammas: Sequence[float] = (0.71, 4.99)
                 ) -> list[Path]:
    """The files and folders :func:`run_demo` writes into ``outdir``.

    Parameters
    ----------
    outdir : path-like
        The demo's output folder.
    gammas : sequence of float
        Its tapping amplitudes [g].

    Returns
    -------
    list of pathlib.Path
        One archive ``demo-gamma-G.h5`` and its tap folder, and one export folder
        ``ovito-gamma-G`` per Γ, then ``snapshots.png`` and ``snapshots.pdf``.
    """
    outdir = Path(outdir)
    names = [f"{float(g):g}" for g in gammas]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        same = [repr(float(g)) for g, n in zip(gammas, names, strict=True) if n == dup]
        raise ValueError(f"gammas {' and '.join(same)} would write one file "
                         f"(demo-gamma-{dup}.h5): give each Γ once (more taps: --taps)")
    out: list[Path] = []
    for g in gammas:
        h5 = outdir / f"demo-gamma-{g:g}.h5"
        out += [h5, h5.with_name(h5.name + ".taps"), outdir / f"ovito-gamma-{g:g}"]
    return out + [outdir / "snapshots.png", outdir / "snapshots.pdf"]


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
        ``rows`` (one per tap: ``gamma`` [g], ``tap``, the statistics, ``n_s`` as an int64
        array with ``n_s[0]`` the disks in no arch), ``table`` (the text the demo prints,
        :func:`!format_report`), ``archives``, ``snapshot`` (PNG path), ``exports`` (paths),
        ``seconds_per_tap`` (wall-clock seconds per tap of the last Γ), ``wall_seconds``.
    """
    import matplotlib.pyplot as plt

    from ..analysis.arches import arch_labels, size_distribution
    from ..io.archive import load_tap, read_taps
    from ..io.config import RunConfig
    from ..io.export import export_tap
    from ..plots.figures import largest_arch, plot_bed
    from ..plots.style import new_figure, save
    from .runner import run

    t0 = time.perf_counter()
    demo_outputs(outdir, gammas)  # checks that no two Γs share a file
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    base = RunConfig().replace(**{"bed.n": n, "bed.width": width, "seed": seed,
                                  "protocol.kind": "fixed", "protocol.taps": taps})
    archives: list[Path] = []
    start = "deposit"
    per_tap = per_tap_gamma = None
    for g in gammas:
        cfg = base.replace(**{"protocol.gamma": float(g), "protocol.start": start})
        path = outdir / f"demo-gamma-{g:g}.h5"
        t_run = time.perf_counter()
        run(cfg, path, progress=progress, overwrite=overwrite)
        if start != "deposit":  # a run without the deposition: the time of its taps alone
            per_tap, per_tap_gamma = (time.perf_counter() - t_run) / taps, float(g)
        archives.append(path)
        start = str(path.resolve())

    rows, exports, beds = [], [], []
    for path in archives:
        t = read_taps(path)
        for j in range(len(t["tap"])):
            conf = load_tap(path, int(t["tap"][j]))
            rows.append({"gamma": float(t["gamma"][j]), "tap": int(t["tap"][j]),
                         **{k: float(t[k][j]) for k in ("z_mean", "z_support_direct",
                                                          "z_support_eq1", "phi_bulk",
                                                          "arches_per_disk")},
                         "n_s": size_distribution(arch_labels(conf["left"], conf["right"]))})
        beds.append(load_tap(path, -1))
        exports += export_tap(path, -1, outdir / f"ovito-gamma-{beds[-1]['gamma']:g}")

    fig, axes = new_figure(1, len(beds), width=3.3, height=3.3 + 0.12 * n / width,
                           layout="constrained")
    # one colour scale of the arch sizes for all the panels, its bar beside the last
    smax = largest_arch(*[(b["left"], b["right"]) for b in beds])
    for k, (ax, b) in enumerate(zip(axes[0], beds, strict=True)):
        plot_bed(b["positions"], b["radii"], b["left"], b["right"], width=b["box"].width,
                 ax=ax, title=rf"$\Gamma = {b['gamma']:g}$, tap {b['tap']}",
                 size_max=smax, colorbar=k == len(beds) - 1)
    png, _ = save(fig, outdir, "snapshots")
    plt.close(fig)
    from .estimate import machine_speed

    # the machine's speed from the taps timed here, at their own Γ and on their own bed
    speed = machine_speed(per_tap, per_tap_gamma, n) if per_tap else None
    # this process kept one core busy: its share of the 1-minute load average
    own_load = 1.0 - math.exp(-(time.perf_counter() - t0) / 60.0)
    return {"rows": rows,
            "table": format_report(rows, gammas=gammas, taps=taps, speed=speed,
                                   own_load=own_load),
            "archives": archives, "snapshot": png, "exports": exports,
            "seconds_per_tap": per_tap, "wall_seconds": time.perf_counter() - t0}
