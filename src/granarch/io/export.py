"""Exports of one tap for OVITO, ParaView (and LAMMPS-aware tools).

Three files per tap. Two plain-text files in LAMMPS' dump conventions:

- ``tap-XXXXX.dump``: a LAMMPS *custom* dump (``ITEM: TIMESTEP``, ``ITEM: NUMBER OF
  ATOMS``, ``ITEM: BOX BOUNDS``, ``ITEM: ATOMS id x y z radius left right left_id right_id
  arch size``), one row per disk. OVITO opens it directly (File > Load File) and maps
  ``radius`` to the disk radius; colour by ``arch`` or ``size`` with the Color coding modifier.
- ``tap-XXXXX.bonds``: the mutually stable pairs as a LAMMPS *dump local* file with the
  ``BONDS`` label (``ITEM: NUMBER OF BONDS``, ``ITEM: BONDS index batom1 batom2``), the
  format LAMMPS writes with ``dump local`` + ``dump_modify label BONDS``. In OVITO, add a
  *Load trajectory* modifier to the pipeline of the atom dump, pick the bonds file, and map
  ``batom1``/``batom2`` to ``Topology.A``/``Topology.B``: the arches show as chains of bonds.

And ``tap-XXXXX.vtu``, a VTK unstructured grid written with ``meshio``, which ParaView opens
directly: the disk centres as points (``z = 0``) with point data ``radius``, ``left``,
``right``, ``arch``, ``size`` (granarch's own 0-based conventions), and the mutually stable
pairs as line cells. In ParaView, a *Glyph* filter (sphere, scale by ``radius``, factor 2)
draws the disks; the lines are the arches.

Supports are written in one convention in every file, the archive's: ``left``/``right``
hold the 0-based index of the supporting disk, ``-1`` for a side wall or the base and
``-2`` for undefined. The dump files number atoms from 1 (disk ``i`` has id ``i + 1``), so
the dump also has ``left_id``/``right_id``: the atom id of the supporting disk, ``0`` when
the support is not a disk (wall, base or undefined). ``z = 0``; ``arch`` is the arch label
(0 = in no arch) and ``size`` the size of the disk's arch (1 for a disk in none).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.arches import arch_labels, mutual_pairs
from ..engine.params import Box
from .archive import load_tap
from .silo_archive import load_clog

__all__ = ["export_clog", "export_tap", "write_bonds", "write_lammps_dump", "write_vtu"]


def write_vtu(path: str | Path, positions, radii, left, right, labels, sizes,
              extra: dict | None = None) -> Path:
    """Disks as points and mutually stable pairs as lines in a VTK ``.vtu`` file (ParaView).

    Parameters
    ----------
    path : path-like
        Output file (``.vtu``).
    positions : (N, 2) array
        Centres [d].
    radii, left, right, labels, sizes : (N,) arrays
        Radii [d], supports, arch labels and arch sizes (granarch conventions).
    extra : dict of (N,) int arrays, optional
        More point data, by name (e.g. ``clogging_arch``).
    """
    import meshio

    pos = np.asarray(positions, float)
    pts = np.column_stack([pos, np.zeros(len(pos))])
    pairs = mutual_pairs(left, right).astype(np.int64).reshape(-1, 2)
    point_data = {"radius": np.asarray(radii, float), "left": np.asarray(left, np.int64),
                  "right": np.asarray(right, np.int64), "arch": np.asarray(labels, np.int64),
                  "size": np.asarray(sizes, np.int64)}
    for name, col in _extra_columns(extra, len(pos)).items():
        point_data[name] = col
    cells = [("line", pairs)] if len(pairs) else [("vertex", np.arange(len(pts))[:, None])]
    path = Path(path)
    meshio.Mesh(pts, cells, point_data=point_data).write(path)
    return path


def _bounds(positions: np.ndarray, radii: np.ndarray, box: Box | None) -> list[tuple]:
    top = float((positions[:, 1] + radii).max()) if len(radii) else 1.0
    if box is None:
        xlo = float((positions[:, 0] - radii).min()) if len(radii) else 0.0
        xhi = float((positions[:, 0] + radii).max()) if len(radii) else 1.0
        ylo = float((positions[:, 1] - radii).min()) if len(radii) else 0.0
    else:
        xlo, xhi, ylo = 0.0, float(box.width), float(box.base_y)
    return [(xlo, xhi), (ylo, max(top, ylo + 1.0)), (-0.5, 0.5)]


def _extra_columns(extra: dict | None, n: int) -> dict[str, np.ndarray]:
    """``extra`` checked: integer columns of length ``n`` with plain names."""
    out = {}
    for name, col in (extra or {}).items():
        a = np.asarray(col)
        if not str(name).isidentifier():
            raise ValueError(f"extra: column name {name!r} must be a plain identifier")
        if a.shape != (n,) or not (np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_):
            raise ValueError(f"extra[{name!r}] must be {n} integers, got shape {a.shape} "
                             f"of {a.dtype}")
        out[str(name)] = a.astype(np.int64)
    return out


def _support_ids(s: np.ndarray) -> np.ndarray:
    """Atom id (1-based) of a supporting disk, 0 for a support that is not a disk."""
    s = np.asarray(s, np.int64)
    return np.where(s >= 0, s + 1, 0)


def write_lammps_dump(path: str | Path, positions, radii, left, right, labels, sizes,
                      timestep: int = 0, box: Box | None = None,
                      extra: dict | None = None) -> Path:
    """Write one configuration as a LAMMPS custom dump (see the module docstring).

    Parameters
    ----------
    path : path-like
    positions : (N, 2) array_like
        Centres [d].
    radii : (N,) array_like or float
        [d]
    left, right : (N,) int array_like
        granarch support arrays (disk index, -1 wall/base, -2 undefined), written as they
        are and as atom ids (``left_id``/``right_id``, 0 for no disk).
    labels : (N,) int array_like
        Arch label per disk (0 = no arch).
    sizes : (N,) int array_like
        Size of each disk's arch (1 for disks in no arch).
    timestep : int
        Value of ``ITEM: TIMESTEP`` (granarch writes the tap index).
    box : granarch.Box, optional
        Box bounds x in [0, width], y from the base to the bed top; by default the bounds of
        the disks.
    extra : dict of (N,) int arrays, optional
        More columns after ``size``, by name (e.g. ``clogging_arch``).
    """
    pos = np.asarray(positions, float)
    n = pos.shape[0]
    more = _extra_columns(extra, n)
    r = np.broadcast_to(np.asarray(radii, float), (n,))
    cols = [np.asarray(a) for a in (left, right, labels, sizes)]
    for name, a in zip(("left", "right", "labels", "sizes"), cols, strict=True):
        if a.shape != (n,):
            raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    b = _bounds(pos, r, box)
    path = Path(path)
    lines = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ATOMS", str(n),
             "ITEM: BOX BOUNDS ff ff pp"]
    lines += [f"{lo:.10g} {hi:.10g}" for lo, hi in b]
    lines.append("ITEM: ATOMS id x y z radius left right left_id right_id arch size"
                 + "".join(f" {k}" for k in more))
    left_, right_ = (np.asarray(c, np.int64) for c in cols[:2])
    if ((left_ < -2) | (left_ >= n) | (right_ < -2) | (right_ >= n)).any():
        raise ValueError(f"left and right must hold disk indices 0..{n - 1}, -1 or -2")
    lid, rid = _support_ids(left_), _support_ids(right_)
    for i in range(n):
        lines.append(f"{i + 1} {pos[i, 0]:.10g} {pos[i, 1]:.10g} 0 {r[i]:.10g} "
                     f"{left_[i]} {right_[i]} {lid[i]} {rid[i]} {int(cols[2][i])} "
                     f"{int(cols[3][i])}" + "".join(f" {c[i]}" for c in more.values()))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def write_bonds(path: str | Path, pairs, timestep: int = 0,
                bounds: list[tuple[float, float]] | None = None) -> Path:
    """Write disk pairs (0-based indices, shape (M, 2)) as a LAMMPS dump local file of
    bonds (``ITEM: BONDS index batom1 batom2``, 1-based atom ids; see the module docstring).

    Parameters
    ----------
    path : path-like
    pairs : (M, 2) int array_like
        E.g. :func:`granarch.mutual_pairs`.
    timestep : int
        Must equal the atom dump's for OVITO to match the frames.
    bounds : list of three (lo, hi), optional
        Box bounds written in the header [d]; a unit box by default.
    """
    p = np.asarray(pairs, np.int64).reshape(-1, 2)
    if (p < 0).any():
        raise ValueError("pairs must hold disk indices >= 0")
    b = bounds or [(0.0, 1.0), (0.0, 1.0), (-0.5, 0.5)]
    lines = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF BONDS", str(len(p)),
             "ITEM: BOX BOUNDS ff ff pp"]
    lines += [f"{lo:.10g} {hi:.10g}" for lo, hi in b]
    lines.append("ITEM: BONDS index batom1 batom2")
    lines += [f"{k + 1} {i + 1} {j + 1}" for k, (i, j) in enumerate(p)]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def _export(stem: Path, conf: dict, timestep: int, box: Box | None,
            extra: dict | None = None) -> list[Path]:
    """``stem.dump``, ``stem.bonds`` and ``stem.vtu`` of one configuration (``positions``,
    ``radii``, ``left``, ``right``), its arches labelled."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    pos, rad, left, right = (conf[k] for k in ("positions", "radii", "left", "right"))
    labels = arch_labels(left, right)
    counts = np.bincount(labels)
    sizes = np.where(labels > 0, counts[labels], 1)
    dump = write_lammps_dump(stem.with_suffix(".dump"), pos, rad, left, right, labels, sizes,
                             timestep=timestep, box=box, extra=extra)
    bounds = _bounds(np.asarray(pos), np.asarray(rad), box)
    bonds = write_bonds(stem.with_suffix(".bonds"), mutual_pairs(left, right),
                        timestep=timestep, bounds=bounds)
    vtu = write_vtu(stem.with_suffix(".vtu"), pos, rad, left, right, labels, sizes,
                    extra=extra)
    return [dump, bonds, vtu]


def export_tap(archive_path: str | Path, k: int, outdir: str | Path) -> list[Path]:
    """Export tap ``k`` of an archive as ``outdir/tap-XXXXX.dump``, ``.bonds`` (OVITO) and
    ``.vtu`` (ParaView).

    Returns
    -------
    list of pathlib.Path
        The dump file, the bonds file and the VTU file.
    """
    tap = load_tap(archive_path, k)
    return _export(Path(outdir) / f"tap-{tap['tap']:05d}", tap, tap["tap"], tap["box"])


def export_clog(silo_path: str | Path, k: int, outdir: str | Path) -> list[Path]:
    """Export the configuration at clog ``k`` of a silo archive as
    ``outdir/clog-XXXXX.dump``, ``.bonds`` (OVITO) and ``.vtu`` (ParaView), with the column
    ``clogging_arch``: 1 for the disks of the arch that blocks the outlet, else 0 (colour by
    it to see the arch). The box bounds are those of the disks (some may be below the
    base, falling out).

    Returns
    -------
    list of pathlib.Path
        The dump file, the bonds file and the VTU file.
    """
    c = load_clog(silo_path, k)
    marked = np.zeros(len(c["radii"]), np.int64)
    marked[c["arch"]] = 1
    return _export(Path(outdir) / f"clog-{c['clog']:05d}", c, c["clog"], None,
                   {"clogging_arch": marked})
