"""Ensembles of independent runs on Dask (``dask.distributed``), or serially.

Each run gets a child seed of ``numpy.random.SeedSequence(cfg.seed).spawn(runs)`` and writes
its own archive ``outdir/run-XXX.h5``; a worker returns a small summary dict. The same tasks
run in-process with ``serial=True`` and give the same archives and summaries.

On a cluster managed by SLURM or PBS, start a ``dask_jobqueue.SLURMCluster`` (or
``PBSCluster``) and pass its ``scheduler_address`` as ``scheduler`` (``docs/experiments.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..io import archive, silo_archive
from ..io.config import RunConfig
from .driver import kind_of, run_or_continue
from .pooling import aggregate, aggregate_tables
from .progress import bar as progress_bar
from .runner import gamma_schedule

__all__ = ["EnsembleFailed", "TasksFailed", "aggregate", "aggregate_tables", "child_seeds",
           "run_ensemble", "run_one"]


def child_seeds(seed: int, runs: int) -> list[int]:
    """Integer seeds of the ``runs`` members: the first 63 bits of the state of each
    ``SeedSequence(seed).spawn(runs)`` child (deterministic, independent streams)."""
    if int(runs) < 1:
        raise ValueError(f"runs must be >= 1, got {runs!r}")
    out = []
    for child in np.random.SeedSequence(int(seed)).spawn(int(runs)):
        out.append(int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)))
    return out


def run_one(cfg: RunConfig, path: str | Path, index: int = 0) -> dict:
    """One ensemble member: run ``cfg`` into ``path`` (or finish it when an archive of the
    same config is already there), then return its summary: ``run``, ``seed``, ``path``,
    ``n_taps``, ``mean_<stat>`` over its taps, ``final_step_count``; for a silo
    (``protocol.kind = "silo"``) ``n_records``, ``n_clogs`` (records that clogged),
    ``n_avalanches``, ``mean_avalanche`` ± ``mean_avalanche_err`` [disks] and
    ``mean_arch_size`` ± ``mean_arch_size_err`` [disks] as
    :func:`~granarch.analysis.silo_stats.silo_summary` counts them (the first flow left
    out, records that did not clog joined), ``final_step_count``."""
    kind = kind_of(cfg)
    path = run_or_continue(cfg, path, progress=False)
    return kind.summary(path, index, cfg.seed)


def run_ensemble(cfg: RunConfig, outdir: str | Path, runs: int, *, scheduler: str | None = None,
                 n_workers: int | None = None, serial: bool = False,
                 progress: bool = True) -> list[dict]:
    """Run ``runs`` independent copies of ``cfg`` with child seeds.

    Parameters
    ----------
    cfg : RunConfig
        The member config; each member gets ``cfg.replace(seed=child_seeds(cfg.seed)[i])``.
    outdir : path-like
        Folder of the archives ``run-000.h5``, ``run-001.h5``, ... (created). Existing
        archives of the same member config are resumed (finished ones are kept), so an
        interrupted ensemble is continued by calling this again.
    runs : int
        Number of members.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``). By default a
        ``LocalCluster(n_workers, threads_per_worker=1, processes=True)`` is started.
    n_workers : int, optional
        Workers of the local cluster; by default ``min(runs, os.cpu_count())``.
    serial : bool
        Run the same tasks one after the other in this process (no Dask).
    progress : bool
        A tqdm bar over finished runs.

    Returns
    -------
    list of dict
        The members' summaries (see :func:`!run_one`), in run order.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    seeds = child_seeds(cfg.seed, runs)
    tasks = [(cfg.replace(seed=s), outdir / f"run-{i:03d}.h5", i) for i, s in enumerate(seeds)]
    try:
        return apply(run_one, tasks, scheduler=scheduler, n_workers=n_workers, serial=serial,
                     progress=progress, desc="ensemble", watch=tap_watch(tasks))
    except TasksFailed as exc:
        raise EnsembleFailed(exc.tasks, exc.failed) from exc


class TasksFailed(RuntimeError):
    """Tasks of :func:`apply` on Dask that raised (a ``KilledWorker`` after Dask's retries,
    or the task's own error) while the other tasks ran to their end.

    Attributes
    ----------
    tasks : list of tuple
        Every task.
    failed : list of (int, Exception)
        The index of each failed task and its error, in task order.
    """

    def __init__(self, tasks: list[tuple], failed: list[tuple[int, BaseException]]):
        self.tasks, self.failed = tasks, failed
        super().__init__(f"{len(failed)} of {len(tasks)} tasks failed: " + "; ".join(
            f"task {k}: {_reason(e)}" for k, e in failed))


class EnsembleFailed(TasksFailed):
    """Members of an ensemble that failed; the message names each one's archive, what it
    keeps and why it failed, and says how to continue: the same call (the same ``granarch
    ensemble`` command) resumes the failed members and keeps the finished ones."""

    def __init__(self, tasks: list[tuple], failed: list[tuple[int, BaseException]]):
        RuntimeError.__init__(self)
        self.tasks, self.failed = tasks, failed
        parts = []
        for k, e in failed:
            cfg, path = tasks[k][0], Path(tasks[k][1])
            parts.append(f"member {k} ({path.name}, {_kept(cfg, path)}): {_reason(e)}")
        self.args = (f"{len(failed)} of {len(tasks)} ensemble members failed: "
                     + "; ".join(parts) + f". The other archives in {Path(tasks[0][1]).parent}"
                     " are complete; run the same ensemble again (the same `granarch "
                     "ensemble` command) to resume the failed members from their last "
                     "finished tap",)


def _reason(exc: BaseException) -> str:
    """Why a task failed, in one line (a worker that died is said so, not Dask's repr)."""
    if type(exc).__name__ == "KilledWorker":
        return ("KilledWorker: the worker running it died each time Dask tried it (out of "
                "memory, or killed)")
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _kept(cfg: RunConfig, path: Path) -> str:
    """What a member's archive keeps, in words."""
    try:
        if cfg.protocol.kind == "silo":
            return f"keeps {silo_archive.n_clogs(path)} of {cfg.silo.clogs} records"
        return f"keeps {archive.n_taps(path)} of {len(gamma_schedule(cfg))} taps"
    except (archive.ArchiveError, OSError):
        return "no archive yet"


def tap_watch(tasks: list[tuple]) -> list[tuple[Path, int]] | None:
    """``(archive, planned taps)`` of each :func:`run_one` task ``(cfg, path, index)`` of a
    tapping run (None for silo runs, whose archives count avalanches): what the ``watch``
    of :func:`apply` reads."""
    if any(cfg.protocol.kind == "silo" for cfg, *_ in tasks):
        return None
    return [(Path(path), len(gamma_schedule(cfg))) for cfg, path, *_ in tasks]


def _taps_done(watch: list[tuple[Path, int]]) -> int:
    """Finished taps in the watched archives (0 for one not written yet; one whose head is
    being replaced at this instant is counted at the next poll)."""
    done = 0
    for path, planned in watch:
        try:
            done += min(archive.n_taps(path), planned)
        except (archive.ArchiveError, OSError):  # not created yet, or replaced at this instant
            pass
    return done


def _quiet_distributed() -> None:
    import logging

    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def apply(func, tasks: list[tuple], *, scheduler: str | None = None,
          n_workers: int | None = None, serial: bool = False, progress: bool = True,
          desc: str = "runs", watch: list[tuple[Path, int]] | None = None,
          poll: float = 2.0) -> list:
    """``[func(*task) for task in tasks]``, serially or on Dask, in task order.

    The one way granarch runs independent computations (the MDAnalysis habit): a
    ``LocalCluster(n_workers, threads_per_worker=1, processes=True)`` by default (workers
    ``min(len(tasks), os.cpu_count())``), ``Client(scheduler)`` for an existing cluster,
    or in this process with ``serial=True``. Path arguments are sent as strings. Tasks must be
    deterministic: serial and Dask runs then give identical results.

    With ``progress``, a tqdm bar counts finished tasks; with ``watch`` (``(archive, planned
    taps)`` of each task, see :func:`tap_watch`) a second bar counts the finished taps of
    all tasks, read from their archives every ``poll`` seconds [s] (> 0), so that a run of an
    hour shows its rate and the time left (on Dask; serially each run has its own bar).
    """
    import os
    import time

    if not (isinstance(poll, (int, float)) and poll > 0):
        raise ValueError(f"poll must be a number of seconds > 0, got {poll!r}")
    # the runs' own bars (serially) or the taps' bar (watched) open inside this one
    bar = progress_bar(progress=progress, outer=serial or watch is not None, total=len(tasks),
                       unit="run", desc=desc)
    try:
        if serial:
            out = []
            for task in tasks:
                out.append(func(*task))
                bar.update(1)
            return out
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        if scheduler is None:
            nw = n_workers or min(len(tasks), os.cpu_count() or 1)
            # no dashboard; the scheduler's small HTTP server (health, metrics) on a free
            # port rather than 8787, which another cluster may hold
            cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                                   dashboard_address=None,
                                   scheduler_kwargs={"dashboard_address": ":0"})
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            futs = {client.submit(func, *[str(a) if isinstance(a, Path) else a for a in task],
                                  pure=False): k for k, task in enumerate(tasks)}
            results: dict[int, object] = {}
            failed: list[tuple[int, BaseException]] = []

            def take(fut, k):  # a task's error (after Dask's retries) is kept, not raised
                try:
                    results[k] = fut.result()
                except Exception as exc:
                    results[k] = None
                    failed.append((k, exc))

            if watch is None or not progress:
                for fut in as_completed(list(futs)):
                    take(fut, futs[fut])
                    bar.update(1)
                if failed:
                    raise TasksFailed(tasks, sorted(failed, key=lambda f: f[0]))
                return [results[k] for k in range(len(tasks))]
            taps = tqdm(total=sum(p for _, p in watch), unit="tap", desc="taps",
                        initial=_taps_done(watch))
            try:
                while len(results) < len(futs):
                    for fut, k in futs.items():
                        if k not in results and fut.done():
                            take(fut, k)
                            bar.update(1)
                    taps.update(_taps_done(watch) - taps.n)
                    if len(results) < len(futs):
                        time.sleep(poll)
            finally:
                taps.close()
            if failed:
                raise TasksFailed(tasks, sorted(failed, key=lambda f: f[0]))
            return [results[k] for k in range(len(tasks))]
        except KeyboardInterrupt:
            # Ctrl-C: stop the workers without their shutdown chatter; every archive keeps
            # its finished taps (each append is a commit)
            _quiet_distributed()
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    finally:
        bar.close()
