"""Silo benchmark: clogs per minute on one core, a 1000-disk silo at D = 4 d, with the exact
skip of the support rules and with the full rules every step.

The silo is filled once (deposited with the outlet closed, then opened; not timed), then
``--clogs`` avalanches are discharged until they clog, each clog found
(:func:`granarch.analysis.clog.blocking_arch`) and broken by taking out the arch's lowest
disk over the outlet (restart "remove", re-insertion at the top): the loop of
``granarch silo`` without the archive. Radii spread ±10 % by default
(``--polydispersity``), as in ``examples/silo.toml``. The same discharge, from the same
state, runs again with the full rules every step (``kernel.exact_every_step``; the clogs
must be the same, step for step), unless ``--no-compare``. Prints each clog, then per
variant clogs per minute, wall seconds, simulated time and particle-steps per second
(disks times steps over wall seconds), and the ratios. The kernels of both variants are
compiled first on a small silo, outside the timings.

Usage::

    python benchmarks/bench_silo.py [--n 1000] [--outlet 4] [--clogs 10] [--width 30]
                                    [--polydispersity 0.1] [--no-compare]
"""

from __future__ import annotations

import argparse
import contextlib
import time

import numba
import numpy as np

import granarch as ga
from granarch.analysis.clog import blocking_arch
from granarch.engine import kernel
from granarch.experiments.silo import lowest_over_outlet
from granarch.protocol.deposit import random_radii


def break_clog(silo: ga.Silo) -> int:
    """Take out the clogging arch's lowest disk over the outlet (the disk nearest the
    outlet's centre when no chain closes it), as ``granarch silo`` does with restart
    "remove"; returns the arch's size."""
    sim = silo.sim
    box = sim.box
    chain = blocking_arch(sim.positions, sim.radii, box)
    silo.remove(lowest_over_outlet(silo, chain))
    return int(chain.size)


def discharge(silo: ga.Silo, clogs: int, max_time: float) -> dict:
    """Discharge ``clogs`` avalanches, breaking each clog; prints a line per clog and
    returns the wall seconds, steps, simulated time and avalanche sizes."""
    print(f"{'clog':>5} {'size':>6} {'sim time':>9} {'wall s':>7} {'arch':>5} {'clogged':>7}")
    steps0, time0 = silo.sim.step_count, silo.sim.time
    sizes = []
    t_all = time.perf_counter()
    for k in range(clogs):
        t = time.perf_counter()
        s0 = silo.sim.time
        av = silo.run(max_time=max_time)
        arch = break_clog(silo) if av.clogged else 0
        sizes.append(av.size)
        print(f"{k + 1:5d} {av.size:6d} {silo.sim.time - s0:9.1f} "
              f"{time.perf_counter() - t:7.1f} {arch:5d} {av.clogged!s:>7}", flush=True)
    return {"wall": time.perf_counter() - t_all, "steps": silo.sim.step_count - steps0,
            "time": silo.sim.time - time0, "sizes": sizes}


def report(what: str, r: dict, n: int, clogs: int, outlet: float) -> None:
    print(f"{what}: {clogs} clogs at D = {outlet:g} d, {n} disks: "
          f"{60.0 * clogs / r['wall']:.2f} clogs/min, {r['wall']:.1f} s wall, "
          f"{r['time']:.1f} sqrt(d/g) simulated, {r['steps']} steps, "
          f"{n * r['steps'] / r['wall']:.3g} particle-steps/s, mean avalanche "
          f"{np.mean(r['sizes']):.1f} disks", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="disks")
    ap.add_argument("--outlet", type=float, default=4.0, help="outlet width D [d]")
    ap.add_argument("--clogs", type=int, default=10, help="clogs timed")
    ap.add_argument("--width", type=float, default=30.0, help="distance of the walls [d]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--polydispersity", type=float, default=0.1,
                    help="radii uniform in 0.5 (1 -+ p) [d]")
    ap.add_argument("--max-time", type=float, default=2000.0,
                    help="longest avalanche [sqrt(d/g)]")
    ap.add_argument("--no-compare", action="store_true",
                    help="skip the run with the full support rules every step")
    args = ap.parse_args(argv)
    if args.clogs < 1:
        ap.error(f"--clogs must be at least 1, got {args.clogs}")
    numba.set_num_threads(1)
    t = time.perf_counter()
    for exact in (False, True)[: 1 if args.no_compare else 2]:  # compile outside the timings
        ctx = kernel.exact_every_step() if exact else contextlib.nullcontext()
        with ctx:
            warm = ga.Silo.fill(40, 8.0, 2.5, seed=0, height=20.0)
            warm.run(max_time=20.0)
            break_clog(warm)
    print(f"compilation and warm-up: {time.perf_counter() - t:.1f} s")
    t = time.perf_counter()
    radii = (random_radii(args.n, 0.5, args.polydispersity, args.seed)
             if args.polydispersity else 0.5)
    silo = ga.Silo.fill(args.n, args.width, args.outlet, seed=args.seed,
                        sim_kwargs={"radii": radii})
    print(f"filling {args.n} disks in {args.width:g} d: {time.perf_counter() - t:.1f} s wall, "
          f"t = {silo.sim.time:.1f}")
    state = silo.state()
    print("with the exact skip of the support rules:")
    skip = discharge(silo, args.clogs, args.max_time)
    report("skip", skip, args.n, args.clogs, args.outlet)
    if args.no_compare:
        return 0
    print("with the full support rules every step:")
    with kernel.exact_every_step():
        full = discharge(ga.Silo.from_state(state, seed=args.seed), args.clogs,
                         args.max_time)
    report("full rules", full, args.n, args.clogs, args.outlet)
    if (full["steps"], full["sizes"]) != (skip["steps"], skip["sizes"]):
        print("the two discharges differ (steps or avalanche sizes): the skip is not exact")
        return 1
    print(f"skip over full rules: {full['wall'] / skip['wall']:.2f}x (the same "
          f"{skip['steps']} steps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
