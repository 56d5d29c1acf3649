"""One driver for every kind of experiment: how a run starts, resumes, commits each record,
stops on Ctrl-C and shows its progress, the same for tapping runs and silos.

A kind (:class:`Experiment`) declares what is its own: how it starts (the start state and
the new archive), what one record is (the step that makes its row and arrays), how its
archive is read and written, and its summary. :func:`run_experiment` and
:func:`resume_experiment` are the one loop; :func:`kind_of` and :func:`kind_of_archive`
dispatch on the kind once (the ensemble and the command line use them).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from tqdm.auto import tqdm

from ..engine.interrupt import is_interrupt
from ..io.config import RunConfig
from ..io.store import ArchiveError
from ..jit import compile_notice
from ..protocol.silo import SiloEmptied

__all__ = ["ArchiveProgress", "Experiment", "RunInterrupted", "archive_progress", "kind_of",
           "kind_of_archive", "resume_experiment", "run_experiment", "run_or_continue"]


class RunInterrupted(KeyboardInterrupt):
    """A stop signal during a run: the archive keeps every finished record.

    Attributes
    ----------
    path : pathlib.Path
        The archive.
    done, planned : int
        Finished and planned records (taps or avalanches).
    """

    def __init__(self, path: Path, done: int, planned: int, unit: str = "taps"):
        super().__init__(f"{path}: interrupted after {done} of {planned} {unit}")
        self.path, self.done, self.planned = Path(path), int(done), int(planned)


@dataclass(frozen=True)
class Experiment:
    """What one kind of experiment declares to the driver.

    Attributes
    ----------
    name : str
        ``"tapping"`` or ``"silo"``.
    unit : str
        What a record is, plural (``"taps"``, ``"records"``).
    archive : str
        What its archive is called in messages (``"run archive"``, ``"silo archive"``).
    is_config : callable
        ``is_config(cfg)``: ``cfg`` is a config of this kind.
    is_archive : callable
        ``is_archive(path)``: ``path`` is an archive of this kind.
    read_config, count : callable
        The config stored in an archive, and its finished records.
    planned : callable
        ``planned(cfg)``: the records the config plans.
    planned_in : callable
        ``planned_in(path)``: the records an archive plans (0 for a deposit).
    start : callable
        ``start(cfg, path, progress)``: the start state, with the new archive at ``path``
        created for it.
    restore : callable
        ``restore(path, cfg)``: the state after the last record and the next record's
        index (checked against the config).
    step : callable
        ``step(state, cfg, k)``: record ``k``, run: ``(row, arrays, checkpoint)``.
    append : callable
        ``append(path, cfg, row, arrays, checkpoint)``: the crash-safe commit.
    label : callable
        ``label(state, k, row)``: the progress bar's text for record ``k`` (``row`` None
        before it runs).
    writing, pack : callable
        The archive's one-writer lock (``writing(path, new=...)``) and its packing into one
        file when the run is complete.
    summary : callable
        ``summary(path, index, seed)``: the ensemble's one-line summary of an archive.
    loops : tuple of str
        The variants of the time loop a run of this kind compiles
        (:func:`granarch.jit.compile_notice`).
    """

    name: str
    unit: str
    archive: str
    is_config: Callable[[RunConfig], bool]
    is_archive: Callable[[Path], bool]
    read_config: Callable[[Path], RunConfig]
    count: Callable[[Path], int]
    planned: Callable[[RunConfig], int]
    planned_in: Callable[[Path], int]
    start: Callable[[RunConfig, Path, bool], Any]
    restore: Callable[[Path, RunConfig], tuple[Any, int]]
    step: Callable[[Any, RunConfig, int], tuple[dict, dict, Any]]
    append: Callable[..., None]
    label: Callable[[Any, int, dict | None], str]
    writing: Callable[..., Any]
    pack: Callable[[Path], bool]
    summary: Callable[[Path, int, int], dict]
    loops: tuple[str, ...] = ("run_steps",)


def _kinds() -> tuple[Experiment, ...]:
    from .runner import TAPPING
    from .silo import SILO

    return SILO, TAPPING


def kind_of(cfg: RunConfig) -> Experiment:
    """The kind of experiment ``cfg`` describes."""
    if not isinstance(cfg, RunConfig):
        raise TypeError(f"cfg must be a RunConfig, got {type(cfg).__name__}")
    return next(k for k in _kinds() if k.is_config(cfg))


def kind_of_archive(path: str | Path) -> Experiment:
    """The kind of experiment whose archive is at ``path`` (a run archive unless it is a
    silo's; the archive is checked when it is read)."""
    return next((k for k in _kinds() if k.is_archive(Path(path))), _kinds()[-1])


class ArchiveProgress(NamedTuple):
    """How far an archive is: ``have`` of ``planned`` ``unit`` of a ``kind``."""

    kind: str  # Experiment.archive: "run archive" or "silo archive"
    have: int
    planned: int
    unit: str  # "taps" or "records"

    def __str__(self) -> str:
        return f"a {self.kind} with {self.have} of {self.planned} {self.unit}"


def archive_progress(path: str | Path) -> ArchiveProgress:
    """What the archive at ``path`` is and how many of its planned records it holds.

    Raises
    ------
    granarch.io.store.ArchiveError
        ``path`` is not an archive granarch can read.
    """
    kind, path = kind_of_archive(path), Path(path)
    return ArchiveProgress(kind.archive, kind.count(path), kind.planned_in(path), kind.unit)


def _check_new(path: Path) -> None:
    """Refuse a ``path`` that exists (naming what it holds) or whose folder does not."""
    if path.exists():
        what = "a file"
        with contextlib.suppress(ArchiveError):
            what = str(archive_progress(path))
        raise ArchiveError(f"{path}: already exists ({what}); continue it with "
                           "granarch.resume(path) (granarch resume) or pass overwrite=True")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ArchiveError(f"{path}: the folder {parent} does not exist")


def _loop(kind: Experiment, path: Path, cfg: RunConfig, state, first: int,
          progress: bool) -> Path:
    total = kind.planned(cfg)
    bar = tqdm(total=total, initial=first, unit=kind.unit.rstrip("s"), disable=not progress,
               desc=path.name, dynamic_ncols=True)
    try:
        for k in range(first, total):
            bar.set_postfix_str(kind.label(state, k, None))
            row, arrays, checkpoint = kind.step(state, cfg, k)
            kind.append(path, cfg, row, arrays, checkpoint)
            bar.set_postfix_str(kind.label(state, k, row))
            bar.update(1)
    except BaseException as exc:
        if is_interrupt(exc) and not isinstance(exc, RunInterrupted):
            raise RunInterrupted(path, kind.count(path), total, kind.unit) from None
        if isinstance(exc, SiloEmptied):
            have = kind.count(path)
            raise SiloEmptied(f"{path}: {exc}; the archive keeps its {have} finished "
                              f"{kind.unit}, all this silo can give (resuming it ends the "
                              "same way)") from None
        raise
    finally:
        bar.close()
    kind.pack(path)  # complete: one ordinary HDF5 file
    return path


def run_experiment(cfg: RunConfig, path: str | Path, *, progress: bool = True,
                   overwrite: bool = False) -> Path:
    """Run ``cfg`` (of any kind) into the archive ``path``, record after record.

    ``path`` is claimed first (atomically, unless ``overwrite``: then it is replaced) and
    held by one writer for the whole run; a stop signal raises :class:`RunInterrupted`
    with every finished record kept; a complete run is packed into one file.
    """
    kind = kind_of(cfg)
    path = Path(path)
    if not overwrite:
        _check_new(path)
    with kind.writing(path, new=not overwrite):
        state = kind.start(cfg, path, progress)
        return _loop(kind, path, cfg, state, 0, progress)


def resume_experiment(path: str | Path, *, progress: bool = True) -> Path:
    """Continue the archive ``path`` (of any kind) from its last record, bit-identically to
    an uninterrupted run; a no-op when it is complete."""
    path = Path(path)
    kind = kind_of_archive(path)
    cfg = kind.read_config(path)
    state, nxt = kind.restore(path, cfg)
    if state is None or nxt >= kind.planned(cfg):
        return path
    if progress and (note := compile_notice(function=kind.loops)):
        tqdm.write(f"granarch: {note}")
    with kind.writing(path):
        return _loop(kind, path, cfg, state, nxt, progress)


def run_or_continue(cfg: RunConfig, path: str | Path, *, progress: bool = False) -> Path:
    """Run ``cfg`` into ``path``, or finish the archive of the same config already there
    (an archive of another config is an error)."""
    from ..io.config import config_diff

    kind, path = kind_of(cfg), Path(path)
    if path.exists():
        stored = kind.read_config(path)
        if stored != cfg:
            raise ArchiveError(f"{path}: holds a run of another config "
                               f"({'; '.join(config_diff(stored, cfg))})")
        return resume_experiment(path, progress=progress)
    return run_experiment(cfg, path, progress=progress)
