"""One place for the JIT flags of every kernel (the PySDM habit).

``cache=True`` keeps compiled kernels on disk between processes so that tests and the CLI
do not pay the compile time twice; ``fastmath`` is worth about 10 % in the force loop and
changes no result that the tests pin (they compare against analytic values with tolerances
derived from the time step, never bit patterns across builds).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

# fastmath without 'nnan'/'ninf': the time loop must still see a NaN to stop on it
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT_FLAGS: dict = {"cache": True, "nogil": True, "fastmath": FASTMATH, "error_model": "numpy"}
if os.environ.get("GRANARCH_NO_CACHE"):
    JIT_FLAGS["cache"] = False


def _cache_dir() -> Path:
    """A cache folder named by a hash of every kernel source file.

    Numba keys a cached function by its own file only; a kernel that calls a function from
    another file would otherwise keep stale machine code after that file changes (and crash
    if a signature changed). Hashing all kernel sources together makes any change a new cache.
    """
    pkg = Path(__file__).resolve().parent.parent
    h = hashlib.sha1(numba.__version__.encode())
    for sub in ("engine", "supports", "analysis"):
        for f in sorted((pkg / sub).glob("*.py")):
            h.update(f.read_bytes())
    root = os.environ.get("GRANARCH_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "granarch")
    return Path(root) / f"numba-{h.hexdigest()[:16]}"


if JIT_FLAGS["cache"]:
    try:
        _dir = _cache_dir()
        _dir.mkdir(parents=True, exist_ok=True)
        numba.config.CACHE_DIR = str(_dir)
    except OSError:  # read-only home: numba's default locations still work
        pass


def jit(func=None, **extra):
    """``numba.njit`` with the project's flags (``extra`` overrides them)."""
    flags = {**JIT_FLAGS, **extra}
    if func is None:
        return lambda f: numba.njit(**flags)(f)
    return numba.njit(**flags)(func)
