"""Protocol benchmark: one deposition of the paper's 512-disk bed, then taps + settle at each
Gamma (wall seconds, simulated time, steps), one core, with the median per Gamma.

Each tap is also run, from the same state, without support tracking for the same number of
steps (the lift, then the base at rest: the cost of tracking is the difference), with the
full support rules on every disk every
step (:func:`granarch.engine.kernel.exact_every_step`; the settle steps must be the same) and,
if Debian's ``lmp`` is on the PATH, by LAMMPS for the same number of steps (the lift by a
``wiggle`` of the base, then the base at rest): LAMMPS cannot track supports, so it runs to
the step at which granarch declared rest.

Usage::

    python benchmarks/bench_protocol.py [--seed 1] [--taps 5] [--gammas 0.71 4.99]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba

import granarch as ga
from bench_engine import lammps_wall
from granarch.engine import kernel
from granarch.engine.simulation import TAP_W


def lammps_tap(sim: ga.Simulation, gamma: float, lift_steps: int, settle_steps: int):
    """LAMMPS wall seconds of one tap of ``sim``'s bed: the base lifted along half a sine
    period (``wiggle``), then ``settle_steps`` steps with the base at rest."""
    amp = gamma / TAP_W**2
    timed = (f"fix w2 all {{wall}} yplane 0 NULL wiggle y {amp!r} {2 * math.pi / TAP_W!r}\n"
             f"run {lift_steps}\nunfix w2\nfix w3 all {{wall}} yplane 0 NULL\n"
             f"run {settle_steps}")
    return lammps_wall(sim, "", timed, warmup=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--taps", type=int, default=5, help="taps at each Gamma")
    ap.add_argument("--gammas", type=float, nargs="+", default=[0.71, 4.99])
    ap.add_argument("--no-untracked", action="store_true",
                    help="do not rerun each tap without support tracking")
    ap.add_argument("--no-every-step", action="store_true",
                    help="do not rerun each tap with the full rules every step")
    ap.add_argument("--no-lammps", action="store_true", help="do not run LAMMPS")
    args = ap.parse_args(argv)
    if args.taps < 1:
        ap.error(f"--taps must be at least 1, got {args.taps}")
    numba.set_num_threads(1)
    ga.deposit(32, 5.0, seed=0, height=20)  # compile outside the timings
    with kernel.exact_every_step():
        ga.deposit(32, 5.0, seed=0, height=20)
    t = time.perf_counter()
    sim = ga.deposit(512, 13.91, seed=args.seed)
    wall = time.perf_counter() - t
    rep = sim.last_settle
    print(f"{'what':>18} {'wall s':>8} {'untracked':>9} {'every step':>10} {'LAMMPS s':>9} "
          f"{'sim time':>9} {'steps':>8} {'unsupported':>11}")
    print(f"{'deposition':>18} {wall:8.2f} {'':>9} {'':>10} {'':>9} {rep.sim_time:9.2f} "
          f"{rep.steps:8d} {len(rep.unsupported):11d}")
    for gamma in args.gammas:
        walls, walls_u, walls_e, walls_l = [], [], [], []
        for k in range(args.taps):
            before = sim.copy()
            t = time.perf_counter()
            tr = sim.tap(gamma)
            wall = time.perf_counter() - t
            walls.append(wall)
            ustr = ""
            if not args.no_untracked:
                free = before.copy()
                free.track_supports = False
                t = time.perf_counter()
                free.lift(gamma)
                free.run(tr.settle.steps)
                walls_u.append(time.perf_counter() - t)
                if not (free.positions == sim.positions).all():
                    raise SystemExit("the tap without tracking moved the disks differently")
                ustr = f"{walls_u[-1]:9.2f}"
            estr = ""
            if not args.no_every_step:
                ref = before.copy()
                with kernel.exact_every_step():
                    t = time.perf_counter()
                    te = ref.tap(gamma)
                    walls_e.append(time.perf_counter() - t)
                if te.steps != tr.steps or not (ref.positions == sim.positions).all():
                    raise SystemExit(f"the exact skip changed the tap: {te.steps} steps with "
                                     f"the full rules, {tr.steps} with the skip")
                estr = f"{walls_e[-1]:10.2f}"
            lw = None if args.no_lammps else lammps_tap(before, gamma, tr.lift_steps,
                                                         tr.settle.steps)
            if lw is not None:
                walls_l.append(lw)
            lstr = f"{lw:9.2f}" if lw is not None else f"{'n/a':>9}"
            print(f"{f'tap G={gamma} #{k + 1}':>18} {wall:8.2f} {ustr:>9} {estr:>10} {lstr} "
                  f"{tr.steps * sim.dt:9.2f} {tr.steps:8d} {len(tr.settle.unsupported):11d}",
                  flush=True)
        med = lambda v: f"{statistics.median(v):.2f}" if v else "n/a"  # noqa: E731
        print(f"{f'median G={gamma}':>18} {med(walls):>8} {med(walls_u):>9} {med(walls_e):>10} "
              f"{med(walls_l):>9}")
        if walls_u:
            cost = sum(walls) / sum(walls_u) - 1.0
            print(f"{f'tracking G={gamma}':>18} costs {100 * cost:.0f} % over the untracked taps")
    print("wall s: granarch with support tracking (exact skip); untracked: the same steps without "
          "it; every step: the same tap with the full rules on every disk every step; LAMMPS s: "
          "the same number of steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
