"""Engine benchmark: particle-steps per second, one core (and two threads at the largest size).

Prints, for settled beds of 512, 8192 and 131072 disks at the paper's density (box width
13.91 d per 512 disks; 512 and 8192 deposited with :func:`granarch.deposit`, 131072 built
by tiling the deposited 8192-disk bed 16 times, every other tile mirrored, and run 250 000
steps for the seams to settle: :func:`settled_tiled`), the particle-steps per second with
and without support tracking; the depositions themselves are timed the first time they run
(then cached in ``benchmarks/.cache``, as the tiled beds are); and the
paper's 512-disk deposition, with and without tracking. At 131072 disks it also runs two
processes side by side, each with half the bed on one thread, against one alone: the
speed-up two cores give this bed with nothing shared and nothing to wait for, the ceiling
of the two-thread run on this machine. If Debian's ``lmp`` (LAMMPS) is on
the PATH, runs LAMMPS on the identical settled beds (``gran/hooke/history``,
``fix nve/sphere disc``, damping scaled by the effective mass as LAMMPS requires: 600/400
disk-disk, 300/200 walls; walls by ``fix wall/gran``) and prints the ratio side by side.

Every rate is the best of its rounds, and in each round all the variants of a bed run in
turn (untracked, tracked, every step; one and two threads; the two processes): the
machine's speed drifts by tens of per cent from one minute to the next. Each ratio is also
given round by round (median and quartiles), each from runs a moment apart: a slow spell
during every run of one variant makes the bests disagree by more than the cost measured,
the rounds do not. ``--repeat`` rounds at least; the settled beds on one thread run rounds
for 20 s at least (a run of the 512-disk bed takes a tenth of a second, where one hiccup of
the machine is tens of per cent), the tiled bed and the one- and two-thread runs of the
largest bed for ``LARGE_BED_SECONDS`` each (a round of the tiled bed takes 20 s, and the
speed-up of one round varies most). The deposition (deterministic, the same work in every
round) is timed chunk by chunk, the protocol's chunks of 20 000 steps, the three variants
side by side, each chunk at its fastest round, in ``DEPOSITION_ROUNDS`` rounds at least;
its cost by round also comes with a distribution-free 95 % interval of the median
(:func:`median_interval`).

Support tracking is timed twice: as the time loop runs it (the exact skip of the rules for
disks whose outcome cannot have changed) and with the debug switch
:func:`granarch.engine.kernel.exact_every_step` (every rule on every disk every step), the
cost the skip saves.

Usage::

    python benchmarks/bench_engine.py                 # everything
    python benchmarks/bench_engine.py --quick         # 512 and 8192 only
    python benchmarks/bench_engine.py --sizes 512     # the paper's bed only (and its deposition)
"""

from __future__ import annotations

import argparse
import contextlib
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
import scipy.stats

import granarch as ga
from granarch.engine import kernel
from granarch.engine.simulation import Simulation

CACHE = Path(__file__).parent / ".cache"
# steps per timed run of a settled bed: at least MIN_STEPS, and 5e6 particle-steps. One run
# is one call of the time loop, which starts the exact skip from a full check of every disk
# (a few steps' worth at 131072 disks); the protocol calls it in chunks of 20 000-50 000
# steps
MIN_STEPS = 1000
# the tiled bed on one thread, and the one- and two-thread runs of the largest bed, run
# rounds for this many seconds at least (each)
LARGE_BED_SECONDS = 240.0
# rounds of the deposition at least (about 13 s each): with 5, the cost from the bests came
# out at 19.1-20.7 % and its median by round at 11.9-23.6 % in three runs of one morning;
# with 12, the 95 % interval of the median spanned 10-11 points (7.7-17.7 %, 11.6-22.6 %;
# docs/performance.md). With 30 it spans the rounds ranked 10 to 21
DEPOSITION_ROUNDS = 30


def settled(n: int = 512, seed: int = 1) -> Simulation:
    """A deposited and settled bed of ``n`` disks at the paper's density (box 13.91 d per
    512 disks), cached on disk between benchmark runs."""
    CACHE.mkdir(exist_ok=True)
    f = CACHE / f"bed{n}-seed{seed}-{ga.__version__}.pkl"
    if f.exists():
        return Simulation.from_state(pickle.loads(f.read_bytes()))
    t = time.perf_counter()
    sim = ga.deposit(n, 13.91 * n / 512, seed)
    wall = time.perf_counter() - t
    print(f"deposition of {n} disks: {wall:.1f} s wall (includes compilation), "
          f"t = {sim.last_settle.sim_time:.2f}, {sim.last_settle.steps} steps, "
          f"{n * sim.last_settle.steps / wall:.3g} particle-steps/s")
    f.write_bytes(pickle.dumps(sim.state_dict()))
    return sim


def settled_512(seed: int = 1) -> Simulation:
    """The paper's bed, deposited and settled."""
    return settled(512, seed)


def tiled(base: Simulation, k: int) -> Simulation:
    """``k`` copies of a settled bed side by side in a box ``k`` times as wide, with their
    full state (velocities, contact history, supports): a bed whose static-friction springs
    were reset would slump and re-settle. Every other copy is mirrored, so the columns that
    leaned on a side wall meet their mirror image at the seams."""
    st = base.state()
    w = base.box.width
    n = base.n
    flip = np.array([-1.0, 1.0])
    out: dict = {key: [] for key in ("positions", "velocities", "omega", "force", "torque",
                                     "pair_i", "pair_j", "pair_zeta", "pair_since",
                                     "wall_zeta", "wall_since", "left", "right")}
    for i in range(k):
        m = i % 2 == 1
        p = st.positions.copy()
        if m:
            p[:, 0] = w - p[:, 0]
        out["positions"].append(p + [i * w, 0.0])
        out["velocities"].append(st.velocities * (flip if m else 1.0))
        out["force"].append(st.force * (flip if m else 1.0))
        # mirroring reverses spins, torques and the sense of every shear displacement
        out["omega"].append(-st.omega if m else st.omega)
        out["torque"].append(-st.torque if m else st.torque)
        out["pair_zeta"].append(-st.pair_zeta if m else st.pair_zeta)
        out["pair_i"].append(st.pair_i + i * n)
        out["pair_j"].append(st.pair_j + i * n)
        out["pair_since"].append(st.pair_since)
        wz, ws = st.wall_zeta.copy(), st.wall_since.copy()
        if m:
            wz = -wz[:, [0, 2, 1]]
            ws = ws[:, [0, 2, 1]]
        out["wall_zeta"].append(wz)
        out["wall_since"].append(ws)
        lft, rgt = (st.right, st.left) if m else (st.left, st.right)
        out["left"].append(np.where(lft >= 0, lft + i * n, lft))
        out["right"].append(np.where(rgt >= 0, rgt + i * n, rgt))
    state = replace(st, **{key: np.concatenate(v) for key, v in out.items()},
                    radii=np.tile(st.radii, k), masses=np.tile(st.masses, k),
                    box=replace(st.box, width=k * w))
    return Simulation.from_state(state)


# steps a tiled bed runs after tiling before it is timed (on two threads, cached on disk)
RELAX_STEPS = 250_000


def settled_tiled(base: Simulation, k: int, seed: int = 1) -> Simulation:
    """:func:`tiled` ``k`` copies of the settled bed ``base`` (deposited with ``seed``), run
    ``RELAX_STEPS`` steps (25 time units) so that the seams settle again, and cached on disk
    between benchmark runs.

    At the seams the columns that leaned on a side wall have lost it and slump, and the
    shocks reach the whole bed. Measured at 131072 disks (16 copies of the 8192-disk bed,
    2026-12-22): 5000 steps after tiling the exact skip rechecks 600-970 disks a step, 8000
    steps later 380-400; after 256 000 steps 15-32 (the settled 8192-disk bed: none), while
    14-40 disks a 4000 steps, most near a seam, still change supports: the paper's
    criterion (no change anywhere for 10 000 steps) is not met by then, so the bed is run
    for a fixed time instead of :meth:`~granarch.Simulation.settle`.
    """
    CACHE.mkdir(exist_ok=True)
    f = CACHE / f"bed{base.n}x{k}-seed{seed}-relax{RELAX_STEPS}-{ga.__version__}.pkl"
    if f.exists():
        return Simulation.from_state(pickle.loads(f.read_bytes()))
    t = time.perf_counter()
    sim = tiled(base, k)
    sim.threads = 2
    sim.run(RELAX_STEPS)
    sim.threads = 1
    numba.set_num_threads(1)  # the run set two; everything else here is timed on one
    print(f"{k} copies of the {base.n}-disk bed relaxed {RELAX_STEPS} steps: "
          f"{time.perf_counter() - t:.0f} s wall (two threads)", flush=True)
    f.write_bytes(pickle.dumps(sim.state_dict()))
    return sim


def round_rates(sim: Simulation, steps: int, variants, repeat: int = 1,
                min_seconds: float = 0.0, first: int = 0) -> np.ndarray:
    """Particle-steps per second of ``steps`` steps (one call of the time loop) for each
    variant ``(track, threads, every_step)`` in each round from the same state, shape
    ``(rounds, len(variants))``: at least ``repeat`` rounds, and more until ``min_seconds``
    have passed (a run of the 512-disk bed takes a tenth of a second, where one hiccup of
    the machine is tens of per cent). Each round runs every variant in turn, in reverse
    order every other round (counted from ``first``), so that a ratio within a round
    compares runs a moment apart (the machine's speed drifts by tens of per cent from one
    minute to the next). ``every_step``: the full support rules on every disk every step."""
    rows = []
    t_end = time.perf_counter() + min_seconds
    r = first
    while len(rows) < repeat or time.perf_counter() < t_end:
        row = np.zeros(len(variants))
        order = list(enumerate(variants))
        for k, (track, threads, every_step) in order if r % 2 == 0 else order[::-1]:
            s = sim.copy()
            s.track_supports = track
            s.threads = threads
            with kernel.exact_every_step() if every_step else contextlib.nullcontext():
                s.run(200)  # compile / warm up
                t = time.perf_counter()
                s.run(steps)
                row[k] = sim.n * steps / (time.perf_counter() - t)
        rows.append(row)
        r += 1
    return np.array(rows)


def round_costs(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """The cost ``num / den - 1`` of each round, from its two rates (or walls) a moment
    apart."""
    return np.asarray(num) / np.asarray(den) - 1.0


def paired_cost(num: np.ndarray, den: np.ndarray) -> tuple[float, float, float]:
    """Median and quartiles over the rounds of :func:`round_costs`: robust where the best
    of each variant is not (a slow spell during every run of one variant makes the bests
    disagree by more than the cost measured)."""
    q1, med, q3 = np.quantile(round_costs(num, den), [0.25, 0.5, 0.75])
    return float(med), float(q1), float(q3)


def median_interval(values: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Distribution-free confidence interval of the median of ``values`` (independent
    rounds), from :func:`scipy.stats.quantile_test`: the order statistics ``x_(k)`` and
    ``x_(n+1-k)`` with the largest ``k`` such that ``P(B < k) <= (1 - level) / 2`` for
    ``B ~ Binomial(n, 1/2)``, which cover the median with probability at least ``level``
    whatever the distribution. ``(nan, nan)`` when ``n`` is too small for ``level`` (fewer
    than 6 rounds for 95 %)."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    ci = scipy.stats.quantile_test(np.asarray(values, dtype=float), q=0.0,
                                   p=0.5).confidence_interval(level)
    return float(ci.low), float(ci.high)


def _pair_worker(path: str, steps: int) -> None:
    """Worker of :func:`pair_processes`: load the bed pickled at ``path``, warm up both
    variants, then for each line ``track`` on stdin run ``steps`` steps from the same state
    and print the wall seconds."""
    numba.set_num_threads(1)
    with open(path, "rb") as f:
        base = Simulation.from_state(pickle.load(f))
    for track in (0, 1):
        warm = base.copy()
        warm.track_supports = bool(track)
        warm.run(200)
    print("ready", flush=True)
    for line in sys.stdin:
        s = base.copy()
        s.track_supports = bool(int(line))
        s.run(200)
        t = time.perf_counter()
        s.run(steps)
        print(time.perf_counter() - t, flush=True)


@contextlib.contextmanager
def pair_processes(half: Simulation, steps: int):
    """Two worker processes, each with its own copy of ``half`` (half the bed) on one
    thread. Yields ``pair_rates(track)``: ``steps`` steps from the same state in the first
    process alone, then in both side by side, nothing shared and nothing to wait for; returns
    the particle-steps per second of the one alone and of the two together (the most two
    cores give this bed on this machine, the ceiling of a two-thread run)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "half.pkl")
        with open(path, "wb") as f:
            pickle.dump(half.state_dict(), f)
        cmd = [sys.executable, __file__, "--pair-worker", path, str(steps)]
        procs = [subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                 for _ in range(2)]
        try:
            for w in procs:
                if w.stdout.readline().strip() != "ready":
                    raise RuntimeError("a pair worker failed to start")

            def walls(ws, track):
                for w in ws:
                    w.stdin.write(f"{int(track)}\n")
                    w.stdin.flush()
                out = [w.stdout.readline().strip() for w in ws]
                if not all(out):
                    raise RuntimeError("a pair worker died (its error is printed above)")
                return [float(x) for x in out]

            def pair_rates(track: bool) -> tuple[float, float]:
                alone = half.n * steps / walls(procs[:1], track)[0]
                together = sum(half.n * steps / t for t in walls(procs, track))
                return alone, together

            yield pair_rates
        finally:
            for w in procs:
                w.stdin.close()
                w.wait()


def thread_rates(sim: Simulation, half: Simulation | None, steps: int, repeat: int,
                 min_seconds: float = 0.0) -> dict[str, np.ndarray]:
    """Particle-steps per second of ``sim`` on one and two threads, untracked (``u1``,
    ``u2``) and tracked (``t1``, ``t2``), and (with ``half``, half the bed) of
    :func:`pair_processes`: one process alone and two together (``pu1``, ``pu2``, ``pt1``,
    ``pt2``), one value per round. In each round every variant runs in turn, so that the
    two-thread speed-up and its ceiling of one round come from the same minute; at least
    ``repeat`` rounds, and more until ``min_seconds`` have passed (two threads share the
    machine's memory and its other guests: the speed-up of one round ranges over
    1.4-2.4x on the AMD EPYC of docs/performance.md, so three rounds do not pin its
    median)."""
    out: dict[str, list[float]] = {}
    variants = [(False, 1, False), (False, 2, False), (True, 1, False), (True, 2, False)]
    t_end = time.perf_counter() + min_seconds
    with pair_processes(half, steps) if half is not None else contextlib.nullcontext() as pair:
        rnd = 0
        while rnd < repeat or time.perf_counter() < t_end:
            row = round_rates(sim, steps, variants, 1, first=rnd)[0]
            rnd += 1
            for key, rate in zip(("u1", "u2", "t1", "t2"), row, strict=True):
                out.setdefault(key, []).append(float(rate))
            if pair is not None:
                for track, tag in ((False, "u"), (True, "t")):
                    alone, together = pair(track)
                    out.setdefault(f"p{tag}1", []).append(alone)
                    out.setdefault(f"p{tag}2", []).append(together)
    return {k: np.array(v) for k, v in out.items()}


def deposition_walls(repeat: int) -> tuple[int, np.ndarray, np.ndarray]:
    """The paper's deposition (512 disks, seed 1) with tracking, with the full rules every
    step and untracked, timed chunk by chunk with the three variants side by side.

    The steps to rest come from one tracked ``settle`` first (not timed). Then, in each of
    ``repeat`` rounds, three copies of the initial state run those steps in the protocol's
    chunks of 20 000 (one call of the time loop each, as ``settle`` makes them), the three
    variants in turn chunk by chunk (the order reversed every other chunk), so that each
    chunk of the three is timed within a second. The run is deterministic: a chunk is the
    same work in every round. Returns the steps, the wall seconds of each variant (tracked,
    every step, untracked), the sum over the chunks of their fastest round, and the wall
    seconds of each round, shape ``(repeat, 3)``.
    """
    nsteps = ga.random_initial(512, 13.91, 100.0, seed=1).settle(500.0, chunk=20_000).steps
    chunks = [min(20_000, nsteps - c) for c in range(0, nsteps, 20_000)]
    times = np.zeros((repeat, 3, len(chunks)))
    for r in range(repeat):
        sims = [ga.random_initial(512, 13.91, 100.0, seed=1) for _ in range(3)]
        sims[2].track_supports = False
        for c, m in enumerate(chunks):
            for k in (0, 1, 2) if (r + c) % 2 == 0 else (2, 1, 0):
                with kernel.exact_every_step() if k == 1 else contextlib.nullcontext():
                    t = time.perf_counter()
                    sims[k].run(m)
                    times[r, k, c] = time.perf_counter() - t
    return nsteps, times.min(axis=0).sum(axis=1), times.sum(axis=2)


def lammps_wall(sim: Simulation, warm: str, timed: str, threads: int = 1,
                skin: float | None = None, warmup: bool = True) -> float | None:
    """Wall seconds LAMMPS takes for the input lines ``timed`` (after the lines ``warm``) on
    the bed of ``sim``, from its positions, velocities and spins (contact history starts at
    zero): the time of a run of both minus that of ``warm`` followed by ``run 0``. ``skin``
    [d] of its neighbour list: by default the skin of granarch's list in hand, so both
    engines list the same pairs. ``warmup``: run everything once before the timed runs. None
    when ``lmp`` is not on the PATH or fails."""
    skin = sim.list_skin if skin is None else skin
    lmp = shutil.which("lmp") or shutil.which("lmp_serial")
    if lmp is None:
        return None
    p = sim.params
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "bed.data"
        n = sim.n
        ytop = float(sim.positions[:, 1].max()) + 50  # room for a tapped bed in flight
        lines = ["granarch bed", "", f"{n} atoms", "1 atom types", "",
                 f"0 {sim.box.width} xlo xhi", f"-1 {ytop} ylo yhi", "-0.5 0.5 zlo zhi", "",
                 "Atoms # sphere", ""]
        for i, ((x, y), r, m) in enumerate(zip(sim.positions, sim.radii, sim.masses,
                                             strict=True)):
            # atom_style sphere: id type diameter density x y z; 2D disk: mass = density*pi r^2
            dens = m / (np.pi * r * r)
            lines.append(f"{i + 1} 1 {2 * r} {dens} {float(x)!r} {float(y)!r} 0")
        lines += ["", "Velocities", ""]
        for i, ((vx, vy), w) in enumerate(zip(sim.velocities, sim.omega, strict=True)):
            lines.append(f"{i + 1} {float(vx)!r} {float(vy)!r} 0 0 0 {float(w)!r}")
        data.write_text("\n".join(lines) + "\n")
        inp = Path(tmp) / "in.bench"
        kn, ks = p.kn, p.ks
        head = f"""
units lj
dimension 2
atom_style sphere
boundary f f p
comm_modify vel yes
read_data {data}
pair_style gran/hooke/history {kn} {ks} {2 * p.gamma_n} {2 * p.gamma_s} {p.mu} 1
pair_coeff * *
neighbor {skin} bin
neigh_modify delay 0 every 1 check yes
fix 1 all nve/sphere disc
fix 2 all gravity 1.0 vector 0 -1 0
fix 3 all enforce2d
fix w1 all wall/gran hooke/history {kn} {ks} {p.gamma_n} {p.gamma_s} {p.mu} 1 &
    xplane 0 {sim.box.width}
timestep {sim.dt}
thermo 0
"""
        # the base: {wall} in the lines is replaced by its wall/gran arguments
        wall = f"wall/gran hooke/history {kn} {ks} {p.gamma_n} {p.gamma_s} {p.mu} 1"
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        cmd = ([lmp, "-in", str(inp), "-log", "none", "-screen", "none"]
               + (["-sf", "omp", "-pk", "omp", str(threads)] if threads > 1 else []))

        def wall_time(body: str) -> float | None:
            inp.write_text(head + body.replace("{wall}", wall) + "\n")
            t = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp)
            if out.returncode != 0:
                print("LAMMPS failed:", out.stderr[-500:], out.stdout[-500:], file=sys.stderr)
                return None
            return time.perf_counter() - t

        if warmup and wall_time(warm + "\n" + timed) is None:  # warms the file caches
            return None
        startup = wall_time(warm + "\nrun 0")
        total = wall_time(warm + "\n" + timed)
        if startup is None or total is None:
            return None
        return max(total - startup, 1e-9)


def lammps_rate(sim: Simulation, steps: int, threads: int = 1,
                skin: float | None = None) -> float | None:
    """LAMMPS particle-steps per second on the same bed (base at rest), see
    :func:`lammps_wall`."""
    warm = "fix w2 all {wall} yplane 0 NULL\nrun 500"
    wall = lammps_wall(sim, warm, f"run {steps}", threads, skin)
    return None if wall is None else sim.n * steps / wall


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--pair-worker"]:  # a process of pair_processes
        _pair_worker(argv[1], int(argv[2]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 131072-disk bed")
    ap.add_argument("--sizes", type=int, nargs="+", choices=(512, 8192, 131072),
                    help="settled beds to time (default: all; --quick: 512 8192)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="rounds at least (each rate: the best of the rounds)")
    ap.add_argument("--no-lammps", action="store_true", help="do not run LAMMPS")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be at least 1, got {args.repeat}")
    numba.set_num_threads(1)
    # 512 and 8192: deposited beds; 131072: 16 copies of the deposited 8192 bed, relaxed
    # (depositing it would take hours; only the seams re-settle)
    chosen = args.sizes or ([512, 8192] if args.quick else [512, 8192, 131072])
    sizes = [{512: (512, 1), 8192: (8192, 1), 131072: (8192, 16)}[n] for n in sorted(chosen)]
    rep = args.repeat
    print(f"{'bed':>24} {'granarch':>10} {'+tracking':>10} {'cost':>6} {'every step':>10} "
          f"{'cost':>6} {'LAMMPS':>9} {'ratio':>6} {'tracked':>7}")
    # the paper's deposition (random initial state to rest), compiled beforehand
    ga.deposit(32, 5.0, seed=0, height=20)
    with kernel.exact_every_step():
        ga.deposit(32, 5.0, seed=0, height=20)
    warm = ga.random_initial(32, 5.0, 20.0, seed=0)
    warm.track_supports = False
    warm.run(1000)
    nsteps, (wall, wall_e, wall0), per_round = deposition_walls(max(rep, DEPOSITION_ROUNDS))
    med, q1, q3 = paired_cost(per_round[:, 0], per_round[:, 2])
    lo, hi = median_interval(round_costs(per_round[:, 0], per_round[:, 2]))
    print(f"{'deposition 512':>24} {512 * nsteps / wall0:10.3g} {512 * nsteps / wall:10.3g} "
          f"{wall / wall0 - 1:6.1%} {512 * nsteps / wall_e:10.3g} {wall_e / wall0 - 1:6.1%}"
          f"  ({nsteps} steps, {wall:.2f} s; every step {wall_e:.2f} s; cost by round, "
          f"{len(per_round)} rounds: median {med:.1%} (95 % interval {lo:.1%}-{hi:.1%}), "
          f"quartiles {q1:.1%}-{q3:.1%})", flush=True)
    threads_check = ceiling_half = None
    for n0, k in sizes:
        base = settled(n0)
        sim = base if k == 1 else settled_tiled(base, k)
        if (n0, k) == sizes[-1] and sim.n >= 8192:
            threads_check = sim
            ceiling_half = settled_tiled(base, k // 2) if k > 1 else None
        steps = max(MIN_STEPS, int(4e7 / sim.n / 8))
        # the tiled bed: a round takes 20 s, and its cost by round spans 20 points in five
        per_round = round_rates(sim, steps, [(False, 1, False), (True, 1, False),
                                             (True, 1, True)], rep,
                                min_seconds=20.0 if k == 1 else LARGE_BED_SECONDS)
        r0, r1, re = per_round.max(axis=0)
        med, q1, q3 = paired_cost(per_round[:, 0], per_round[:, 1])
        lr = None if args.no_lammps else lammps_rate(sim, steps)
        lstr = (f"{lr:9.3g} {r0 / lr:6.2f} {r1 / lr:7.2f}" if lr
                else f"{'n/a':>9} {'':>6} {'':>7}")
        print(f"{'settled ' + str(sim.n):>24} {r0:10.3g} {r1:10.3g} {r0 / r1 - 1:6.1%} "
              f"{re:10.3g} {r0 / re - 1:6.1%} {lstr}  ({len(per_round)} rounds, cost by "
              f"round: median {med:.1%}, quartiles {q1:.1%}-{q3:.1%})", flush=True)
    if threads_check is not None:
        steps = max(MIN_STEPS, int(4e7 / threads_check.n / 8))
        r = thread_rates(threads_check, ceiling_half, steps, rep, LARGE_BED_SECONDS)
        best = {k: float(v.max()) for k, v in r.items()}
        su, st = (float(np.median(r["u2"] / r["u1"])), float(np.median(r["t2"] / r["t1"])))
        sq1, sq3 = np.quantile(r["t2"] / r["t1"], [0.25, 0.75])
        med, q1, q3 = paired_cost(r["u2"], r["t2"])
        print(f"{'settled ' + str(threads_check.n) + ', 2 threads':>24} {best['u2']:10.3g} "
              f"{best['t2']:10.3g} {best['u2'] / best['t2'] - 1:6.1%}  ({len(r['u1'])} rounds; "
              f"speed-up by round: median {su:.2f}x, tracking {st:.2f}x, quartiles "
              f"{sq1:.2f}-{sq3:.2f}x; of the bests {best['u2'] / best['u1']:.2f}x, "
              f"{best['t2'] / best['t1']:.2f}x; cost by round: median {med:.1%}, quartiles "
              f"{q1:.1%}-{q3:.1%})", flush=True)
        if "pu1" in r:
            cu = float(np.median(r["pu2"] / r["pu1"]))
            ct = float(np.median(r["pt2"] / r["pt1"]))
            share_u = float(np.median(r["u2"] / r["u1"] / (r["pu2"] / r["pu1"])))
            share_t = float(np.median(r["t2"] / r["t1"] / (r["pt2"] / r["pt1"])))
            print(f"{'2 processes, half each':>24} {best['pu2']:10.3g} {best['pt2']:10.3g}  "
                  f"together over one alone by round: median {cu:.2f}x, tracking {ct:.2f}x: "
                  f"the ceiling of two threads here; the threads reach {share_u:.0%} of it "
                  f"({share_t:.0%} tracking)")
    print(f"particle-steps per second, one core unless said (the best of the rounds, {rep} at "
          "least); cost = of "
          "support tracking over the untracked step, from the bests; cost by round = the "
          "same ratio in each round (the runs a moment apart), its median and quartiles; every "
          "step = tracking with the full rules on every disk every step "
          "(kernel.exact_every_step); ratio = granarch / LAMMPS untracked, tracked = with "
          "tracking")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
