"""What the first run compiles: the time loop in variants, each compiled at its first use.

A run on one thread must not compile the threaded kernels, nor a box without an outlet the
corners' rules (about half of the cold compile time: docs/performance.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numba
import pytest

from granarch.engine import kernel
from granarch.experiments.silo import LOOPS
from granarch.jit import specialise


@numba.njit
def _heavy(x):
    return x + 1


@numba.njit
def _light(x):
    return x - 1


RULED_OUT = True


def _choose(x):
    if RULED_OUT:
        return _heavy(x)
    return _light(x)


def test_a_ruled_out_branch_is_not_compiled():
    f = numba.njit(specialise(_choose, "_choose_light", RULED_OUT=False))
    assert f(3) == 2
    assert f.py_func.__qualname__ == "_choose_light"
    assert _heavy.signatures == []  # the branch on the constant was dropped before typing
    assert numba.njit(_choose)(3) == 4 and len(_heavy.signatures) == 1
    with pytest.raises(NameError, match="RULED_OUTT"):
        specialise(_choose, "bad", RULED_OUTT=False)


def test_variant_names_are_those_the_notice_looks_for():
    names = {kernel._variant(t, o, False).py_func.__name__
             for t in (False, True) for o in (False, True)}
    assert names == {"run_steps", "run_steps_threads", "run_steps_outlet",
                     "run_steps_threads_outlet"}
    assert set(LOOPS) <= names
    assert kernel._variant(False, False, True).py_func.__name__ == "run_steps_exact"


_CHILD = """
import json, granarch as ga
from granarch.engine import forces, integrate, skip, tracking
from granarch.supports import protocol
sim = ga.deposit(40, 6.0, seed=2, height=20.0)
sim.tap(0.71)
print(json.dumps({f.__name__: len(f.signatures) for f in (
    forces.compute_forces_parallel, integrate.drift_parallel, integrate.kick_parallel,
    tracking.supports_parallel, tracking.recheck_parallel, skip.recheck_deferred,
    protocol._apply_rules)}))
"""


@pytest.mark.slow
def test_one_thread_run_compiles_no_threaded_kernel():
    """Compiled in memory (no cache), a deposition and a tap on one thread: no parallel
    kernel, and the rules in two versions (all disks; the skip's rechecks), not four."""
    env = {**os.environ, "GRANARCH_NO_CACHE": "1", "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True,
                         text=True, timeout=900, check=True).stdout
    counts = json.loads(out.strip().splitlines()[-1])
    assert counts.pop("_apply_rules") == 2
    assert counts == dict.fromkeys(counts, 0)
