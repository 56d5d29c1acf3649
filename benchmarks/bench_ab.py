"""A/B benchmark: this working tree against a git revision, interleaved chunk by chunk.

The project's machines change speed by up to 1.8x from one minute to the next
(``docs/performance.md``), so two benchmark runs one after the other can differ by more than
the change being measured. Here two worker processes, one importing this tree's ``src`` and
one a copy of ``src`` at ``--rev`` (each with its own kernel cache), run the same phase side
by side: every chunk of steps runs in A, then in B (the order alternating), with and
without support tracking, so both see the same machine at nearly the same moment. The
printed ratios come from one run.

Phases (the paper's 512-disk bed, one core):

- ``rest``: the deposited bed at rest, the best of the chunks [µs per step];
- ``deposition``: the paper's deposition from ``random_initial(seed=1)``, 272 015 steps;
- ``tap``: the lift of a tap at Γ = 4.99 and the steps to rest after it.

Usage::

    python benchmarks/bench_ab.py --rev HEAD          # uncommitted changes against HEAD
    python benchmarks/bench_ab.py --rev 34598cd --phases rest tap
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PHASES = ("rest", "deposition", "tap")
DEPOSITION_STEPS = 272_015  # the paper's deposition of seed 1 (docs/performance.md)


def worker() -> None:
    """Answer one JSON command per line on stdin: ``setup`` a phase, ``run`` a chunk."""
    import numba

    import granarch as ga

    numba.set_num_threads(1)
    ga.deposit(32, 5.0, seed=0, height=20)  # compile before any timing
    sims: dict = {}
    for line in sys.stdin:
        cmd = json.loads(line)
        out: dict = {}
        if cmd["op"] == "setup":
            if cmd["phase"] == "deposition":
                sims = {tr: ga.random_initial(512, 13.91, 100.0, seed=1) for tr in (1, 0)}
            else:
                bed = ga.deposit(512, 13.91, seed=1)
                if cmd["phase"] == "tap":
                    rep = bed.copy().tap(4.99)
                    out["settle_steps"] = rep.settle.steps
                    bed.lift(4.99)
                sims = {tr: bed.copy() for tr in (1, 0)}
            for tr, s in sims.items():
                s.track_supports = bool(tr)
        elif cmd["op"] == "run":
            for tr, s in sims.items():
                t = time.perf_counter()
                s.run(cmd["steps"])
                out[str(tr)] = time.perf_counter() - t
        print(json.dumps(out), flush=True)


def start(src: Path, cache: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(src), GRANARCH_CACHE_DIR=str(cache))
    return subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env, cwd=src.parent)


def ask(w: subprocess.Popen, **cmd) -> dict:
    w.stdin.write(json.dumps(cmd) + "\n")
    w.stdin.flush()
    line = w.stdout.readline()
    if not line:
        raise RuntimeError(f"a worker stopped (exit code {w.wait()})")
    return json.loads(line)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD", help="git revision to compare against")
    ap.add_argument("--phases", nargs="+", choices=PHASES, default=list(PHASES))
    ap.add_argument("--chunk", type=int, default=4000, help="steps per chunk (>= 1)")
    ap.add_argument("--rest-chunks", type=int, default=30, help="chunks of the rest phase")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker()
        return 0
    if args.chunk < 1 or args.rest_chunks < 1:
        ap.error("--chunk and --rest-chunks must be at least 1")
    with tempfile.TemporaryDirectory(prefix="bench-ab-") as tmp:
        tmp = Path(tmp)
        try:
            blob = subprocess.run(["git", "archive", args.rev, "src"], cwd=ROOT, check=True,
                                  capture_output=True).stdout
        except subprocess.CalledProcessError as exc:
            ap.error(f"--rev {args.rev!r}: {exc.stderr.decode().strip()}")
        (tmp / "rev.tar").write_bytes(blob)
        with tarfile.open(tmp / "rev.tar") as tf:
            tf.extractall(tmp / "rev", filter="data")
        names = ("tree", args.rev)
        workers = [start(ROOT / "src", tmp / "cache-tree"), start(tmp / "rev" / "src",
                                                                 tmp / "cache-rev")]
        try:
            print(f"A = this tree, B = {args.rev}; one core each, chunks interleaved")
            print(f"{'phase':>12} {'':>10} {'tracked':>10} {'untracked':>10} {'cost':>7}")
            for phase in args.phases:
                setup = [ask(w, op="setup", phase=phase) for w in workers]
                if phase == "rest":
                    chunks = [args.chunk] * args.rest_chunks
                else:
                    total = (DEPOSITION_STEPS if phase == "deposition"
                             else setup[0]["settle_steps"])
                    chunks = [args.chunk] * (total // args.chunk) + [total % args.chunk]
                times = [{"1": [], "0": []} for _ in workers]
                for k, steps in enumerate(c for c in chunks if c > 0):
                    order = (0, 1) if k % 2 == 0 else (1, 0)
                    for wi in order:
                        res = ask(workers[wi], op="run", steps=steps)
                        for tr in ("1", "0"):
                            times[wi][tr].append(res[tr] / steps)
                for wi, name in enumerate(names):
                    t = times[wi]
                    if phase == "rest":  # the best chunk [µs per step]
                        a, b, unit = min(t["1"]) * 1e6, min(t["0"]) * 1e6, "µs/step"
                    else:  # the whole phase [s]
                        w = [c for c in chunks if c > 0]
                        a = sum(x * s for x, s in zip(t["1"], w, strict=True))
                        b = sum(x * s for x, s in zip(t["0"], w, strict=True))
                        unit = "s"
                    print(f"{phase:>12} {name:>10} {a:10.3f} {b:10.3f} {a / b - 1:7.1%}  {unit}",
                          flush=True)
        finally:
            for w in workers:
                w.stdin.close()
                w.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
