"""Silo runs from a config (``protocol.kind = "silo"``, the ``[silo]`` section): fill,
open the outlet, then avalanche after avalanche, each archived with its clogging arch and
the way the clog was broken, with an exact resume.

One record (``docs/silo.md``):

1. :meth:`granarch.Silo.run` discharges until the clog rule holds or
   ``silo.max_flow_time`` has passed (an unclogged record: a stretch of steady flow).
2. At a clog, :func:`~granarch.analysis.clog.blocking_arch` finds the chain of touching
   disks that closes the outlet (the clogging arch) and
   :func:`~granarch.analysis.clog.arch_shape` measures it;
   :func:`~granarch.analysis.clog.clogging_arch` says whether the support rules see an
   arch over the outlet too, and the record counts the clogging arch's disks that lack two
   supports (defects held by friction fail the paper's chord test). The configuration is
   kept.
3. The clog is broken (``silo.restart``): the arch's lowest disk over the outlet is taken
   out (``"remove"``), or the silo is vibrated (``"vibrate"``, ``"ramp"``); a vibration that
   has not broken it after ``silo.max_break_time`` is followed by the removal (the record
   says ``broken = False``). When no arch spans the outlet, the disk taken out is the one
   nearest the outlet's centre.
4. The record and the silo's state after it go to the archive in one atomic append
   (:mod:`granarch.io.silo_archive`).

Each avalanche starts with a new Verlet list, so a run resumed from its last record
(:func:`resume_silo`) repeats the uninterrupted one bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import __version__
from ..analysis.clog import arch_shape, blocking_arch, clogging_arch
from ..analysis.silo_stats import silo_summary
from ..engine.simulation import SimulationError
from ..io import silo_archive
from ..io.archive import ArchiveError
from ..io.config import RunConfig
from ..jit import compile_notice
from ..protocol.deposit import deposit
from ..protocol.silo import Silo, open_outlet
from .driver import Experiment, resume_experiment, run_experiment
from .progress import DepositionProgress

__all__ = ["SILO", "fill", "lowest_over_outlet", "resume_silo", "run_silo", "silo_settings"]

# the time loops a silo compiles: the filling's (outlet closed) and the discharge's
LOOPS = ("run_steps", "run_steps_outlet")


def silo_settings(cfg: RunConfig) -> dict:
    """The keyword arguments of :class:`granarch.Silo` for ``cfg``."""
    s = cfg.silo
    return {"reinsert": s.reinsert, "exit_depth": s.exit_depth, "clog_time": s.clog_time,
            "chunk": s.chunk, "seed": cfg.seed, "insert_band": s.insert_band}


def _check(cfg) -> None:
    if not isinstance(cfg, RunConfig):
        raise TypeError(f"cfg must be a RunConfig, got {type(cfg).__name__}")
    if cfg.protocol.kind != "silo":
        raise ValueError(f"cfg: protocol.kind must be 'silo' for a silo run, got "
                         f"{cfg.protocol.kind!r}")


def fill(cfg: RunConfig, *, progress: bool = False) -> Silo:
    """The silo of ``cfg`` filled (deposited with the outlet closed) and opened."""
    _check(cfg)
    b = cfg.bed
    tick = DepositionProgress(compile_notice(function=LOOPS), progress, dt=cfg.integration.dt,
                              desc="filling")
    try:
        sim = deposit(b.n, b.width, cfg.seed, height=b.height,
                      max_time=cfg.integration.max_settle_time, radii=b.radii(cfg.seed),
                      velocity_std=b.velocity_std, box=cfg.box(), progress=tick,
                      **cfg.sim_kwargs())
    finally:
        tick.close()
    return Silo(open_outlet(sim, cfg.silo.outlet_width, cfg.outlet_x()),
                **silo_settings(cfg))


def _nearest_outlet(silo: Silo) -> int:
    box = silo.sim.box
    a, b = box.outlet_edges
    d = np.hypot(silo.sim.positions[:, 0] - 0.5 * (a + b),
                 silo.sim.positions[:, 1] - box.base_y)
    return int(np.argmin(d))


def lowest_over_outlet(silo: Silo, chain: np.ndarray) -> int:
    """The arch's lowest disk over the outlet (its ends rest beside it); the disk nearest
    the outlet's centre when there is no arch."""
    if chain.size == 0:
        return _nearest_outlet(silo)
    a, b = silo.sim.box.outlet_edges
    x, y = silo.sim.positions[chain, 0], silo.sim.positions[chain, 1]
    over = (x > a) & (x < b)
    pool = np.flatnonzero(over) if over.any() else np.arange(chain.size)
    return int(chain[pool[np.argmin(y[pool])]])


def _break(silo: Silo, cfg: RunConfig, chain: np.ndarray):
    """Break the clog as ``silo.restart`` says; returns the :class:`Break`."""
    s = cfg.silo
    lowest = lowest_over_outlet(silo, chain)
    if s.restart == "remove":
        return silo.remove(lowest)
    br = silo.vibrate(s.gamma, frequency=s.frequency,
                      dgamma=s.dgamma if s.restart == "ramp" else 0.0,
                      ramp_periods=s.ramp_periods, gamma_max=s.gamma_max,
                      max_time=s.max_break_time)
    if not br.broken:  # take it apart so that the next avalanche can start
        silo.remove(lowest)
    return br


def _record(silo: Silo, cfg: RunConfig, k: int) -> tuple[dict, dict]:
    """Discharge one avalanche, measure the clog, break it: the record's row and arrays."""
    av = silo.run(max_time=cfg.silo.max_flow_time)
    sim = silo.sim
    arrays = {"positions": sim.positions.copy(), "radii": sim.radii.copy(),
              "left": sim.left.copy(), "right": sim.right.copy(),
              "exit_times": np.asarray(av.exit_times, float)}
    chain = rules = np.zeros(0, np.int64)
    if av.clogged:
        box = sim.box
        chain = blocking_arch(sim.positions, sim.radii, box)
        rules = clogging_arch(sim.positions, sim.radii, sim.left, sim.right, box)
    arrays["arch"] = chain
    nan = math.nan
    unsupported = int(np.sum((sim.left[chain] == -2) | (sim.right[chain] == -2)))
    row = {"clog": k, "size": av.size, "start": av.start, "last_exit": av.last_exit,
           "end": av.end, "duration": av.duration, "clogged": av.clogged, "n_disks": sim.n,
           "arch_size": int(chain.size), "arch_span": nan, "arch_height": nan,
           "aspect_ratio": nan, "max_angle": nan, "n_defects": 0,
           "rules_arch_size": int(rules.size), "arch_unsupported": unsupported}
    angles = np.zeros(0)
    if chain.size >= 2:
        shape = arch_shape(sim.positions, chain)
        angles = shape.angles
        row.update(arch_span=shape.span, arch_height=shape.height,
                   aspect_ratio=shape.aspect_ratio, max_angle=shape.max_angle,
                   n_defects=shape.n_defects)
    arrays["angles"] = angles
    if av.clogged:
        br = _break(silo, cfg, chain)
        row.update(restart=br.method, broken=br.broken, break_time=br.time,
                   break_gamma=br.gamma, removed_disk=br.disk)
    else:
        row.update(restart="none", broken=False, break_time=nan, break_gamma=nan,
                   removed_disk=-1)
    row.update(exits_total=silo.exits, step_count=silo.sim.step_count,
               sim_time=silo.sim.time)
    return row, arrays


def run_silo(cfg: RunConfig, path: str | Path, *, progress: bool = True,
             overwrite: bool = False) -> Path:
    """Fill the silo of ``cfg``, open it and archive ``silo.clogs`` records in ``path``.

    Parameters
    ----------
    cfg : RunConfig
        ``protocol.kind = "silo"``; the bed section gives the disks and the width.
    path : path-like
        The silo archive (``path`` and its folder ``<path>.clogs``).
    progress : bool
        A tqdm bar over records (the last avalanche's size).
    overwrite : bool
        Replace an existing file at ``path`` (else an error: continue it with
        :func:`resume_silo`).

    Raises
    ------
    ArchiveError
        ``path`` exists and ``overwrite`` is false, or its folder does not exist.
    RunInterrupted
        Ctrl-C: the archive keeps every finished record.
    granarch.SimulationError
        The filling did not settle, or the simulation blew up (the archive keeps every
        finished record and resumes from there).
    """
    _check(cfg)
    return run_experiment(cfg, path, progress=progress, overwrite=overwrite)


def resume_silo(path: str | Path, *, progress: bool = True) -> Path:
    """Continue a silo run from its last record; a no-op when it is complete. The continued
    run is bit-identical to an uninterrupted one."""
    if not silo_archive.is_silo_archive(path):
        silo_archive.read_silo_config(path)  # the error that says what the file is
    return resume_experiment(path, progress=progress)


def _start(cfg: RunConfig, path: Path, progress: bool) -> Silo:
    silo = fill(cfg, progress=progress)
    sim = silo.sim
    silo_archive.create_silo_archive(path, cfg, sim.radii,
                          {"positions": sim.positions.copy(), "left": sim.left.copy(),
                           "right": sim.right.copy()}, silo.state(), version=__version__)
    return silo


def _restore(path: Path, cfg: RunConfig) -> tuple[Silo | None, int]:
    state, nxt = silo_archive.load_silo_checkpoint(path)
    if nxt >= cfg.silo.clogs:
        return None, nxt
    try:
        return Silo.from_state(state, **silo_settings(cfg)), nxt
    except (ValueError, SimulationError) as exc:
        raise ArchiveError(f"{path}: the checkpoint is not a usable silo state: {exc}") from exc


def _step(silo: Silo, cfg: RunConfig, k: int) -> tuple[dict, dict, dict]:
    row, arrays = _record(silo, cfg, k)
    return row, arrays, silo.state()


def _label(silo: Silo, k: int, row: dict | None) -> str:
    if row is None:
        return "discharging"
    return f"last avalanche {row['size']}" + ("" if row["clogged"] else " (no clog)")


def _summary(path: Path, index: int, seed: int) -> dict:
    t = silo_archive.read_clogs(path)
    s = silo_summary(t)
    r = s.iloc[0] if len(s) else {}
    nan = float("nan")
    return {"run": index, "seed": seed, "path": str(path), "n_records": len(t),
            "n_clogs": int(t["clogged"].sum()), "n_avalanches": int(r.get("clogs", 0)),
            **{k: float(r.get(k, nan)) for k in ("mean_avalanche", "mean_avalanche_err",
                                                 "mean_arch_size", "mean_arch_size_err")},
            "final_step_count": int(t["step_count"].iloc[-1]) if len(t) else 0}


#: silo runs for the driver
SILO = Experiment(
    name="silo", unit="records", archive="silo archive",
    is_config=lambda cfg: cfg.protocol.kind == "silo",
    is_archive=silo_archive.is_silo_archive, read_config=silo_archive.read_silo_config,
    count=silo_archive.n_clogs,
    planned=lambda cfg: cfg.silo.clogs,
    planned_in=lambda path: silo_archive.read_silo_config(path).silo.clogs,
    start=_start, restore=_restore, step=_step,
    append=lambda *a: silo_archive.append_clog(*a),  # looked up at each call (tests replace it)
    label=_label, writing=silo_archive.writing, pack=silo_archive.pack_silo_archive,
    summary=_summary, loops=LOOPS)
