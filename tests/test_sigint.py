"""Ctrl-C (SIGINT) on the command line: exit status 130, one line on stderr that says what
was kept and how to continue, finished taps kept, and a resumed run bit-identical to an
uninterrupted one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from granarch.cli.main import COMMANDS, main
from granarch.io import archive as A
from scenes import TINY_TOML, assert_same_archives, tiny_config

ENTRY = "from granarch.cli.main import entry; entry()"


def _start(argv, cwd):
    return subprocess.Popen([sys.executable, "-c", ENTRY, "-q", *argv], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for(cond, proc, timeout=300.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"finished before the interrupt (rc {proc.returncode}): {err.decode()}")
        try:
            if cond():
                return
        except A.ArchiveError:
            pass  # replaced between our checks
        time.sleep(0.02)
    proc.kill()
    pytest.fail("timed out waiting")


def _interrupt(proc) -> tuple[int, list[str]]:
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    lines = [ln for ln in err.decode().splitlines() if ln.strip()]
    return proc.returncode, lines


def _taps_at_least(path, k):
    return lambda: path.exists() and A.n_taps(path) >= k


# examples/tiny.toml as 30 taps at Γ = 1, through the command line's own overrides
FIXED_TINY = [str(TINY_TOML), "--set", "protocol.kind=fixed", "--set", "protocol.taps=30",
              "--set", "protocol.gamma=1.0"]


@pytest.fixture(scope="module")
def tiny_ref(tmp_path_factory):
    from granarch.experiments.runner import run

    return run(tiny_config(), tmp_path_factory.mktemp("ref") / "ref.h5", progress=False)


@pytest.mark.slow
def test_anneal_interrupted_keeps_its_taps_and_resumes_bit_identically(tmp_path, tiny_ref):
    out = tmp_path / "run.h5"
    proc = _start(["anneal", str(TINY_TOML), "-o", str(out)], tmp_path)
    _wait_for(_taps_at_least(out, 1), proc)
    rc, lines = _interrupt(proc)
    assert rc == 130
    assert len(lines) == 1, lines
    assert lines[0].startswith("granarch: interrupted")
    assert f"granarch resume {out}" in lines[0]
    kept = A.n_taps(out)
    assert 1 <= kept < 9 and f"its {kept} finished taps of 9" in lines[0]
    assert main(["resume", "-q", str(out)]) == 0
    assert_same_archives(out, tiny_ref)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_turns_ctrl_c_into_130_and_one_line(name, monkeypatch, capsys,
                                                          tmp_path):
    """Whatever the command, an interrupt (also one the interpreter wrapped in a
    SystemError inside compiled code) is exit 130 with one line."""
    import granarch.cli.main as cli

    add, _, help_ = COMMANDS[name]
    for exc in (KeyboardInterrupt(), _wrapped_interrupt()):
        def boom(args, exc=exc):
            raise exc

        monkeypatch.setitem(cli.COMMANDS, name, (add, boom, help_))
        argv = {"demo": [], "deposit": ["-o", "x.h5"], "tap": ["s.h5", "--gamma", "1", "-o",
                                                               "x.h5"],
                "anneal": ["c.toml", "-o", "x.h5"], "fixed": ["c.toml", "-o", "x.h5"],
                "resume": ["x.h5"], "ensemble": ["c.toml", "-o", "ens"],
                "analyze": ["x.h5"], "static": ["p.csv", "--width", "3"],
                "export": ["x.h5"], "figures": ["x.h5"], "reproduce": ["--toy"],
                "silo": ["c.toml", "-o", "x.h5"], "image": ["p.png", "-o", "img"],
                "archive": ["info", "x.h5"]}[name]
        monkeypatch.chdir(tmp_path)
        assert main([name, *argv]) == 130
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("granarch: interrupted"), err


@pytest.mark.slow
def test_silo_interrupted_keeps_its_records_and_resumes_bit_identically(tmp_path):
    """Ctrl-C during `granarch silo`: 130, one line naming the records kept and the resume
    command; the resumed archive equals one never interrupted, record for record."""
    from granarch.experiments.silo import run_silo
    from granarch.io import silo_archive as S
    from granarch.io.config import RunConfig

    cfg = RunConfig().replace(**{
        "protocol.kind": "silo", "bed.n": 60, "bed.width": 6.0, "bed.height": 20.0,
        "bed.polydispersity": 0.1, "integration.settle_window": 2000,
        "silo.outlet_width": 2.0, "silo.clog_time": 1.0, "silo.chunk": 500,
        "silo.clogs": 6, "seed": 3})
    toml = tmp_path / "silo.toml"
    toml.write_text(cfg.to_toml())
    ref = run_silo(cfg, tmp_path / "ref.h5", progress=False)
    out = tmp_path / "cut.h5"
    proc = _start(["silo", str(toml), "-o", str(out)], tmp_path)
    _wait_for(lambda: S.is_silo_archive(out) and S.n_clogs(out) >= 1, proc)
    rc, lines = _interrupt(proc)
    kept = S.n_clogs(out)
    assert rc == 130 and len(lines) == 1, lines
    assert f"its {kept} finished records of 6" in lines[0] and "granarch resume" in lines[0]
    assert main(["resume", "-q", str(out)]) == 0
    a, b = S.read_clogs(ref), S.read_clogs(out)
    assert a.equals(b)
    for k in range(6):
        assert (S.load_clog(ref, k)["positions"].tobytes()
                == S.load_clog(out, k)["positions"].tobytes())


def _wrapped_interrupt() -> SystemError:
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as k:
            raise SystemError("CPUDispatcher(<function run_steps>) returned a result with "
                              "an exception set") from k
    except SystemError as e:
        return e


@pytest.mark.slow
def test_deposit_interrupted(tmp_path):
    out = tmp_path / "bed.h5"
    proc = _start(["deposit", "--n", "3000", "--width", "60", "-o", str(out)], tmp_path)
    time.sleep(8.0)  # in the deposition (minutes for this bed)
    assert proc.poll() is None
    rc, lines = _interrupt(proc)
    assert rc == 130 and len(lines) == 1 and "nothing was written" in lines[0]
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["tap", "fixed", "resume"])
def test_tap_fixed_resume_interrupted(kind, tmp_path):
    out = tmp_path / "run.h5"
    if kind == "tap":
        dep = tmp_path / "dep.h5"
        assert main(["deposit", "-q", "--n", "48", "--width", "5", "-o", str(dep)]) == 0
        argv = ["tap", str(dep), "--gamma", "1", "--taps", "30", "-o", str(out)]
    else:
        argv = ["fixed", *FIXED_TINY, "-o", str(out)]
    proc = _start(argv, tmp_path)
    _wait_for(_taps_at_least(out, 1), proc)
    if kind == "resume":  # killed, then resumed, then interrupted
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate()
        have = A.n_taps(out)
        proc = _start(["resume", str(out)], tmp_path)
        _wait_for(_taps_at_least(out, have + 1), proc)
    rc, lines = _interrupt(proc)
    assert rc == 130 and len(lines) == 1, lines
    assert f"granarch resume {out}" in lines[0]
    assert 1 <= A.n_taps(out) < 30


@pytest.mark.slow
def test_ensemble_interrupted(tmp_path):
    out = tmp_path / "ens"
    proc = _start(["ensemble", *FIXED_TINY, "--runs", "2", "--serial", "-o", str(out)], tmp_path)
    _wait_for(_taps_at_least(out / "run-000.h5", 1), proc)
    rc, lines = _interrupt(proc)
    assert rc == 130 and len(lines) == 1, lines
    assert "run the same command again" in lines[0]
    assert A.n_taps(out / "run-000.h5") >= 1


@pytest.mark.slow
def test_reproduce_interrupted(tmp_path):
    out = tmp_path / "rep"
    proc = _start(["reproduce", "--toy", "--serial", "-o", str(out)], tmp_path)
    _wait_for(lambda: any(A.n_taps(p) >= 1 for p in out.glob("*/*.h5")), proc, timeout=600)
    rc, lines = _interrupt(proc)
    assert rc == 130 and len(lines) == 1, lines
    assert lines[0].startswith("granarch: interrupted")
