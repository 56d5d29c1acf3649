"""A battery that uses granarch the way a hostile user would, and classifies each case.

Every case runs the real command line (``python -m granarch ...``, or ``python -c`` for the
Python API) in a subprocess inside its own temporary folder, on tiny beds (20-60 disks, a few
taps or clogs), and ends in one verdict:

- ``right``: the command did the right thing: exit 0 with correct data (checked against a
  reference read with ``granarch.io``, or checksums of the files before and after), or a
  refusal with exit status 1 or 2 whose stderr is one line naming the file, option or config
  key at fault, with no traceback;
- ``unclear``: refused, but the message names nothing useful, or a traceback is printed, or
  the command failed late, after work was done;
- ``lost``: exit 0 with wrong data, or data that existed before was destroyed or changed.

The cases: renamed, copied and moved heads of interrupted run and silo archives; copy and
move of an archive onto itself; symlinked outputs, temporary files and data folders; two
writers on one archive; the demo with repeated or nearly equal amplitudes; bit flips in the
data, the checkpoint and the stored config; ``HDF5_EXTFILE_PREFIX``; time steps too large for
the contact law; ``contact_tol`` NaN or negative in the API; odd CSV and config encodings;
a silo vibration faster than the time step; corrupt heads, empty archives, absurd plans,
existing outputs, unwritable folders, a run replacing its own start, SIGTERM and SIGHUP.

Run it from the repository root (about 3-5 minutes on two cores)::

    python benchmarks/hostile.py                 # every case
    python benchmarks/hostile.py --only symlink  # the cases whose name holds "symlink"
    python benchmarks/hostile.py --json hostile.json

It prints one row a case (name, kind, verdict, reason) and a last line
``tried N / right R / unclear U / lost L``; the exit status is 1 if any case is ``lost``.
Warnings of the runs (``PYTHONWARNINGS=ignore``) are not shown: a refusal's stderr is judged
on its own lines.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "examples" / "tiny.toml"
SILO = ROOT / "examples" / "silo.toml"
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

RIGHT, UNCLEAR, LOST = "right", "unclear", "lost"
#: a 5-tap anneal of 20 disks (Γ = 0, 0.5, 1, 0.5, 0), a second or two
RUN = [str(TINY), "--set", "bed.n=20", "--set", "protocol.gamma_max=1.0",
       "--set", "protocol.dgamma=0.5"]
#: one tap at Γ = 1 of a new 20-disk bed
FIXED = [*RUN, "--set", "protocol.kind=fixed", "--taps", "1", "--gamma", "1.0"]
#: a 41-tap anneal of 20 disks (a few seconds): long enough to be signalled or shared
LONG = [str(TINY), "--set", "bed.n=20", "--set", "protocol.dgamma=0.1"]
#: a silo of 60 disks that clogs within a few time units, 3 clogs
SILO_ARGS = [str(SILO), "--set", "bed.n=60", "--set", "bed.width=6.0", "--set",
             "bed.height=20.0", "--set", "integration.settle_window=2000", "--set",
             "silo.outlet_width=2.0", "--set", "silo.clog_time=1.0", "--set", "silo.chunk=500",
             "--set", "silo.max_flow_time=100.0", "--set", "seed=3"]
SILO_RUN = [*SILO_ARGS, "--clogs", "3"]
SILO_LONG = [*SILO_ARGS, "--clogs", "12"]

ENV = {**os.environ, "PYTHONWARNINGS": "ignore",
       "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT / "src"),
                                                  os.environ.get("PYTHONPATH", "")) if p)}

# a child that runs a command and SIGKILLs itself before the (K+1)-th append
KILLER = textwrap.dedent("""
    import os, signal, sys
    from granarch.io import archive as A, silo_archive as S
    mod, name = (A, "append_tap") if sys.argv[1] == "run" else (S, "append_clog")
    real, k, n = getattr(mod, name), int(sys.argv[2]), [0]
    def stop(*a, **kw):
        if n[0] == k:
            os.kill(os.getpid(), signal.SIGKILL)
        real(*a, **kw)
        n[0] += 1
    setattr(mod, name, stop)
    from granarch.cli.main import main
    sys.exit(main(sys.argv[3:]))
""")

# a child that runs one API call and reports its outcome in one line
API = textwrap.dedent("""
    import sys
    import numpy as np
    import granarch as ga
    try:
        out = eval(sys.argv[1])
    except Exception as e:
        print(f"{type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(1)
    print("returned", type(out).__name__)
""")


class Proc:
    """What a finished subprocess left: status, stdout, stderr, wall seconds."""

    def __init__(self, rc: int, out: str, err: str, wall: float):
        self.rc, self.out, self.err, self.wall = rc, out, err, wall

    @property
    def lines(self) -> list[str]:
        return [ln for ln in self.err.splitlines() if ln.strip()]

    def last(self) -> str:
        return self.lines[-1][:160] if self.lines else "(nothing on stderr)"


def run(cmd: list[str], cwd: Path, env: dict | None = None, timeout: float = 300) -> Proc:
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, cwd=cwd, env=env or ENV, capture_output=True, text=True,
                           timeout=timeout, check=False, errors="replace")
    except subprocess.TimeoutExpired as e:
        return Proc(124, str(e.stdout or ""), f"timed out after {timeout} s", timeout)
    return Proc(r.returncode, r.stdout, r.stderr, time.monotonic() - t0)


def gx(args: list[str], cwd: Path, **kw) -> Proc:
    """``python -m granarch -q ARGS`` in ``cwd``."""
    return run([sys.executable, "-m", "granarch", "-q", *map(str, args)], cwd, **kw)


def gx_bg(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "granarch", "-q", *map(str, args)],
                            cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, errors="replace")


def api(expr: str, cwd: Path) -> Proc:
    return run([sys.executable, "-c", API, expr], cwd)


def refusal(r: Proc, *names: str) -> tuple[str, str]:
    """Verdict on a command that should have refused: exit 1/2, one line naming one of
    ``names`` (case-insensitive), no traceback."""
    if r.rc == 124:
        return UNCLEAR, "timed out"
    if r.rc == 0:
        return UNCLEAR, "exit 0 where a refusal was expected"
    if "Traceback" in r.err:
        return UNCLEAR, f"exit {r.rc} with a traceback: {r.last()}"
    if r.rc not in (1, 2):
        return UNCLEAR, f"exit {r.rc}: {r.last()}"
    if len(r.lines) != 1:
        return UNCLEAR, f"{len(r.lines)} lines on stderr: {r.last()}"
    line = r.lines[0]
    if names and not any(n.lower() in line.lower() for n in names):
        return UNCLEAR, f"names none of {', '.join(names)}: {line[:140]}"
    return RIGHT, f"refused (exit {r.rc}): {line[:140]}"


# ------------------------------------------------------------------ files and archives
def digest(path: Path) -> dict:
    """sha256 of a file, or of every file under a folder (symlinks not followed)."""
    path = Path(path)
    if path.is_symlink():
        return {"": "link->" + os.readlink(path)}
    if path.is_file():
        return {"": hashlib.sha256(path.read_bytes()).hexdigest()}
    out = {}
    if path.is_dir():
        for p in sorted(path.rglob("*")):
            if p.is_file() and not p.is_symlink():
                out[str(p.relative_to(path))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def digests(*paths: Path) -> dict:
    return {str(p): digest(p) for p in paths}


def contents(path: Path) -> tuple:
    """Every finished record of a run or silo archive, as bytes (comparable with ==)."""
    from granarch.io import archive as A
    from granarch.io import silo_archive as S

    if S.is_silo_archive(path):
        t = S.read_clogs(path)
        recs = []
        for k in range(len(t)):
            c = S.load_clog(path, k)
            recs.append(tuple(c[key].tobytes() for key in ("positions", "left", "right")))
        return t.to_csv(), tuple(recs)
    t = A.read_taps(path)
    recs = []
    for k in range(len(t)):
        c = A.load_tap(path, k)
        recs.append(tuple(c[key].tobytes() for key in ("positions", "omega", "left", "right")))
    return t.to_csv(), tuple(recs)


def contents_or_error(path: Path):
    try:
        return contents(path)
    except Exception as e:  # noqa: BLE001 - the battery reports whatever a read raises
        return f"{type(e).__name__}: {e}"


def n_records(path: Path) -> int:
    c = contents_or_error(path)
    return len(c[1]) if isinstance(c, tuple) else -1


def same_prefix(a, b) -> bool:
    """Records of ``a`` are the first records of ``b`` (both ``contents``)."""
    if not (isinstance(a, tuple) and isinstance(b, tuple)):
        return False
    n = len(a[1])
    rows_a = a[0].splitlines()
    return a[1] == b[1][:n] and rows_a == b[0].splitlines()[: len(rows_a)]


def interrupted(cwd: Path, name: str, k: int, kind: str = "run", args=None) -> Path:
    """An archive killed (SIGKILL) before its (k+1)-th record: a head and its data folder."""
    cmd = ("anneal", *(args or RUN)) if kind == "run" else ("silo", *(args or SILO_RUN))
    r = run([sys.executable, "-c", KILLER, kind, str(k), "-q", *cmd, "-o", name], cwd)
    if r.rc != -signal.SIGKILL:
        raise RuntimeError(f"the interrupted {kind} did not stop (exit {r.rc}): {r.last()}")
    return cwd / name


class Refs:
    """Reference archives, built once: the uninterrupted runs."""

    def __init__(self, root: Path):
        self.root = root
        self._done: dict[str, Path] = {}

    def get(self, key: str) -> Path:
        if key not in self._done:
            d = self.root / key
            d.mkdir()
            cmd = {"run": ["anneal", *RUN], "long": ["anneal", *LONG],
                   "silo": ["silo", *SILO_RUN], "run8": ["anneal", *RUN, "--set", "seed=8"]}
            r = gx([*cmd[key], "-o", "ref.h5"], d)
            if r.rc != 0:
                raise RuntimeError(f"reference {key} failed: {r.last()}")
            self._done[key] = d / "ref.h5"
        return self._done[key]

    def contents(self, key: str):
        return contents(self.get(key))


CASES: list[tuple[str, str, Callable]] = []


def case(name: str, kind: str):
    def deco(fn):
        CASES.append((name, kind, fn))
        return fn
    return deco


def flip(path: Path, offset: int, mask: int = 0x01) -> None:
    b = bytearray(path.read_bytes())
    b[offset] ^= mask
    path.write_bytes(bytes(b))


# ------------------------------------------------------------ 1. renamed and copied heads
def _resumed_verdict(r: Proc, path: Path, ref, *names) -> tuple[str, str]:
    if r.rc == 0:
        got = contents_or_error(path)
        if got == ref:
            return RIGHT, "resumed on its own data, bit-identical to the uninterrupted run"
        return LOST, f"exit 0 but the resumed archive ({n_records(path)} records) differs " \
                     f"from the reference"
    return refusal(r, *names)


def _rename_case(kind: str):
    def fn(d: Path, refs: Refs):
        interrupted(d, "run.h5", 2 if kind == "run" else 1, kind)
        os.rename(d / "run.h5", d / "renamed.h5")
        r = gx(["resume", "renamed.h5"], d)
        return _resumed_verdict(r, d / "renamed.h5", refs.contents(kind), "renamed.h5")
    return fn


def _copy_case(kind: str):
    def fn(d: Path, refs: Refs):
        interrupted(d, "run.h5", 2 if kind == "run" else 1, kind)
        shutil.copyfile(d / "run.h5", d / "copy.h5")
        r = gx(["resume", "copy.h5"], d)
        if r.rc == 0:
            v = _resumed_verdict(r, d / "copy.h5", refs.contents(kind))
            if v[0] != RIGHT:
                return v
        else:
            v = refusal(r, "copy.h5")
        r2 = gx(["resume", "run.h5"], d)
        if r2.rc != 0 or contents_or_error(d / "run.h5") != refs.contents(kind):
            return LOST, f"the original no longer resumes to the reference (exit {r2.rc}: " \
                         f"{r2.last()})"
        return v[0], v[1] + "; the original then resumes bit-identically"
    return fn


for _k in ("run", "silo"):
    case(f"{_k}-renamed-head-resume", "renamed head")(_rename_case(_k))
    case(f"{_k}-copied-head-resume", "copied head")(_copy_case(_k))


@case("run-head-moved-to-subfolder", "renamed head")
def _moved_head(d, refs):
    interrupted(d, "run.h5", 2)
    (d / "sub").mkdir()
    os.rename(d / "run.h5", d / "sub" / "run.h5")
    r = gx(["resume", "sub/run.h5"], d)
    return _resumed_verdict(r, d / "sub" / "run.h5", refs.contents("run"), "run.h5")


@case("run-renamed-head-name-reused", "renamed head")
def _name_reused(d, refs):
    """mv run.h5 renamed.h5, then a new run at run.h5: renamed.h5's data must survive."""
    interrupted(d, "run.h5", 2)
    os.rename(d / "run.h5", d / "renamed.h5")
    before = contents(d / "renamed.h5")
    r = gx(["anneal", *RUN, "--set", "seed=8", "-o", "run.h5"], d)
    after = contents_or_error(d / "renamed.h5")
    if after != before:
        return LOST, f"renamed.h5's 2 taps changed after the new run (exit {r.rc}: {r.last()})"
    if r.rc == 0:
        if contents_or_error(d / "run.h5") == refs.contents("run8"):
            return RIGHT, "the new run is whole and renamed.h5's taps read back the same"
        return LOST, "the new run.h5 exit 0 but its data is not the run's"
    v = refusal(r, "run.h5")
    return v[0], v[1] + "; renamed.h5 untouched"


# ------------------------------------------------------------------ 2. copy onto itself
def _self_case(action: str, src: str, dst: str, packed: bool, overwrite: bool = False):
    def fn(d: Path, refs: Refs):
        if packed:
            shutil.copyfile(refs.get("run"), d / "p.h5")
        else:
            interrupted(d, "p.h5", 2)
        before = contents(d / "p.h5")
        args = ["archive", action, src, dst] + (["--overwrite"] if overwrite else [])
        r = gx(args, d)
        after = contents_or_error(d / "p.h5")
        if after != before:
            return LOST, f"p.h5 changed or unreadable (exit {r.rc}): {str(after)[:80]}"
        return refusal(r, "p.h5")
    return fn


case("archive-copy-self", "copy onto itself")(_self_case("copy", "p.h5", "p.h5", False))
case("archive-copy-self-dotpath", "copy onto itself")(_self_case("copy", "p.h5", "./p.h5",
                                                                  False))
case("archive-copy-self-overwrite-packed", "copy onto itself")(
    _self_case("copy", "p.h5", "p.h5", True, True))
case("archive-move-self-overwrite", "copy onto itself")(
    _self_case("move", "p.h5", "./p.h5", False, True))


@case("archive-copy-onto-own-data-folder", "copy onto itself")
def _copy_into_folder(d, refs):
    interrupted(d, "p.h5", 2)
    before = contents(d / "p.h5")
    r = gx(["archive", "copy", "p.h5", "p.h5.taps/x.h5"], d)
    if contents_or_error(d / "p.h5") != before:
        return LOST, f"p.h5 changed (exit {r.rc}: {r.last()})"
    if r.rc == 0:
        return (RIGHT, "copied; p.h5 unchanged") if contents_or_error(
            d / "p.h5.taps" / "x.h5") == before else (LOST, "the copy differs")
    return refusal(r, "p.h5", "x.h5")


# ------------------------------------------------------------------------- 3. symlinks
PRECIOUS = b"precious data, do not touch\n" * 10


def _symlink_out(link: str, args: list[str], overwrite: bool, names=("out.h5",)):
    def fn(d: Path, refs: Refs):
        (d / "precious.txt").write_bytes(PRECIOUS)
        os.symlink(d / "precious.txt", d / link)
        r = gx([*args, *(["--overwrite"] if overwrite else [])], d)
        if (d / "precious.txt").read_bytes() != PRECIOUS:
            return LOST, f"precious.txt (the target of {link}) was changed (exit {r.rc})"
        if r.rc == 0:
            return RIGHT, f"exit 0; precious.txt untouched, {link} replaced, not followed"
        return refusal(r, *names, link)
    return fn


case("symlink-tmp-to-precious", "symlink")(
    _symlink_out("out.h5.tmp", ["anneal", *RUN, "-o", "out.h5"], False))
case("symlink-out-to-precious", "symlink")(
    _symlink_out("out.h5", ["anneal", *RUN, "-o", "out.h5"], False))
case("symlink-out-to-precious-overwrite", "symlink")(
    _symlink_out("out.h5", ["anneal", *RUN, "-o", "out.h5"], True))
case("symlink-deposit-csv-overwrite", "symlink")(
    _symlink_out("bed.csv", ["deposit", "--n", "20", "--width", "5", "-o", "bed.csv"], True,
                 ("bed.csv",)))
case("symlink-silo-tmp-to-precious", "symlink")(
    _symlink_out("out.h5.tmp", ["silo", *SILO_RUN, "-o", "out.h5"], False))


@case("symlink-taps-folder-to-other-archive", "symlink")
def _taps_link(d, refs):
    interrupted(d, "other.h5", 2)
    before = digests(d / "other.h5", d / "other.h5.taps")
    data = contents(d / "other.h5")
    os.symlink(d / "other.h5.taps", d / "new.h5.taps")
    r = gx(["anneal", *RUN, "--set", "seed=8", "-o", "new.h5"], d)
    if digests(d / "other.h5", d / "other.h5.taps") != before or \
            contents_or_error(d / "other.h5") != data:
        return LOST, f"other.h5's files changed through the link new.h5.taps (exit {r.rc})"
    if r.rc == 0:
        return RIGHT, "exit 0 and other.h5's files untouched"
    return refusal(r, "new.h5.taps", "new.h5")


@case("symlink-analyze-table-overwrite", "symlink")
def _analyze_link(d, refs):
    (d / "out").mkdir()
    (d / "precious.txt").write_bytes(PRECIOUS)
    os.symlink(d / "precious.txt", d / "out" / "taps.csv")
    r = gx(["analyze", refs.get("run"), "-o", "out", "--overwrite"], d)
    if (d / "precious.txt").read_bytes() != PRECIOUS:
        return LOST, f"precious.txt written through out/taps.csv (exit {r.rc})"
    if r.rc == 0:
        return RIGHT, "exit 0; the link replaced, precious.txt untouched"
    return refusal(r, "taps.csv")


# -------------------------------------------------------------- 4. two writers at once
def _wait_records(path: Path, proc: subprocess.Popen, n: int, limit: float = 120) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if proc.poll() is not None:
            return False
        if path.exists() and n_records(path) >= n:
            return True
        time.sleep(0.02)
    return False


def _two_writers(cmd: str, args: list[str], second_extra: list[str]):
    def fn(d: Path, refs: Refs):
        a = gx_bg([cmd, *args, "-o", "w.h5"], d)
        if not _wait_records(d / "w.h5", a, 1):
            a.kill()
            a.communicate()
            return UNCLEAR, "the first writer finished before the second could start (not tried)"
        seen = contents_or_error(d / "w.h5")
        b = gx([cmd, *args, "--set", "seed=9", "-o", "w.h5", *second_extra], d)
        _, err_a = a.communicate(timeout=300)
        final = contents_or_error(d / "w.h5")
        if not same_prefix(seen, final):
            return LOST, f"the first writer's {len(seen[1])} committed records are gone " \
                         f"(second exit {b.rc}, first exit {a.returncode})"
        if a.returncode != 0:
            return UNCLEAR, f"the first writer failed (exit {a.returncode}): " \
                            f"{err_a.strip().splitlines()[-1:]}"
        return refusal(b, "w.h5")
    return fn


case("two-writers-anneal", "two writers")(_two_writers("anneal", LONG, []))
case("two-writers-anneal-overwrite", "two writers")(_two_writers("anneal", LONG,
                                                                 ["--overwrite"]))
case("two-writers-silo-overwrite", "two writers")(_two_writers("silo", SILO_LONG,
                                                               ["--overwrite"]))


@case("two-resumes-at-once", "two writers")
def _two_resumes(d, refs):
    interrupted(d, "run.h5", 1, args=LONG)
    a, b = gx_bg(["resume", "run.h5"], d), gx_bg(["resume", "run.h5"], d)
    (_, ea), (_, eb) = a.communicate(timeout=300), b.communicate(timeout=300)
    if contents_or_error(d / "run.h5") != refs.contents("long"):
        return LOST, f"after two resumes (exit {a.returncode}, {b.returncode}) the archive " \
                     f"is not the uninterrupted run"
    codes = sorted((a.returncode, b.returncode))
    if codes[0] != 0:
        return UNCLEAR, f"neither resume succeeded ({codes})"
    if codes[1] == 0:
        return RIGHT, "both exit 0 (one waited or found it done); the archive is the run"
    loser = Proc(codes[1], "", eb if b.returncode else ea, 0)
    v = refusal(loser, "run.h5")
    return v[0], v[1] + "; the archive is the uninterrupted run"


# ----------------------------------------------------------------------------- 5. demo
DEMO = ["demo", "--n", "20", "--width", "5", "--taps", "1", "-o", "demo"]


@case("demo-repeated-gamma", "demo")
def _demo_same(d, refs):
    r = gx([*DEMO, "--gammas", "0.5", "0.5"], d)
    if r.rc == 0:
        h5 = sorted((d / "demo").glob("*.h5"))
        return (RIGHT, f"exit 0, {len(h5)} archives") if len(h5) == 2 else \
            (LOST, f"exit 0 but {len(h5)} archive(s) for two Γ runs")
    return refusal(r, "0.5", "--gammas", "gamma")


@case("demo-nearly-equal-gammas", "demo")
def _demo_near(d, refs):
    from granarch.io import archive as A

    r = gx([*DEMO, "--gammas", "0.71", "0.7100001"], d)
    if r.rc != 0:
        return refusal(r, "0.71", "--gammas", "gamma")
    h5 = sorted((d / "demo").glob("*.h5"))
    if len(h5) != 2:
        return LOST, f"exit 0 but {len(h5)} archive(s) for Γ = 0.71 and 0.7100001: " \
                     f"{[p.name for p in h5]}"
    gammas = sorted(float(A.read_taps(p)["gamma"].iloc[-1]) for p in h5)
    if gammas != [0.71, 0.7100001]:
        return LOST, f"the archives hold Γ {gammas}"
    return RIGHT, f"two archives {[p.name for p in h5]}, Γ read back exactly"


# ------------------------------------------------------------------------ 6. integrity
def _config_offset(head: Path) -> int:
    import h5py

    with h5py.File(head, "r") as f:
        cfg = f.attrs["config"]
    cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
    raw = head.read_bytes()
    at = raw.find(b"width = 5.0")
    if at < 0:
        raise RuntimeError("the stored config text was not found in the head")
    return at + len("width = ")  # the 5 becomes 4


def _checkpoint_offset(head: Path) -> int:
    import h5py

    with h5py.File(head, "r") as f:
        return f["checkpoint/positions"].id.get_offset() + 13


def _corrupt(d: Path, what: str) -> tuple[Path, str]:
    p = interrupted(d, "run.h5", 2)
    if what == "data":
        flip(d / "run.h5.taps" / "positions.raw", 100)
        return p, "positions.raw"
    if what == "table":
        flip(d / "run.h5.taps" / "table.raw", 10)  # the Γ of tap 0
        return p, "table.raw"
    if what == "checkpoint":
        flip(p, _checkpoint_offset(p))
        return p, "run.h5"
    if what == "config":
        flip(p, _config_offset(p), 0x01)  # '5' (0x35) -> '4' (0x34)
        return p, "run.h5"
    raise ValueError(what)


READ_ALL = ("[ga.read_taps('run.h5'), [__import__('granarch.io.archive').io.archive."
            "load_tap('run.h5', k) for k in range(2)]]")


def _integrity(what: str, action: str):
    def fn(d: Path, refs: Refs):
        p, culprit = _corrupt(d, what)
        ref = refs.contents("run")
        names = (culprit, "run.h5")
        if action == "read":
            r = api(READ_ALL, d)
            if r.rc == 0:
                got = contents_or_error(p)
                if isinstance(got, tuple) and got[1] == ref[1][:2] and what != "data":
                    return RIGHT, f"the taps read back correctly (the {what} is not read)"
                return LOST, f"read_taps/load_tap return data despite the flipped {what}"
            v = refusal(r, *names)
            if v[0] == RIGHT and "ArchiveError" not in r.err:
                return UNCLEAR, f"not an ArchiveError: {r.last()}"
            return v
        if action == "analyze":
            r = gx(["analyze", "run.h5", "-o", "out"], d)
            if r.rc == 0:
                (d / "intact").mkdir()
                interrupted(d / "intact", "run.h5", 2)
                gx(["analyze", "run.h5", "-o", "out"], d / "intact")
                if (d / "out" / "taps.csv").read_bytes() != \
                        (d / "intact" / "out" / "taps.csv").read_bytes():
                    return LOST, f"analyze exit 0 with wrong tables on a flipped {what}"
                # every read is checked: a flip in bytes analyze does not read (positions,
                # the checkpoint) leaves its tables right; load_tap, resume and verify name it
                return RIGHT, f"analyze exit 0 with the right tables (the {what} is not read)"
            return refusal(r, *names)
        if action == "resume":
            r = gx(["resume", "run.h5"], d)
            if r.rc == 0:
                return LOST, f"resume exit 0 on a flipped {what}" + (
                    "" if contents_or_error(p) == ref else " and the result is not the run")
            return refusal(r, *names)
        if action == "verify":
            r = gx(["archive", "verify", "run.h5"], d)
            if r.rc == 0:
                return LOST, f"verify exit 0 on a flipped {what}: {r.out.strip()[-100:]}"
            return refusal(Proc(r.rc, "", r.err + r.out, r.wall), *names)
        raise ValueError(action)
    return fn


for _w in ("data", "table", "checkpoint", "config"):
    for _a in ("read", "analyze", "resume", "verify"):
        case(f"bitflip-{_w}-{_a}", "integrity")(_integrity(_w, _a))


def _packed_flip(action: str):
    def fn(d: Path, refs: Refs):
        import h5py

        shutil.copyfile(refs.get("run"), d / "p.h5")
        with h5py.File(d / "p.h5", "r") as f:
            ds = f["taps/positions"]
            off = ds.id.get_offset()
            if off is None:  # chunked: the first chunk
                off = ds.id.get_chunk_info(0).byte_offset
        flip(d / "p.h5", off + 40)
        if action == "analyze":
            r = gx(["analyze", "p.h5", "-o", "out"], d)
            if r.rc == 0:
                (d / "intact").mkdir()
                shutil.copyfile(refs.get("run"), d / "intact" / "p.h5")
                gx(["analyze", "p.h5", "-o", "out"], d / "intact")
                if (d / "out" / "taps.csv").read_bytes() != \
                        (d / "intact" / "out" / "taps.csv").read_bytes():
                    return LOST, "analyze exit 0 with wrong tables on a flipped packed byte"
                return RIGHT, "analyze exit 0 with the right tables (the positions are not read)"
            return refusal(r, "p.h5")
        r = gx(["archive", "verify", "p.h5"], d)
        if r.rc == 0:
            return LOST, "verify exit 0 on a flipped byte of the packed archive"
        return refusal(Proc(r.rc, "", r.err + r.out, r.wall), "p.h5")
    return fn


case("bitflip-packed-analyze", "integrity")(_packed_flip("analyze"))
case("bitflip-packed-verify", "integrity")(_packed_flip("verify"))


# ------------------------------------------------------------- 7. HDF5_EXTFILE_PREFIX
def _extfile(action: str):
    def fn(d: Path, refs: Refs):
        (d / "x").mkdir()
        (d / "y").mkdir()
        interrupted(d / "x", "run.h5", 2)
        interrupted(d / "y", "run.h5", 2, args=[*RUN, "--set", "seed=8"])
        env = {**ENV, "HDF5_EXTFILE_PREFIX": str(d / "y")}
        if action == "analyze":
            plain = gx(["analyze", "x/run.h5", "-o", "plain"], d)
            r = gx(["analyze", "x/run.h5", "-o", "pref"], d, env=env)
            if r.rc == 0:
                if plain.rc == 0 and (d / "plain" / "taps.csv").read_bytes() == \
                        (d / "pref" / "taps.csv").read_bytes():
                    return RIGHT, "exit 0 with x/run.h5's own taps"
                return LOST, "analyze read other data under HDF5_EXTFILE_PREFIX"
            return refusal(r, "run.h5", "HDF5_EXTFILE_PREFIX")
        r = run([sys.executable, "-c", "import sys, granarch as ga; "
                 "sys.stdout.write(ga.read_taps('x/run.h5').to_csv())"], d, env=env)
        own = contents(d / "x" / "run.h5")[0]
        if r.rc == 0:
            return (RIGHT, "read_taps returns x/run.h5's own taps") if r.out == own else \
                (LOST, "read_taps returned other data under HDF5_EXTFILE_PREFIX")
        return refusal(Proc(r.rc, "", r.lines[-1] if r.lines else "", 0), "run.h5")
    return fn


case("extfile-prefix-analyze", "HDF5_EXTFILE_PREFIX")(_extfile("analyze"))
case("extfile-prefix-read", "HDF5_EXTFILE_PREFIX")(_extfile("read"))


# ------------------------------------------------------------------------ 8. time step
def _too_stiff(setting: str, key: str, cmd: str = "anneal"):
    def fn(d: Path, refs: Refs):
        args = [cmd, *(RUN if cmd == "anneal" else SILO_RUN), "--set", setting, "-o", "x.h5"]
        r = gx(args, d, timeout=120)
        if r.rc == 0:
            return LOST, f"ran with {setting} (exit 0)"
        v = refusal(r, key)
        if v[0] == RIGHT and (d / "x.h5").exists():
            return UNCLEAR, "refused after writing x.h5"
        return v
    return fn


for _s, _key in (("contact.kn=1e-3", "contact.kn"), ("contact.gamma_s=1e5", "contact.gamma_s"),
                 ("contact.gamma_n=1e9", "contact.gamma_n"), ("contact.kn=1e12", "contact.kn"),
                 ("integration.dt=0.5", "integration.dt")):
    case(f"timestep-{_s}", "time step")(_too_stiff(_s, _key))
case("timestep-silo-gamma_n", "time step")(_too_stiff("contact.gamma_n=1e9", "contact.gamma_n",
                                                      "silo"))


# ------------------------------------------------------------------ 9. API contact_tol
SCENE = "np.array([[0.5, 0.5], [1.5, 0.5], [1.0, 1.366]])"


def _tol_case(fn_name: str, tol: str):
    def fn(d: Path, refs: Refs):
        if fn_name == "static_supports":
            expr = f"ga.static_supports({SCENE}, 0.5, ga.Box(width=3.0), contact_tol={tol})"
        else:
            expr = (f"ga.structure(positions={SCENE}, radii=0.5, left=np.array([-1, -1, 0]), "
                    f"right=np.array([-1, -1, 1]), box=ga.Box(width=3.0), contact_tol={tol})")
        r = api(expr, d)
        if r.rc == 0:
            return LOST, f"{fn_name}(contact_tol={tol}) returned: {r.out.strip()}"
        v = refusal(r, "contact_tol")
        if v[0] == RIGHT and not r.err.startswith("ValueError"):
            return UNCLEAR, f"not a ValueError: {r.last()}"
        return v
    return fn


for _f in ("static_supports", "structure"):
    for _t in ("float('nan')", "-0.5"):
        case(f"api-{_f}-contact_tol={_t.replace('float', '').strip('()')}", "API")(
            _tol_case(_f, _t))


# ------------------------------------------------------------------- 10. CSV and TOML
def _bed(d: Path) -> Path:
    r = gx(["deposit", "--n", "20", "--width", "5", "-o", "bed.csv"], d)
    if r.rc != 0:
        raise RuntimeError(f"deposit failed: {r.last()}")
    return d / "bed.csv"


def _csv_case(variant: str):
    def fn(d: Path, refs: Refs):
        bed = _bed(d)
        lines = bed.read_bytes().splitlines(keepends=True)
        if variant == "bom":
            base = gx(["static", "bed.csv", "--width", "5", "-o", "base"], d)
            Path(d / "bom.csv").write_bytes(b"\xef\xbb\xbf" + bed.read_bytes())
            r = gx(["static", "bom.csv", "--width", "5", "-o", "out"], d)
            if r.rc != 0:
                v = refusal(r, "bom.csv")
                return UNCLEAR, f"a UTF-8 BOM CSV refused: {v[1]}"
            same = base.rc == 0 and all(
                (d / "base" / f).read_bytes() == (d / "out" / f).read_bytes()
                for f in ("arches.csv", "disks.csv"))
            return (RIGHT, "accepted; arches and disks equal the plain file's") if same else \
                (LOST, "accepted but the arches differ from the plain file's")
        if variant == "underscore":
            x, rest = lines[3].split(b",", 1)
            lines[3] = b"1_0," + rest  # line 4 of the file
        else:  # a latin-1 byte in a value
            x, rest = lines[3].split(b",", 1)
            lines[3] = x + b"\xe9," + rest
        Path(d / "bad.csv").write_bytes(b"".join(lines))
        r = gx(["static", "bad.csv", "--width", "5", "-o", "out"], d)
        if r.rc == 0:
            return LOST, f"bad.csv accepted ({variant}): exit 0"
        v = refusal(r, "bad.csv")
        if v[0] == RIGHT and "4" not in r.lines[0]:
            return UNCLEAR, f"names the file, not the line: {r.lines[0][:120]}"
        return v
    return fn


case("static-csv-underscore-number", "CSV")(_csv_case("underscore"))
case("static-csv-utf8-bom", "CSV")(_csv_case("bom"))
case("static-csv-not-utf8", "CSV")(_csv_case("latin1"))


@case("config-not-utf8", "CSV")
def _toml_latin1(d, refs):
    text = TINY.read_bytes().splitlines(keepends=True)
    text.insert(2, b"# d\xe9p\xf4t\n")  # line 3
    (d / "bad.toml").write_bytes(b"".join(text))
    r = gx(["anneal", "bad.toml", "-o", "x.h5"], d)
    if r.rc == 0:
        return LOST, "a non-UTF-8 config accepted"
    v = refusal(r, "bad.toml")
    if v[0] == RIGHT and "3" not in r.lines[0]:
        return UNCLEAR, f"names the file, not the line: {r.lines[0][:120]}"
    return v


# ----------------------------------------------------------------- 11. silo frequency
@case("silo-frequency-above-1/dt", "silo vibration")
def _silo_freq(d, refs):
    r = gx(["silo", *SILO_RUN, "--restart", "vibrate", "--set", "silo.frequency=2e4",
            "-o", "x.h5"], d, timeout=120)
    if r.rc == 0:
        return LOST, "ran a vibration faster than 1/dt"
    return refusal(r, "silo.frequency")


# ------------------------------------------------------------------- the unclear kinds
def _corrupt_head(action: str, how: str):
    def fn(d: Path, refs: Refs):
        p = interrupted(d, "run.h5", 2)
        data = digests(d / "run.h5.taps")
        raw = p.read_bytes()
        p.write_bytes(raw[: len(raw) // 2] if how == "cut" else
                      raw[:512] + os.urandom(2048) + raw[2560:])
        r = gx(["analyze", "run.h5"] if action == "analyze" else ["resume", "run.h5"], d)
        if digests(d / "run.h5.taps") != data:
            return LOST, f"{action} changed the data folder of a corrupt head (exit {r.rc})"
        if r.rc == 0:
            return LOST, f"{action} exit 0 on a corrupt head"
        return refusal(r, "run.h5")
    return fn


case("corrupt-head-garbage-analyze", "corrupt head")(_corrupt_head("analyze", "garbage"))
case("corrupt-head-garbage-resume", "corrupt head")(_corrupt_head("resume", "garbage"))
case("corrupt-head-cut-resume", "corrupt head")(_corrupt_head("resume", "cut"))


@case("figures-zero-tap-archive", "empty archive")
def _figures_empty(d, refs):
    interrupted(d, "z.h5", 0)
    r = gx(["figures", "z.h5", "-o", "figs"], d)
    if r.rc == 0:
        files = list((d / "figs").glob("*")) if (d / "figs").exists() else []
        return UNCLEAR, f"exit 0 on an archive with no taps ({len(files)} files written)"
    return refusal(r, "z.h5")


@case("analyze-zero-tap-archive", "empty archive")
def _analyze_empty(d, refs):
    interrupted(d, "z.h5", 0)
    r = gx(["analyze", "z.h5"], d)
    if r.rc == 0:
        return RIGHT, "exit 0: an empty table"
    return refusal(r, "z.h5")


def _absurd(setting: str, names: tuple):
    def fn(d: Path, refs: Refs):
        r = gx(["anneal", str(TINY), "--set", setting, "-o", "x.h5"], d, timeout=60)
        if r.rc == 124:
            return UNCLEAR, f"started the plan ({setting}) instead of refusing it"
        if r.rc == 0:
            return LOST, f"ran {setting} to the end (exit 0)"
        v = refusal(r, *names)
        if v[0] == RIGHT and (d / "x.h5").exists():
            return UNCLEAR, "refused after writing x.h5"
        return v
    return fn


case("plan-dgamma-1e-12", "absurd plan")(_absurd("protocol.dgamma=1e-12",
                                                 ("dgamma", "--yes")))
case("plan-cycles-1e9", "absurd plan")(_absurd("protocol.cycles=1000000000",
                                               ("cycles", "--yes")))


def _existing(args: list[str], out: str, archive: bool = False):
    def fn(d: Path, refs: Refs):
        if archive:
            shutil.copyfile(refs.get("run"), d / out)
        else:
            (d / out).write_bytes(PRECIOUS)
        before = digests(d / out)
        r = gx([*args, "-o", out], d)
        if digests(d / out) != before:
            return LOST, f"{out} replaced without --overwrite (exit {r.rc})"
        if r.rc == 0:
            return UNCLEAR, f"exit 0 but {out} was not written"
        if r.rc != 2:
            return UNCLEAR, f"exit {r.rc}, not 2: {r.last()}"
        return refusal(r, out)
    return fn


case("exists-anneal-archive", "existing output")(_existing(["anneal", *RUN], "a.h5", True))
case("exists-fixed-file", "existing output")(
    _existing(["fixed", *FIXED], "a.h5"))
case("exists-silo-file", "existing output")(_existing(["silo", *SILO_RUN], "s.h5"))
case("exists-deposit-npz", "existing output")(
    _existing(["deposit", "--n", "20", "--width", "5"], "bed.npz"))


@case("read-only-output-folder", "unwritable output")
def _read_only(d, refs):
    if os.geteuid() == 0:  # root writes anywhere chmod allows: use a folder no one can write
        out = "/sys/x.h5"
    else:
        (d / "ro").mkdir()
        os.chmod(d / "ro", 0o555)
        out = "ro/x.h5"
    t0 = gx(["--version"], d).wall
    r = gx(["anneal", str(TINY), "-o", out], d)  # 48 disks, 9 taps: tens of seconds of work
    if r.rc == 0:
        return LOST, f"exit 0 writing into an unwritable folder ({out})"
    v = refusal(r, out.rsplit("/", 1)[0])
    if r.wall > t0 + 4:
        return UNCLEAR, f"refused after {r.wall:.1f} s of work: {r.last()}"
    return v


@case("fixed-start-is-output-overwrite", "own input")
def _fixed_self(d, refs):
    shutil.copyfile(refs.get("run"), d / "a.h5")
    before = digests(d / "a.h5")
    r = gx(["fixed", *FIXED, "--start", "a.h5", "-o", "a.h5", "--overwrite"], d)
    if digests(d / "a.h5") != before:
        return LOST, f"a.h5 (the start) replaced by its own continuation (exit {r.rc})"
    return refusal(r, "a.h5", "--start")


def _signal_case(signum: int, status: int, name: str):
    def fn(d: Path, refs: Refs):
        ref = refs.contents("long")
        p = gx_bg(["anneal", *LONG, "-o", "run.h5"], d)
        if not _wait_records(d / "run.h5", p, 1):
            p.kill()
            p.communicate()
            return UNCLEAR, "the run finished before the signal (not tried)"
        p.send_signal(signum)
        _, err = p.communicate(timeout=300)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        kept = n_records(d / "run.h5")
        if not same_prefix(contents_or_error(d / "run.h5"), ref):
            return LOST, f"after {name} the kept taps differ from the run's"
        if p.returncode != status:
            return UNCLEAR, f"exit {p.returncode}, not {status}: {lines[-1:]}"
        if len(lines) != 1 or "resume" not in lines[0] or str(kept) not in lines[0]:
            return UNCLEAR, f"stderr does not say what is kept and how to resume: {lines[:2]}"
        r = gx(["resume", "run.h5"], d)
        if r.rc != 0:
            return UNCLEAR, f"resume failed (exit {r.rc}): {r.last()}"
        if contents_or_error(d / "run.h5") != ref:
            return LOST, "the resumed run differs from the uninterrupted one"
        return RIGHT, f"exit {status}, kept {kept} taps, one line; resume bit-identical"
    return fn


case("sigterm-anneal", "signal")(_signal_case(signal.SIGTERM, 143, "SIGTERM"))
if hasattr(signal, "SIGHUP"):
    case("sighup-anneal", "signal")(_signal_case(signal.SIGHUP, 129, "SIGHUP"))


def _replace(cmd: str, extra: list[str]):
    def fn(d: Path, refs: Refs):
        shutil.copyfile(refs.get("run"), d / "a.h5")
        first = gx([cmd, "a.h5", "-o", "out", *extra], d, timeout=200)
        if first.rc != 0:
            return UNCLEAR, f"the first {cmd} failed (exit {first.rc}): {first.last()}"
        for f in (d / "out").iterdir():  # make the outputs distinguishable from a rewrite
            f.write_bytes(f.read_bytes() + b"\n% mine")
        before = digests(d / "out")
        r = gx([cmd, "a.h5", "-o", "out", *extra], d, timeout=200)
        if digests(d / "out") != before:
            return LOST, f"{cmd} replaced files in out/ without --overwrite (exit {r.rc})"
        if r.rc != 2:
            return UNCLEAR, f"exit {r.rc}, not 2: {r.last()}"
        return refusal(r, "out", "--overwrite")
    return fn


case("replace-analyze-tables", "existing output")(_replace("analyze", []))
case("replace-export-files", "existing output")(_replace("export", ["--tap", "0"]))
case("replace-figures", "existing output")(_replace("figures", []))


@case("replace-analyze-one-table", "existing output")
def _replace_one(d, refs):
    (d / "out").mkdir()
    (d / "out" / "aggregate.json").write_bytes(PRECIOUS)
    r = gx(["analyze", refs.get("run"), "-o", "out"], d)
    if (d / "out" / "aggregate.json").read_bytes() != PRECIOUS:
        return LOST, f"out/aggregate.json replaced without --overwrite (exit {r.rc})"
    return refusal(r, "aggregate.json", "out")


# ----------------------------------------------------------------------------- driver
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", metavar="SUBSTR", help="run the cases whose name holds SUBSTR")
    ap.add_argument("--json", metavar="FILE", help="write the table and counts as JSON")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folders")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if not args.only or args.only in c[0]]
    if not cases:
        ap.error(f"no case name holds {args.only!r}")
    root = Path(tempfile.mkdtemp(prefix="granarch-hostile-"))
    refs_dir = root / "refs"
    refs_dir.mkdir()
    refs = Refs(refs_dir)
    rows = []
    t_all = time.monotonic()
    width = max(len(c[0]) for c in cases)
    print(f"{'case':<{width}}  {'kind':<20} {'verdict':<8} reason", flush=True)
    for name, kind, fn in cases:
        d = root / name.replace("/", "_").replace("=", "_")
        d.mkdir()
        t0 = time.monotonic()
        try:
            verdict, reason = fn(d, refs)
        except Exception as e:  # noqa: BLE001 - a case that could not be set up
            verdict, reason = UNCLEAR, f"the case itself failed: {type(e).__name__}: {e}"
        finally:
            for p in d.rglob("*"):  # read-only folders would stop the clean-up
                if p.is_dir() and not p.is_symlink():
                    os.chmod(p, 0o755)
        rows.append({"case": name, "kind": kind, "verdict": verdict, "reason": reason,
                     "seconds": round(time.monotonic() - t0, 2)})
        print(f"{name:<{width}}  {kind:<20} {verdict:<8} {reason}", flush=True)
    counts = {v: sum(r["verdict"] == v for r in rows) for v in (RIGHT, UNCLEAR, LOST)}
    wall = time.monotonic() - t_all
    print(f"wall time {wall:.0f} s")
    print(f"tried {len(rows)} / right {counts[RIGHT]} / unclear {counts[UNCLEAR]} / "
          f"lost {counts[LOST]}")
    if args.json:
        Path(args.json).write_text(json.dumps({"cases": rows, "tried": len(rows), **counts,
                                               "seconds": round(wall, 1)}, indent=1))
    if args.keep:
        print(f"kept {root}")
    else:
        shutil.rmtree(root, ignore_errors=True)
    return 1 if counts[LOST] else 0


if __name__ == "__main__":
    sys.exit(main())
