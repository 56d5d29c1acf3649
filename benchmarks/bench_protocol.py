"""Protocol benchmark: one deposition of the paper's 512-disk bed and one tap + settle at
Gamma = 0.71 and 4.99 (wall seconds, simulated time, steps), one core.

Usage::

    python benchmarks/bench_protocol.py [--seed 1] [--taps 3]
"""

from __future__ import annotations

import argparse
import time

import numba

import granarch as ga


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--taps", type=int, default=3, help="taps at each Gamma")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)
    ga.deposit(32, 5.0, seed=0, height=20)  # compile outside the timings
    t = time.perf_counter()
    sim = ga.deposit(512, 13.91, seed=args.seed)
    wall = time.perf_counter() - t
    rep = sim.last_settle
    print(f"{'what':>18} {'wall s':>8} {'sim time':>9} {'steps':>8} {'unsupported':>11}")
    print(f"{'deposition':>18} {wall:8.2f} {rep.sim_time:9.2f} {rep.steps:8d} "
          f"{len(rep.unsupported):11d}")
    for gamma in (0.71, 4.99):
        for k in range(args.taps):
            t = time.perf_counter()
            tr = sim.tap(gamma)
            wall = time.perf_counter() - t
            print(f"{f'tap G={gamma} #{k + 1}':>18} {wall:8.2f} {tr.steps * sim.dt:9.2f} "
                  f"{tr.steps:8d} {len(tr.settle.unsupported):11d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
