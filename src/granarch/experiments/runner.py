"""Tapping experiments (paper Sec. IV): annealing ramps and fixed-Γ runs, archived tap by
tap with an exact resume.

A run is: the start state (a new deposition, or the last tap of another archive), then one
tap per entry of :func:`gamma_schedule`. Each tap is ``sim.tap(gamma)`` (half-sine lift,
then settling until the supports are unchanged for the settle window), then
:func:`granarch.structure`, then one atomic append to the archive that also stores the full
simulation state (:mod:`granarch.io.archive`). The taps draw no random numbers, so a run
continued from its checkpoint (:func:`resume`) repeats the uninterrupted run bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm.auto import tqdm

from .. import __version__
from ..analysis.structure import structure
from ..engine.simulation import Simulation
from ..io import archive
from ..io.config import ConfigError, RunConfig
from ..jit import compile_notice
from ..protocol.deposit import deposit
from .driver import Experiment, RunInterrupted, resume_experiment, run_experiment
from .progress import COMPILE_MESSAGE, DEPOSITION_TIME, DepositionProgress

__all__ = ["TAPPING", "RunInterrupted", "gamma_schedule", "n_done", "planned_taps", "resume",
           "run", "start_state"]


#: the most taps one run schedules (a plan beyond is a mistake in the config)
MAX_SCHEDULE = 10**8


def planned_taps(cfg: RunConfig) -> int:
    """The number of taps :func:`gamma_schedule` plans, without building it."""
    p = cfg.protocol
    if p.kind == "fixed":
        return int(p.taps)
    K = int(math.floor(p.gamma_max / p.dgamma + 1e-9))
    return (K + 1) + K + (p.cycles - 1) * 2 * K  # up and down, turning points once


def gamma_schedule(cfg: RunConfig) -> list[tuple[float, str, int]]:
    """The planned taps of a run: ``(gamma [g], branch, cycle)`` per tap.

    Anneal: Γ_k = k ΔΓ for k = 0 .. K with K = floor(Γ_max/ΔΓ) (to within 1e-9), up the ramp
    and back down to 0, ``cycles`` times, as a triangle wave whose turning points are not
    repeated: 0, ΔΓ, ..., KΔΓ, (K-1)ΔΓ, ..., 0, ΔΓ, ..., 0. The first increasing ramp
    (k = 0..K of cycle 0) is the ``"irreversible"`` branch, every later tap ``"reversible"``;
    a cycle is one ramp up and one down (a paper-default cycle has 957 taps).

    Fixed: ``taps`` taps at ``gamma``, branch ``"fixed"``, cycle 0.
    """
    p = cfg.protocol
    n = planned_taps(cfg)
    if n > MAX_SCHEDULE:
        keys = ("protocol.taps" if p.kind == "fixed" else
                f"protocol.gamma_max = {p.gamma_max:g}, dgamma = {p.dgamma:g}, cycles = "
                f"{p.cycles}")
        raise ValueError(f"{keys}: the schedule has {n:.3g} taps, more than granarch "
                         f"schedules ({MAX_SCHEDULE:.0e}); check the config")
    if p.kind == "fixed":
        return [(float(p.gamma), "fixed", 0)] * p.taps
    K = int(math.floor(p.gamma_max / p.dgamma + 1e-9))
    up = list(range(K + 1))
    down = list(range(K - 1, -1, -1))
    out: list[tuple[float, str, int]] = []
    for c in range(p.cycles):
        ramp_up = up if c == 0 else up[1:]
        for k in ramp_up:
            out.append((k * p.dgamma, "irreversible" if c == 0 else "reversible", c))
        for k in down:
            out.append((k * p.dgamma, "reversible", c))
    return out


def typical_deposition_time(cfg: RunConfig) -> float | None:
    """How long the deposition of ``cfg``'s bed typically lasts [sqrt(d/g)]: that of the
    paper's bed (:data:`granarch.experiments.progress.DEPOSITION_TIME`) when the bed is the
    paper's (512 disks of diameter 1, 13.91 d, dropped from 100 d), else None (unknown)."""
    b = cfg.bed
    paper = type(b)()
    same = all(getattr(b, f) == getattr(paper, f) for f in ("n", "width", "height", "radius",
                                                            "polydispersity"))
    return DEPOSITION_TIME if same else None


def start_state(cfg: RunConfig, *, progress: bool = False) -> Simulation:
    """The state the run starts from: a new deposition (``protocol.start = "deposit"``) or
    the checkpoint of the archive named by ``protocol.start``, whose bed, contact law and
    integration settings must be those of ``cfg``."""
    p = cfg.protocol
    if p.start == "deposit":
        b = cfg.bed
        # cold kernel cache: the first chunk compiles for a minute, with a ticker; then the
        # bar counts simulated time, against the paper's deposition for the paper's bed
        tick = DepositionProgress(compile_notice(), progress, dt=cfg.integration.dt,
                                  typical=typical_deposition_time(cfg))
        try:
            return deposit(b.n, b.width, cfg.seed, height=b.height,
                           max_time=cfg.integration.max_settle_time, radii=b.radii(cfg.seed),
                           velocity_std=b.velocity_std, box=cfg.box(), progress=tick,
                           **cfg.sim_kwargs())
        finally:
            tick.close()
    src = Path(p.start)
    other = archive.read_config(src)
    diff = [d for d in archive.config_diff(other, cfg)
            if d.split(".")[0] in ("bed", "contact", "integration")]
    if diff:
        raise ConfigError(f"protocol.start: {src} was run with a different bed, contact law "
                          f"or integration ({'; '.join(diff)})")
    state, _ = archive.load_checkpoint(src)
    if progress and (note := compile_notice()):
        message = COMPILE_MESSAGE if "once" in note else COMPILE_MESSAGE.replace("once; ", "")
        tqdm.write(f"granarch: {message}, before the first tap")
    return Simulation.from_state(state)


def _initial_arrays(sim: Simulation) -> dict:
    return {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(),
            "omega": sim.omega.copy(), "left": sim.left.copy(), "right": sim.right.copy()}


def _measure(sim: Simulation, k: int, gamma: float, branch: str, cycle: int, rep) -> tuple:
    st = structure(sim)
    row = {"tap": k, "gamma": float(gamma), "branch": branch, "cycle": int(cycle),
           "lift_steps": int(rep.lift_steps), "settle_steps": int(rep.settle.steps),
           "settle_time": float(rep.settle.sim_time), "step_count": sim.step_count,
           "sim_time": float(sim.time)}
    for key in ("z_mean", "z_mean_disk_disk", "z_support_direct", "z_support_eq1",
                "phi_bulk", "phi_bed", "bed_top", "arches_per_disk"):
        row[key] = float(st[key])
    row["n_arches"] = int(st["n_arches"])
    row["n_without_two_supports"] = int(st["n_without_two_supports"])
    arrays = {"positions": sim.positions, "omega": sim.omega, "left": sim.left,
              "right": sim.right, "n_s": np.asarray(st["n_s"], np.int64),
              "arch_size": np.asarray(st["table"]["size"], np.int64),
              "arch_span": np.asarray(st["table"]["span"], np.float64)}
    return row, arrays


def run(cfg: RunConfig, path: str | Path, *, progress: bool = True,
        overwrite: bool = False) -> Path:
    """Run the protocol of ``cfg`` and archive every tap in ``path`` (HDF5).

    Parameters
    ----------
    cfg : RunConfig
    path : path-like
        The archive to write (one per run): the head file ``path`` and its tap folder
        ``<path>.taps`` (:mod:`!granarch.io.archive`).
    progress : bool
        Show a tqdm bar over taps (taps done, current Γ, time left).
    overwrite : bool
        Replace an existing file at ``path``. Without it an existing file is an error (use
        :func:`resume` to continue an interrupted run).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ArchiveError
        ``path`` exists and ``overwrite`` is false, or its folder does not exist.
    RunInterrupted
        Ctrl-C (a ``KeyboardInterrupt``): the archive keeps the finished taps; continue
        with :func:`resume`.
    granarch.SimulationError
        The deposition or a tap did not settle within ``integration.max_settle_time``, or the
        simulation blew up (the archive keeps every finished tap and resumes from there).
    """
    if not isinstance(cfg, RunConfig):
        raise TypeError(f"cfg must be a RunConfig, got {type(cfg).__name__}")
    if cfg.protocol.kind == "silo":
        raise ValueError("cfg: a silo config (protocol.kind = 'silo'): run it with "
                         "granarch.run_silo")
    gamma_schedule(cfg)  # an impossible schedule is refused before any work
    return run_experiment(cfg, path, progress=progress, overwrite=overwrite)


def n_done(path: str | Path) -> tuple[int, int]:
    """``(finished taps, planned taps)`` of an archive."""
    return archive.n_taps(path), len(archive.read_schedule(path)["gamma"])


def resume(path: str | Path, *, progress: bool = True) -> Path:
    """Continue an interrupted run from its checkpoint; a no-op for a finished run.

    The continued run is bit-identical to one that was never interrupted (same positions,
    supports and statistics at every tap).

    Raises
    ------
    ArchiveError
        Not a run archive of this schema, or its stored schedule does not match its config.
    RunInterrupted
        Ctrl-C; the archive keeps the finished taps.
    """
    return resume_experiment(path, progress=progress)


class _Taps(NamedTuple):
    """The tapping state the driver carries: the simulation and its planned taps."""

    sim: Simulation
    schedule: list[tuple[float, str, int]]


def _restore(path: Path, cfg: RunConfig) -> tuple[_Taps | None, int]:
    """The simulation after the last finished tap and the next tap's index (None for a
    deposit, which plans no taps)."""
    stored = archive.read_schedule(path)
    if len(stored["gamma"]) == 0:  # a deposit (granarch deposit -o bed.h5): no taps planned
        return None, 0
    schedule = gamma_schedule(cfg)
    if (len(stored["gamma"]) != len(schedule)
            or not np.array_equal(stored["gamma"], [g for g, _, _ in schedule])
            or list(stored["branch"]) != [b for _, b, _ in schedule]):
        raise archive.ArchiveError(f"{path}: the stored schedule does not match the stored config "
                             "(written by another granarch version?)")
    state, nxt = archive.load_checkpoint(path)
    if nxt >= len(schedule):
        return None, nxt
    return _Taps(Simulation.from_state(state), schedule), nxt


def _start(cfg: RunConfig, path: Path, progress: bool) -> _Taps:
    sim = start_state(cfg, progress=progress)
    schedule = gamma_schedule(cfg)
    archive.create_archive(path, cfg, schedule, sim.radii, _initial_arrays(sim), sim.state_dict(),
                     version=__version__)
    return _Taps(sim, schedule)


def _step(state: _Taps, cfg: RunConfig, k: int) -> tuple[dict, dict, dict]:
    sim = state.sim
    gamma, branch, cycle = state.schedule[k]
    rep = sim.tap(gamma, max_time=cfg.integration.max_settle_time, law=cfg.protocol.tap_law)
    row, arrays = _measure(sim, k, gamma, branch, cycle, rep)
    return row, arrays, sim.state_dict()


def _label(state: _Taps, k: int, row: dict | None) -> str:
    gamma, branch, _ = state.schedule[k]
    return f"Γ={gamma:.4g} {branch}"


def _summary(path: Path, index: int, seed: int) -> dict:
    t = archive.read_taps(path)
    out = {"run": index, "seed": seed, "path": str(path), "n_taps": len(t)}
    for s in ("z_mean", "z_support_direct", "phi_bulk", "arches_per_disk"):
        v = t[s].to_numpy(float)  # NaN stays NaN (pandas' mean would skip it)
        out[f"mean_{s}"] = float(np.mean(v)) if len(v) else float("nan")
    out["final_step_count"] = int(t["step_count"].iloc[-1]) if len(t) else 0
    return out


def _is_run_archive(path: Path) -> bool:
    from ..io.silo_archive import is_silo_archive

    return not is_silo_archive(path)


#: tapping runs (annealing ramps and fixed Γ) for the driver
TAPPING = Experiment(
    name="tapping", unit="taps", archive="run archive",
    is_config=lambda cfg: cfg.protocol.kind != "silo",
    is_archive=_is_run_archive, read_config=archive.read_config, count=archive.n_taps,
    planned=planned_taps, planned_in=lambda path: len(archive.read_schedule(path)["gamma"]),
    start=_start, restore=_restore, step=_step,
    append=lambda *a: archive.append_tap(*a),  # looked up at each call (tests replace it)
    label=_label, writing=archive.writing, pack=archive.pack_archive, summary=_summary)
