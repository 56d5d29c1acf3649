"""Progress bars of the runs: the compile ticker, the deposition bar, bars on a log file.

- :class:`CompileTicker`: while the kernels compile (the first call of a run on a cold
  cache), a line that counts the elapsed seconds, refreshed by a thread, so that a minute of
  compilation does not look like a hang.
- :func:`deposition_bar`: the deposition's progress in simulated time [sqrt(d/g)], against
  the typical length of the paper's deposition when the bed is the paper's.
- :func:`bar`: ``tqdm`` with granarch's rule for bars inside bars: on a stream that is not a
  terminal (a log file, a pipe) an *outer* bar is not drawn, because two bars open at once
  are drawn with cursor-up escapes (``ESC [A``) that such a stream shows as garbage.
"""

from __future__ import annotations

import sys
import threading

from tqdm.auto import tqdm

__all__ = ["COMPILE_MESSAGE", "DEPOSITION_TIME", "CompileTicker", "bar", "deposition_bar",
           "DepositionProgress", "draws_nested_bars"]

#: what the ticker says while the kernels compile
COMPILE_MESSAGE = ("compiling the kernels (once; typically about 1 min on one core: "
                   "docs/performance.md)")

#: simulated time of the paper's deposition (512 disks, 13.91 d, seed 1): 272 015 steps of
#: 1e-4 [sqrt(d/g)], docs/performance.md
DEPOSITION_TIME = 27.2


def draws_nested_bars(stream=None) -> bool:
    """Whether two bars open at once can be drawn on ``stream`` (default: stderr): a
    terminal, or a notebook (whose bars are widgets)."""
    if any(c.__module__.startswith("tqdm.notebook") for c in tqdm.__mro__):
        return True  # tqdm.auto chose the notebook's widgets
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def bar(*, progress: bool, outer: bool = False, **kwargs):
    """A ``tqdm`` bar, off without ``progress``.

    Parameters
    ----------
    progress : bool
        Draw it.
    outer : bool
        Other bars are opened while this one is open; it is then not drawn on a stream that
        is not a terminal (see the module docstring).
    **kwargs
        ``tqdm`` arguments.
    """
    disable = not progress or (outer and not draws_nested_bars(kwargs.get("file")))
    return tqdm(disable=disable, **kwargs)


class CompileTicker:
    """A line that counts the seconds while the kernels compile.

    Parameters
    ----------
    note : str or None
        :func:`granarch.jit.compile_notice`: None when nothing will compile, and then the
        ticker shows nothing.
    progress : bool
        Show it.
    what : str
        The phase that waits for the compilation (e.g. ``"deposition"``).
    interval : float
        Seconds between two refreshes of the line.

    Notes
    -----
    :meth:`stop` (or leaving the ``with`` block) ends the line with the time the
    compilation took; it is safe to call more than once.
    """

    def __init__(self, note: str | None, progress: bool, *, what: str = "run",
                 interval: float = 1.0):
        self.active = bool(note) and progress
        self._stop = threading.Event()
        self._bar = None
        self._thread = None
        if not self.active:
            return
        message = COMPILE_MESSAGE if "once" in note else COMPILE_MESSAGE.replace("once; ", "")
        self._bar = tqdm(desc=f"{what}: {message}", bar_format="{desc}: {elapsed} elapsed",
                         leave=True)
        self._thread = threading.Thread(target=self._tick, args=(interval,), daemon=True)
        self._thread.start()

    def _tick(self, interval: float) -> None:
        while not self._stop.wait(interval):
            self._bar.refresh()

    def stop(self) -> None:
        """End the line (once)."""
        if self._bar is None:
            return
        self._stop.set()
        self._thread.join()
        self._bar.refresh()
        self._bar.close()
        self._bar = None

    def __enter__(self) -> CompileTicker:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def deposition_bar(*, progress: bool, dt: float, typical: float | None = None,
                   desc: str = "deposition"):
    """The deposition's bar: simulated time [sqrt(d/g)], against ``typical`` when given.

    Parameters
    ----------
    progress : bool
        Draw it.
    dt : float
        Time step [sqrt(d/g)]: the bar is fed with steps (``bar.update(steps * dt)``).
    typical : float, optional
        Typical length of this deposition [sqrt(d/g)] (:data:`DEPOSITION_TIME` for the
        paper's bed): the bar's total, so that it shows a fraction and a time left; a
        deposition may take longer, and the bar then runs past 100 %.
    desc : str
        Its label.
    """
    if typical:
        fmt = ("{desc}: {percentage:3.0f}%|{bar}| {n:.1f} of typically {total:.0f} "
               "sqrt(d/g) simulated [{elapsed}<{remaining}]")
    else:
        fmt = "{desc}: {n:.1f} sqrt(d/g) simulated [{elapsed}]"
    return tqdm(desc=desc, total=typical, bar_format=fmt, disable=not progress,
                dynamic_ncols=True)



class DepositionProgress:
    """The ``progress`` callback of a deposition: the compile ticker, then the bar.

    Parameters
    ----------
    note : str or None
        :func:`granarch.jit.compile_notice`.
    progress : bool
        Show them.
    dt : float
        Time step [sqrt(d/g)].
    typical : float, optional
        Typical length of the deposition [sqrt(d/g)] (see :func:`deposition_bar`).
    desc : str
        The phase (``"deposition"``, ``"filling"``).

    Notes
    -----
    Called with the steps of each chunk; the first call ends the ticker (the kernels are
    compiled by then) and opens the bar, so that only one line is open at a time.
    :meth:`close` ends whichever is open.
    """

    def __init__(self, note: str | None, progress: bool, *, dt: float,
                 typical: float | None = None, desc: str = "deposition"):
        self.ticker = CompileTicker(note, progress, what=desc)
        self.progress, self.dt, self.typical, self.desc = progress, dt, typical, desc
        self.bar = None

    def __call__(self, k: int) -> None:
        if self.bar is None:
            self.ticker.stop()
            self.bar = deposition_bar(progress=self.progress, dt=self.dt,
                                      typical=self.typical, desc=self.desc)
        t = k * self.dt
        if self.bar.total and self.bar.n + t > self.bar.total:
            self.bar.total = self.bar.n + t  # longer than typical: the bar ends at its end
        self.bar.update(t)

    def close(self) -> None:
        """End the ticker and the bar."""
        self.ticker.stop()
        if self.bar is not None:
            self.bar.close()
