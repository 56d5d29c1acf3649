"""Exports for OVITO: the LAMMPS custom dump and the dump-local bonds file, checked on a
hand-built packing whose supports and arches are known on paper."""

from __future__ import annotations

import numpy as np
import pytest

import granarch as ga
from granarch.analysis.structure import BulkSlabWarning
from granarch.io import archive as A
from granarch.io.config import RunConfig
from granarch.io.export import export_tap, write_bonds, write_lammps_dump

# two disks on the base (0, 1) and two that lean on each other above them (2 on 0 and 3,
# 3 on 2 and 1): one mutually stable pair, one arch of 2; disks 0 and 1 rest on the base
POS = np.array([[0.5, 0.5], [2.5, 0.5], [1.05, 1.35], [1.95, 1.35]])
LEFT = np.array([-1, -1, 0, 2])
RIGHT = np.array([-1, -1, 3, 1])


def parse_dump(path):
    """Read a LAMMPS dump (atoms or local) back: header items and the table."""
    lines = path.read_text().splitlines()
    items, i = {}, 0
    while i < len(lines):
        assert lines[i].startswith("ITEM: "), lines[i]
        key = lines[i][6:]
        j = i + 1
        while j < len(lines) and not lines[j].startswith("ITEM: "):
            j += 1
        items[key] = lines[i + 1:j]
        i = j
    return items


def table(items, prefix):
    key = next(k for k in items if k.startswith(prefix))
    cols = key.split()[1:]
    rows = np.array([[float(v) for v in line.split()] for line in items[key]])
    return {c: rows[:, n] for n, c in enumerate(cols)}


def test_dump_has_the_lammps_items_and_our_columns(tmp_path):
    labels = ga.arch_labels(LEFT, RIGHT)
    sizes = np.where(labels > 0, np.bincount(labels)[labels], 1)
    p = write_lammps_dump(tmp_path / "a.dump", POS, 0.5, LEFT, RIGHT, labels, sizes,
                          timestep=12, box=ga.Box(width=3.0))
    items = parse_dump(p)
    assert items["TIMESTEP"] == ["12"]
    assert items["NUMBER OF ATOMS"] == ["4"]
    bounds = next(v for k, v in items.items() if k.startswith("BOX BOUNDS"))
    assert [float(x) for x in bounds[0].split()] == [0.0, 3.0]
    assert float(bounds[1].split()[1]) >= 1.85  # the top of the highest disk
    t = table(items, "ATOMS")
    assert list(t) == ["id", "x", "y", "z", "radius", "left", "right", "left_id", "right_id",
                       "arch", "size"]
    assert np.array_equal(t["id"], [1, 2, 3, 4])
    assert np.allclose(np.c_[t["x"], t["y"]], POS, atol=1e-9) and np.all(t["z"] == 0)
    # left/right in the archive's convention (0-based disk, -1 base/wall) ...
    assert np.array_equal(t["left"], LEFT) and np.array_equal(t["right"], RIGHT)
    # ... and as atom ids: disk 2 rests on atoms 1 and 4, disk 3 on 3 and 2; base/wall 0
    assert np.array_equal(t["left_id"], [0, 0, 1, 3])
    assert np.array_equal(t["right_id"], [0, 0, 4, 2])
    # each id column names the atom whose index the granarch column holds
    for a, b in (("left", "left_id"), ("right", "right_id")):
        disk = t[a] >= 0
        assert np.array_equal(t[b][disk], t[a][disk] + 1) and np.all(t[b][~disk] == 0)
    assert np.array_equal(t["size"], [1, 1, 2, 2])
    assert t["arch"][0] == t["arch"][1] == 0 and t["arch"][2] == t["arch"][3] > 0


def test_undefined_supports_keep_the_archive_convention(tmp_path):
    p = write_lammps_dump(tmp_path / "u.dump", POS[:2], 0.5, [-2, -1], [1, -2], [0, 0],
                          [1, 1])
    t = table(parse_dump(p), "ATOMS")
    assert t["left"].tolist() == [-2, -1] and t["right"].tolist() == [1, -2]
    assert t["left_id"].tolist() == [0, 0] and t["right_id"].tolist() == [2, 0]


def test_dump_refuses_supports_that_are_not_disks_walls_or_undefined(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="left and right"):
        write_lammps_dump(tmp_path / "x.dump", POS[:2], 0.5, [-3, -1], [0, 0], [0, 0], [1, 1])
    with pytest.raises(ValueError, match="left and right"):
        write_lammps_dump(tmp_path / "x.dump", POS[:2], 0.5, [2, -1], [0, 0], [0, 0], [1, 1])


def test_bonds_file_lists_the_mutually_stable_pairs(tmp_path):
    pairs = ga.mutual_pairs(LEFT, RIGHT)
    assert pairs.tolist() == [[2, 3]]
    items = parse_dump(write_bonds(tmp_path / "b.bonds", pairs, timestep=3))
    assert items["TIMESTEP"] == ["3"] and items["NUMBER OF BONDS"] == ["1"]
    t = table(items, "BONDS")
    assert list(t) == ["index", "batom1", "batom2"]
    assert (t["batom1"][0], t["batom2"][0]) == (3, 4)  # 1-based atom ids


def test_export_tap_from_an_archive(tmp_path):
    cfg = RunConfig().replace(**{"bed.n": 4, "bed.width": 3.0})
    state = {"positions": POS, "settings": {}, "box": {}, "params": {}}
    path = tmp_path / "hand.h5"
    A.create_archive(path, cfg, [(0.5, "irreversible", 0)], np.full(4, 0.5),
                     {"positions": POS}, state, version="test")
    with pytest.warns(BulkSlabWarning):  # four disks: no bulk slab to measure φ in
        st = ga.structure(positions=POS, radii=0.5, left=LEFT, right=RIGHT, box=cfg.box())
    row = {k: 0 for k in A.SCALAR_COLUMNS}
    row.update(tap=0, gamma=0.5, branch="irreversible")
    arrays = {"positions": POS, "omega": np.zeros(4), "left": LEFT, "right": RIGHT,
              "n_s": st["n_s"], "arch_size": st["table"]["size"],
              "arch_span": st["table"]["span"]}
    A.append_tap(path, cfg, row, arrays, state)
    dump, bonds, vtu = export_tap(path, 0, tmp_path / "out")
    assert dump.name == "tap-00000.dump" and bonds.name == "tap-00000.bonds"
    # the VTU file (ParaView) holds the same disks and the mutually stable pair as a line
    import meshio

    mesh = meshio.read(vtu)
    np.testing.assert_allclose(mesh.points[:, :2], POS)
    assert mesh.cells_dict["line"].tolist() == [[2, 3]]
    assert mesh.point_data["size"].tolist() == [1, 1, 2, 2]
    np.testing.assert_array_equal(mesh.point_data["left"], LEFT)
    t = table(parse_dump(dump), "ATOMS")
    assert np.array_equal(t["size"], [1, 1, 2, 2])
    # one convention for supports: the dump's left/right are the archive's
    tap = A.load_tap(path, 0)
    assert np.array_equal(t["left"], tap["left"]) and np.array_equal(t["right"], tap["right"])
    np.testing.assert_array_equal(mesh.point_data["right"], tap["right"])
    b = table(parse_dump(bonds), "BONDS")
    assert b["batom1"].tolist() == [3] and b["batom2"].tolist() == [4]
    # the bonded atoms are in one arch
    arch = dict(zip(t["id"], t["arch"], strict=True))
    assert arch[3] == arch[4] > 0
    # the ragged arch table round-trips: one arch of 2 with the span the analysis gave
    spans = A.read_spans(path)
    assert list(spans) == [2] and np.allclose(spans[2], st["table"]["span"])
    assert A.read_size_distribution(path).tolist() == [2, 1]
