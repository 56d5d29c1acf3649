"""The run archive: schema, contents, refusal of foreign or corrupt files, version-1 archives
read and upgraded, an append whose cost does not grow, and crash safety."""

from __future__ import annotations

import os

import h5py
import numpy as np
import pandas as pd
import pytest

import archive_v1 as V1  # tests/ is on sys.path
from granarch.io import archive as A
from granarch.io.config import RunConfig
from scenes import (  # tests/ is on sys.path (rootdir-less layout)
    TINY,
    assert_same_archives,
    tiny_config,
)

CFG3 = {"protocol.gamma_max": 1.0, "protocol.dgamma": 1.0}  # Γ = 0, 1, 0


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    from granarch.experiments.runner import run

    return run(tiny_config(**CFG3), tmp_path_factory.mktemp("arc") / "run.h5", progress=False)


def _tap_data(path, k: int) -> tuple[dict, dict]:
    """The row and arrays of tap ``k`` as ``append_tap`` takes them."""
    t = A.read_taps(path)
    row = t.iloc[k].to_dict()
    tap = A.load_tap(path, k)
    arrays = {key: tap[key] for key in ("positions", "omega", "left", "right")}
    arrays["n_s"] = A.read_size_distribution(path, taps=[k])
    with A._Arc(path) as a:  # the arch rows in their stored order
        off = a.offsets("arch_size")
        arrays["arch_size"] = a.read("arch_size")[off[k]:off[k + 1]]
        arrays["arch_span"] = a.read("arch_span")[off[k]:off[k + 1]]
    return row, arrays


def make_v1(src, dst):
    """The same run written by the version-1 writer (one append per tap, as the old code)."""
    cfg = A.read_config(src)
    sched = A.read_schedule(src)
    schedule = list(zip(sched["gamma"].tolist(), sched["branch"].tolist(),
                        sched["cycle"].tolist(), strict=True))
    with h5py.File(src, "r") as f:
        initial = {k: v[()] for k, v in f["initial"].items()}
        radii = f["bed"]["radii"][()]
    state, _ = A.load_checkpoint(src)
    V1.create_archive(dst, cfg, schedule, radii, initial, state, version="v1-test")
    for k in range(A.n_taps(src)):
        row, arrays = _tap_data(src, k)
        V1.append_tap(dst, cfg, row, arrays, state)
    return dst


# ---------------------------------------------------------------------- contents
def test_header_and_contract_columns(archive):
    with h5py.File(archive, "r") as f:
        assert f.attrs["format"] == b"granarch-run"
        # strings fixed-length (no global heap, whose bytes HDF5 does not checksum), UTF-8
        for obj in (f, f["schedule"]["branch"]):
            t = (f.attrs.get_id("config").get_type() if obj is f else obj.id.get_type())
            assert not t.is_variable_str() and t.get_cset() == h5py.h5t.CSET_UTF8
        assert f.attrs["schema_version"] == A.SCHEMA_VERSION == 3
        assert f.attrs["seed"] == TINY["seed"] and f.attrs["n_taps"] == 3
        assert "created" in f.attrs and "granarch_version" in f.attrs
    assert A.read_config(archive) == tiny_config(**CFG3)
    t = A.read_taps(archive)
    assert isinstance(t, pd.DataFrame) and list(t.columns) == list(A.SCALAR_COLUMNS)
    assert len(t) == 3 and t["tap"].tolist() == [0, 1, 2]
    assert t["tap"].dtype == np.int64 and t["gamma"].dtype == np.float64
    assert t["branch"].tolist() == ["irreversible", "irreversible", "reversible"]
    assert A.n_taps(archive) == 3 and A.schema_version(archive) == 3
    assert [p.name for p in A.archive_paths(archive)] == ["run.h5"]  # a finished run is packed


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


def test_h5py_sees_the_taps_as_external_datasets(archive):
    """The head declares the tap data as HDF5 external datasets: h5py reads them with the
    archive's folder as the external-file prefix, and gets what the API gives."""
    with h5py.File(archive, "r") as f:
        dapl = h5py.h5p.create(h5py.h5p.DATASET_ACCESS)
        dapl.set_efile_prefix(str(archive.parent).encode())
        pos = h5py.Dataset(h5py.h5d.open(f["taps"].id, b"positions", dapl))[()]
        table = h5py.Dataset(h5py.h5d.open(f["taps"].id, b"table", dapl))[()]
    assert np.array_equal(pos[1], A.load_tap(archive, 1)["positions"])
    assert np.array_equal(table["z_mean"], A.read_taps(archive)["z_mean"])


# ---------------------------------------------------------------------- refusals
def test_missing_file(tmp_path):
    with pytest.raises(A.ArchiveError, match=r"nope\.h5: no such run archive"):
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
    p = A.copy_archive(archive, tmp_path / "v99.h5")
    with h5py.File(p, "r+") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(A.ArchiveError, match=r"v99\.h5: run archive schema version 99"):
        A.load_tap(p, 0)


def test_refuses_a_truncated_head(archive, tmp_path):
    p = tmp_path / "cut.h5"
    data = archive.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(A.ArchiveError, match=r"cut\.h5: corrupt or truncated"):
        A.n_taps(p)


def _head_form(archive, path):
    """A copy of the (packed) archive with one more tap appended: head + tap folder."""
    p = A.copy_archive(archive, path)
    row, arrays = _tap_data(p, 2)
    state, _ = A.load_checkpoint(p)
    A.append_tap(p, A.read_config(p), {**row, "tap": 3}, arrays, state)
    return p


def test_a_head_without_its_tap_folder_says_so(archive, tmp_path):
    src = _head_form(archive, tmp_path / "run.h5")
    assert [q.name for q in A.archive_paths(src)] == ["run.h5", "run.h5.taps"]
    (tmp_path / "else").mkdir()
    p = tmp_path / "else" / "alone.h5"
    p.write_bytes(src.read_bytes())  # the head only; its folder is run.h5.taps
    with pytest.raises(A.ArchiveError,
                       match=r"data folder run\.h5\.taps/ is missing.*archive copy\|move"):
        A.read_taps(p)
    q = A.copy_archive(src, tmp_path / "copy.h5")
    assert (tmp_path / "copy.h5.taps").is_dir()
    assert_same_archives(q, src)


def test_append_refuses_another_config_a_wrong_tap_index_and_bad_arrays(archive, tmp_path):
    p = A.copy_archive(archive, tmp_path / "a.h5")
    row, arrays = _tap_data(p, 2)
    state, _ = A.load_checkpoint(p)
    other = A.read_config(p).replace(**{"contact.mu": 0.3})
    with pytest.raises(A.ArchiveError, match=r"different config \(contact\.mu: 0\.5 != 0\.3"):
        A.append_tap(p, other, {**row, "tap": 3}, arrays, state)
    with pytest.raises(A.ArchiveError, match="has 3 taps, cannot append tap 2"):
        A.append_tap(p, A.read_config(p), row, arrays, state)
    with pytest.raises(ValueError, match=r"arrays\['positions'\] must have shape \(48, 2\)"):
        A.append_tap(p, A.read_config(p), {**row, "tap": 3},
                     {**arrays, "positions": arrays["positions"][:5]}, state)
    assert A.n_taps(p) == 3
    A.append_tap(p, A.read_config(p), {**row, "tap": 3}, arrays, state)
    assert A.n_taps(p) == 4
    assert np.array_equal(A.load_tap(p, 3)["positions"], arrays["positions"])


def test_create_refuses_a_missing_folder(tmp_path):
    with pytest.raises(A.ArchiveError, match="the folder .*nowhere does not exist"):
        A.create_archive(tmp_path / "nowhere" / "x.h5", RunConfig(), [], np.full(3, 0.5),
                         {"positions": np.zeros((3, 2))}, {"settings": {}}, version="t")


def test_create_over_an_archive_drops_its_taps(archive, tmp_path):
    p = A.copy_archive(archive, tmp_path / "o.h5")
    state, _ = A.load_checkpoint(p)
    A.create_archive(p, A.read_config(p), [(0.0, "irreversible", 0)], np.full(48, 0.5),
                     {"positions": np.zeros((48, 2))}, state, version="test")
    assert A.n_taps(p) == 0 and len(A.read_taps(p)) == 0
    assert all(os.path.getsize(f) == 0 for f in (tmp_path / "o.h5.taps").glob("*.raw"))
    assert A.read_schedule(p)["branch"].tolist() == ["irreversible"]


# ---------------------------------------------------------------------- version 1
@pytest.fixture(scope="module")
def v1_archive(archive, tmp_path_factory):
    return make_v1(archive, tmp_path_factory.mktemp("v1") / "old.h5")


def test_version_1_archives_are_read_as_they_are(archive, v1_archive):
    assert A.schema_version(v1_archive) == 1
    with h5py.File(v1_archive, "r") as f:
        assert f.attrs["schema_version"] == 1 and "tap" in f["taps"]  # the old layout
    assert A.read_config(v1_archive) == tiny_config(**CFG3) == A.read_config(archive)
    pd.testing.assert_frame_equal(A.read_taps(v1_archive), A.read_taps(archive))
    for k in range(3):
        a, b = A.load_tap(v1_archive, k), A.load_tap(archive, k)
        for key in ("positions", "omega", "left", "right", "radii"):
            assert np.array_equal(a[key], b[key]), key
        assert (a["gamma"], a["branch"], a["cycle"]) == (b["gamma"], b["branch"], b["cycle"])
        assert np.array_equal(A.read_size_distribution(v1_archive, [k]),
                              A.read_size_distribution(archive, [k]))
    sa, na = A.load_checkpoint(v1_archive)
    sb, nb = A.load_checkpoint(archive)
    assert na == nb == 3 and all(np.array_equal(sa[k], sb[k]) for k in sa)
    assert A.archive_paths(v1_archive) == [v1_archive]


def test_version_1_archive_is_upgraded_by_its_first_append(archive, v1_archive, tmp_path):
    p = tmp_path / "old.h5"
    p.write_bytes(v1_archive.read_bytes())
    row, arrays = _tap_data(archive, 2)
    state, _ = A.load_checkpoint(archive)
    A.append_tap(p, A.read_config(p), {**row, "tap": 3}, arrays, state)
    assert A.schema_version(p) == 3 and A.n_taps(p) == 4
    t = A.read_taps(p)
    pd.testing.assert_frame_equal(t.iloc[:3], A.read_taps(archive))
    assert np.array_equal(A.load_tap(p, 3)["positions"], arrays["positions"])
    assert A.read_spans(p, [3]).keys() == A.read_spans(archive, [2]).keys()


def test_a_version_1_run_resumes_bit_identically(tmp_path):
    """An interrupted run written by the version-1 code, continued by this one, equals the
    uninterrupted run (the reproduction run writes version-1 archives)."""
    from granarch.experiments.runner import _measure, gamma_schedule, resume, start_state

    cfg = tiny_config(**CFG3)
    ref = tmp_path / "ref.h5"
    from granarch.experiments.runner import run

    run(cfg, ref, progress=False)
    # the old writer, stopped after one tap
    p = tmp_path / "old.h5"
    sim = start_state(cfg)
    initial = {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(),
               "omega": sim.omega.copy(), "left": sim.left.copy(), "right": sim.right.copy()}
    sched = gamma_schedule(cfg)
    V1.create_archive(p, cfg, sched, sim.radii, initial, sim.state_dict(), version="old")
    rep = sim.tap(sched[0][0], max_time=cfg.integration.max_settle_time)
    row, arrays = _measure(sim, 0, *sched[0], rep)
    V1.append_tap(p, cfg, row, arrays, sim.state_dict())
    assert A.schema_version(p) == 1 and A.n_taps(p) == 1
    resume(p, progress=False)
    assert A.schema_version(p) == 3
    assert_same_archives(p, ref)


# ---------------------------------------------------------------------- cost of an append
def test_an_append_writes_one_tap_not_the_archive(archive, tmp_path):
    """The bytes an append writes do not depend on the taps already stored: the tap data
    grow by exactly one tap, and the head (rewritten) stays the same size."""
    p = A.copy_archive(archive, tmp_path / "g.h5")
    row, arrays = _tap_data(p, 2)
    state, _ = A.load_checkpoint(p)
    cfg = A.read_config(p)
    taps = tmp_path / "g.h5.taps"
    sizes, heads = [], []
    for k in range(3, 40):
        A.append_tap(p, cfg, {**row, "tap": k}, arrays, state)
        sizes.append(sum(f.stat().st_size for f in taps.glob("*.raw")))
        heads.append(p.stat().st_size)
    one_tap = len(arrays["positions"]) * (16 + 8 + 8 + 8) + A.TABLE_DTYPE.itemsize + 16 + 8 * (
        len(arrays["n_s"]) + 2 * len(arrays["arch_size"])) + A.LAYOUT.index_dtype.itemsize
    assert set(np.diff(sizes)) == {one_tap}
    assert max(heads) - min(heads) < 0.05 * max(heads)  # the head does not grow with T


def test_row_with_a_missing_column_is_refused(archive, tmp_path):
    p = A.copy_archive(archive, tmp_path / "r.h5")
    row, arrays = _tap_data(p, 2)
    del row["z_mean"]
    state, _ = A.load_checkpoint(p)
    with pytest.raises(ValueError, match=r"row lacks the columns \['z_mean'\]"):
        A.append_tap(p, A.read_config(p), {**row, "tap": 3}, arrays, state)
    assert A.n_taps(p) == 3


# ---------------------------------------------------------------------- state files
def test_npz_state_is_a_full_restartable_state(small_bed, tmp_path):
    from granarch.engine.simulation import Simulation

    sim = small_bed.copy()
    p = A.write_state(tmp_path / "bed.npz", sim.state_dict())
    back = Simulation.from_state(A.read_state(p))
    sim.tap(1.0)
    back.tap(1.0)
    assert np.array_equal(sim.positions, back.positions)
    assert np.array_equal(sim.left, back.left) and sim.step_count == back.step_count
    bad = tmp_path / "other.npz"
    np.savez(bad, x=np.arange(3))
    with pytest.raises(A.ArchiveError, match="not a granarch state file"):
        A.read_state(bad)


def test_schema_version_is_written_by_create(tmp_path):
    cfg = RunConfig()
    sched = [(0.0, "irreversible", 0)]
    A.create_archive(tmp_path / "e.h5", cfg, sched, np.full(3, 0.5),
                     {"positions": np.zeros((3, 2))},
                     {"positions": np.zeros((3, 2)), "settings": {"dt": 1e-4}, "box": {},
                      "params": {}}, version="test")
    assert A.n_taps(tmp_path / "e.h5") == 0 and A.schema_version(tmp_path / "e.h5") == 3
    assert A.read_schedule(tmp_path / "e.h5")["branch"].tolist() == ["irreversible"]
