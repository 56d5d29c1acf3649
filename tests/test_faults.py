"""Fault injection: the archive writer killed with SIGKILL at random points inside the append
(each write, truncation, fsync, HDF5 dataset creation of the head and the rename, with
half-written data too), and at random instants. After every kill the archive must open, hold
only whole taps (each equal to what was appended) with a checkpoint of the last one, and
take the next append; a real run killed inside an append resumes bit-identically."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pandas as pd
import pytest

from granarch.io import archive as A
from scenes import TINY, assert_same_archives, tiny_config

CFG3 = {"protocol.gamma_max": 1.0, "protocol.dgamma": 1.0}
#: the calls of an append where the writer is killed (counted across appends)
EVENTS = ("pwrite", "ftruncate", "fsync", "replace", "truncate")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """Three real taps whose rows, arrays and checkpoint are appended over and over."""
    from granarch.experiments.runner import run

    path = run(tiny_config(**CFG3), tmp_path_factory.mktemp("src") / "src.h5", progress=False)
    t = A.read_taps(path)
    taps = []
    for k in range(3):
        tap = A.load_tap(path, k)
        arrays = {key: tap[key] for key in ("positions", "omega", "left", "right")}
        arrays["n_s"] = A.read_size_distribution(path, [k])
        with A._Arc(path) as a:
            off = a.offsets("arch_size")
            arrays["arch_size"] = a.read("arch_size")[off[k]:off[k + 1]]
            arrays["arch_span"] = a.read("arch_span")[off[k]:off[k + 1]]
        taps.append((t.iloc[k].to_dict(), arrays))
    state, _ = A.load_checkpoint(path)
    return {"path": path, "cfg": A.read_config(path), "taps": taps, "state": state}


def _tap(source, k: int) -> tuple[dict, dict, dict]:
    """Row, arrays and checkpoint of synthetic tap ``k`` (the checkpoint marks ``k``)."""
    row, arrays = source["taps"][k % 3]
    state = dict(source["state"])
    state["istate"] = np.array(state["istate"]).copy()
    state["istate"][0] = 1000 + k
    return {**row, "tap": k}, arrays, state


def _writer(path, source, first: int, last: int, kill_at: int, torn: bool) -> None:
    """In a forked child: append taps ``first..last-1``, SIGKILL at event ``kill_at``."""
    count = [0]
    real = {name: getattr(os, name) for name in EVENTS}
    real_create = h5py.Group.create_dataset

    def tick(name, args):
        count[0] += 1
        if count[0] == kill_at:
            if name == "pwrite" and torn:  # half the bytes reach the file, then the kill
                fd, data, off = args
                real["pwrite"](fd, bytes(data)[: len(data) // 2], off)
            os.kill(os.getpid(), signal.SIGKILL)

    def hook(name):
        def f(*args, **kw):
            tick(name, args)
            return real[name](*args, **kw)
        return f

    def create(self, *args, **kw):  # inside the HDF5 write of the next head
        tick("create_dataset", args)
        return real_create(self, *args, **kw)

    for name in EVENTS:
        setattr(os, name, hook(name))
    h5py.Group.create_dataset = create
    for k in range(first, last):
        A.append_tap(path, source["cfg"], *_tap(source, k))


def _fork(fn, *args) -> int:
    pid = os.fork()
    if pid == 0:  # the child never returns into pytest
        code = 0
        try:
            fn(*args)
        except BaseException:
            code = 3
        os._exit(code)
    return pid


def _check(path, source, at_least: int) -> int:
    """The archive opens and holds whole taps 0..T-1 equal to what was appended; returns T."""
    T = A.n_taps(path)
    assert T >= at_least
    t = A.read_taps(path)
    assert len(t) == T and t["tap"].tolist() == list(range(T))
    expect = pd.DataFrame([_tap(source, k)[0] for k in range(T)], columns=t.columns)
    pd.testing.assert_frame_equal(t, expect.astype(t.dtypes.to_dict()), check_exact=True)
    for k in {0, max(T - 2, 0), T - 1} if T else ():
        _, arrays, _ = _tap(source, k)
        tap = A.load_tap(path, k)
        for key in ("positions", "omega", "left", "right"):
            assert np.array_equal(tap[key], arrays[key]), (k, key)
        assert np.array_equal(A.read_size_distribution(path, [k]), arrays["n_s"])
    state, nxt = A.load_checkpoint(path)
    assert nxt == T
    assert int(state["istate"][0]) == (1000 + T - 1 if T else source["state"]["istate"][0])
    return T


def _new_archive(tmp_path, source, name="f.h5"):
    path = tmp_path / name
    with h5py.File(source["path"], "r") as f:
        initial = {k: v[()] for k, v in f["initial"].items()}
    A.create_archive(path, source["cfg"], [(0.0, "irreversible", 0)] * 3, np.full(48, 0.5),
                     initial, source["state"], version="test")
    return path


def kill_many(tmp_path, source, n_events: int, n_timed: int, seed: int) -> dict:
    """Kill the writer ``n_events`` times at a random event and ``n_timed`` times at a
    random instant; check the archive after every kill. Returns the counts."""
    rng = np.random.default_rng(seed)
    path = _new_archive(tmp_path, source)
    # events of one append (to draw kill points inside it): count them in a dry run
    probe = _new_archive(tmp_path, source, "probe.h5")
    pid = _fork(_writer, probe, source, 0, 1, 10**9, False)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    per_append = _count_events(probe, source)
    counts = {"kills": 0, "checked": 0, "torn": 0, "events_per_append": per_append}
    T = 0
    for trial in range(n_events + n_timed):
        todo = int(rng.integers(1, 4))
        if trial < n_events:
            kill_at = int(rng.integers(1, todo * per_append + 1))
            torn = bool(rng.integers(0, 2))
            pid = _fork(_writer, path, source, T, T + todo, kill_at, torn)
            counts["torn"] += torn
        else:
            pid = _fork(_writer, path, source, T, T + todo, 10**9, False)
            time.sleep(float(rng.uniform(0.0, 0.08)))
            os.kill(pid, signal.SIGKILL)
        _, status = os.waitpid(pid, 0)
        code = os.waitstatus_to_exitcode(status)
        assert code in (-signal.SIGKILL, 0), f"writer failed ({code})"
        counts["kills"] += code == -signal.SIGKILL
        T = _check(path, source, T)
        counts["checked"] += 1
    # after all that, the archive takes the remaining appends and reads back whole
    for k in range(T, T + 2):
        A.append_tap(path, source["cfg"], *_tap(source, k))
    _check(path, source, T + 2)
    counts["taps"] = T + 2
    return counts


def _count_events(probe, source) -> int:
    """Events of one append (a forked writer counts them and reports through a file)."""
    out = probe.with_suffix(".count")

    def count_one():
        n = [0]
        real = {name: getattr(os, name) for name in EVENTS}
        real_create = h5py.Group.create_dataset

        def hook(name):
            def f(*args, **kw):
                n[0] += 1
                return real[name](*args, **kw)
            return f

        def create(self, *args, **kw):
            n[0] += 1
            return real_create(self, *args, **kw)

        for name in EVENTS:
            setattr(os, name, hook(name))
        h5py.Group.create_dataset = create
        A.append_tap(probe, source["cfg"], *_tap(source, 1))
        for name in EVENTS:
            setattr(os, name, real[name])
        out.write_text(str(n[0]))

    pid = _fork(count_one)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    n = int(out.read_text())
    assert n > 20  # writes, truncations, fsyncs, HDF5 datasets of the head, the rename
    return n


@pytest.mark.slow
def test_kills_inside_the_append_leave_whole_taps(tmp_path, source):
    counts = kill_many(tmp_path, source, n_events=14, n_timed=6, seed=1)
    assert counts["checked"] == 20 and counts["kills"] >= 14
    print(f"fault injection (fast): {counts}")


@pytest.mark.slow
def test_many_kills_inside_the_append_leave_whole_taps(tmp_path, source):
    counts = kill_many(tmp_path, source, n_events=300, n_timed=100, seed=2)
    assert counts["checked"] == 400 and counts["kills"] >= 300
    print(f"fault injection (slow): {counts}")


# ---------------------------------------------------------------------- a real run
RUN_CHILD = textwrap.dedent("""
    import os, signal, sys
    import h5py
    from granarch.experiments.runner import run
    from granarch.io.config import RunConfig
    kill_at = int(sys.argv[2])
    n = [0]
    names = {events!r}
    real = {{k: getattr(os, k) for k in names}}
    def hook(name):
        def f(*a, **k):
            n[0] += 1
            if n[0] == kill_at:
                os.kill(os.getpid(), signal.SIGKILL)
            return real[name](*a, **k)
        return f
    for k in names:
        setattr(os, k, hook(k))
    run(RunConfig().replace(**{tiny!r}), sys.argv[1], progress=False)
""")


def _killed_run_resumes(tmp_path, ref, kill_at: int) -> int:
    from granarch.experiments.runner import resume

    path = tmp_path / f"killed-{kill_at}.h5"
    r = subprocess.run([sys.executable, "-c", RUN_CHILD.format(events=EVENTS, tiny=TINY),
                        str(path), str(kill_at)], capture_output=True, timeout=600, check=False)
    assert r.returncode == -signal.SIGKILL, r.stderr.decode()[-2000:]
    done = A.n_taps(path)  # opens, and holds only finished taps
    assert A.load_checkpoint(path)[1] == done
    resume(path, progress=False)
    assert_same_archives(path, ref)
    return done


@pytest.fixture(scope="module")
def tiny_ref(tmp_path_factory):
    from granarch.experiments.runner import run

    return run(tiny_config(), tmp_path_factory.mktemp("ref") / "ref.h5", progress=False)


@pytest.mark.slow
def test_a_run_killed_inside_an_append_resumes_bit_identically(tmp_path, tiny_ref):
    # a kill point among the 9 appends of the tiny run (~34 file operations each)
    rng = np.random.default_rng(5)
    done = _killed_run_resumes(tmp_path, tiny_ref, int(rng.integers(60, 200)))
    assert 0 <= done < 9


@pytest.mark.slow
def test_runs_killed_at_many_points_resume_bit_identically(tmp_path, tiny_ref):
    rng = np.random.default_rng(6)
    points = sorted(int(k) for k in rng.integers(1, 300, size=6))  # ~310 in the run
    done = [_killed_run_resumes(tmp_path, tiny_ref, k) for k in points]
    assert len(done) == 6
    print(f"real runs killed at events {points}: {done} taps kept, all resumed")


# ---------------------------------------------------------------------- a failed Simulation
def _snapshot(sim) -> dict:
    st = sim.state_dict()
    return {k: v for k, v in st.items() if not isinstance(v, dict)}


def _same(a: dict, b: dict) -> bool:
    return sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k]) for k in a)


def test_a_failed_tap_restores_the_simulation(small_bed):
    import granarch as ga

    # the bed under a low ceiling, which a strong tap (Γ = 150, within the walls' speed
    # bound) throws disks above
    state = small_bed.state_dict()
    state["box"] = {**state["box"], "ceiling": 30.0}
    low = ga.Simulation.from_state(state)
    sim = low.copy()
    before = _snapshot(sim)
    with pytest.raises(ga.SimulationError, match="left the box") as err:
        sim.tap(150.0)
    msg = str(err.value)
    # where the walls were: the base lifted by the tap, the side walls, the ceiling
    assert "base y = " in msg and "right wall x = 6" in msg and "ceiling y = " in msg
    assert "back at its state before this call" in msg
    assert _same(_snapshot(sim), before)
    # the restored bed taps exactly as one that never failed
    ref = low.copy()
    sim.tap(0.71)
    ref.tap(0.71)
    assert np.array_equal(sim.positions, ref.positions) and np.array_equal(sim.left, ref.left)
    z = ga.structure(sim)["z_mean"]
    assert 2.5 < z < 6  # a bed at rest, not the z = 0 of a bed left in the air


def test_an_interrupted_run_restores_the_simulation(small_bed):
    sim = small_bed.copy()
    before = _snapshot(sim)
    calls = []

    def progress(k):
        calls.append(k)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as a Ctrl-C between two chunks

    with pytest.raises(KeyboardInterrupt):
        sim.run(100_000, chunk=500, progress=progress)
    assert len(calls) == 3 and _same(_snapshot(sim), before)


def test_not_settled_restores_and_says_so(small_bed):
    import granarch as ga

    sim = small_bed.copy()
    sim.run(10)  # supports changed: the rest clock is short of the window
    before = _snapshot(sim)
    with pytest.raises(ga.NotSettledError, match="back at its state before this call"):
        sim.tap(3.0, max_time=0.01)
    assert _same(_snapshot(sim), before)


@pytest.mark.parametrize("call, err, match", [
    (lambda s: s.run(1.5), ValueError, "steps must be an integer"),
    (lambda s: s.run(-1), ValueError, "steps must be >= 0"),
    (lambda s: s.run(True), TypeError, "steps must be an integer"),
    (lambda s: s.run(10, chunk=0), ValueError, "chunk must be >= 1"),
    (lambda s: s.settle(float("nan")), ValueError, "max_time must be finite"),
    (lambda s: s.tap(-1.0), ValueError, "gamma must be finite and >= 0"),
    (lambda s: s.tap("1"), TypeError, "gamma must be a number"),
    (lambda s: s.tap(1.0, max_time=0), ValueError, "max_time must be finite and > 0"),
])
def test_stepping_arguments_are_checked(small_bed, call, err, match):
    sim = small_bed.copy()
    with pytest.raises(err, match=match):
        call(sim)
    assert sim.step_count == small_bed.step_count


def test_threads_are_checked(small_bed):
    sim = small_bed.copy()
    sim.threads = 0
    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        sim.run(1)


# ---------------------------------------------------------------------- held-back Ctrl-C
def test_ctrl_c_is_held_until_the_block_ends():
    from granarch.engine.interrupt import deferred_sigint, is_interrupt

    reached = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_sigint():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            reached.append("end of block")
    assert reached == ["end of block"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    # a second Ctrl-C does not wait
    with pytest.raises(KeyboardInterrupt):
        with deferred_sigint():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            reached.append("not reached")
    assert reached == ["end of block"]
    wrapped = SystemError("returned a result with an exception set")
    wrapped.__cause__ = KeyboardInterrupt()
    assert is_interrupt(wrapped) and not is_interrupt(SystemError("other"))


# ---------------------------------------------------------------- ensemble members that fail


def test_failed_members_are_named_with_their_archive_and_how_to_continue(tmp_path):
    """After Dask's retries a member that failed is reported with its archive, what the
    archive keeps and why (a dead worker said so, not Dask's repr), and the way on: the
    same ensemble again."""
    from granarch.experiments.ensemble import EnsembleFailed

    class KilledWorker(Exception):  # the name Dask gives it
        pass

    cfg = tiny_config()
    tasks = [(cfg, tmp_path / f"run-{i:03d}.h5", i) for i in range(3)]
    e = EnsembleFailed(tasks, [(1, KilledWorker("('run_one-1f3c', <WorkerState ...>)")),
                               (2, ValueError("bad\nsecond line"))])
    msg = str(e)
    assert "\n" not in msg
    assert msg.startswith("2 of 3 ensemble members failed: member 1 (run-001.h5, no archive "
                          "yet): KilledWorker: the worker running it died")
    assert "member 2 (run-002.h5, no archive yet): ValueError: bad;" not in msg
    assert "member 2 (run-002.h5, no archive yet): ValueError: bad." in msg
    assert "WorkerState" not in msg
    assert "run the same ensemble again (the same `granarch ensemble` command)" in msg

