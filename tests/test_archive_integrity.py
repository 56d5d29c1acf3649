"""Archives that cannot be silently wrong: a head bound to its data, checksums on every stored
byte, one writer, no followed symlinks, the packed single-file form read by plain HDF5
tools, and any sequence of appends, crashes, packs, copies and moves equal to the
uninterrupted run."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granarch.experiments.runner import (
    _measure,
    gamma_schedule,
    resume,
    run,
    start_state,
)
from granarch.io import archive as A
from granarch.io import manage
from scenes import assert_same_archives, tiny_config

CFG = tiny_config(**{"protocol.gamma_max": 1.0, "protocol.dgamma": 0.5})  # 5 taps


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted run (packed when it finished)."""
    return run(CFG, tmp_path_factory.mktemp("ref") / "ref.h5", progress=False)


class _Taps(tuple):
    def __repr__(self) -> str:  # hypothesis prints its arguments: keep it short
        return f"<the {len(self[1])} taps of CFG>"


@pytest.fixture(scope="module")
def taps(reference):
    """What the run appends: (row, arrays, state after the tap) for every tap, and the
    start (radii, initial arrays, start state)."""
    sim = start_state(CFG)
    initial = {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(),
               "omega": sim.omega.copy(), "left": sim.left.copy(), "right": sim.right.copy()}
    start = (sim.radii.copy(), initial, sim.state_dict())
    out = []
    for k, (g, b, c) in enumerate(gamma_schedule(CFG)):
        rep = sim.tap(g, max_time=CFG.integration.max_settle_time)
        row, arrays = _measure(sim, k, g, b, c, rep)
        out.append((row, {key: np.array(v) for key, v in arrays.items()}, sim.state_dict()))
    return _Taps((start, out))


def interrupted(path: Path, taps, k: int) -> Path:
    """An archive of ``CFG`` stopped after ``k`` taps: a head and its tap folder."""
    (radii, initial, state), done = taps
    A.create_archive(path, CFG, gamma_schedule(CFG), radii, initial, state, version="t")
    for row, arrays, after in done[:k]:
        A.append_tap(path, CFG, row, arrays, after)
    return path


# ---------------------------------------------------------------------- binding
def test_a_renamed_head_resumes_on_its_own_data(reference, taps, tmp_path):
    p = interrupted(tmp_path / "run.h5", taps, 2)
    renamed = tmp_path / "renamed.h5"
    os.rename(p, renamed)  # the folder stays run.h5.taps
    assert A.read_taps(renamed)["gamma"].tolist() == A.read_taps(reference)["gamma"][:2].tolist()
    resume(renamed, progress=False)
    assert_same_archives(renamed, reference)


def test_a_copied_head_is_refused_and_the_original_is_untouched(reference, taps, tmp_path):
    p = interrupted(tmp_path / "run.h5", taps, 2)
    cp = tmp_path / "copy.h5"
    shutil.copyfile(p, cp)  # the head only: its folder is run.h5.taps
    with pytest.raises(A.ArchiveError, match=r"copy\.h5: its data folder run\.h5\.taps/ "
                       r"belongs to .*run\.h5.*granarch archive copy"):
        resume(cp, progress=False)
    resume(p, progress=False)
    assert_same_archives(p, reference)


def test_a_head_with_another_archives_folder_is_refused(taps, tmp_path):
    a = interrupted(tmp_path / "a.h5", taps, 2)
    b = interrupted(tmp_path / "b.h5", taps, 1)
    shutil.rmtree(tmp_path / "a.h5.taps")
    shutil.copytree(tmp_path / "b.h5.taps", tmp_path / "a.h5.taps")
    with pytest.raises(A.ArchiveError, match=r"a\.h5: the folder a\.h5\.taps/ holds another "
                       r"archive's data"):
        A.read_taps(a)
    assert A.n_taps(b) == 1


def test_copy_onto_itself_is_refused_and_deletes_nothing(taps, tmp_path):
    p = interrupted(tmp_path / "p.h5", taps, 2)
    with pytest.raises(A.ArchiveError, match="is the source archive itself"):
        A.copy_archive(p, p)
    with pytest.raises(A.ArchiveError, match="is the source archive itself"):
        manage.move(p, tmp_path / "." / "p.h5")
    assert A.n_taps(p) == 2 and (tmp_path / "p.h5.taps").is_dir()


def test_copy_and_move_carry_head_and_data(reference, taps, tmp_path):
    p = interrupted(tmp_path / "p.h5", taps, 3)
    q = manage.copy(p, tmp_path / "q.h5")
    assert manage.archive_info(q)["archive_id"][0] != manage.archive_info(p)["archive_id"][0]
    m = manage.move(q, tmp_path / "sub.h5")
    assert not q.exists() and not (tmp_path / "q.h5.taps").exists()
    assert (tmp_path / "sub.h5.taps").is_dir()
    resume(m, progress=False)
    resume(p, progress=False)
    assert_same_archives(m, reference)
    assert_same_archives(p, reference)


# ---------------------------------------------------------------------- checksums
def _flip(path: Path, offset: int) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        b = fh.read(1)
        fh.seek(offset)
        fh.write(bytes([b[0] ^ 0x10]))


@pytest.mark.parametrize("name", [*A.LAYOUT.names, "_index"])
def test_a_flipped_bit_in_any_raw_file_is_detected_and_named(taps, tmp_path, name):
    p = interrupted(tmp_path / "c.h5", taps, 3)
    raw = tmp_path / "c.h5.taps" / f"{name}.raw"
    size = raw.stat().st_size
    if size == 0:
        pytest.skip(f"{name} holds no bytes in this run")
    _flip(raw, size - 1)  # a byte of the last tap
    with pytest.raises(A.ArchiveError) as err:
        for k in range(3):
            A.load_tap(p, k)
        A.read_taps(p)
        A.read_spans(p)
        A.read_size_distribution(p)
    msg = str(err.value)
    assert "c.h5" in msg and "checksum" in msg
    if name != "_index":
        assert f"record 2 of c.h5.taps/{name}.raw" in msg and "--to 2" in msg
        assert manage.verify(p) == 2
        manage.truncate(p, 2)
        assert manage.verify(p) is None and A.n_taps(p) == 2
        with pytest.raises(A.ArchiveError, match="can be read but not resumed"):
            A.load_checkpoint(p)


def test_a_changed_stored_config_is_detected(taps, tmp_path):
    p = interrupted(tmp_path / "cfg.h5", taps, 1)
    text = A.read_config(p).to_toml()
    with h5py.File(p, "r+") as f:  # what `mu = 0.5` -> `0.7` by hand would do
        f.attrs["config"] = text.replace("mu = 0.5", "mu = 0.7")
    with pytest.raises(A.ArchiveError, match=r"cfg\.h5: the head does not match its checksum"):
        A.read_config(p)


def test_a_flipped_bit_in_the_checkpoint_stops_the_resume_not_the_reading(taps, tmp_path):
    p = interrupted(tmp_path / "ck.h5", taps, 2)
    with h5py.File(p, "r+") as f:
        v = f["checkpoint/positions"]
        a = v[()]
        a.view(np.uint8)[5] ^= 1
        v[...] = a
    assert len(A.read_taps(p)) == 2  # the records are fine
    with pytest.raises(A.ArchiveError, match=r"ck\.h5: the checkpoint does not match its "
                       "checksum"):
        resume(p, progress=False)
    with pytest.raises(A.ArchiveError, match="checkpoint does not match"):
        manage.verify(p)


def test_hdf5s_external_file_prefix_does_not_redirect_reads(reference, taps, tmp_path,
                                                           monkeypatch):
    p = interrupted(tmp_path / "e.h5", taps, 2)
    (tmp_path / "elsewhere").mkdir()
    other = interrupted(tmp_path / "elsewhere" / "e.h5", taps, 1)
    monkeypatch.setenv("HDF5_EXTFILE_PREFIX", str(other.parent))
    pd.testing.assert_frame_equal(A.read_taps(p), A.read_taps(reference).iloc[:2])


# ---------------------------------------------------------------------- one writer
HOLDER = """
import sys, time
from granarch.io import archive as A
with A.writing(sys.argv[1]):
    print("holding", flush=True)
    time.sleep(60)
"""


def test_one_writer_at_a_time_and_a_dead_writers_lock_is_released(taps, tmp_path):
    p = interrupted(tmp_path / "w.h5", taps, 1)
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(p)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().decode().strip() == "holding"
        row, arrays, after = taps[1][1]
        with pytest.raises(A.ArchiveError, match=rf"w\.h5: the archive is being written by "
                           rf"pid {proc.pid}"):
            A.append_tap(p, CFG, row, arrays, after)
        with pytest.raises(A.ArchiveError, match="being written"):
            A.create_archive(p, CFG, [], *taps[0], version="t")
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    assert A.n_taps(p) == 1
    A.append_tap(p, CFG, row, arrays, after)  # the killed holder's lock went with it
    assert A.n_taps(p) == 2


def test_a_new_archive_is_claimed_atomically(tmp_path):
    p = tmp_path / "x.h5"
    with A.writing(p, new=True):
        with pytest.raises(A.ArchiveError, match=r"x\.h5: its data folder x\.h5\.taps/ "
                           "exists"):
            with A.writing(p, new=True):
                pass
    with pytest.raises(RuntimeError), A.writing(p, new=True):
        raise RuntimeError("the deposition failed")
    assert not (tmp_path / "x.h5.taps").exists()  # nothing committed: nothing left behind


CLAIMER = """
import os, sys
from granarch.io import archive as A
with A.writing(sys.argv[1], new=True):
    os._exit(9)  # killed before its first commit
"""


def test_the_claim_of_a_writer_killed_before_its_first_commit_is_taken_over(taps, tmp_path):
    p = tmp_path / "k.h5"
    proc = subprocess.run([sys.executable, "-c", CLAIMER, str(p)])
    assert proc.returncode == 9 and (tmp_path / "k.h5.taps").is_dir() and not p.exists()
    with A.writing(p, new=True):  # the dead claim is taken over
        A.create_archive(p, CFG, gamma_schedule(CFG), *taps[0], version="t")
    assert A.n_taps(p) == 0
    # a folder with anything else in it is not a dead claim
    q = tmp_path / "q.h5"
    (tmp_path / "q.h5.taps").mkdir()
    (tmp_path / "q.h5.taps" / "mine.txt").write_text("x")
    with pytest.raises(A.ArchiveError, match="holds data of an old one"):
        with A.writing(q, new=True):
            pass
    assert (tmp_path / "q.h5.taps" / "mine.txt").exists()


# ---------------------------------------------------------------------- symlinks
def test_symlinked_targets_are_refused(taps, tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    link = tmp_path / "out.h5"
    link.symlink_to(precious)
    with pytest.raises(A.ArchiveError, match=r"out\.h5: the archive is a symbolic link"):
        A.create_archive(link, CFG, [], *taps[0], version="t")
    other = interrupted(tmp_path / "other.h5", taps, 2)
    (tmp_path / "new.h5.taps").symlink_to(tmp_path / "other.h5.taps")
    with pytest.raises(A.ArchiveError, match=r"new\.h5\.taps: the data folder is a symbolic"):
        A.create_archive(tmp_path / "new.h5", CFG, [], *taps[0], version="t")
    assert precious.read_text() == "keep me" and A.n_taps(other) == 2


# ---------------------------------------------------------------------- the packed form
def test_a_finished_run_is_one_file_that_plain_hdf5_reads_from_anywhere(reference, tmp_path,
                                                                      monkeypatch):
    info = manage.archive_info(reference).iloc[0]
    assert info["form"] == "packed" and A.archive_paths(reference) == [reference]
    monkeypatch.chdir(tmp_path)  # another directory
    names = []
    with h5py.File(reference, "r") as f:
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        for n in names:
            f[n][()]  # every dataset reads
        assert f["taps/positions"].shape == (5, CFG.bed.n, 2)
        np.testing.assert_array_equal(f["taps/positions"][3], A.load_tap(reference, 3)["positions"])
    assert "taps/table" in names and "checkpoint/positions" in names


@pytest.mark.skipif(shutil.which("h5dump") is None, reason="h5dump (hdf5-tools) not installed")
def test_h5dump_reads_a_packed_archive(reference, tmp_path):
    out = subprocess.run(["h5dump", "-d", "/taps/positions", "-c", "1,1,2", str(reference)],
                         capture_output=True, text=True, cwd=tmp_path, check=True).stdout
    x, y = A.load_tap(reference, 0)["positions"][0]
    assert "H5T_IEEE_F64LE" in out and f"{x:.6g}"[:5] in out
    full = subprocess.run(["h5dump", str(reference)], capture_output=True, text=True,
                          cwd=tmp_path)
    assert full.returncode == 0 and "ERROR" not in full.stderr


def test_a_packed_interrupted_run_still_resumes_bit_identically(reference, taps, tmp_path):
    p = interrupted(tmp_path / "pk.h5", taps, 2)
    assert A.pack_archive(p) and not (tmp_path / "pk.h5.taps").exists()
    assert not A.pack_archive(p)
    resume(p, progress=False)
    assert_same_archives(p, reference)


def test_a_corrupt_chunk_of_a_packed_archive_is_named_by_reading_and_verify(reference, tmp_path,
                                                                         capsys):
    from granarch.cli.main import main

    p = tmp_path / "pk.h5"
    shutil.copyfile(reference, p)
    with h5py.File(p, "r") as f:
        off = f["taps/positions"].id.get_chunk_info(0).byte_offset
    _flip(p, off + 40)
    with pytest.raises(A.ArchiveError, match=r"pk.h5: rows .* of /taps/positions cannot be "
                       r"read \(corrupt"):
        A.load_tap(p, 0)
    assert manage.verify(p) == 0
    assert main(["archive", "verify", str(p)]) == 1
    assert "record 0 does not match its checksum; no record before it" in capsys.readouterr().out


def test_a_head_with_garbage_in_its_metadata_is_named_by_every_command(taps, tmp_path, capsys):
    from granarch.cli.main import main
    from granarch.io.silo_archive import is_silo_archive

    p = interrupted(tmp_path / "g.h5", taps, 2)
    raw = p.read_bytes()
    p.write_bytes(raw[:512] + bytes(b ^ 0x5A for b in raw[512:2560]) + raw[2560:])
    assert not is_silo_archive(p)
    for argv in (["analyze", str(p)], ["resume", str(p)],
                 ["figures", str(p), "-o", str(tmp_path / "figs")],
                 ["archive", "verify", str(p)]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        cmd = argv[0]
        assert f"{p}: corrupt" in err and "Traceback" not in err, (cmd, err)
    with pytest.raises(A.ArchiveError, match="g.h5: corrupt"):
        A.read_taps(p)


def _variable_strings(path: Path) -> list[str]:
    """The attributes and datasets of an HDF5 file stored as variable-length strings."""
    found = []

    def check(name, obj):
        for k in obj.attrs:
            t = obj.attrs.get_id(k).get_type()
            if isinstance(t, h5py.h5t.TypeStringID) and t.is_variable_str():
                found.append(f"{name}@{k}")
        if isinstance(obj, h5py.Dataset):
            fields = obj.dtype.fields or {"": (obj.dtype,)}  # a compound's fields, or itself
            for field, (dt, *_) in fields.items():
                info = h5py.check_string_dtype(dt)
                if info is not None and info.length is None:
                    found.append(f"{name}.{field}" if field else name)

    with h5py.File(path, "r") as f:
        check("/", f)
        f.visititems(check)
    return found


def test_the_variable_string_finder_finds_each_kind(tmp_path):
    p = tmp_path / "v.h5"
    vlen = h5py.string_dtype()
    with h5py.File(p, "w") as f:
        f.attrs["a"] = "variable"
        f.attrs["b"] = np.bytes_(b"fixed")
        f.create_dataset("d", data=["x", "y"], dtype=vlen)
        f.create_dataset("e", data=np.array([b"x"], "S1"))
        f.create_dataset("c", shape=(1,), dtype=np.dtype([("s", vlen), ("t", "S4")]))
    assert sorted(_variable_strings(p)) == ["/@a", "c.s", "d"]


def test_no_string_of_a_head_lives_in_hdf5s_unchecksummed_global_heap(reference, taps,
                                                                      tmp_path):
    p = interrupted(tmp_path / "h.h5", taps, 2)
    assert _variable_strings(p) == [] and _variable_strings(reference) == []
    resume(p, progress=False)  # rewritten heads, then the packed file
    assert _variable_strings(p) == []


def test_figures_of_an_archive_without_taps_say_so(taps, tmp_path, capsys):
    from granarch.cli.main import main
    from granarch.experiments.pooling import aggregate

    p = interrupted(tmp_path / "z.h5", taps, 0)
    agg = aggregate([p])
    assert agg.empty and {"gamma", "branch", "n_taps", "z_mean_mean"} <= set(agg.columns)
    assert main(["figures", str(p), "-o", str(tmp_path / "figs")]) == 2
    assert f"no finished taps in {p}" in capsys.readouterr().err
    assert not (tmp_path / "figs").exists()


# ---------------------------------------------------------------------- properties
OPS = st.lists(st.sampled_from(["append", "torn", "pack", "copy", "move"]), min_size=1,
               max_size=12)


@pytest.mark.slow
@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=OPS)
def test_any_sequence_of_appends_crashes_packs_copies_and_moves_is_the_run(
        reference, taps, tmp_path_factory, ops):
    d = tmp_path_factory.mktemp("ops")
    p = interrupted(d / "a0.h5", taps, 0)
    done, i = 0, 0
    for op in ops:
        if op == "append" and done < 5:
            row, arrays, after = taps[1][done]
            A.append_tap(p, CFG, row, arrays, after)
            done += 1
        elif op == "torn" and manage.archive_info(p)["form"][0] == "head":
            # a crash during an append: bytes past the committed ends of every raw file
            for raw in (d / (p.name + ".taps")).glob("*.raw"):
                with open(raw, "ab") as fh:
                    fh.write(os.urandom(37))
        elif op == "pack":
            A.pack_archive(p)
        elif op in ("copy", "move"):
            i += 1
            q = d / f"a{i}.h5"
            p = (manage.copy if op == "copy" else manage.move)(p, q)
        assert A.n_taps(p) == done and manage.verify(p) is None
    resume(p, progress=False)
    assert_same_archives(p, reference)


@pytest.mark.slow
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.floats(0, 1, exclude_max=True), file=st.integers(0, 100))
def test_any_single_corrupted_byte_is_detected_or_harmless(taps, tmp_path_factory, where,
                                                           file):
    d = tmp_path_factory.mktemp("flip")
    p = interrupted(d / "f.h5", taps, 3)
    files = sorted(q for q in (d / "f.h5.taps").glob("*.raw") if q.stat().st_size) + [p]
    target = files[file % len(files)]
    good = _everything(p)
    _flip(target, int(where * target.stat().st_size))
    try:
        got = _everything(p)
    except A.ArchiveError:
        return  # detected, and named
    # an undetected flip may only hit bytes no value is read from (HDF5 padding)
    assert set(got) == set(good)
    for k in good:
        assert repr(got[k]) == repr(good[k]), k


def _everything(p: Path) -> dict:
    out = {"config": A.read_config(p).to_toml(), "taps": A.read_taps(p).to_dict("list"),
           "schedule": {k: v.tolist() for k, v in A.read_schedule(p).items()}}
    state, nxt = A.load_checkpoint(p)
    out["checkpoint"] = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in state.items()}
    for k in range(A.n_taps(p)):
        t = A.load_tap(p, k)
        out[f"tap{k}"] = {key: t[key].tolist() for key in ("positions", "omega", "left",
                                                            "right", "radii")}
    out["spans"] = {k: v.tolist() for k, v in A.read_spans(p).items()}
    out["n_s"] = A.read_size_distribution(p).tolist()
    return out


def test_the_cli_verifies_truncates_and_packs(taps, tmp_path, capsys):
    from granarch.cli.main import main

    p = interrupted(tmp_path / "cli.h5", taps, 3)
    assert main(["archive", "verify", str(p)]) == 0
    _flip(tmp_path / "cli.h5.taps" / "positions.raw", 10)  # tap 0
    assert main(["archive", "verify", str(p)]) == 1
    assert "record 0 does not match" in capsys.readouterr().out
    assert main(["archive", "truncate", str(p), "--to", "0"]) == 0
    assert main(["archive", "verify", str(p)]) == 0
    assert main(["archive", "pack", str(p)]) == 0
    assert main(["archive", "info", str(p)]) == 0
    assert "packed" in capsys.readouterr().out
    assert main(["archive", "copy", str(p), str(p)]) == 2
    assert main(["archive", "truncate", str(p), "--to", "9"]) == 2


def test_a_copied_head_cannot_pack_move_or_truncate_the_original(reference, taps, tmp_path):
    p = interrupted(tmp_path / "run.h5", taps, 2)
    cp = tmp_path / "copy.h5"
    shutil.copyfile(p, cp)
    for act in (lambda: manage.pack(cp), lambda: manage.move(cp, tmp_path / "m.h5"),
                lambda: manage.truncate(cp, 1)):
        with pytest.raises(A.ArchiveError, match="belongs to"):
            act()
    resume(p, progress=False)
    assert_same_archives(p, reference)


def test_copy_and_move_refuse_an_existing_data_folder_and_a_folder(taps, tmp_path):
    p = interrupted(tmp_path / "run.h5", taps, 2)
    (tmp_path / "z.h5.taps").mkdir()
    (tmp_path / "z.h5.taps" / "notes.txt").write_text("mine")
    (tmp_path / "dd").mkdir()
    for fn in (manage.copy, manage.move):
        with pytest.raises(A.ArchiveError, match=r"z\.h5: its data folder z\.h5\.taps/ exists"):
            fn(p, tmp_path / "z.h5")
        with pytest.raises(A.ArchiveError, match=r"dd: is a folder"):
            fn(p, tmp_path / "dd", overwrite=True)
    assert (tmp_path / "z.h5.taps" / "notes.txt").read_text() == "mine"
    assert A.n_taps(p) == 2
    # a head renamed by hand moves back beside its folder
    os.rename(p, tmp_path / "renamed.h5")
    back = manage.move(tmp_path / "renamed.h5", tmp_path / "run.h5")
    assert A.n_taps(back) == 2 and not (tmp_path / "renamed.h5").exists()
