"""Stop signals at safe points: SIGINT (Ctrl-C), SIGTERM and SIGHUP held back while compiled
code or an archive commit runs.

A ``KeyboardInterrupt`` raised by Python's SIGINT handler while a Numba function returns
its result turns into ``SystemError: CPUDispatcher(...) returned a result with an exception
set``, and one raised in the middle of a commit leaves work half done. Inside
:func:`deferred_sigint` the first stop signal is only recorded; its exception is raised when
the block ends, at a point where the state is whole. A second signal inside a block of
compiled code raises at once (for a block that is stuck); inside a commit
(``deferred_sigint(commit=True)``) every signal waits for the commit to end.

SIGTERM and SIGHUP are stop signals only inside :func:`stop_signals_as_interrupts` (the
command line runs every command inside it): there they raise :class:`Terminated`, a
``KeyboardInterrupt``, so that a run stopped by ``kill`` or by a closed terminal keeps what
it finished exactly as after Ctrl-C. Elsewhere their handlers are left alone.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["STOP_SIGNALS", "Terminated", "deferred_sigint", "exit_status", "interrupt_signal",
           "is_interrupt", "stop_signals_as_interrupts"]

#: the signals that stop a command cleanly: Ctrl-C, ``kill`` and a closed terminal
STOP_SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP received inside :func:`stop_signals_as_interrupts`.

    Attributes
    ----------
    signum : int
        The signal.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)


def _stop_exception(signum: int) -> KeyboardInterrupt:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _terminate(signum, frame):
    """The handler of SIGTERM and SIGHUP inside :func:`stop_signals_as_interrupts`."""
    raise Terminated(signum)


@contextmanager
def stop_signals_as_interrupts() -> Iterator[None]:
    """Inside the block SIGTERM and SIGHUP raise :class:`Terminated` (held back by
    :func:`deferred_sigint` like Ctrl-C); their previous handlers are put back at the end.

    A no-op outside the main thread (signals reach only the main thread).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _terminate) for s in STOP_SIGNALS if s != signal.SIGINT}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _ours(signum: int) -> bool:
    """``signum`` has the handler that turns it into an interrupt."""
    h = signal.getsignal(signum)
    return h is (signal.default_int_handler if signum == signal.SIGINT else _terminate)


_block: dict = {"active": False, "commits": 0}


@contextmanager
def deferred_sigint(commit: bool = False) -> Iterator[None]:
    """Hold the stop signals until the block ends, then raise :class:`KeyboardInterrupt`
    (SIGINT) or :class:`Terminated` (SIGTERM, SIGHUP): the exception of the first signal.

    Parameters
    ----------
    commit : bool
        The block writes something that must be whole (an archive commit): a second signal
        waits too. Otherwise (compiled code) a second signal raises at once.

    Notes
    -----
    A no-op outside the main thread (signals reach only the main thread; Dask workers run
    tasks in other threads), for a signal whose handler is not the interrupting one (the
    caller's choice wins; SIGTERM and SIGHUP outside :func:`stop_signals_as_interrupts`),
    and inside an enclosing ``deferred_sigint`` block (the outermost block raises; a commit
    inside it still makes a second signal wait).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _block["active"]:  # an enclosing block holds the signals
        _block["commits"] += int(commit)
        try:
            yield
        finally:
            _block["commits"] -= int(commit)
        return
    held = [s for s in STOP_SIGNALS if _ours(s)]
    if not held:
        yield
        return
    hits: list[int] = []

    def handler(signum, frame):
        hits.append(signum)
        if len(hits) > 1 and not _block["commits"]:  # a second signal: do not wait
            raise _stop_exception(signum)

    old = {s: signal.signal(s, handler) for s in held}
    _block.update(active=True, commits=int(commit))
    try:
        yield
    finally:
        _block.update(active=False, commits=0)
        for s, h in old.items():
            signal.signal(s, h)
    if hits:
        raise _stop_exception(hits[0])


def is_interrupt(exc: BaseException | None) -> bool:
    """True for a :class:`KeyboardInterrupt` (a :class:`Terminated` too), also one wrapped
    by the interpreter in a ``SystemError`` (a compiled function interrupted while it
    returned)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        if not isinstance(exc, SystemError):
            return False
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def interrupt_signal(exc: BaseException | None) -> int:
    """The stop signal behind an interrupt: the :class:`Terminated` found in ``exc``, its
    cause or its context (an interrupt re-raised as another one keeps it there), else
    SIGINT."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Terminated):
            return exc.signum
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return int(signal.SIGINT)


def exit_status(exc: BaseException | None) -> int:
    """The shell's exit status of a command stopped by ``exc``: 128 + the signal (130
    Ctrl-C, 143 SIGTERM, 129 SIGHUP)."""
    return 128 + interrupt_signal(exc)
