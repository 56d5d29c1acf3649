"""SIGTERM and SIGHUP stop a command as Ctrl-C does: the finished taps are kept, one line on
stderr says so and how to continue, the exit status is 128 + the signal (143, 129), and a
resumed run equals an uninterrupted one. A second signal waits for an archive commit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from granarch.cli.main import main
from granarch.engine.interrupt import (
    Terminated,
    deferred_sigint,
    exit_status,
    interrupt_signal,
    stop_signals_as_interrupts,
)
from granarch.io import archive as A
from scenes import TINY_TOML, tiny_config

ENTRY = "from granarch.cli.main import entry; entry()"


@pytest.fixture(scope="module")
def tiny_ref(tmp_path_factory):
    from granarch.experiments.runner import run

    return run(tiny_config(), tmp_path_factory.mktemp("ref") / "ref.h5", progress=False)


def _run_until_first_tap(out, cwd) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", ENTRY, "-q", "anneal", str(TINY_TOML),
                             "-o", str(out)], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"finished before the signal: {proc.communicate()[1].decode()}")
        try:
            if out.exists() and A.n_taps(out) >= 1:
                return proc
        except A.ArchiveError:
            pass
        time.sleep(0.02)
    proc.kill()
    pytest.fail("timed out waiting for the first tap")


@pytest.mark.parametrize("signum, status, name", [
    (signal.SIGTERM, 143, "SIGTERM"),
    pytest.param(getattr(signal, "SIGHUP", None), 129, "SIGHUP",
                 marks=pytest.mark.skipif(not hasattr(signal, "SIGHUP"), reason="no SIGHUP")),
])
@pytest.mark.slow
def test_stop_signal_keeps_the_taps_and_resume_finishes_the_run(signum, status, name,
                                                                 tmp_path, tiny_ref):
    out = tmp_path / "run.h5"
    proc = _run_until_first_tap(out, tmp_path)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=300)
    lines = [ln for ln in err.decode().splitlines() if ln.strip()]
    assert proc.returncode == status, lines
    assert len(lines) == 1, lines
    kept = A.n_taps(out)
    assert lines[0].startswith(f"granarch: interrupted by {name}")
    assert f"its {kept} finished taps of 9" in lines[0]
    assert f"granarch resume {out}" in lines[0]
    assert 1 <= kept < 9
    assert main(["resume", "-q", str(out)]) == 0
    a, b = A.read_taps(out), A.read_taps(tiny_ref)
    assert len(a) == len(b) == 9
    np.testing.assert_array_equal(a["z_mean"].to_numpy(), b["z_mean"].to_numpy())
    np.testing.assert_array_equal(a["phi_bulk"].to_numpy(), b["phi_bulk"].to_numpy())
    assert A.load_tap(out, 8)["positions"].tobytes() == A.load_tap(tiny_ref, 8)[
        "positions"].tobytes()


def test_sigterm_inside_a_commit_waits_for_it_even_twice():
    done = []
    with stop_signals_as_interrupts():
        with pytest.raises(Terminated) as info:
            with deferred_sigint(commit=True):
                signal.raise_signal(signal.SIGTERM)
                signal.raise_signal(signal.SIGTERM)  # a second one waits too
                done.append("written")
    assert done == ["written"]
    assert info.value.signum == signal.SIGTERM
    assert exit_status(info.value) == 143


def test_commit_inside_a_compiled_code_block_makes_the_second_signal_wait():
    done = []
    with stop_signals_as_interrupts():
        with pytest.raises(Terminated):
            with deferred_sigint():
                signal.raise_signal(signal.SIGTERM)
                with deferred_sigint(commit=True):
                    signal.raise_signal(signal.SIGTERM)
                    done.append("written")
                done.append("after")  # the outer block raises when it ends
    assert done == ["written", "after"]


def test_second_signal_outside_a_commit_raises_at_once():
    reached = []
    with stop_signals_as_interrupts():
        with pytest.raises(Terminated):
            with deferred_sigint():
                signal.raise_signal(signal.SIGTERM)
                reached.append(1)
                signal.raise_signal(signal.SIGTERM)
                reached.append(2)
    assert reached == [1]


def test_ctrl_c_then_sigterm_keeps_the_first_signal():
    with stop_signals_as_interrupts():
        with pytest.raises(KeyboardInterrupt) as info:
            with deferred_sigint(commit=True):
                signal.raise_signal(signal.SIGINT)
                signal.raise_signal(signal.SIGTERM)
    assert not isinstance(info.value, Terminated)
    assert exit_status(info.value) == 130


def test_handlers_are_put_back_and_untouched_outside_the_command_line():
    before = signal.getsignal(signal.SIGTERM)
    with stop_signals_as_interrupts():
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before
    # outside stop_signals_as_interrupts SIGTERM is not held (its handler is someone else's)
    with deferred_sigint():
        assert signal.getsignal(signal.SIGTERM) is before


def test_signal_survives_being_rewrapped():
    """The runner re-raises an interrupt as RunInterrupted ``from None``: the signal is still
    found in its context."""
    from granarch.experiments.runner import RunInterrupted

    try:
        try:
            raise Terminated(signal.SIGTERM)
        except KeyboardInterrupt:
            raise RunInterrupted("x.h5", 1, 9) from None
    except RunInterrupted as e:
        assert interrupt_signal(e) == signal.SIGTERM and exit_status(e) == 143


def test_every_command_turns_sigterm_into_143(monkeypatch, capsys, tmp_path):
    import granarch.cli.main as cli

    add, _, help_ = cli.COMMANDS["deposit"]

    def boom(args):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        return 0

    monkeypatch.setitem(cli.COMMANDS, "deposit", (add, boom, help_))
    monkeypatch.chdir(tmp_path)
    t0 = time.monotonic()
    assert main(["deposit", "-o", "x.h5"]) == 143
    assert time.monotonic() - t0 < 4
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["granarch: interrupted by SIGTERM; nothing was written"]
