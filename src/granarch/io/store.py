"""The crash-safe append store under the run and silo archives (``docs/archive.md``).

An archive is a small HDF5 *head* plus, while records are being appended, a folder of raw
files beside it (one per appended dataset, little-endian, append-only). A :class:`Layout`
declares what a kind of archive holds (its datasets and how each one is cut into records);
:mod:`granarch.io.archive` and :mod:`granarch.io.silo_archive` are such declarations with
their readers and writers on top of this module.

Guarantees
----------
- **Crash safety.** An append writes its bytes at the end of the raw files (cut back first
  to the length the head records: a torn tail of an earlier crash goes), ``fsync``-s them,
  then writes a new head to an exclusive temporary file in the same folder and moves it
  over the old one with :func:`os.replace`: that rename is the commit. Readers trust only
  the head, so a ``kill -9`` at any instant leaves the archive of the last commit.
- **Integrity.** Every record's bytes in every raw file have a CRC-32 (:func:`zlib.crc32`),
  kept in the store's index (``_index.raw``: per record, the end row and the CRC of each
  dataset), whose own running CRC is in the head; the head's content (its attributes and
  every dataset outside the records) has a CRC attribute of its own. Readers check the
  CRC of every record they read, and the head's on every open; :func:`verify` checks all.
- **Binding.** The head names its folder (``dir`` attribute) and carries an archive id; the
  folder holds the same id and the name of its head (``ARCHIVE``). A head without its data,
  with another archive's data, or a copied head (whose folder belongs to the original) is a
  clear error; :func:`copy` and :func:`move` carry both parts.
- **One writer.** Writes hold an advisory lock (:func:`fcntl.flock`) on ``<dir>/LOCK``,
  which names the holder's pid; a lock of a dead process is released by the system, so a
  stale lock never blocks. :func:`writer` holds it for a whole run.
- **No followed symlinks.** A head, temporary file, folder or raw file that is a symbolic
  link is refused; temporary files are created exclusively.
- **Packed form.** :func:`pack` turns a finished archive into one self-contained HDF5 file
  (the records as regular chunked datasets, the index beside them), which any HDF5 tool
  reads; the next append unpacks it back to head + folder (crash-safely: the packed file
  stays whole until the new head replaces it).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import tempfile
import uuid
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

__all__ = ["ArchiveError", "Head", "Layout", "Reader", "append", "append_next", "bound",
           "check_target", "copy", "create", "index_of", "move", "pack", "text", "truncate",
           "write_all", "writer", "writing"]

INDEX = "_index"
MARKER = "ARCHIVE"
LOCKFILE = "LOCK"
CRC_ATTR = "content_crc32"
CHECKPOINT_CRC_ATTR = "checkpoint_crc32"
#: compute and check the CRCs (switched off only by ``benchmarks/bench_archive.py``, to
#: measure what they cost; such archives fail their checks once it is on again)
CHECKSUMS = True


def _crc(data, start: int = 0) -> int:
    return zlib.crc32(data, start) if CHECKSUMS else 0


class ArchiveError(ValueError):
    """A file that is not a usable granarch archive; the message names the file."""


@dataclass(frozen=True)
class Layout:
    """What one kind of archive stores: its schema.

    Attributes
    ----------
    format : str
        The head's ``format`` attribute (``granarch-run``, ``granarch-silo``).
    version : int
        The schema version written.
    what : str
        The archive's name in messages (``run archive``).
    group : str
        The head group of the appended datasets (``taps``, ``clogs``).
    suffix : str
        The folder's suffix after the head's name (``.taps``).
    dir_attr, count_attr : str
        Head attributes naming the folder and counting the records.
    datasets : dict
        Appended dataset name -> (dtype, trailing shape, rows): ``rows`` is 1 for one row
        per record, or the name of the dataset of end offsets (one row per record) that
        cuts a flat dataset into records.
    state_attrs : tuple of str
        Attributes of ``/checkpoint`` that belong to the stored state (dicts kept as
        JSON); its other attributes are the kind's own (``Head.checkpoint_attrs``).
    head_groups : tuple of str
        The kind's groups of the head besides the records and the checkpoint (``bed``,
        ``initial``, ...): required on reading, carried over when a head is rewritten.
    """

    format: str
    version: int
    what: str
    group: str
    suffix: str
    dir_attr: str
    count_attr: str
    datasets: Mapping[str, tuple[np.dtype, tuple, int | str]]
    state_attrs: tuple[str, ...] = ()
    head_groups: tuple[str, ...] = ()

    def sized(self, n: int) -> Layout:
        """The layout with the symbol ``"N"`` of the trailing shapes set to ``n``."""
        ds = {k: (dt, tuple(n if t == "N" else t for t in tail), rows)
              for k, (dt, tail, rows) in self.datasets.items()}
        return Layout(**{**self.__dict__, "datasets": ds})

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.datasets)

    def row_size(self, name: str) -> int:
        dt, tail, _ = self.datasets[name]
        return np.dtype(dt).itemsize * int(np.prod(tail, dtype=np.int64))

    @property
    def index_dtype(self) -> np.dtype:
        d = len(self.datasets)
        return np.dtype([("end", "<i8", (d,)), ("crc", "<u4", (d,))])


@dataclass
class Head:
    """The head of an archive in memory, without its record extents.

    Attributes
    ----------
    attrs : dict
        Root attributes (``format``, ``config``, ...); the store adds its own.
    groups : dict
        Group name -> {dataset name -> array} (``bed``, ``initial``, ...); a list of str
        is stored as UTF-8 strings.
    checkpoint : dict
        The state after the last record: arrays as datasets, dicts as JSON attributes.
    checkpoint_attrs : dict
        More attributes of ``/checkpoint`` (plain values; dicts as JSON).
    archive_id : str
        The id shared by the head and its folder.
    dir : str
        The folder's name (beside the head).
    """

    attrs: dict
    groups: dict
    checkpoint: Mapping
    checkpoint_attrs: dict = field(default_factory=dict)
    archive_id: str = ""
    dir: str = ""


# ---------------------------------------------------------------------- small file tools
def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _no_symlink(path: Path, what: str) -> None:
    if path.is_symlink():
        raise ArchiveError(f"{path}: the {what} is a symbolic link; granarch does not write "
                           "through links (give the real path)")


def check_target(path: str | Path, what: str = "archive") -> Path:
    """``path`` checked as a file to write (the head of an archive, or ``what``): its
    folder exists and is writable, and it is not a symbolic link."""
    path = Path(path)
    parent = _parent(path)
    if not parent.is_dir():
        raise ArchiveError(f"{path}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ArchiveError(f"{path}: the folder {parent} is not writable")
    _no_symlink(path, what)
    return path


def _open_raw(path: Path, flags: int) -> int:
    try:
        return os.open(path, flags | os.O_NOFOLLOW, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ArchiveError(f"{path}: is a symbolic link; granarch does not write through "
                               "links") from exc
        raise


def _write_at(fd: int, data: bytes, off: int) -> None:
    view = memoryview(data)
    while view:
        k = os.pwrite(fd, view, off)
        view, off = view[k:], off + k


def _append_raw(raw: Path, committed: int, data: bytes) -> None:
    """Cut ``raw`` back to ``committed`` bytes (a torn tail goes), append ``data``, fsync."""
    fd = _open_raw(raw, os.O_RDWR | os.O_CREAT)
    try:
        os.ftruncate(fd, committed)
        _write_at(fd, data, committed)
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_new(path: Path, data: bytes) -> None:
    """Write ``path`` whole through an exclusive temporary file, then rename it."""
    fd, tmp = tempfile.mkstemp(dir=_parent(path), prefix=f".{path.name}.", suffix=".tmp")
    try:
        _write_at(fd, data, 0)
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)


# ---------------------------------------------------------------------- the lock
_held: dict[str, int] = {}  # lock files this process holds -> fd


def _lock_key(folder: Path) -> str:
    return str((folder / LOCKFILE).absolute())


@contextlib.contextmanager
def _locked(folder: Path, path: Path) -> Iterator[None]:
    """Hold the writer's lock of the archive whose folder is ``folder`` (re-entrant in one
    process); :class:`ArchiveError` naming the holder when another process has it."""
    key = _lock_key(folder)
    if key in _held:
        yield
        return
    folder.mkdir(exist_ok=True)
    _no_symlink(folder, "data folder")
    fd = _open_raw(folder / LOCKFILE, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "another process"
        os.close(fd)
        raise ArchiveError(f"{path}: the archive is being written by {holder}; one writer "
                           "at a time (wait for it, or stop it)") from None
    os.ftruncate(fd, 0)
    _write_at(fd, f"pid {os.getpid()}\n".encode(), 0)
    _held[key] = fd
    try:
        yield
    finally:
        del _held[key]
        os.close(fd)  # closing releases the lock


@contextlib.contextmanager
def writer(path: str | Path, layout: Layout) -> Iterator[None]:
    """Hold the one-writer lock of the archive ``path`` for the block (a whole run: the
    appends inside it take it without waiting); another process's writes are refused
    meanwhile. The lock lives in the archive's folder, created if needed."""
    path = Path(path)
    folder = _folder_of(path, layout)
    with _locked(folder, path):
        yield


@contextlib.contextmanager
def writing(path: str | Path, layout: Layout, *, new: bool = False) -> Iterator[None]:
    """Hold the one-writer lock of the archive ``path`` for the block (a whole run); with
    ``new``, first claim ``path`` atomically as a new archive: an existing head is an
    error, and so is a data folder that another process is writing or that holds more
    than a claim (of two runs started together, one fails). A claim left by a process that
    died before its first commit (a folder of store files and no head) is taken over. If
    the block fails before anything is committed, the claim is withdrawn."""
    path = check_target(path)
    folder = path.with_name(path.name + layout.suffix)
    made = False
    if new:
        if path.exists():
            raise ArchiveError(f"{path}: exists (give --overwrite to replace it)")
        _no_symlink(folder, "data folder")
        try:
            folder.mkdir()
            made = True
        except FileExistsError:
            if not _stale_claim(folder):
                raise ArchiveError(
                    f"{path}: its data folder {folder.name}/ exists (another run is writing "
                    "it, or it holds data of an old one: give --overwrite)") from None
            made = True
    try:
        with writer(path, layout):
            yield
    except BaseException:
        if made and not path.exists():  # nothing was committed: leave no folder behind
            _remove_folder(folder)
        raise


def _stale_claim(folder: Path) -> bool:
    """``folder`` is a claim whose writer died before its first commit: only the store's
    own files, none of them holding records, and its lock free."""
    names = {p.name for p in folder.iterdir()}
    if not names <= {LOCKFILE, MARKER} | {f"{k}.raw" for k in _raw_names(folder)}:
        return False
    if any((folder / n).stat().st_size for n in names if n.endswith(".raw")):
        return False
    if LOCKFILE in names:
        fd = os.open(folder / LOCKFILE, os.O_RDWR | os.O_NOFOLLOW)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # a live writer holds it
        finally:
            os.close(fd)
    return True


def _raw_names(folder: Path) -> list[str]:
    return [p.name[:-4] for p in folder.glob("*.raw")]


def _folder_of(path: Path, layout: Layout) -> Path:
    """The data folder a writer of ``path`` uses: the one its head names, else the
    default ``<name><suffix>``."""
    name = path.name + layout.suffix
    if path.is_file() and h5py.is_hdf5(path):
        try:
            with h5py.File(path, "r") as f:
                if text(f.attrs.get("form", "head")) == "head":
                    name = text(f.attrs.get(layout.dir_attr, name))
        except OSError:
            pass
    return path.with_name(name)


# ---------------------------------------------------------------------- CRCs
def text(v) -> str:
    """An HDF5 string attribute (``bytes`` or ``str``) as ``str``."""
    return v.decode() if isinstance(v, bytes) else str(v)


def _value_bytes(v) -> bytes:
    if isinstance(v, str):
        return b"s" + v.encode()
    if isinstance(v, bytes):
        return b"b" + v
    a = np.asarray(v)
    if a.dtype.kind == "O":
        return b"o" + b"\0".join(x if isinstance(x, bytes) else str(x).encode()
                                 for x in a.ravel())
    return a.dtype.str.encode() + str(a.shape).encode() + np.ascontiguousarray(a).tobytes()


def _content_crc(f: h5py.File, records: str, part: str = "head") -> int:
    """CRC-32 of a head's content in a fixed order: with ``part="head"`` every attribute
    (but the CRCs) and every dataset outside the records and the checkpoint (the records'
    datasets by their shapes only); with ``part="checkpoint"`` the ``/checkpoint`` group."""
    own = (CRC_ATTR, CHECKPOINT_CRC_ATTR)

    def attrs(obj, crc):
        for k, v in sorted(obj.attrs.items()):
            if k not in own:
                crc = zlib.crc32(k.encode() + b"=" + _value_bytes(v), crc)
        return crc

    root = f["checkpoint"] if part == "checkpoint" else f
    prefix = "checkpoint/" if part == "checkpoint" else ""
    objs: list = []
    root.visititems(lambda n, o: objs.append((prefix + n, o)))
    if part != "checkpoint":
        objs = [(n, o) for n, o in objs if n.split("/")[0] != "checkpoint"]
    crc = attrs(root, 0)
    for name, obj in sorted(objs, key=lambda t: t[0]):
        crc = attrs(obj, zlib.crc32(name.encode(), crc))
        if isinstance(obj, h5py.Dataset):
            crc = zlib.crc32(str(obj.shape).encode(), crc)
            if name.split("/")[0] != records:
                crc = zlib.crc32(_value_bytes(obj[()]), crc)
    return crc


# ---------------------------------------------------------------------- writing a head
# Strings are written fixed-length (UTF-8): HDF5 keeps variable-length strings in its global
# heap, the one structure of a v110 file without a checksum, where a flipped byte can make
# the library (h5dump too) loop forever instead of reporting the damage.
def _fixed_strings(values: list[str]) -> np.ndarray:
    """``values`` as an array of fixed-length UTF-8 strings (at least 1 byte long)."""
    raw = [v.encode("utf-8") for v in values]
    return np.array(raw, dtype=h5py.string_dtype("utf-8", max([1, *map(len, raw)])))


def _write_group_items(g: h5py.Group, items: Mapping) -> None:
    for k, v in items.items():
        if isinstance(v, (list, tuple)) and (not v or isinstance(v[0], (str, bytes))):
            g.create_dataset(k, data=_fixed_strings([text(x) for x in v]))
        else:
            g.create_dataset(k, data=np.asarray(v))


def _attr_value(v):
    """An attribute as written: a dict or list as JSON, a string fixed-length."""
    if isinstance(v, (dict, list)):
        v = json.dumps(v)
    if isinstance(v, (str, bytes)):
        return _fixed_strings([text(v)]).reshape(())  # 0-d: the dtype keeps its UTF-8 tag
    return v


def _write_head_file(target: Path, layout: Layout, head: Head, ext: dict[str, int],
                     index_crc: int, *, packed_from: Callable[[h5py.Group], None] | None = None,
                     ) -> None:
    """Write a head (or, with ``packed_from``, a packed archive whose records that
    callable writes) to an exclusive temporary file beside ``target``, fsync, and move it
    over ``target``: the commit."""
    parent = _parent(target)
    fd, tmp_name = tempfile.mkstemp(dir=parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with h5py.File(tmp, "w", libver=("v110", "latest")) as f:
            for k, v in head.attrs.items():
                f.attrs[k] = _attr_value(v)
            f.attrs["schema_version"] = layout.version
            f.attrs[layout.count_attr] = int(ext[INDEX])
            f.attrs[layout.dir_attr] = _attr_value(head.dir)
            f.attrs["archive_id"] = _attr_value(head.archive_id)
            f.attrs["form"] = _attr_value("packed" if packed_from else "head")
            f.attrs["index_crc32"] = np.uint32(index_crc)
            for gname, items in head.groups.items():
                _write_group_items(f.create_group(gname), items)
            c = f.create_group("checkpoint")
            for k, v in head.checkpoint.items():
                if isinstance(v, dict):
                    c.attrs[k] = _attr_value(v)
                else:
                    c.create_dataset(k, data=np.asarray(v))
            for k, v in head.checkpoint_attrs.items():
                c.attrs[k] = _attr_value(v)
            g = f.create_group(layout.group)
            if packed_from is not None:
                packed_from(g)
            else:
                for name in (*layout.names, INDEX):
                    dt, tail = _dtype_tail(layout, name)
                    g.create_dataset(name, shape=(int(ext[name]),) + tail, dtype=dt,
                                     external=[(f"{head.dir}/{name}.raw", 0,
                                                h5py.h5f.UNLIMITED)])
        with h5py.File(tmp, "r+") as f:
            f.attrs[CRC_ATTR] = np.uint32(_content_crc(f, layout.group) if CHECKSUMS else 0)
            f.attrs[CHECKPOINT_CRC_ATTR] = np.uint32(
                _content_crc(f, layout.group, "checkpoint") if CHECKSUMS else 0)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        _no_symlink(target, "archive")
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(parent)


def _dtype_tail(layout: Layout, name: str) -> tuple[np.dtype, tuple]:
    if name == INDEX:
        return layout.index_dtype, ()
    dt, tail, _ = layout.datasets[name]
    return np.dtype(dt), tuple(tail)


def _write_marker(folder: Path, archive_id: str, head_name: str) -> None:
    _no_symlink(folder / MARKER, "archive marker")
    _write_new(folder / MARKER, json.dumps({"archive_id": archive_id, "head": head_name})
               .encode())
    _fsync_dir(folder)


def _read_marker(folder: Path) -> dict | None:
    p = folder / MARKER
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {"archive_id": "(unreadable marker)", "head": ""}


# ---------------------------------------------------------------------- reading
class Reader:
    """An open, checked archive of one :class:`Layout` (a context manager).

    Opens the head and checks its format, version and content CRC. :meth:`bind` then ties
    it to its data (the folder's marker, the raw files' lengths, the index and its CRC);
    :meth:`read` returns records with their CRCs checked.

    Parameters
    ----------
    path : path-like
        The head (or packed archive).
    layout : Layout
    versions : tuple of int
        Schema versions accepted; a head without the store's CRC attributes (written
        before the store had them) is read as it is, without checks of its bytes.
    """

    def __init__(self, path: str | Path, layout: Layout, *, versions: tuple[int, ...] = ()):
        path = Path(path)
        self.path, self.layout = path, layout
        what = layout.what
        if not path.exists():
            raise ArchiveError(f"{path}: no such {what}")
        if path.is_dir():
            raise ArchiveError(f"{path}: is a folder, not a {what}")
        if not h5py.is_hdf5(path):
            raise ArchiveError(f"{path}: not an HDF5 file (not a granarch {what})")
        try:
            self.f = h5py.File(path, "r")
        except OSError as exc:
            raise ArchiveError(f"{path}: corrupt or truncated HDF5 file ({exc})") from exc
        try:
            self._open(versions or (layout.version,))
        except (KeyError, OSError, RuntimeError) as exc:
            self.f.close()
            raise ArchiveError(f"{path}: corrupt {what} ({exc})") from exc
        except BaseException:
            self.f.close()
            raise

    def __enter__(self) -> Reader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.f.close()

    def _open(self, versions) -> None:
        f, path, lay = self.f, self.path, self.layout
        fmt = text(f.attrs.get("format", ""))
        if fmt != lay.format:
            raise ArchiveError(f"{path}: HDF5 file without the granarch {lay.what} "
                               f"attributes (format = {fmt!r}, expected {lay.format!r})")
        ver = f.attrs.get("schema_version")
        if ver is None:
            raise ArchiveError(f"{path}: archive has no schema_version attribute")
        self.version = int(ver)
        if self.version not in versions:
            raise ArchiveError(f"{path}: {lay.what} schema version {self.version}, this "
                               f"granarch reads versions {', '.join(map(str, versions))}")
        self.indexed = CRC_ATTR in f.attrs
        if (self.indexed and CHECKSUMS
                and _content_crc(f, lay.group) != int(f.attrs[CRC_ATTR])):
            raise ArchiveError(
                f"{path}: the head does not match its checksum (its stored config or metadata "
                "changed or is corrupt); the archive cannot be trusted")
        self.form = text(f.attrs.get("form", "head"))
        self.archive_id = text(f.attrs.get("archive_id", ""))
        # a packed file owns no folder: when it is unpacked, its data go beside its own name
        self.dir = path.with_name(path.name + lay.suffix if self.form == "packed" else
                                  text(f.attrs.get(lay.dir_attr, path.name + lay.suffix)))
        self.marker_head = path.name

    def bind(self) -> Reader:
        """Tie the head to its data and load the index (returns ``self``): in the head
        form the folder's marker must carry the head's archive id and every raw file must
        hold the bytes the head records. A reader that fails to bind is closed."""
        try:
            return self._bind()
        except BaseException:
            self.close()
            raise

    def _bind(self) -> Reader:
        f, path, lay = self.f, self.path, self.layout
        for g in (lay.group, "checkpoint", *lay.head_groups):
            if g not in f:
                raise ArchiveError(f"{path}: {lay.what} is missing the group /{g} "
                                   "(truncated?)")
        g = f[lay.group]
        names = (*lay.names, INDEX) if self.indexed else lay.names
        missing = [k for k in names if k not in g]
        if missing:
            raise ArchiveError(f"{path}: {lay.what} is missing the datasets {missing}")
        self.extents = {k: int(g[k].shape[0]) for k in names}
        self.spec = {k: (g[k].dtype, tuple(g[k].shape[1:])) for k in names}
        self.layout = lay = Layout(**{**lay.__dict__, "datasets": {
            k: (self.spec[k][0], self.spec[k][1], rows)
            for k, (_, _, rows) in lay.datasets.items()}})
        first = next(k for k, v in lay.datasets.items() if v[2] == 1)
        self.n = self.extents[INDEX] if self.indexed else self.extents[first]
        count = f.attrs.get(lay.count_attr)
        if count is None or int(count) != self.n:
            raise ArchiveError(f"{path}: the head records {count} records but its data "
                               f"has {self.n}")
        if self.form == "head":
            if self.indexed:
                self._check_marker()
            for k in names:
                need = self.extents[k] * self.row_size(k)
                raw = self.dir / f"{k}.raw"
                have = raw.stat().st_size if raw.is_file() else 0
                if have < need:
                    raise ArchiveError(
                        f"{path}: the data {raw} is missing or shorter than the "
                        f"{self.n} records the head holds; an archive is the file and its "
                        f"folder {self.dir.name}/ (copy or move both with `granarch "
                        "archive copy|move`)")
        if self.indexed:
            self.index = self._rows(INDEX, 0, self.n)
            if _crc(self.index.tobytes()) != int(f.attrs["index_crc32"]):
                raise ArchiveError(f"{path}: the index of its records does not match its "
                                   f"checksum (corrupt); run `granarch archive verify {path}`")
        else:
            self.index = index_of({k: None for k in lay.names},
                                  {k: self._legacy_ends(k) for k in lay.names}, lay)
        return self

    def _legacy_ends(self, name: str) -> np.ndarray:
        rows = self.layout.datasets[name][2]
        if rows == 1:
            return np.arange(self.n + 1, dtype=np.int64)
        return np.concatenate([[0], self._rows(rows, 0, self.n)]).astype(np.int64)

    def _check_marker(self) -> None:
        m = _read_marker(self.dir)
        how = "an archive is the file and its folder (use `granarch archive copy|move`)"
        if not self.dir.is_dir():
            raise ArchiveError(f"{self.path}: its data folder {self.dir.name}/ is missing; "
                               f"{how}")
        if m is None:
            raise ArchiveError(f"{self.path}: the folder {self.dir.name}/ has no ARCHIVE "
                               f"marker, it is not this archive's data; {how}")
        if m.get("archive_id") != self.archive_id:
            raise ArchiveError(
                f"{self.path}: the folder {self.dir.name}/ holds another archive's data "
                f"(id {m.get('archive_id')}, this head's is {self.archive_id}); {how}")
        self.marker_head = m.get("head", "")

    def row_size(self, name: str) -> int:
        """Bytes of one row of dataset ``name``."""
        dt, tail = self.spec[name]
        return dt.itemsize * int(np.prod(tail, dtype=np.int64))

    def _rows(self, name: str, lo: int, hi: int) -> np.ndarray:
        """Rows ``lo:hi`` of dataset ``name`` as stored, unchecked."""
        dt, tail = self.spec[name]
        if hi <= lo:
            return np.zeros((0,) + tail, dt)
        if self.form == "packed":
            try:
                return self.f[self.layout.group][name][lo:hi]
            except (OSError, KeyError, RuntimeError) as exc:  # HDF5's chunk checks failed
                raise ArchiveError(
                    f"{self.path}: rows {lo}..{hi - 1} of /{self.layout.group}/{name} cannot "
                    f"be read (corrupt: {exc}); find the first whole records with `granarch "
                    f"archive verify {self.path}`") from exc
        size = self.row_size(name)
        raw = self.dir / f"{name}.raw"
        with open(raw, "rb") as fh:
            fh.seek(lo * size)
            buf = fh.read((hi - lo) * size)
        if len(buf) != (hi - lo) * size:
            raise ArchiveError(f"{self.path}: {raw} is shorter than the head records")
        return np.frombuffer(buf, dt).reshape((hi - lo,) + tail).copy()

    # -- records
    def ends(self, name: str) -> np.ndarray:
        """(n+1,) row offsets of the records in dataset ``name`` (0 first)."""
        j = self.layout.names.index(name)
        return np.concatenate([[0], self.index["end"][:, j]]).astype(np.int64)

    def read(self, name: str, records: slice | int | None = None) -> np.ndarray:
        """The rows of dataset ``name`` of ``records`` (a slice of record indices, or one
        record; all by default), with each record's CRC checked."""
        if isinstance(records, (int, np.integer)):
            records = slice(int(records), int(records) + 1)
        r0, r1, _ = (records or slice(None)).indices(self.n)
        r1 = max(r0, r1)
        e = self.ends(name)
        rows = self._rows(name, int(e[r0]), int(e[r1]))
        if self.indexed and CHECKSUMS:
            self._check_crcs(name, rows, r0, r1, e)
        return rows

    def _check_crcs(self, name, rows, r0, r1, e) -> None:
        j = self.layout.names.index(name)
        buf = memoryview(np.ascontiguousarray(rows).tobytes())
        size, base = self.row_size(name), int(e[r0])
        for r in range(r0, r1):
            lo, hi = (int(e[r]) - base) * size, (int(e[r + 1]) - base) * size
            if zlib.crc32(buf[lo:hi]) != int(self.index["crc"][r, j]):
                where = (f"{self.dir.name}/{name}.raw" if self.form == "head"
                         else f"/{self.layout.group}/{name}")
                raise ArchiveError(
                    f"{self.path}: record {r} of {where} does not match its checksum "
                    f"(corrupt); the records before it can be kept: `granarch archive "
                    f"verify {self.path}`, then `granarch archive truncate {self.path} "
                    f"--to {r}`")

    def verify(self) -> int | None:
        """The first record whose bytes do not match their CRC in some dataset, or None
        (always None for an archive without CRCs)."""
        if not self.indexed:
            return None
        bad = None
        for name in self.layout.names:
            e = self.ends(name)
            for r in range(self.n if bad is None else bad):
                try:
                    self._check_crcs(name, self._rows(name, int(e[r]), int(e[r + 1])),
                                     r, r + 1, e)
                except ArchiveError:
                    bad = r
                    break
        return bad

    def checkpoint(self) -> tuple[dict, dict]:
        """The stored state (arrays; the layout's state attributes decoded from JSON) and
        the checkpoint's other attributes, with the checkpoint's CRC checked."""
        f = self.f
        if self.indexed and CHECKSUMS and (_content_crc(f, self.layout.group, "checkpoint")
                             != int(f.attrs[CHECKPOINT_CRC_ATTR])):
            raise ArchiveError(
                f"{self.path}: the checkpoint does not match its checksum (corrupt): the "
                "records can still be read, but the run cannot be resumed from it")
        c = f["checkpoint"]
        state: dict[str, Any] = {k: v[()] for k, v in c.items()}
        own = {}
        for k, v in c.attrs.items():
            if k in self.layout.state_attrs:
                state[k] = json.loads(text(v))
            else:
                own[k] = v
        return state, own

    def head(self, *, checkpoint: bool = True) -> Head:
        """The head in memory, to write the next one (without ``checkpoint`` an empty
        one, for a writer that replaces it)."""
        f = self.f
        out = {}
        for gname in self.layout.head_groups:
            out[gname] = {k: (list(v.asstr()[()]) if h5py.check_string_dtype(v.dtype)
                              else v[()]) for k, v in f[gname].items()}
        state, own = self.checkpoint() if checkpoint else ({}, {})
        skip = {"schema_version", self.layout.count_attr, self.layout.dir_attr, "archive_id",
                "form", "index_crc32", CRC_ATTR, CHECKPOINT_CRC_ATTR}
        return Head(attrs={k: f.attrs[k] for k in f.attrs if k not in skip}, groups=out,
                    checkpoint=state, checkpoint_attrs=own, archive_id=self.archive_id,
                    dir=self.dir.name)


def index_of(rows: Mapping[str, np.ndarray | None], ends: Mapping[str, np.ndarray],
             layout: Layout) -> np.ndarray:
    """The index of records whose rows and end offsets are given per dataset (a CRC of
    zero where ``rows[name]`` is None: an index to cut records, not to check them)."""
    n = len(next(iter(ends.values()))) - 1
    index = np.zeros(n, layout.index_dtype)
    for j, k in enumerate(layout.names):
        e = np.asarray(ends[k], np.int64)
        index["end"][:, j] = e[1:]
        if rows[k] is not None:
            v = np.ascontiguousarray(rows[k])
            buf = memoryview(v.tobytes())
            size = v.itemsize * int(np.prod(v.shape[1:], dtype=np.int64))
            index["crc"][:, j] = [_crc(buf[int(e[r]) * size:int(e[r + 1]) * size])
                                  for r in range(n)]
    return index


# ---------------------------------------------------------------------- writing
def _new_id() -> str:
    return uuid.uuid4().hex


def _write_file(path: Path, data: bytes) -> None:
    fd = _open_raw(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC)
    try:
        _write_at(fd, data, 0)
        os.fsync(fd)
    finally:
        os.close(fd)


def create(path: str | Path, layout: Layout, head: Head, *, exclusive: bool = False) -> None:
    """Write a new, empty archive at ``path``, replacing one there and its data; with
    ``exclusive`` an existing head or data folder is an error instead (checked atomically:
    of two writers started together, one fails)."""
    from ..engine.interrupt import deferred_sigint

    path = check_target(path)
    folder = path.with_name(path.name + layout.suffix)
    _no_symlink(folder, "data folder")
    if exclusive:
        if path.exists():
            raise ArchiveError(f"{path}: exists (give --overwrite to replace it)")
        try:
            folder.mkdir()
        except FileExistsError:
            raise ArchiveError(f"{path}: its data folder {folder.name}/ exists (another "
                               "writer, or an old run: give --overwrite)") from None
    head.archive_id, head.dir = _new_id(), folder.name
    with _locked(folder, path), deferred_sigint(commit=True):
        # the empty head first: from then on the old bytes are past its extents
        _write_marker(folder, head.archive_id, path.name)
        _write_head_file(path, layout, head, dict.fromkeys((*layout.names, INDEX), 0), 0)
        for raw in folder.glob("*.raw"):
            if not raw.is_symlink():
                os.truncate(raw, 0)


def _refuse_shared(reader: Reader) -> None:
    """A head copied without its folder shares the original's data: refuse to write."""
    path, owner = reader.path, reader.marker_head
    if reader.form != "head" or not reader.indexed or owner in ("", path.name):
        return
    other = path.with_name(owner)
    try:
        with h5py.File(other, "r") as f:
            shared = text(f.attrs.get("archive_id", "")) == reader.archive_id
    except OSError:
        shared = False
    if shared:
        raise ArchiveError(
            f"{path}: its data folder {reader.dir.name}/ belongs to {other} (this head is a "
            "copy of it); writing would change both. Make an independent copy with "
            f"`granarch archive copy {other} NEW.h5`")


def _refuse_shared_closing(reader: Reader) -> None:
    try:
        _refuse_shared(reader)
    except ArchiveError:
        reader.close()
        raise


def bound(path: str | Path, layout: Layout, *, versions: tuple[int, ...] = ()) -> Reader:
    """An open :class:`Reader` of ``path`` bound to its data (:meth:`Reader.bind`)."""
    return Reader(path, layout, versions=versions).bind()


def append_next(reader: Reader, encode: Callable[[Reader], Mapping[str, bytes | np.ndarray]],
                checkpoint: Mapping, checkpoint_attrs: Mapping) -> None:
    """Append the record ``encode(reader)`` builds (checks included) to the bound archive
    ``reader`` with a new checkpoint, as :func:`append`; ``reader`` is closed in any case.

    Parameters
    ----------
    reader : Reader
        Bound (:func:`bound`).
    encode : callable
        ``encode(reader)``: the record's datasets -> their rows or bytes; may raise (a
        record that does not fit the archive) before anything is written.
    checkpoint, checkpoint_attrs : mapping
        The state after the record and its attributes (the next record's index).
    """
    try:
        records = encode(reader)
        head = reader.head(checkpoint=False)
    except BaseException:
        reader.close()
        raise
    head.checkpoint, head.checkpoint_attrs = dict(checkpoint), dict(checkpoint_attrs)
    append(reader, records, head)


def append(reader: Reader, records: Mapping[str, bytes | np.ndarray], head: Head) -> None:
    """Append one record (``records``: dataset -> its rows or bytes) to the bound archive
    ``reader`` (closed here) and commit ``head`` (the new checkpoint) with it. A packed
    archive returns to head + folder; an archive without an index gets one."""
    from ..engine.interrupt import deferred_sigint

    path, lay = reader.path, reader.layout
    missing = [k for k in lay.names if k not in records]
    if missing:
        reader.close()
        raise ValueError(f"record lacks the datasets {missing}")
    data = {k: (np.ascontiguousarray(v).tobytes() if isinstance(v, np.ndarray) else bytes(v))
            for k, v in records.items()}
    size = {k: reader.row_size(k) for k in (*lay.names, INDEX) if k in reader.spec}
    size[INDEX] = lay.index_dtype.itemsize
    for k, b in data.items():
        if len(b) % size[k]:
            reader.close()
            raise ValueError(f"record[{k!r}]: {len(b)} bytes are not whole rows")
    try:
        _refuse_shared(reader)
    except ArchiveError:
        reader.close()
        raise
    folder = reader.dir
    _no_symlink(folder, "data folder")
    with _locked(folder, path), deferred_sigint(commit=True):  # a stop waits for the commit
        index, ext = _indexed_folder(reader)
        reader.close()
        n = len(index)
        row = np.zeros(1, lay.index_dtype)
        new = dict(ext)
        for j, k in enumerate(lay.names):
            new[k] = ext[k] + len(data[k]) // size[k]
            row["end"][0, j] = new[k]
            row["crc"][0, j] = _crc(data[k])
        data[INDEX] = row.tobytes()
        new[INDEX] = n + 1
        for k, b in data.items():
            _append_raw(folder / f"{k}.raw", ext[k] * size[k], b)
        _fsync_dir(folder)
        head.archive_id = head.archive_id or _new_id()
        if _read_marker(folder) != {"archive_id": head.archive_id, "head": path.name}:
            _write_marker(folder, head.archive_id, path.name)
        head.dir = folder.name
        crc = _crc(data[INDEX], _crc(index.tobytes()))
        _write_head_file(path, lay, head, new, crc)


def _indexed_folder(reader: Reader) -> tuple[np.ndarray, dict[str, int]]:
    """The index and extents of ``reader``'s records in raw files of its folder: as they
    are for an indexed head; for a packed archive the raw files are written first (in
    blocks of records, each checked against its CRC), for an index-less head only the
    index. The head itself is not touched: it stays the archive until the caller's
    commit."""
    lay, folder = reader.layout, reader.dir
    if reader.form == "head" and reader.indexed:
        return reader.index, dict(reader.extents)
    folder.mkdir(exist_ok=True)
    ext = {k: reader.extents[k] for k in lay.names}
    if reader.form == "packed":
        for k in lay.names:
            fd = _open_raw(folder / f"{k}.raw", os.O_RDWR | os.O_CREAT | os.O_TRUNC)
            try:
                off = 0
                for rows in _blocks(reader, k):
                    b = np.ascontiguousarray(rows).tobytes()
                    _write_at(fd, b, off)
                    off += len(b)
                os.fsync(fd)
            finally:
                os.close(fd)
        index = reader.index
    else:
        index = index_of({k: reader.read(k) for k in lay.names},
                         {k: reader.ends(k) for k in lay.names}, lay)
    _write_file(folder / f"{INDEX}.raw", index.tobytes())
    _fsync_dir(folder)
    ext[INDEX] = len(index)
    return index, ext


def _blocks(reader: Reader, name: str, nbytes: int = 1 << 26) -> Iterator[np.ndarray]:
    """The rows of dataset ``name`` in blocks of whole records of about ``nbytes``."""
    e = reader.ends(name)
    per = max(1, (int(e[-1]) * reader.row_size(name)) // max(reader.n, 1))
    step = max(1, nbytes // per)
    for r0 in range(0, reader.n, step):
        yield reader.read(name, slice(r0, min(reader.n, r0 + step)))


def write_all(path: str | Path, layout: Layout, head: Head, rows: Mapping[str, np.ndarray],
              ends: Mapping[str, np.ndarray]) -> None:
    """Write a whole archive at once (an upgrade from an older layout): ``rows`` and
    ``ends`` per dataset; the data go to the fresh folder ``<path><suffix>`` before the
    head is committed over ``path``."""
    path = check_target(path)
    folder = path.with_name(path.name + layout.suffix)
    _no_symlink(folder, "data folder")
    folder.mkdir(exist_ok=True)
    head.archive_id, head.dir = head.archive_id or _new_id(), folder.name
    with _locked(folder, path):
        index = index_of(rows, ends, layout)
        for k, v in rows.items():
            _write_file(folder / f"{k}.raw", np.ascontiguousarray(v).tobytes())
        _write_file(folder / f"{INDEX}.raw", index.tobytes())
        _write_marker(folder, head.archive_id, path.name)
        ext = {k: len(v) for k, v in rows.items()}
        ext[INDEX] = len(index)
        _write_head_file(path, layout, head, ext, _crc(index.tobytes()))


# ---------------------------------------------------------------------- whole archives
def truncate(reader: Reader, keep: int) -> None:
    """Keep the first ``keep`` records of the bound archive ``reader`` (closed here). The
    checkpoint stays the one after the last record: a truncated archive reads, but
    resumes only if ``keep`` is all its records."""
    path, lay = reader.path, reader.layout
    _refuse_shared_closing(reader)
    if not 0 <= keep <= reader.n:
        reader.close()
        raise ArchiveError(f"{path}: cannot keep {keep} records of {reader.n}")
    head = reader.head()
    folder = reader.dir
    with _locked(folder, path):
        index, ext = _indexed_folder(reader)
        reader.close()
        index = index[:keep]
        new = {k: (int(index["end"][-1, j]) if keep else 0) for j, k in enumerate(lay.names)}
        new[INDEX] = keep
        head.checkpoint_attrs = {**head.checkpoint_attrs, "truncated_from": int(ext[INDEX])}
        _write_marker(folder, head.archive_id, path.name)
        _write_head_file(path, lay, head, new, _crc(index.tobytes()))


def _write_packed(g: h5py.Group, reader: Reader, index: np.ndarray) -> None:
    """The records of ``reader`` as regular chunked datasets of ``g`` (chunks of about
    1 MiB, HDF5's Fletcher-32 filter), copied in blocks with their CRCs checked."""
    for k in reader.layout.names:
        dt, tail = reader.spec[k]
        rows = max(1, (1 << 20) // max(reader.row_size(k), 1))
        ds = g.create_dataset(k, shape=(reader.extents[k],) + tail, dtype=dt,
                              chunks=(rows,) + tail, maxshape=(None,) + tail,
                              fletcher32=True)
        off = 0
        for block in _blocks(reader, k):
            ds[off:off + len(block)] = block
            off += len(block)
    g.create_dataset(INDEX, data=index, chunks=(max(1, min(len(index), 4096)),),
                     maxshape=(None,), fletcher32=True)


def pack(reader: Reader) -> bool:
    """Rewrite the bound head-form archive ``reader`` (closed here) as one self-contained
    HDF5 file: the records as regular chunked datasets (HDF5's Fletcher-32 filter on
    each), the index beside them; the folder is removed after the commit. Returns False
    if it was packed already."""
    from ..engine.interrupt import deferred_sigint

    path, lay, folder = reader.path, reader.layout, reader.dir
    _refuse_shared_closing(reader)
    try:
        if reader.form == "packed":
            return False
        head = reader.head()
        head.archive_id = head.archive_id or _new_id()
        index = reader.index
        if not reader.indexed:
            index = index_of({k: reader.read(k) for k in lay.names},
                             {k: reader.ends(k) for k in lay.names}, lay)
        ext = {k: reader.extents[k] for k in lay.names}
        ext[INDEX] = len(index)
        with _locked(folder, path), deferred_sigint(commit=True):
            _write_head_file(path, lay, head, ext, _crc(index.tobytes()),
                             packed_from=lambda g: _write_packed(g, reader, index))
    finally:
        reader.close()
    _remove_folder(folder)
    return True


def _remove_folder(folder: Path) -> None:
    if folder.is_symlink():
        folder.unlink()
    elif folder.is_dir():
        shutil.rmtree(folder)


def copy(reader: Reader, dst: str | Path, *,
         overwrite: bool = False) -> Path:
    """Copy the bound archive ``reader`` (closed here) to ``dst``: an independent archive
    with its own id and folder ``<dst><suffix>`` (a packed archive stays packed). Refuses
    ``dst`` equal to the source, and an existing ``dst`` without ``overwrite``."""
    lay = reader.layout
    try:
        dst = _check_dst(reader, dst, overwrite)
    except ArchiveError:
        reader.close()
        raise
    head = reader.head()
    new_dir = dst.with_name(dst.name + lay.suffix)
    _no_symlink(new_dir, "data folder")
    head.archive_id = _new_id()
    if reader.form == "packed":
        head.dir = new_dir.name
        ext = {k: reader.extents[k] for k in lay.names}
        ext[INDEX] = reader.n
        try:
            _write_head_file(dst, lay, head, ext, _crc(reader.index.tobytes()),
                             packed_from=lambda g: _write_packed(g, reader, reader.index))
        finally:
            reader.close()
        _remove_folder(new_dir)
        return dst
    rows = {k: reader.read(k) for k in lay.names}
    ends = {k: reader.ends(k) for k in lay.names}
    reader.close()
    _remove_folder(new_dir)
    write_all(dst, lay, head, rows, ends)
    return dst


def move(reader: Reader, dst: str | Path, *,
         overwrite: bool = False) -> Path:
    """Move the bound archive ``reader`` (closed here) to ``dst``: its folder becomes
    ``<dst><suffix>``, the new head names it, the old head goes."""
    src, lay = reader.path, reader.layout
    _refuse_shared_closing(reader)
    try:
        dst = _check_dst(reader, dst, overwrite, moving=True)
    except ArchiveError:
        reader.close()
        raise
    if reader.form == "packed":
        reader.close()
        os.replace(src, dst)
        return dst
    head = reader.head()
    index, ext, folder = reader.index, dict(reader.extents), reader.dir
    if not reader.indexed:
        reader.close()
        raise ArchiveError(f"{src}: an archive without checksums (written by an older "
                           "granarch); `granarch archive copy` it instead")
    reader.close()
    new_dir = dst.with_name(dst.name + lay.suffix)
    with _locked(folder, src):
        if new_dir.absolute() != folder.absolute():
            _remove_folder(new_dir)
            os.rename(folder, new_dir)
    head.dir = new_dir.name
    _write_marker(new_dir, head.archive_id, dst.name)
    _write_head_file(dst, lay, head, ext, _crc(index.tobytes()))
    src.unlink()
    return dst


def _check_dst(reader: Reader, dst, overwrite: bool, *, moving: bool = False) -> Path:
    dst = check_target(dst)
    if dst.exists() and os.path.samefile(reader.path, dst):
        raise ArchiveError(f"{dst}: is the source archive itself")
    if dst.is_dir():
        raise ArchiveError(f"{dst}: is a folder; give the new archive's file name (e.g. "
                           f"{dst / reader.path.name})")
    folder = dst.with_name(dst.name + reader.layout.suffix)
    _no_symlink(folder, "data folder")
    ours = folder.exists() and folder.absolute() == reader.dir.absolute()
    if ours and not moving:
        raise ArchiveError(f"{dst}: its data folder {folder.name}/ is the source's")
    if not overwrite:
        if dst.exists():
            raise ArchiveError(f"{dst}: exists (give --overwrite to replace it)")
        if folder.exists() and not ours:
            raise ArchiveError(f"{dst}: its data folder {folder.name}/ exists (give "
                               "--overwrite to replace it)")
    return dst
