"""One place for the JIT flags of every kernel (the PySDM habit).

``cache=True`` keeps compiled kernels on disk between processes so that tests and the CLI
do not pay the compile time twice; ``fastmath`` is worth about 10 % in the force loop and
changes no result that the tests pin (they compare against analytic values with tolerances
derived from the time step, never bit patterns across builds).
"""

from __future__ import annotations

import os

import numba

# fastmath without 'nnan'/'ninf': the time loop must still see a NaN to stop on it
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT_FLAGS: dict = {"cache": True, "nogil": True, "fastmath": FASTMATH, "error_model": "numpy"}
if os.environ.get("GRANARCH_NO_CACHE"):
    JIT_FLAGS["cache"] = False


def jit(func=None, **extra):
    """``numba.njit`` with the project's flags (``extra`` overrides them)."""
    flags = {**JIT_FLAGS, **extra}
    if func is None:
        return lambda f: numba.njit(**flags)(f)
    return numba.njit(**flags)(func)
