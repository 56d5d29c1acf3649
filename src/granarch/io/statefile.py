"""State files: one full, restartable simulation state as a NumPy ``.npz`` file."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..engine.state import DICT_FIELDS, State
from .store import ArchiveError, check_target

__all__ = ["checked_state", "read_state", "write_state"]


def checked_state(d: Mapping, what: str) -> dict[str, Any]:
    """``d`` checked as a State (:meth:`~granarch.engine.state.State.from_dict`), in its
    dict form; ``what`` names the file in the error."""
    try:
        return State.from_dict(d).to_dict()
    except ValueError as exc:
        raise ArchiveError(f"{what}: not a valid granarch state: {exc}") from exc


def write_state(path: str | Path, state: State | Mapping) -> Path:
    """Save a :class:`~granarch.engine.state.State` (or its dict form,
    :meth:`granarch.Simulation.state_dict`) as a NumPy ``.npz`` file (arrays as they are,
    ``settings``/``box``/``params`` as JSON text): a full restartable state,
    ``Simulation.from_state(read_state(path))``."""
    path = check_target(path, "state file")  # never through a symbolic link
    d = state.to_dict() if isinstance(state, State) else state
    arrays = {k: (np.array(json.dumps(v)) if k in DICT_FIELDS else np.asarray(v))
              for k, v in d.items()}
    arrays["format"] = np.array("granarch-state")
    np.savez(path, **arrays)
    return path


def read_state(path: str | Path) -> dict:
    """The state saved by :func:`write_state`, as a dict (:meth:`State.to_dict
    <granarch.engine.state.State.to_dict>`, for :meth:`granarch.Simulation.from_state`).

    Raises
    ------
    ArchiveError
        Missing file, or a ``.npz`` that is not a valid granarch state.
    """
    path = Path(path)
    if not path.is_file():
        raise ArchiveError(f"{path}: no such state file")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != "granarch-state":
                raise ArchiveError(f"{path}: not a granarch state file (.npz written by "
                                   "write_state / granarch deposit)")
            out: dict[str, Any] = {}
            for k in z.files:
                if k == "format":
                    continue
                out[k] = json.loads(str(z[k])) if k in DICT_FIELDS else z[k]
    except (OSError, ValueError) as exc:
        if isinstance(exc, ArchiveError):
            raise
        raise ArchiveError(f"{path}: not a readable .npz file ({exc})") from exc
    return checked_state(out, str(path))


