"""Progress bars: the compile ticker counts seconds, the deposition bar measures progress
with one label, and bars inside bars leave no cursor-up escapes on a log file."""

from __future__ import annotations

import io
import time

import pytest

from granarch.experiments import progress as P
from granarch.experiments.runner import typical_deposition_time
from granarch.io.config import RunConfig


class Log(io.StringIO):
    """A stream that is not a terminal (a log file)."""

    def isatty(self) -> bool:
        return False


def test_compile_ticker_counts_seconds_and_says_where_the_times_are(monkeypatch):
    log = Log()
    monkeypatch.setattr("sys.stderr", log)
    ticker = P.CompileTicker("compiling the kernels (once, about a minute)", True,
                             what="deposition", interval=0.05)
    time.sleep(0.3)
    ticker.stop()
    ticker.stop()  # safe twice
    text = log.getvalue()
    assert "deposition: compiling the kernels (once; typically about 1 min on one core: " \
           "docs/performance.md): 00:00 elapsed" in text
    assert text.count("elapsed") >= 3  # refreshed by its thread while nothing else ran


def test_no_ticker_when_nothing_compiles_or_quiet(monkeypatch):
    log = Log()
    monkeypatch.setattr("sys.stderr", log)
    for note, progress in ((None, True), ("compiling the kernels", False)):
        with P.CompileTicker(note, progress):
            pass
    assert log.getvalue() == ""


def test_deposition_bar_has_one_label_and_a_measure(monkeypatch):
    log = Log()
    monkeypatch.setattr("sys.stderr", log)
    tick = P.DepositionProgress("compiling the kernels (once, about a minute)", True,
                                dt=1e-4, typical=P.DEPOSITION_TIME)
    for _ in range(3):
        tick(20_000)  # 2 time units per chunk
    tick.close()
    lines = [x for x in log.getvalue().replace("\r", "\n").splitlines() if x.strip()]
    bars = [x for x in lines if "simulated" in x]
    assert bars and all(x.count("deposition") == 1 and ": :" not in x for x in bars)
    assert "6.0 of typically 27 sqrt(d/g) simulated" in bars[-1] and "22%" in bars[-1]
    # the ticker's line ended before the bar began: one open line at a time
    assert lines.index(bars[0]) > max(i for i, x in enumerate(lines) if "compiling" in x)


def test_the_papers_bed_has_a_typical_deposition_time():
    assert typical_deposition_time(RunConfig()) == pytest.approx(27.2)
    assert typical_deposition_time(RunConfig().replace(**{"bed.n": 48})) is None


def test_bars_inside_bars_write_no_cursor_escapes_on_a_log():
    log = Log()
    outer = P.bar(progress=True, outer=True, total=2, file=log, desc="ensemble")
    for _ in range(2):
        inner = P.bar(progress=True, total=3, file=log, desc="run")
        for _ in range(3):
            inner.update(1)
        inner.close()
        outer.update(1)
    outer.close()
    text = log.getvalue()
    assert "\x1b[A" not in text and "run" in text and "ensemble" not in text
    assert P.bar(progress=False, total=1, file=log).disable


def test_a_deposition_longer_than_typical_ends_its_bar_without_a_warning(recwarn):
    from granarch.experiments.progress import DepositionProgress

    d = DepositionProgress(None, True, dt=1.0, typical=5.0)
    for _ in range(8):
        d(1)
    assert d.bar.n == 8 and d.bar.total == 8
    d.close()
    assert not [w for w in recwarn if "clamping frac" in str(w.message)]
