"""Time of one archive append at a given number of stored taps, old layout vs new.

``python benchmarks/bench_archive.py [--dir DIR] [--repeat 3]``

For a 512-disk bed at taps 10, 1000 and 10000, and a 131072-disk bed at taps 10 and 100,
an archive already holding that many taps is built directly (synthetic but realistically
sized arrays: the tap arrays, ~60 arches, a checkpoint with ~1.3 contacts per disk), then
``--repeat`` appends are timed and the median printed, for

- schema version 1 (``granarch.io.archive_v1``: copy the file, append, fsync, replace),
- schema version 2 (``granarch.io.archive``: append to the raw tap files, commit a new head).

Each append includes its fsyncs. The numbers depend on the disk; the shape does not: the
version-1 time grows with the taps stored, the version-2 time does not.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from granarch import Box, ContactParams, State
from granarch.io import archive as A
from granarch.io import archive_v1 as V1
from granarch.io.config import RunConfig

CASES = [(512, 10), (512, 1000), (512, 10000), (131072, 10), (131072, 100)]


def synthetic(n: int, rng: np.random.Generator) -> tuple[dict, dict, State, dict]:
    """Row, tap arrays, checkpoint state and initial arrays of an ``n``-disk bed."""
    m = int(1.3 * n)  # contacts
    a = max(1, n // 8)  # arches
    pos = rng.uniform(0, 10, (n, 2))
    arrays = {"positions": pos, "omega": rng.normal(size=n),
              "left": rng.integers(-2, n, n), "right": rng.integers(-2, n, n),
              "n_s": rng.integers(0, 50, 12), "arch_size": rng.integers(2, 8, a),
              "arch_span": rng.uniform(0, 5, a)}
    vel, force, torque = rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), rng.normal(size=n)
    pair_i = rng.integers(0, n - 1, m)  # a valid state: 0 <= pair_i < pair_j < n
    state = State(positions=pos, velocities=vel, omega=arrays["omega"], radii=np.full(n, 0.5),
                  masses=np.ones(n), force=force, torque=torque, pair_i=pair_i,
                  pair_j=rng.integers(pair_i + 1, n), pair_zeta=rng.normal(size=m),
                  pair_since=rng.integers(0, 10**6, m), wall_zeta=np.zeros((n, 3)),
                  wall_since=np.full((n, 3), -1), left=arrays["left"], right=arrays["right"],
                  istate=np.zeros(7, np.int64), box=Box(), params=ContactParams(), dt=1e-4,
                  gravity=1.0, skin=0.3, adaptive_skin=True, track_supports=True,
                  settle_window=10_000, air_speed=0.1)
    row = {k: (0.5 if d is np.float64 else "irreversible" if d == "str" else 0)
           for k, d in A.SCALAR_COLUMNS.items()}
    initial = {k: getattr(state, k) for k in ("positions", "velocities", "omega", "left",
                                              "right")}
    return row, arrays, state, initial


def _schedule(T: int) -> list:
    return [(0.01 * (k % 479), "irreversible", 0) for k in range(T + 8)]


def build_v2(path: Path, cfg, n: int, T: int, row, arrays, state, initial) -> None:
    A.create_archive(path, cfg, _schedule(T), np.full(n, 0.5), initial, state,
                     version="bench")
    tdir = path.with_name(path.name + ".taps")
    tdir.mkdir(exist_ok=True)
    rec = np.frombuffer(A._row_bytes(row), A.TABLE_DTYPE)
    per = {"table": rec.tobytes(), **{k: np.ascontiguousarray(arrays[k], d).tobytes()
                                      for k, (d, _) in A._PER_DISK.items()},
           **{k: np.ascontiguousarray(arrays[k], d).tobytes() for k, d in A._RAGGED.items()}}
    for k, b in per.items():
        with open(tdir / f"{k}.raw", "wb") as fh:
            for _ in range(T):
                fh.write(b)
    ext = {"table": T, **{k: T for k in A._PER_DISK},
           **{k: T * len(arrays[k]) for k in A._RAGGED}}
    for k, flat in A._ENDS.items():
        ends = (np.arange(1, T + 1) * len(arrays[flat])).astype("<i8")
        (tdir / f"{k}.raw").write_bytes(ends.tobytes())
        ext[k] = T
    with h5py.File(path, "r") as f:
        head = A._read_head(f, path)
    A._write_head(path, head, ext)


def build_v1(path: Path, cfg, n: int, T: int, row, arrays, state, initial) -> None:
    V1.create_archive(path, cfg, _schedule(T), np.full(n, 0.5), initial, state,
                      version="bench")
    with h5py.File(path, "r+") as f:
        t = f["taps"]
        for k in A.SCALAR_COLUMNS:
            t[k].resize(T, axis=0)
            t[k][:] = [row[k]] * T if k != "tap" else np.arange(T)
        for k in ("positions", "omega", "left", "right"):
            t[k].resize(T, axis=0)
            for lo in range(0, T, 64):
                hi = min(T, lo + 64)
                t[k][lo:hi] = np.broadcast_to(arrays[k], (hi - lo,) + arrays[k].shape)
        for flat, off in (("n_s", "n_s_offsets"), ("arch_size", "arch_offsets")):
            t[flat].resize(T * len(arrays[flat]), axis=0)
            t[flat][:] = np.tile(arrays[flat], T)
            t[off].resize(T + 1, axis=0)
            t[off][:] = np.arange(T + 1) * len(arrays[flat])
        t["arch_span"].resize(T * len(arrays["arch_span"]), axis=0)
        t["arch_span"][:] = np.tile(arrays["arch_span"], T)
        f["checkpoint"].attrs["next_tap"] = T


def time_appends(mod, path, cfg, T, row, arrays, state, repeat) -> list[float]:
    out = []
    for j in range(repeat):
        t0 = time.perf_counter()
        mod.append_tap(path, cfg, {**row, "tap": T + j}, arrays, state)
        out.append(time.perf_counter() - t0)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", help="folder for the archives (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    base = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="bench-archive-"))
    base.mkdir(parents=True, exist_ok=True)
    results = []
    print(f"{'disks':>7} {'taps':>6} {'v1 [s/append]':>14} {'v2 [s/append]':>14} "
          f"{'v1 file [MB]':>12} {'v2 head [MB]':>12}")
    for n, T in CASES:
        cfg = RunConfig().replace(**{"bed.n": n})
        row, arrays, state, initial = synthetic(n, rng)
        res = {"disks": n, "taps": T}
        for name, mod, build in (("v1", V1, build_v1), ("v2", A, build_v2)):
            path = base / f"{name}-{n}-{T}.h5"
            build(path, cfg, n, T, row, arrays, state, initial)
            ts = time_appends(mod, path, cfg, T, row, arrays, state, args.repeat)
            res[f"{name}_s"] = statistics.median(ts)
            res[f"{name}_mb"] = path.stat().st_size / 1e6
            for p in A.archive_paths(path):
                if p.is_dir():
                    for q in p.iterdir():
                        q.unlink()
                    p.rmdir()
                else:
                    p.unlink()
        results.append(res)
        print(f"{n:7d} {T:6d} {res['v1_s']:14.4f} {res['v2_s']:14.4f} "
              f"{res['v1_mb']:12.1f} {res['v2_mb']:12.2f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    if not args.dir:
        os.rmdir(base)


if __name__ == "__main__":
    main()
