"""Time of one archive append at a given number of stored taps, with and without checksums.

``python benchmarks/bench_archive.py [--dir DIR] [--repeat 5]``

For a 512-disk bed at taps 10, 1000 and 10000, and a 131072-disk bed at taps 10 and 100,
an archive already holding that many taps is built directly (synthetic but realistically
sized arrays: the tap arrays, ~60 arches, a checkpoint with ~1.3 contacts per disk), then
``--repeat`` appends are timed and the median printed, twice in the same run:

- with the store's checksums (:mod:`granarch.io.store`: a CRC-32 of every appended record
  and of the head's content, as every archive is written),
- without (``store.CHECKSUMS = False``, which only this benchmark sets).

Each append includes its fsyncs. The numbers depend on the disk; the shape does not: the
append time does not grow with the taps stored.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from granarch import Box, ContactParams, State
from granarch.io import archive as A
from granarch.io import store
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
    return [(0.01 * (k % 479), "irreversible", 0) for k in range(T + 64)]


def build(path: Path, cfg, n: int, T: int, row, arrays, state, initial) -> None:
    """An archive holding ``T`` copies of one tap, written in one go by the store."""
    A.create_archive(path, cfg, _schedule(T), np.full(n, 0.5), initial, state,
                     version="bench")
    rec = np.frombuffer(A._row_bytes(row), A.TABLE_DTYPE)
    rows = {"table": np.repeat(rec, T)}
    ends = {"table": np.arange(T + 1)}
    for k in ("positions", "omega", "left", "right"):
        rows[k] = np.broadcast_to(arrays[k], (T,) + arrays[k].shape).astype(
            A.LAYOUT.datasets[k][0])
        ends[k] = np.arange(T + 1)
    for k, (dt, _) in A._RAGGED.items():
        rows[k] = np.tile(np.asarray(arrays[k], dt), T)
        ends[k] = np.arange(T + 1) * len(arrays[k])
    for k, flat in A._ENDS.items():
        rows[k] = (np.arange(1, T + 1) * len(arrays[flat])).astype("<i8")
        ends[k] = np.arange(T + 1)
    with store.Reader(path, A.LAYOUT) as r:
        head = r.bind().head()
    head.checkpoint_attrs = {"next_tap": T}
    shutil.rmtree(path.with_name(path.name + ".taps"))
    store.write_all(path, A.LAYOUT.sized(n), head, rows, ends)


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
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    base = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="bench-archive-"))
    base.mkdir(parents=True, exist_ok=True)
    results = []
    print(f"{'disks':>7} {'taps':>6} {'with [s/append]':>16} {'without [s/append]':>19} "
          f"{'cost':>6} {'head [MB]':>10}")
    for n, T in CASES:
        cfg = RunConfig().replace(**{"bed.n": n})
        row, arrays, state, initial = synthetic(n, rng)
        res = {"disks": n, "taps": T}
        for name, on in (("with", True), ("without", False)):
            path = base / f"{name}-{n}-{T}.h5"
            store.CHECKSUMS = on
            try:
                build(path, cfg, n, T, row, arrays, state, initial)
                ts = time_appends(A, path, cfg, T, row, arrays, state, args.repeat)
            finally:
                store.CHECKSUMS = True
            res[f"{name}_s"] = statistics.median(ts)
            res["head_mb"] = path.stat().st_size / 1e6
            for p in A.archive_paths(path):
                shutil.rmtree(p) if p.is_dir() else p.unlink()
        res["cost"] = res["with_s"] / res["without_s"] - 1
        results.append(res)
        print(f"{n:7d} {T:6d} {res['with_s']:16.4f} {res['without_s']:19.4f} "
              f"{100 * res['cost']:5.0f}% {res['head_mb']:10.2f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    if not args.dir:
        shutil.rmtree(base)


if __name__ == "__main__":
    main()
