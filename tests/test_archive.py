"""The HDF5 run archive: schema, contents, refusal of foreign or corrupt files, atomic
updates that survive a crash in the middle of a write."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from granarch.io import archive as A
from granarch.io.config import RunConfig
from test_runner import TINY, tiny_config  # tests/ is on sys.path (rootdir-less layout)


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    from granarch.experiments.runner import run

    cfg = tiny_config(**{"protocol.gamma_max": 1.0, "protocol.dgamma": 1.0})  # Γ = 0, 1, 0
    return run(cfg, tmp_path_factory.mktemp("arc") / "run.h5", progress=False)


def copy_of(src, dst):
    dst.write_bytes(src.read_bytes())
    return dst


def test_header_and_contract_columns(archive):
    with h5py.File(archive, "r") as f:
        assert f.attrs["format"] == "granarch-run"
        assert f.attrs["schema_version"] == A.SCHEMA_VERSION
        assert f.attrs["seed"] == TINY["seed"]
        assert "created" in f.attrs and "granarch_version" in f.attrs
    cfg = A.read_config(archive)
    assert cfg == tiny_config(**{"protocol.gamma_max": 1.0, "protocol.dgamma": 1.0})
    t = A.read_taps(archive)
    for col in ("tap", "gamma", "branch", "cycle", "settle_steps", "settle_time", "z_mean",
                "z_support_direct", "z_support_eq1", "phi_bulk", "phi_bed", "arches_per_disk",
                "n_arches", "n_without_two_supports"):
        assert t[col].shape == (3,), col
    assert t["branch"].tolist() == ["irreversible", "irreversible", "reversible"]
    assert A.n_taps(archive) == 3


def test_load_tap_and_ragged_statistics_agree(archive):
    N = TINY["bed.n"]
    tap = A.load_tap(archive, -1)
    assert tap["tap"] == 2 and tap["gamma"] == 0.0 and tap["branch"] == "reversible"
    assert tap["positions"].shape == (N, 2) and tap["left"].shape == (N,)
    assert tap["box"].width == TINY["bed.width"]
    with pytest.raises(IndexError, match="out of range.*3 finished taps"):
        A.load_tap(archive, 3)
    t = A.read_taps(archive)
    for k in range(3):
        ns = A.read_size_distribution(archive, taps=[k])
        s = np.arange(1, len(ns) + 1)
        assert (s * ns).sum() == N  # every disk is in exactly one arch (or none, s = 1)
        assert ns[1:].sum() == t["n_arches"][k]
        spans = A.read_spans(archive, taps=[k])
        for size, v in spans.items():
            assert size >= 2 and len(v) == ns[size - 1]
            # an s-disk arch spans at most s - 1 diameters between its end centres
            assert (np.abs(v) <= size - 1 + 1e-6).all()
    total = A.read_size_distribution(archive)
    parts = [A.read_size_distribution(archive, taps=[k]) for k in range(3)]
    n = max(len(p) for p in parts)
    assert np.array_equal(total, sum(np.pad(p, (0, n - len(p))) for p in parts))


def test_missing_file(tmp_path):
    with pytest.raises(A.ArchiveError, match=r"nope\.h5: no such archive"):
        A.read_taps(tmp_path / "nope.h5")


def test_refuses_a_file_that_is_not_hdf5(tmp_path):
    p = tmp_path / "notes.h5"
    p.write_text("x,y\n1,2\n")
    with pytest.raises(A.ArchiveError, match=r"notes\.h5: not an HDF5 file"):
        A.n_taps(p)


def test_refuses_hdf5_without_our_attributes(tmp_path):
    p = tmp_path / "foreign.h5"
    with h5py.File(p, "w") as f:
        f["data"] = np.arange(3)
    with pytest.raises(A.ArchiveError, match=r"foreign\.h5: HDF5 file without the granarch"):
        A.read_config(p)


def test_refuses_another_schema_version(archive, tmp_path):
    p = copy_of(archive, tmp_path / "v99.h5")
    with h5py.File(p, "r+") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(A.ArchiveError, match=r"v99\.h5: archive schema version 99"):
        A.load_tap(p, 0)


def test_refuses_a_truncated_file(archive, tmp_path):
    p = tmp_path / "cut.h5"
    data = archive.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(A.ArchiveError, match=r"cut\.h5: corrupt or truncated"):
        A.n_taps(p)


def test_append_refuses_another_config_and_a_wrong_tap_index(archive, tmp_path):
    p = copy_of(archive, tmp_path / "a.h5")
    t = A.read_taps(p)
    row = {k: t[k][-1] for k in A.SCALAR_COLUMNS}
    tap = A.load_tap(p, -1)
    arrays = {k: tap[k] for k in ("positions", "omega", "left", "right")}
    arrays.update(n_s=np.array([48]), arch_size=np.zeros(0, int), arch_span=np.zeros(0))
    state, _ = A.load_checkpoint(p)
    other = A.read_config(p).replace(**{"contact.mu": 0.3})
    with pytest.raises(A.ArchiveError, match=r"different config \(contact\.mu: 0\.5 != 0\.3"):
        A.append_tap(p, other, {**row, "tap": 3}, arrays, state)
    with pytest.raises(A.ArchiveError, match="has 3 taps, cannot append tap 2"):
        A.append_tap(p, A.read_config(p), row, arrays, state)
    assert A.n_taps(p) == 3


def test_failed_update_leaves_the_archive_as_it_was(archive, tmp_path):
    p = copy_of(archive, tmp_path / "b.h5")

    def half_a_tap(f):
        f["taps"]["gamma"].resize(4, axis=0)
        f["taps"]["gamma"][3] = 9.0
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        A.atomic_update(p, half_a_tap)
    assert A.n_taps(p) == 3 and A.read_taps(p)["gamma"].shape == (3,)


KILL_MID_WRITE = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from granarch.io import archive as A
    def change(f):
        t = f["taps"]
        for k in ("gamma", "tap"):
            t[k].resize(4, axis=0)
        t["positions"].resize(4, axis=0)
        f.flush()
        os.kill(os.getpid(), signal.SIGKILL)  # kill -9 between two writes of a tap
    A.atomic_update(sys.argv[1], change)
""")


def test_kill_in_the_middle_of_a_write_keeps_the_last_finished_tap(archive, tmp_path):
    p = copy_of(archive, tmp_path / "c.h5")
    before = A.read_taps(p)
    r = subprocess.run([sys.executable, "-c", KILL_MID_WRITE, str(p)], check=False)
    assert r.returncode == -signal.SIGKILL
    assert os.path.exists(str(p) + ".tmp")  # the half-written copy, never the archive
    after = A.read_taps(p)
    assert all(np.array_equal(before[k], after[k]) for k in before)
    assert A.load_checkpoint(p)[1] == 3
    # the next update simply overwrites the stale copy
    A.atomic_update(p, lambda f: f.attrs.__setitem__("note", "ok"))
    assert not os.path.exists(str(p) + ".tmp") and A.n_taps(p) == 3


def test_schema_version_is_written_by_create(tmp_path):
    cfg = RunConfig()
    sched = [(0.0, "irreversible", 0)]
    A.create_archive(tmp_path / "e.h5", cfg, sched, np.full(3, 0.5),
                     {"positions": np.zeros((3, 2))},
                     {"positions": np.zeros((3, 2)), "settings": {"dt": 1e-4}, "box": {},
                      "params": {}}, version="test")
    assert A.n_taps(tmp_path / "e.h5") == 0
    assert A.read_schedule(tmp_path / "e.h5")["branch"].tolist() == ["irreversible"]
