"""Bottom layer: the JIT flags of every compiled kernel and their on-disk cache.

Every module with compiled code (the contact law and time loop in ``engine``, the support
rules in ``supports``, the static criteria in ``analysis``) decorates its kernels with
:func:`jit` from here, so the flags are set once and no layer has to import a higher one to
get them. ``cache=True`` keeps compiled kernels on disk between processes so that tests and
the CLI do not pay the compile time twice; ``fastmath`` is worth about 10 % in the force
loop and changes no result that the tests pin (they compare against analytic values with
tolerances derived from the time step, never bit patterns across builds).

Environment
-----------
GRANARCH_NO_CACHE
    Any non-empty value: compile in memory only.
GRANARCH_CACHE_DIR
    Root folder of the cache (default ``$XDG_CACHE_HOME/granarch`` or ``~/.cache/granarch``).
"""

from __future__ import annotations

import ast
import hashlib
import os
import types
from pathlib import Path

import numba
import numpy as np

__all__ = ["FASTMATH", "JIT_FLAGS", "U", "compile_notice", "compiled_modules", "jit",
           "specialise"]

# fastmath without 'nnan'/'ninf': the time loop must still see a NaN to stop on it
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT_FLAGS: dict = {"cache": True, "nogil": True, "fastmath": FASTMATH, "error_model": "numpy"}
if os.environ.get("GRANARCH_NO_CACHE"):
    JIT_FLAGS["cache"] = False

# Hot loops index with unsigned integers: a signed index makes Numba emit the negative-index
# wrap-around (a shift, a mask and an add per access) and keeps shapes in registers; casting
# made the pair loop 18 % faster (measured at 512 disks). Mixed int64/uint64 arithmetic
# promotes to float in Numba, so only cast values are combined with each other.
U = np.uint64

_PKG = Path(__file__).resolve().parent


def _imports_jit(source: bytes, path: Path) -> bool:
    """Whether a module's source imports this module or its :func:`jit` decorator
    (absolutely or relatively)."""
    try:
        tree = ast.parse(source, filename=str(path))
    except SyntaxError:  # a broken file cannot hold compiled code; the import will say why
        return False
    depth = len(path.relative_to(_PKG).parts)  # 1 for granarch/x.py, 2 for granarch/sub/x.py
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level == 0:
                target = mod
            elif node.level <= depth:
                # resolve ``from ..jit`` / ``from .. import jit`` against the file's package
                base = ["granarch", *path.relative_to(_PKG).parts[:-1]]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, mod] if mod else base)
            else:
                continue
            names = {a.name for a in node.names}
            # the decorator, not a helper such as compile_notice: a module that only asks
            # about the cache compiles nothing and must not change the cache key
            if (target == "granarch.jit" and names & {"jit", "*"}) or (
                    target == "granarch" and "jit" in names):
                return True
        elif isinstance(node, ast.Import):
            if any(a.name == "granarch.jit" for a in node.names):
                return True
    return False


def compiled_modules() -> list[Path]:
    """Every package source file that imports :mod:`granarch.jit`, in a fixed order.

    Returns
    -------
    list of pathlib.Path
        The files whose compiled code the cache key covers (this file included).
    """
    files = [Path(__file__).resolve()]
    for f in sorted(_PKG.rglob("*.py")):
        if f != files[0] and _imports_jit(f.read_bytes(), f):
            files.append(f)
    return files


def _cache_dir() -> Path:
    """A cache folder named by a hash of numba's version and every compiled module.

    Numba keys a cached function by its own file only; a kernel that calls a function from
    another file would otherwise keep stale machine code after that file changes (and crash
    if a signature changed). Hashing every module that compiles code, found by scanning the
    package for imports of this module, makes any change to any of them a new cache, wherever
    the module lives.
    """
    h = hashlib.sha1(numba.__version__.encode())
    for f in compiled_modules():
        h.update(str(f.relative_to(_PKG)).encode())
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
    """``numba.njit`` with the project's flags (``extra`` overrides them).

    Parameters
    ----------
    func : callable, optional
        The function to compile; omitted, a decorator is returned.
    **extra
        Numba options that override :data:`JIT_FLAGS` for this function.
    """
    flags = {**JIT_FLAGS, **extra}
    if func is None:
        return lambda f: numba.njit(**flags)(f)
    return numba.njit(**flags)(func)


def specialise(func, name: str, **constants):
    """A copy of the plain function ``func`` named ``name`` that sees ``constants`` in place
    of the module globals of the same names.

    Numba freezes globals at compile time and drops a branch on a constant before typing
    it, so a variant compiled from the copy (``jit(specialise(...))``) compiles neither the
    callees of the branches its constants rule out nor those of a replaced global. The name
    keeps the variants apart in the on-disk cache.

    Parameters
    ----------
    func : function
        A plain Python function (``dispatcher.py_func`` for a compiled one).
    name : str
        The copy's ``__name__`` and ``__qualname__``.
    **constants
        Globals of ``func``'s module to replace, by name; each must exist there.

    Examples
    --------
    >>> THREADED = True
    >>> def loop(x):
    ...     return 2 * x if THREADED else x
    >>> jit(specialise(loop, "loop_one_thread", THREADED=False))(3)  # doctest: +SKIP
    3
    """
    unknown = sorted(set(constants) - set(func.__globals__))
    if unknown:
        raise NameError(f"{func.__qualname__} has no globals {unknown} to specialise")
    scope = {**func.__globals__, **constants}
    copy = types.FunctionType(func.__code__, scope, name, func.__defaults__, func.__closure__)
    copy.__qualname__ = name
    copy.__doc__ = func.__doc__
    copy.__module__ = func.__module__
    copy.__kwdefaults__ = func.__kwdefaults__
    return copy


def compile_notice(module: str = "engine.kernel",
                   function: str | tuple[str, ...] = "run_steps") -> str | None:
    """What to tell the user before the first call of a kernel in this process.

    Parameters
    ----------
    module : str
        The kernels' module (``granarch.<module>``).
    function : str or tuple of str
        The kernels' names, as cached; by default the one-thread time loop of a box without
        an outlet, the one every tapping run calls first (a silo adds ``"run_steps_outlet"``).

    Returns
    -------
    str or None
        ``"compiling the kernels (once, about a minute)"`` when the on-disk cache holds no
        up-to-date machine code of the kernel (a first run, a changed source, or the cache
        off), None when the call will load it from the cache.
    """
    message = "compiling the kernels (once, about a minute)"
    if not JIT_FLAGS["cache"]:
        return message.replace("once, ", "")
    src = _PKG.joinpath(*module.split(".")).with_suffix(".py")
    root = Path(getattr(numba.config, "CACHE_DIR", "") or src.parent / "__pycache__")
    stem = module.rsplit(".", 1)[-1]
    names = (function,) if isinstance(function, str) else tuple(function)
    try:
        made = src.stat().st_mtime
        # numba drops an index older than its source, so such an index does not count
        fresh = all(any(f.stat().st_mtime >= made for f in root.rglob(f"{stem}.{name}-*.nbi"))
                    for name in names)
    except OSError:
        fresh = False
    return None if fresh else message
