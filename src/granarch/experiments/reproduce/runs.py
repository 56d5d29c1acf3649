"""The reproduction's runs: presets, their cost, and :func:`reproduce` (runs, figures,
claims, report)."""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

__all__ = ["PRESETS", "ReproducePlan", "estimate_core_hours", "reproduce", "tap_seconds"]


@dataclass(frozen=True)
class ReproducePlan:
    """What :func:`reproduce` runs. Lengths in d, Γ in g.

    ``runs`` beds each run ``cycles`` up-and-down ramps of step ``dgamma`` up to
    ``gamma_max``; the first ``fixed_runs`` of them are then tapped ``fixed_taps`` times at
    each of ``fixed_gammas``, starting from the end of their ramp (the reversible branch at
    Γ = 0). The first ``burn`` taps of each fixed-Γ run are left out of the statistics.
    """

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
    burn: int = 10
    calibrate_reps: int = 400

    def __post_init__(self) -> None:
        for name in ("n", "runs", "cycles", "fixed_taps", "calibrate_reps"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (0 if name ==
                                                                       "calibrate_reps" else 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not 0 <= self.fixed_runs <= self.runs:
            raise ValueError(f"fixed_runs must be in [0, runs={self.runs}], got "
                             f"{self.fixed_runs!r}")
        if not (self.dgamma > 0 and self.gamma_max >= self.dgamma):
            raise ValueError(f"need 0 < dgamma <= gamma_max, got dgamma={self.dgamma!r}, "
                             f"gamma_max={self.gamma_max!r}")
        if not 0 <= self.burn < self.fixed_taps:
            raise ValueError(f"burn must be in [0, fixed_taps), got {self.burn!r}")


PRESETS: dict[str, ReproducePlan] = {
    "toy": ReproducePlan("CI size: 64 disks, 4 Γ values, a few taps; decides nothing",
                         n=64, width=5.0, gamma_max=6.0, dgamma=2.0, cycles=1, runs=2,
                         fixed_taps=3, fixed_runs=2, burn=0, calibrate_reps=50),
    "quick": ReproducePlan("the paper's 512-disk bed, coarse ΔΓ = 0.6, one up-and-down ramp "
                           "on each of 2 beds, 12 taps at each fixed Γ; decides few claims",
                           dgamma=0.6, cycles=1, runs=2, fixed_taps=12, fixed_runs=2, burn=2,
                           calibrate_reps=200),
    "standard": ReproducePlan(
        "the paper's bed and ΔΓ = 0.0134: one full up-and-down cycle (957 taps) on each of 4 "
        "independent beds, then 100 taps at Γ = 0.71 and at 4.99 from the end of each ramp "
        "(400 taps at each Γ from 4 beds); sized for 2 cores", dgamma=0.0134, cycles=1,
        runs=4, fixed_taps=100, fixed_runs=4, burn=10),
    "full": ReproducePlan("the paper's statistics: ΔΓ = 0.0134, 2 cycles on 16 beds, 1000 "
                          "taps at Γ = 0.71 and 4.99 from each ramp", dgamma=0.0134,
                          cycles=2, runs=16, fixed_taps=1000, fixed_runs=16, burn=10),
}


#: steps of one tap and its settling of the paper's bed, ``STEPS_0 + STEPS_G * Γ``: a
#: least-squares line through every tap of the committed standard run (1914 ramp taps and
#: 400 fixed-Γ taps; 71 800 steps at Γ = 0.71 and 232 400 at 4.99 on average)
STEPS_0, STEPS_G = 70_900.0, 32_300.0
#: steps per second of one tapping run of the paper's bed while the other core runs another:
#: measured end to end on the project's 2-core Intel Xeon, ``reproduce --standard`` from an
#: empty folder on 2026-12-15 (10:27-11:34 UTC): 2 x 168.9 M ramp steps and 2 x 30.7 M
#: fixed-Γ steps in 3915 s, 51 000 steps/s per core. The same machine ran at half that
#: speed earlier the same day (26 100 steps/s per core in two ramps, projected from 18 min
#: of a run): the estimate can be short by up to 2x when the machine is slow
STEPS_PER_SECOND = 51_000.0


def tap_seconds(gamma: float, n: int = 512) -> float:
    """Wall seconds of one tap plus settle of an ``n``-disk bed at ``gamma`` [g] on one
    core: ``(STEPS_0 + STEPS_G Γ) / STEPS_PER_SECOND * n / 512``, about
    ``(1.4 + 0.63 Γ) n / 512`` s."""
    return (STEPS_0 + STEPS_G * max(float(gamma), 0.0)) / STEPS_PER_SECOND * n / 512


def estimate_core_hours(plan: ReproducePlan) -> float:
    """Core-hours of a plan: depositions, ramps and fixed-Γ runs from :func:`tap_seconds`."""
    from ...io.config import RunConfig
    from ..runner import gamma_schedule

    cfg = RunConfig().replace(**{"bed.n": plan.n, "bed.width": plan.width,
                                 "protocol.kind": "anneal", "protocol.gamma_max": plan.gamma_max,
                                 "protocol.dgamma": plan.dgamma, "protocol.cycles": plan.cycles})
    ramp = sum(tap_seconds(g, plan.n) for g, _, _ in gamma_schedule(cfg))
    deposit = 10.0 * plan.n / 512
    fixed = sum(tap_seconds(g, plan.n) for g in plan.fixed_gammas) * plan.fixed_taps
    return (plan.runs * (ramp + deposit) + plan.fixed_runs * fixed) / 3600.0


def _plan(preset, overrides) -> tuple[ReproducePlan, str]:
    if isinstance(preset, ReproducePlan):
        plan, name = preset, "custom"
    elif isinstance(preset, str):
        if preset not in PRESETS:
            raise ValueError(f"preset: unknown {preset!r}; allowed: {', '.join(PRESETS)}")
        plan, name = PRESETS[preset], preset
    else:
        raise TypeError(f"preset must be a preset name or a ReproducePlan, got "
                        f"{type(preset).__name__}")
    if overrides:
        bad = sorted(set(overrides) - set(asdict(plan)))
        if bad:
            raise ValueError(f"unknown plan field(s) {', '.join(bad)}; allowed: "
                             f"{', '.join(asdict(plan))}")
        plan, name = replace(plan, **overrides), f"{name} (modified)"
    return plan, name


def run_archives(outdir: Path, plan: ReproducePlan, *, scheduler=None, n_workers=None,
                 serial=False, progress=True) -> tuple[list[Path], list[Path], dict]:
    """Run (or resume, or keep) the ramps and the fixed-Γ runs of ``plan`` under
    ``outdir``; returns the ramp archives, the fixed-Γ archives and wall times."""
    from ...io.config import RunConfig
    from ..ensemble import apply, run_ensemble, run_one, tap_watch

    t0 = time.perf_counter()
    base = RunConfig().replace(**{
        "bed.n": plan.n, "bed.width": plan.width, "seed": plan.seed,
        "protocol.kind": "anneal", "protocol.gamma_max": plan.gamma_max,
        "protocol.dgamma": plan.dgamma, "protocol.cycles": plan.cycles,
    })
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
    # longest first (the high-Γ runs settle longest): 2 workers then each run one high- and
    # one low-Γ run instead of one of them running both high-Γ runs
    tasks.sort(key=lambda t: -tap_seconds(t[0].protocol.gamma, plan.n))
    fixed_sum = apply(run_one, tasks, scheduler=scheduler, n_workers=n_workers, serial=serial,
                      progress=progress, desc="fixed-Γ runs",
                      watch=tap_watch(tasks)) if tasks else []
    fixed = [Path(r["path"]) for r in fixed_sum]
    return ramps, fixed, {"wall_seconds_ramps": round(t_ramps, 1),
                          "wall_seconds_runs": round(time.perf_counter() - t0, 1)}


def reproduce(outdir: str | os.PathLike, preset: str | ReproducePlan = "quick", *,
              scheduler: str | None = None, n_workers: int | None = None,
              serial: bool = False, progress: bool = True, analyse_only: bool = False,
              **overrides) -> dict:
    """Run the paper's experiments, make the figures and write the report.

    Parameters
    ----------
    outdir : path-like
        Output folder: ``ramps/run-XXX.h5``, ``fixed/gamma-G-run-XXX.h5``, the figures,
        ``report.md``, ``claims.json``, ``taps.csv``, ``fig7_sizes.csv``. Archives already
        there of the same config are resumed or kept, so an interrupted reproduction
        continues where it stopped.
    preset : {"toy", "quick", "standard", "full"} or ReproducePlan
    scheduler : str, optional
        Dask scheduler address (``tcp://host:port``); default a LocalCluster.
    n_workers : int, optional
        Workers of the LocalCluster.
    serial : bool
        No Dask: run everything in this process.
    progress : bool
        tqdm bars.
    analyse_only : bool
        Run nothing: analyse the archives already in ``outdir`` (they must be finished).
    **overrides
        Fields of :class:`!ReproducePlan` to change (e.g. ``runs=1``).

    Returns
    -------
    dict
        ``report`` (Path), ``claims`` (list of :class:`!claims.Claim`), ``figures``,
        ``archives``, ``wall_seconds``, ``plan``, ``data``.
    """
    import matplotlib.pyplot as plt

    from ...io.tables import write_csv
    from ...plots import build_figures
    from ...plots.style import save
    from ..figdata import collect
    from .claims import claims_table, consistency_checks, fig7_table
    from .data import ReproData
    from .explain import explanations
    from .report import (
        fig7_frame,
        ramp_noise_frame,
        write_claims_json,
        write_report,
        write_tallies,
        write_taps_csv,
    )

    plan, name = _plan(preset, overrides)
    t0 = time.perf_counter()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    present = len(list((outdir / "ramps").glob("run-*.h5"))) + len(
        list((outdir / "fixed").glob("gamma-*.h5")))
    if analyse_only:
        ramps = sorted((outdir / "ramps").glob("run-*.h5"))
        fixed = sorted((outdir / "fixed").glob("gamma-*.h5"))
        if not ramps and not fixed:
            raise FileNotFoundError(f"{outdir}: no archives to analyse (ramps/, fixed/)")
        walls = {}
    else:
        ramps, fixed, walls = run_archives(outdir, plan, scheduler=scheduler,
                                           n_workers=n_workers, serial=serial,
                                           progress=progress)
    t_runs = time.perf_counter() - t0
    collected = collect(ramps + fixed, gammas=plan.fixed_gammas)
    data = ReproData.from_archives(ramps, fixed, collected=collected, burn=plan.burn)
    claims = claims_table(data, calibrate_reps=plan.calibrate_reps, seed=plan.seed)
    fig7 = fig7_table(data)
    checks = consistency_checks(data)
    noise = ramp_noise_frame(data)
    figs = build_figures(collected)
    fig_paths: list[Path] = []
    for fname, fig in figs.items():
        fig_paths += save(fig, outdir, fname)
        plt.close(fig)
    exps = explanations(data, collected, claims, outdir)
    wall = time.perf_counter() - t0
    settings = {"preset": name, **asdict(plan),
                "estimated_core_hours": round(estimate_core_hours(plan), 2),
                "archives": ", ".join(str(p.relative_to(outdir)) for p in ramps + fixed),
                "archives_present_at_start": f"{present} (resumed or kept, not rerun)",
                **walls, "wall_seconds_analysis": round(wall - t_runs, 1),
                "wall_seconds_total": round(wall, 1),
                "scheduler": scheduler or ("serial" if serial else "LocalCluster"),
                "cpu_count": os.cpu_count()}
    report = write_report(outdir, claims, fig_paths, settings, data, fig7, exps,
                          collected.get("skipped"), checks=checks, ramp_noise=noise)
    write_claims_json(outdir / "claims.json", claims, settings,
                      {"fig7_sizes": fig7, "consistency_checks": checks,
                       "explanations": exps})
    write_taps_csv(outdir / "taps.csv", data)
    write_tallies(outdir, data, seed=plan.seed)
    write_csv(outdir / "ramp_noise.csv", noise, float_format="%.6g")
    write_csv(outdir / "fig7_sizes.csv", fig7_frame(fig7), float_format="%.6g")
    return {"report": report, "claims": claims, "figures": fig_paths,
            "archives": ramps + fixed, "wall_seconds": wall, "plan": plan, "data": data,
            "collected": collected}
