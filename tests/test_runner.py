"""Tapping protocols end to end: the Γ schedule, a small annealing ramp, fixed-Γ runs, and a
run killed with SIGKILL that resumes bit for bit."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import granarch as ga
from granarch.engine.simulation import Simulation
from granarch.experiments.runner import gamma_schedule, resume, run
from granarch.io import archive as A
from granarch.io.config import RunConfig

# examples/tiny.toml: 48 disks in a 5 d box, Γ = 0, 0.5, ..., 2, ..., 0 (9 taps)
from scenes import TINY, assert_same_archives, tiny_config


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """The uninterrupted reference run of the tiny anneal (do not modify)."""
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    return run(tiny_config(), path, progress=False)


# ---------------------------------------------------------------------- schedules
def test_paper_ramp_is_a_triangle_wave_of_step_dgamma():
    cfg = RunConfig()
    sched = gamma_schedule(cfg)
    g = np.array([s[0] for s in sched])
    K = math.floor(6.41 / 0.0134)  # 478 steps: the top is 478 * 0.0134 = 6.4052 <= 6.41
    # up 0..K, down K-1..0, then (cycle 2) up 1..K and down again: turning points once
    assert len(sched) == (K + 1) + K + K + K
    assert np.allclose(np.abs(np.diff(g)), 0.0134)
    assert g.min() == 0.0 and g[0] == 0.0 and g[-1] == 0.0
    assert g.max() <= 6.41 and g.max() > 6.41 - 0.0134
    branch = np.array([s[1] for s in sched])
    # the first increasing ramp, and nothing else, is the irreversible branch
    assert (branch[:K + 1] == "irreversible").all() and (branch[K + 1:] == "reversible").all()
    assert np.all(np.diff(g[:K + 1]) > 0)
    cycle = np.array([s[2] for s in sched])
    assert (cycle[:2 * K + 1] == 0).all() and (cycle[2 * K + 1:] == 1).all()


def test_fixed_schedule():
    cfg = RunConfig().replace(**{"protocol.kind": "fixed", "protocol.gamma": 4.99,
                                 "protocol.taps": 5})
    assert gamma_schedule(cfg) == [(4.99, "fixed", 0)] * 5


# ---------------------------------------------------------------------- a ramp end to end
def test_tiny_anneal_end_to_end(tiny_run):
    cfg = tiny_config()
    sched = gamma_schedule(cfg)
    t = A.read_taps(tiny_run)
    assert A.n_taps(tiny_run) == len(sched) == 9
    assert np.array_equal(t["tap"], np.arange(9))
    assert np.array_equal(t["gamma"], [s[0] for s in sched])
    assert list(t["branch"]) == [s[1] for s in sched]
    # every tap came to rest: supports unchanged for a whole settle window
    assert (t["settle_steps"] >= cfg.integration.settle_window).all()
    # the lift is half a sine period pi / w, w = 2 sqrt(g/d)
    assert (t["lift_steps"] == round(math.pi / 2.0 / cfg.integration.dt)).all()
    steps = t["lift_steps"].to_numpy() + t["settle_steps"].to_numpy()
    assert np.all(np.diff(t["step_count"].to_numpy()) == steps[1:])
    # the stored statistics are those of the stored configuration
    for k in (0, 4, 8):
        tap = A.load_tap(tiny_run, k)
        st = ga.structure(positions=tap["positions"], radii=tap["radii"], left=tap["left"],
                          right=tap["right"], box=tap["box"])
        for key in ("z_mean", "z_support_direct", "z_support_eq1", "phi_bulk",
                    "arches_per_disk"):
            assert st[key] == t[key][k], key
        ns = A.read_size_distribution(tiny_run, taps=[k])
        assert np.array_equal(ns, st["n_s"])
        # a packing at rest in the box
        p, r = tap["positions"], tap["radii"]
        assert (p[:, 0] - r > -0.05).all() and (p[:, 0] + r < 5.05).all()
        assert (p[:, 1] - r > -0.05).all()
        assert 0.6 < t["phi_bulk"][k] < math.pi / (2 * math.sqrt(3))


def test_run_refuses_an_existing_file_unless_overwrite(tiny_run, tmp_path):
    with pytest.raises(A.ArchiveError, match="already exists.*9 of 9 taps"):
        run(tiny_config(), tiny_run, progress=False)
    other = tmp_path / "x.h5"
    other.write_text("hello")
    with pytest.raises(A.ArchiveError, match="already exists"):
        run(tiny_config(), other, progress=False)


def test_resume_of_a_finished_run_changes_nothing(tiny_run, tmp_path):
    copy = tmp_path / "copy.h5"
    A.copy_archive(tiny_run, copy)
    resume(copy, progress=False)
    assert_same_archives(copy, tiny_run)


def test_fixed_run_starts_from_the_last_tap_of_an_archive(tiny_run, tmp_path, capsys):
    cfg = tiny_config(**{"protocol.kind": "fixed", "protocol.gamma": 1.0, "protocol.taps": 2,
                         "protocol.start": str(tiny_run)})
    out = run(cfg, tmp_path / "fixed.h5", progress=True)
    assert "2/2" in capsys.readouterr().err  # the tqdm bar went over both taps
    t = A.read_taps(out)
    assert list(t["branch"]) == ["fixed", "fixed"] and np.all(t["gamma"] == 1.0)
    # the same two taps done by hand on the archived state
    state, nxt = A.load_checkpoint(tiny_run)
    assert nxt == 9
    sim = Simulation.from_state(state)
    assert np.array_equal(sim.positions, A.load_tap(tiny_run, -1)["positions"])
    for k in range(2):
        sim.tap(1.0, max_time=cfg.integration.max_settle_time)
        assert np.array_equal(sim.positions, A.load_tap(out, k)["positions"])
        assert np.array_equal(sim.left, A.load_tap(out, k)["left"])


def test_fixed_start_from_an_archive_of_another_bed_is_refused(tiny_run, tmp_path):
    cfg = tiny_config(**{"protocol.kind": "fixed", "protocol.start": str(tiny_run),
                         "bed.n": 40})
    with pytest.raises(ValueError, match="bed.n: 48 != 40"):
        run(cfg, tmp_path / "f.h5", progress=False)


# ---------------------------------------------------------------------- kill -9 and resume
CHILD = textwrap.dedent("""
    import sys
    from granarch.experiments.runner import run
    from granarch.io.config import RunConfig
    cfg = RunConfig().replace(**{tiny!r})
    run(cfg, sys.argv[1], progress=False)
""")


@pytest.mark.slow
def test_run_killed_with_sigkill_resumes_bit_identically(tiny_run, tmp_path):
    path = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, "-c", CHILD.format(tiny=TINY), str(path)],
                            stderr=subprocess.PIPE)
    done = 0
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists():
                try:
                    done = A.n_taps(path)
                except A.ArchiveError:
                    pass  # created between our checks; try again
                if done >= 1:
                    break
            time.sleep(0.005)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    killed_at = A.n_taps(path)  # the file opens and holds only finished taps
    assert 1 <= killed_at < 9
    assert A.load_checkpoint(path)[1] == killed_at
    resume(path, progress=False)
    assert A.n_taps(path) == 9
    assert_same_archives(path, tiny_run)
