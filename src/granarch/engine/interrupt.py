"""Ctrl-C at safe points: SIGINT held back while compiled code or an archive commit runs.

A ``KeyboardInterrupt`` raised by Python's SIGINT handler while a Numba function returns
its result turns into ``SystemError: CPUDispatcher(...) returned a result with an exception
set``, and one raised in the middle of a commit leaves work half done. Inside
:func:`deferred_sigint` the first Ctrl-C is only recorded; ``KeyboardInterrupt`` is raised
when the block ends, at a point where the state is whole. A second Ctrl-C inside the block
raises at once (for a block that is stuck).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["deferred_sigint", "is_interrupt"]


@contextmanager
def deferred_sigint() -> Iterator[None]:
    """Hold SIGINT until the block ends, then raise :class:`KeyboardInterrupt`.

    A no-op outside the main thread (signals reach only the main thread; Dask workers run
    tasks in other threads), when SIGINT has a handler other than Python's default (the
    caller's choice wins), and inside an enclosing ``deferred_sigint`` block (the outermost
    block raises).
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    hits: list[int] = []

    def handler(signum, frame):
        hits.append(signum)
        if len(hits) > 1:  # a second Ctrl-C: do not wait for the block
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hits:
        raise KeyboardInterrupt


def is_interrupt(exc: BaseException | None) -> bool:
    """True for a :class:`KeyboardInterrupt`, also one wrapped by the interpreter in a
    ``SystemError`` (a compiled function interrupted while it returned)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        if not isinstance(exc, SystemError):
            return False
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
