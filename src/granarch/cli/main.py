"""The ``granarch`` command: a thin table of subcommands over the library (ASE style).

Each subcommand is ``add_<name>(parser)`` + ``cmd_<name>(args) -> int``; :func:`main` parses,
dispatches and turns exceptions into one-line messages::

    granarch: error: <message>

Exit status: 0 success; 2 bad usage or bad input (unknown option, malformed config, positions
file or archive, a file that is missing or already there); 1 a failure while running (e.g. a
tap that did not settle); 130 interrupted (Ctrl-C), with one line saying what was kept and
how to continue. ``--traceback`` shows the full traceback instead; ``--quiet`` turns
progress bars and chatter off.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
import traceback
from collections.abc import Sequence
from pathlib import Path

from .. import __version__
from . import archive_cmd

__all__ = ["main", "entry", "build_parser", "UsageError"]

PROG = "granarch"


class UsageError(ValueError):
    """Bad command-line input found after parsing (exit status 2)."""


def _say(args, *parts) -> None:
    if not getattr(args, "quiet", False):
        print(*parts)


def _progress(args) -> bool:
    return not getattr(args, "quiet", False)



def _check_output(path: Path, overwrite: bool, *, option: str = "-o") -> None:
    """Refuse an output that exists (without ``--overwrite``) or whose folder does not."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: the folder {parent} does not exist")
    if path.exists() and not overwrite:
        what = ""
        if path.suffix == ".h5":
            from ..experiments.runner import n_done
            from ..io import silo_archive as S
            from ..io.archive import ArchiveError

            try:
                if S.is_silo_archive(path):
                    have, planned = S.n_clogs(path), S.read_silo_config(path).silo.clogs
                    kind, unit = "silo archive", "records"
                else:
                    (have, planned), kind, unit = n_done(path), "run archive", "taps"
                what = (f" (a {kind} with {have} of {planned} {unit}; continue it with "
                        f"`granarch resume {path}`)")
            except ArchiveError:
                pass
        raise FileExistsError(f"{path} already exists{what}: pass --overwrite to replace it")


def _refuse_existing(paths, overwrite: bool) -> None:
    """FileExistsError naming the first of ``paths`` that exists, unless ``overwrite``.

    Parameters
    ----------
    paths : iterable of path-like
        The files (or folders) a command is about to write.
    overwrite : bool
        The command's ``--overwrite``: replacing them is allowed.
    """
    if overwrite:
        return
    there = [Path(p) for p in paths if Path(p).exists()]
    if there:
        more = f" (and {len(there) - 1} more of its outputs)" if len(there) > 1 else ""
        raise FileExistsError(f"{there[0]} already exists{more}: pass --overwrite to "
                              "replace it")


def _add_overwrite_option(p, what: str) -> None:
    """``--overwrite``: replace the files ``what`` names if they exist."""
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace {what} if they exist (default: refuse and exit with 2)")


def _not_its_own_start(start: Path, output: str) -> None:
    """UsageError when the output archive is the archive the run starts from."""
    out = Path(output)
    if out.exists() and out.resolve() == start.resolve():
        raise UsageError(f"-o {output} is the start archive itself: --overwrite would delete "
                         "the state the run starts from; write to another file, e.g. "
                         f"-o {out.with_name(out.stem + '-taps.h5')}")


def _input_file(path, what: str = "archive") -> Path:
    """``path`` as a Path, or FileNotFoundError "``what`` ``path`` not found"."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} {p} not found")
    return p


def _int_option(name: str, value, lo: int) -> int:
    if value is None:
        return value
    if value < lo:
        raise UsageError(f"{name} must be >= {lo}, got {value}")
    return value


def _float_option(name: str, value, *, lo: float | None = 0.0, positive: bool = False):
    if value is None:
        return value
    if not math.isfinite(value) or (lo is not None and value < lo) or (positive and value <= 0):
        want = "> 0" if positive else (f">= {lo:g}" if lo is not None else "finite")
        raise UsageError(f"{name} must be finite and {want}, got {value}")
    return value


def _add_set_option(p, after: str = "", example: str = "protocol.gamma=4.99") -> None:
    """``--set KEY=VALUE`` (repeatable): override any config key.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    after : str
        The command's own options that replace config keys after ``--set`` (e.g.
        ``"--gamma, --taps, --start"``); empty when it has none.
    example : str
        A ``KEY=VALUE`` this command would use.
    """
    then = f"; {after} {'are' if ',' in after else 'is'} applied after it" if after else ""
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   dest="set_values",
                   help=f"override a config key, e.g. --set {example} or "
                   "--set bed.n=1024; VALUE is read as a TOML value (a bare word is a "
                   f"string); repeat for several keys{then}")


def _add_archive_output(p, what: str = "run archive to write (.h5)") -> None:
    """``-o FILE``, the archive that ``tap``, ``anneal``, ``fixed`` and ``silo`` write, and
    ``--overwrite``."""
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help=f"required: {what}")
    p.add_argument("--overwrite", action="store_true",
                   help="replace OUTPUT if it exists (default: refuse and exit with 2; an "
                   "interrupted run continues with `granarch resume`)")


def _add_force_kind_option(p) -> None:
    p.add_argument("--force-kind", action="store_true",
                   help="run a config whose protocol.kind is the other kind as this "
                   "command's kind (default: refuse it)")


def _parse_sets(items) -> dict:
    """``["a.b=1", ...]`` -> ``{"a.b": 1, ...}``, each value read as TOML."""
    out = {}
    for item in items or ():
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. protocol.gamma=4.99")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()  # a bare word: a string (a path, a kind)
        out[key] = value
    return out


def _apply_sets(cfg, args):
    from ..io.config import ConfigError

    sets = _parse_sets(getattr(args, "set_values", None))
    if not sets:
        return cfg
    try:
        return cfg.replace(**sets)
    except ConfigError as exc:
        raise ConfigError(f"--set: {exc}") from exc


def _load_cfg(path: str):
    from ..io.config import load_config

    return load_config(_input_file(path, "config file"))


def _add_bed(p):
    """``--n`` and ``--width``: the bed of a new deposition (defaults: the paper's)."""
    p.add_argument("--n", type=int, default=512, metavar="N",
                   help="number of disks (default: 512, the paper's bed)")
    p.add_argument("--width", type=float, default=13.91, metavar="W",
                   help="box width [d] (default: 13.91, the paper's box)")


# ----------------------------------------------------------------------------- demo
def add_demo(p):
    p.add_argument("-o", "--output", default="demo-output", metavar="DIR",
                   help="folder for the archives, the snapshot PNG and the OVITO/ParaView "
                   "files, created if missing (default: ./demo-output)")
    _add_bed(p)
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the random initial state; the same seed gives the same "
                   "bed and taps (default: 1)")
    p.add_argument("--taps", type=int, default=3,
                   help="taps at each Γ; a few taps do not reach the steady state, "
                   "`granarch fixed examples/paper-fixed.toml` does (default: 3)")
    p.add_argument("--gammas", type=float, nargs="+", default=[0.71, 4.99], metavar="Γ",
                   help="tapping amplitudes Γ, the peak acceleration of the lift [g], "
                   "applied in this order to the same bed (default: 0.71 4.99)")
    _add_overwrite_option(p, "the archives, exports and snapshot in OUTPUT")


def cmd_demo(args) -> int:
    from ..experiments.demo import run_demo

    if args.n < 2 or args.taps < 1:
        raise UsageError("--n must be >= 2 and --taps >= 1")
    from ..experiments.demo import demo_outputs

    _refuse_existing(demo_outputs(args.output, args.gammas), args.overwrite)
    _say(args, f"granarch demo: depositing {args.n} disks in a {args.width:g} d wide box, "
         f"then {args.taps} taps at Γ = {', '.join(f'{g:g}' for g in args.gammas)}")
    r = run_demo(args.output, n=args.n, width=args.width, seed=args.seed, taps=args.taps,
                 gammas=args.gammas, progress=_progress(args), overwrite=True)
    print(r["table"])
    _say(args, f"\nsnapshot with the arches drawn: {r['snapshot']}")
    _say(args, f"archives: {', '.join(str(p) for p in r['archives'])}")
    where = Path(r["exports"][0]).parent.parent
    _say(args, f"OVITO and ParaView files (LAMMPS dump + bonds, VTU): {where}")
    _say(args, f"done in {r['wall_seconds']:.0f} s")
    return 0


# -------------------------------------------------------------------------- deposit
def add_deposit(p):
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="required: out.h5 (a run archive with the deposit as its start "
                   "state, usable as `tap START` or `fixed --start`), out.npz (all state "
                   "arrays) or out.csv (x, y, radius [d])")
    _add_bed(p)
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the random initial positions and velocities (default: 1)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace OUTPUT if it exists (default: refuse and exit with 2)")


def cmd_deposit(args) -> int:
    from ..io.config import RunConfig

    out = Path(args.output)
    if out.suffix not in (".h5", ".npz", ".csv"):
        raise UsageError(f"-o {out}: the output must end in .h5, .npz or .csv")
    _int_option("--n", args.n, 1)
    _float_option("--width", args.width, positive=True)
    _int_option("--seed", args.seed, 0)
    _check_output(out, args.overwrite)
    cfg = RunConfig().replace(**{"bed.n": args.n, "bed.width": args.width, "seed": args.seed,
                                 "protocol.kind": "fixed", "protocol.taps": 1})
    from ..experiments.runner import start_state

    sim = start_state(cfg, progress=_progress(args))
    rep = sim.last_settle
    if out.suffix == ".h5":
        from ..io import archive as A

        initial = {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(),
                   "omega": sim.omega.copy(), "left": sim.left.copy(),
                   "right": sim.right.copy()}
        A.create_archive(out, cfg, [], sim.radii, initial, sim.state_dict(),
                         version=__version__)
    elif out.suffix == ".npz":
        from ..io.archive import write_state

        write_state(out, sim.state_dict())
    else:
        from ..io.tables import write_csv

        write_csv(out, {"x": sim.positions[:, 0], "y": sim.positions[:, 1],
                        "radius": sim.radii})
    _say(args, f"deposited {sim.n} disks: {rep.steps} steps, {rep.sim_time:.1f} sqrt(d/g), "
         f"{rep.wall_seconds:.1f} s wall; {len(rep.unsupported)} disks without two supports")
    _say(args, f"wrote {out}")
    return 0


# ------------------------------------------------------------------------------ tap
def add_tap(p):
    p.add_argument("start", metavar="START",
                   help="run archive (.h5) whose last state is tapped, e.g. from "
                   "`granarch deposit -o bed.h5`")
    p.add_argument("--gamma", type=float, required=True, metavar="Γ",
                   help="required: peak acceleration Γ of the half-sine lift [g]")
    p.add_argument("--taps", type=int, default=1,
                   help="number of taps, each a lift then settling (default: 1)")
    _add_archive_output(p)


def cmd_tap(args) -> int:
    from ..experiments.runner import run
    from ..io.archive import read_config

    start = _input_file(args.start)
    _float_option("--gamma", args.gamma)
    _int_option("--taps", args.taps, 1)
    out = Path(args.output)
    _not_its_own_start(start, args.output)
    _check_output(out, args.overwrite)
    cfg = read_config(start).replace(**{"protocol.kind": "fixed", "protocol.gamma": args.gamma,
                                        "protocol.taps": args.taps,
                                        "protocol.start": str(start.resolve())})
    run(cfg, out, progress=_progress(args), overwrite=args.overwrite)
    return _print_taps(args, out)


def _print_taps(args, path: Path) -> int:
    from ..io.archive import read_taps

    t = read_taps(path)
    if not args.quiet:
        print(f"{'tap':>5} {'Γ [g]':>7} {'branch':>12} {'⟨z⟩':>6} {'zs(dir)':>7} "
              f"{'zs(Eq1)':>7} {'φ bulk':>7} {'arch/N':>7}")
        for r in t.itertuples(index=False):
            print(f"{r.tap:5d} {r.gamma:7.4g} {r.branch:>12} {r.z_mean:6.3f} "
                  f"{r.z_support_direct:7.3f} {r.z_support_eq1:7.3f} {r.phi_bulk:7.4f} "
                  f"{r.arches_per_disk:7.4f}")
        print(f"wrote {path}")
    return 0


# ------------------------------------------------------------------ anneal / fixed
def _add_run_options(p, kind: str) -> None:
    """The options ``anneal`` and ``fixed`` share: a config of ``kind``, the archive."""
    if kind == "fixed":
        _add_set_option(p, "--gamma, --taps, --start")
    else:
        _add_set_option(p, example="protocol.gamma_max=2.0")
    _add_force_kind_option(p)
    _add_yes_option(p)
    p.add_argument("config", metavar="CONFIG",
                   help=f"run config (TOML; see examples/paper-{kind}.toml and "
                   f"docs/experiments.md); its protocol.kind is set to {kind}")
    _add_archive_output(p)


def add_anneal(p):
    _add_run_options(p, "anneal")


def cmd_anneal(args) -> int:
    from ..experiments.runner import run

    cfg = _apply_sets(_load_cfg(args.config), args)
    cfg = _force_kind(cfg, "anneal", args)
    return _run_to_archive(run, cfg, args)


def _force_kind(cfg, kind: str, args, **over):
    """``cfg`` with ``protocol.kind = kind``; a config of the other kind is refused unless
    ``--force-kind`` is given (and then the command says what it runs)."""
    have = cfg.protocol.kind
    if have != kind and not getattr(args, "force_kind", False):
        article = "an" if have[0] in "aeiou" else "a"
        output = getattr(args, "output", None) or f"{have}.h5"
        raise UsageError(
            f"{args.config} is {article} {have} config (protocol.kind is {have!r}), but "
            f"`granarch {kind}` runs "
            f"{'annealing ramps' if kind == 'anneal' else 'taps at a fixed Γ'}: run it with "
            f"`granarch {have} {args.config} -o {output}`, or pass --force-kind to run it "
            f"as {kind}")
    cfg = cfg.replace(**{"protocol.kind": kind, **over})
    if have != kind:
        from ..experiments.runner import gamma_schedule

        p = cfg.protocol
        what = (f"{p.taps} taps at Γ = {p.gamma:g}" if kind == "fixed" else
                f"{len(gamma_schedule(cfg))} taps, ramps of Γ from 0 to {p.gamma_max:g} in "
                f"steps of {p.dgamma:g}, {p.cycles} cycles")
        print(f"{PROG}: {args.config} is a {have} config; --force-kind: running it as "
              f"{kind}: {what}", file=sys.stderr)
    return cfg


def _add_yes_option(p) -> None:
    p.add_argument("--yes", action="store_true",
                   help="run a plan estimated to take more than a week of one core "
                   "(default: refuse it and exit with 2, saying how long it would take)")


def _check_plan(cfg, args, runs: int = 1) -> None:
    """UsageError for a tapping plan longer than a week of one core, without ``--yes``."""
    from ..experiments.estimate import LONG_PLAN, format_duration, plan_seconds
    from ..experiments.runner import planned_taps

    if cfg.protocol.kind == "silo" or getattr(args, "yes", False):
        return
    t = runs * plan_seconds(cfg)
    if t > LONG_PLAN:
        p = cfg.protocol
        what = (f"protocol.taps = {p.taps}" if p.kind == "fixed" else
                f"protocol.gamma_max = {p.gamma_max:g}, dgamma = {p.dgamma:g}, cycles = "
                f"{p.cycles}")
        raise UsageError(f"{what}: {runs * planned_taps(cfg):.3g} taps of {cfg.bed.n} disks, "
                         f"about {format_duration(t)} of one core; pass --yes to run it "
                         "anyway")


def _run_to_archive(run, cfg, args) -> int:
    """Run ``cfg`` into the archive ``args.output`` (anneal and fixed share this)."""
    out = Path(args.output)
    _check_plan(cfg, args)
    _check_output(out, args.overwrite)
    run(cfg, out, progress=_progress(args), overwrite=args.overwrite)
    _say(args, f"wrote {out}")
    return 0


def add_fixed(p):
    _add_run_options(p, "fixed")
    p.add_argument("--gamma", type=float, metavar="Γ",
                   help="tapping amplitude [g], replaces protocol.gamma (default: the "
                   "config's)")
    p.add_argument("--taps", type=int,
                   help="number of taps, replaces protocol.taps (default: the config's)")
    p.add_argument("--start", metavar="ARCHIVE",
                   help="run archive whose last state is the start, replaces "
                   "protocol.start (default: the config's, usually a new deposition)")


def cmd_fixed(args) -> int:
    from ..experiments.runner import run

    over = {}
    if args.gamma is not None:
        over["protocol.gamma"] = _float_option("--gamma", args.gamma)
    if args.taps is not None:
        over["protocol.taps"] = _int_option("--taps", args.taps, 1)
    if args.start is not None:
        start = _input_file(args.start, "--start archive")
        _not_its_own_start(start, args.output)
        over["protocol.start"] = str(start.resolve())
    cfg = _apply_sets(_load_cfg(args.config), args)
    cfg = _force_kind(cfg, "fixed", args, **over)
    return _run_to_archive(run, cfg, args)


def add_resume(p):
    p.add_argument("archive", metavar="ARCHIVE",
                   help="run archive or silo archive (.h5) to continue from its last "
                   "checkpoint; the result is bit-identical to an uninterrupted run")


def cmd_resume(args) -> int:
    from ..experiments.driver import kind_of_archive, resume_experiment

    path = _input_file(args.archive)
    kind = kind_of_archive(path)
    before, planned = kind.count(path), kind.planned_in(path)
    if planned == 0:
        _say(args, f"{path} holds a deposit and plans no taps: nothing to resume (tap it "
             f"with `granarch tap {path} --gamma G`)")
        return 0
    resume_experiment(path, progress=_progress(args))
    _say(args, f"{path}: {before} -> {kind.count(path)} of {planned} {kind.unit}")
    return 0


# ----------------------------------------------------------------------------- silo
def add_silo(p):
    _add_set_option(p, "--clogs, --outlet-width, --restart", example="silo.gamma=1.5")
    p.add_argument("config", metavar="CONFIG",
                   help="config (TOML) with a [silo] section (see examples/silo.toml and "
                   "docs/silo.md); the bed section gives the disks and the silo's width; "
                   "its protocol.kind is set to silo")
    p.add_argument("--clogs", type=int,
                   help="records to run, replaces silo.clogs (default: the config's)")
    p.add_argument("--outlet-width", type=float, metavar="D",
                   help="outlet width [d], replaces silo.outlet_width (default: the "
                   "config's)")
    p.add_argument("--restart", choices=("remove", "vibrate", "ramp"),
                   help="how a clog is broken, replaces silo.restart: remove the clogging "
                   "arch's lowest disk, vibrate at silo.gamma, or ramp Γ up (default: the "
                   "config's)")
    _add_archive_output(p, "silo archive to write (.h5; its data in FILE.clogs/)")


def cmd_silo(args) -> int:
    from ..experiments.silo import run_silo
    from ..io.silo_archive import read_clogs

    over = {"protocol.kind": "silo"}
    if args.clogs is not None:
        over["silo.clogs"] = _int_option("--clogs", args.clogs, 1)
    if args.outlet_width is not None:
        over["silo.outlet_width"] = _float_option("--outlet-width", args.outlet_width,
                                                  positive=True)
    if args.restart is not None:
        over["silo.restart"] = args.restart
    cfg = _apply_sets(_load_cfg(args.config), args).replace(**over)
    out = Path(args.output)
    if out.suffix != ".h5":
        raise UsageError(f"-o {out}: the silo archive must end in .h5")
    _check_output(out, args.overwrite)
    run_silo(cfg, out, progress=_progress(args), overwrite=args.overwrite)
    from ..analysis.silo_stats import silo_summary

    t = read_clogs(out)
    summary = silo_summary(t)
    # the summary is the command's result: printed with --quiet too
    print(f"{len(t)} records, {int(t['clogged'].sum())} clogs, {int(t['size'].sum())} "
          "disks out")
    for r in summary.itertuples(index=False):  # the first avalanche, from the fill, left out
        print(f"after the first avalanche: {r.clogs} clogs, mean avalanche "
              f"{r.mean_avalanche:.1f} ± {r.mean_avalanche_err:.1f} disks, clogging arches of "
              f"{r.mean_arch_size:.2f} disks on average")
    _say(args, f"wrote {out} (tables: `granarch analyze {out} -o DIR`)")
    return 0


# ------------------------------------------------------------------------- ensemble
def add_ensemble(p):
    _add_set_option(p)
    p.add_argument("config", metavar="CONFIG",
                   help="run config (TOML) of one member; member i gets the i-th child seed "
                   "of the config's seed")
    p.add_argument("--runs", type=int, default=8,
                   help="number of independent runs (default: 8)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address tcp://host:port of a running Dask scheduler (default: a "
                   "LocalCluster on this machine)")
    p.add_argument("--workers", type=int,
                   help="worker processes of the LocalCluster (default: the smaller of "
                   "--runs and the number of cores)")
    p.add_argument("--serial", action="store_true",
                   help="no Dask: the runs one after the other in this process (default: "
                   "off)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="required: folder for run-XXX.h5, aggregate.csv (clogs.csv for a "
                   "silo config), summaries.json")
    _add_overwrite_option(p, "aggregate.csv (clogs.csv) and summaries.json in OUTPUT (the "
                          "run archives of the same config are kept and an interrupted one "
                          "resumed either way)")
    _add_yes_option(p)


def cmd_ensemble(args) -> int:
    from ..experiments.ensemble import aggregate, run_ensemble
    from ..io.tables import write_csv, write_json

    _int_option("--runs", args.runs, 1)
    _int_option("--workers", args.workers, 1)
    cfg = _apply_sets(_load_cfg(args.config), args)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"-o {out}: exists and is not a folder")
    table = "clogs.csv" if cfg.protocol.kind == "silo" else "aggregate.csv"
    _check_plan(cfg, args, args.runs)
    _refuse_existing([out / table, out / "summaries.json"], args.overwrite)
    res = run_ensemble(cfg, out, args.runs, scheduler=args.scheduler, n_workers=args.workers,
                       serial=args.serial, progress=_progress(args))
    if cfg.protocol.kind == "silo":
        import pandas as pd

        from ..io.silo_archive import read_clogs

        clogs = pd.concat([read_clogs(r["path"]).assign(run=r["run"]) for r in res],
                          ignore_index=True)
        write_csv(out / "clogs.csv", clogs)
        write_json(out / "summaries.json", res)
        for r in res:
            _say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_clogs']} clogs, mean "
                 f"avalanche {r['mean_avalanche']:.1f} -> {r['path']}")
        _say(args, f"wrote {out / 'clogs.csv'} and {out / 'summaries.json'}")
        return 0
    agg = aggregate([r["path"] for r in res])
    write_csv(out / "aggregate.csv", agg)
    write_json(out / "summaries.json", res)
    for r in res:
        _say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_taps']} taps -> {r['path']}")
    _say(args, f"wrote {out / 'aggregate.csv'} and {out / 'summaries.json'}")
    return 0


# -------------------------------------------------------------------------- analyze
def add_analyze(p):
    p.add_argument("archives", nargs="+", metavar="ARCHIVE",
                   help="run archive(s) (.h5); taps at the same (branch, Γ) are pooled; or "
                   "silo archive(s): avalanches and clogging arches, by outlet width")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="folder for taps.csv, aggregate.csv, aggregate.json (silo archives: "
                   "clogs.csv, angles.csv, exit_times.csv, summary.csv, summary.json) "
                   "(default: print the table only, write nothing)")
    _add_overwrite_option(p, "the tables already in OUTPUT")
    p.add_argument("--pool", action="store_true",
                   help="silo archives: pool the records of silos of different sizes "
                   "(bed.n disks) at the same outlet width (default: refuse, since the "
                   "avalanches of a smaller silo are not those of a larger one)")


def cmd_analyze(args) -> int:
    import pandas as pd

    from ..experiments.ensemble import aggregate
    from ..io.archive import read_taps
    from ..io.tables import write_csv, write_json

    paths = [_input_file(a) for a in args.archives]
    from ..io.silo_archive import is_silo_archive

    silo = [is_silo_archive(p) for p in paths]
    if any(silo):
        if not all(silo):
            raise UsageError("analyze: give either run archives or silo archives, not both")
        return _analyze_silos(args, paths)
    tables = [read_taps(p) for p in paths]
    if not any(len(t) for t in tables):
        raise UsageError("no finished taps in " + ", ".join(map(str, paths)))
    if args.output:
        out = Path(args.output)
        if out.exists() and not out.is_dir():
            raise NotADirectoryError(f"-o {out}: exists and is not a folder")
        _refuse_existing([out / n for n in ("taps.csv", "aggregate.csv", "aggregate.json")],
                         args.overwrite)
    agg = pd.DataFrame(aggregate(paths))
    if not args.quiet:
        print(format_tap_statistics(agg))
    if args.output:
        taps = pd.concat([t.assign(archive=str(p))[["archive", *t.columns]]
                          for p, t in zip(paths, tables, strict=True)], ignore_index=True)
        write_csv(out / "taps.csv", taps)
        write_csv(out / "aggregate.csv", agg)
        write_json(out / "aggregate.json", agg)
        _say(args, f"wrote {out / 'taps.csv'}, {out / 'aggregate.csv'}, "
             f"{out / 'aggregate.json'}")
    return 0


#: the columns of ``granarch analyze``'s table of run archives: (column stem in
#: :func:`granarch.experiments.ensemble.aggregate`, header, what it is)
TAP_COLUMNS = (
    ("z_mean", "⟨z⟩", "mean contacts per disk (a base contact counts twice)"),
    ("z_support_direct", "⟨z⟩_support (counted)",
     "supporting contacts per disk, counted from the two supports of each disk"),
    ("z_support_eq1", "⟨z⟩_support (Eq. 1)",
     "the same from the arch sizes by the paper's Eq. (1); the two agree when every disk "
     "has two supports"),
    ("phi_bulk", "φ bulk", "packing fraction of the slab away from the base and the free "
     "surface"),
    ("arches_per_disk", "arches per disk", "number of arches / number of disks"),
)

#: the columns of ``granarch analyze``'s table of silo archives that it names in words:
#: (column of :func:`granarch.analysis.silo_stats.silo_summary`, header, unit and meaning); any
#: other column is printed under its own name
SILO_COLUMNS = (
    ("outlet_width", "D [d]", "outlet width, in disk diameters d"),
    ("records", "records", "records pooled (each archive's first flow left out)"),
    ("clogs", "clogs", "clogs counted, one per avalanche"),
    ("censored", "censored", "flows that had not clogged when the record ended"),
    ("mean_avalanche", "avalanche [disks]", "mean avalanche size: disks out per clog"),
    ("arch_found", "arch found", "fraction of clogs with an arch over the outlet"),
    ("arches", "arches", "clogging arches found"),
    ("mean_arch_size", "arch [disks]", "mean size of the clogging arch"),
    ("mean_aspect_ratio", "aspect ratio", "mean height / half-span of the clogging arch"),
    ("mean_max_angle", "max angle [°]", "mean largest vertex angle of the arch, in degrees"),
    ("with_defect", "with defect", "fraction of arches with a vertex angle above 180°"),
    ("angles", "angles", "vertex angles of the arches"),
    ("below_180", "below 180°", "fraction of the vertex angles below 180°"),
    ("broken", "broken", "fraction of vibrated clogs that broke"),
    ("mean_break_time", "break time [√(d/g)]", "mean time to break a clog by vibration"),
)


def format_tap_statistics(agg) -> str:
    """The table ``granarch analyze`` prints for run archives, with its legend.

    Parameters
    ----------
    agg : pandas.DataFrame
        :func:`granarch.experiments.ensemble.aggregate` of the archives.

    Returns
    -------
    str
        One row per (branch, Γ): each statistic as mean ± standard error, the headers in
        words, then a legend of the columns.
    """
    import numpy as np

    heads = [h for _, h, _ in TAP_COLUMNS]
    widths = [max(len(h), 19) for h in heads]
    lines = [f"{'branch':>12} {'Γ [g]':>7} {'taps':>5} "
             + " ".join(f"{h:>{w}}" for h, w in zip(heads, widths, strict=True))]
    lines.append("-" * len(lines[0]))
    for _, r in agg.iterrows():
        cells = []
        for (s, _, _), w in zip(TAP_COLUMNS, widths, strict=True):
            m, e = r[f"{s}_mean"], r[f"{s}_err"]
            cell = f"{m:.4f} ± {e:.4f}" if np.isfinite(e) else f"{m:.4f} (no error)"
            cells.append(f"{cell:>{w}}")
        lines.append(f"{r['branch']:>12} {r['gamma']:7.4g} {int(r['n_taps']):5d} "
                     + " ".join(cells))
    lines += ["",
              "Each cell: mean ± standard error over the taps at that branch and Γ (the taps "
              "of one fixed-Γ run",
              "are correlated: their error uses the run's statistical inefficiency; runs are "
              "independent); \"(no error)\": too few taps to estimate one.",
              "All the statistics are dimensionless. Γ: peak acceleration of the tap, in g; "
              "taps: taps pooled."]
    lines += [f"  {h}: {what}" for _, h, what in TAP_COLUMNS]
    return "\n".join(lines)


def format_silo_summary(summary) -> str:
    """The table ``granarch analyze`` prints for silo archives, with its legend.

    Parameters
    ----------
    summary : pandas.DataFrame
        :func:`granarch.analysis.silo_stats.silo_summary` of the records (one row per outlet
        width); its numbers are printed as they are.

    Returns
    -------
    str
        The table with its headers in words and units, a line saying that each silo's first
        flow is left out, and a legend of the columns.
    """
    import math

    import pandas as pd

    names = {c: (h, what) for c, h, what in SILO_COLUMNS}

    def cell(v) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    def err_of(c):
        for e in (f"{c}_err", "avalanche_err" if c == "mean_avalanche" else None):
            if e in summary.columns:
                return e
        return None

    shown, paired = {}, set()
    for c in summary.columns:
        if c in paired:
            continue
        e = err_of(c)
        head = names.get(c, (c, ""))[0]
        if e is None:
            shown[head] = [cell(v) for v in summary[c]]
            continue
        paired.add(e)
        shown[head] = [cell(m) + (f" ± {s:.2g}" if isinstance(s, float) and math.isfinite(s)
                                  else "") for m, s in zip(summary[c], summary[e],
                                                           strict=True)]
    lines = [pd.DataFrame(shown).to_string(index=False), "",
             "Each silo's first flow (record 0, from the filled silo, not from a broken clog) "
             "is left out.",
             "Each ± is the standard error of the mean. Lengths in disk diameters d, angles "
             "in degrees, times in √(d/g)."]
    lines += [f"  {names[c][0]}: {names[c][1]}" for c in summary.columns if c in names]
    return "\n".join(lines)


def _check_silo_sizes(paths, args) -> None:
    """UsageError when silo archives of different sizes (bed.n) would be pooled without
    ``--pool``."""
    from ..io import silo_archive as S

    sizes = {p: S.read_silo_config(p).bed.n for p in paths}
    if len(set(sizes.values())) > 1 and not getattr(args, "pool", False):
        listed = ", ".join(f"{p} ({n} disks)" for p, n in sizes.items())
        raise UsageError(f"analyze: these silos have different sizes: {listed}; their "
                         "records at the same outlet width would be pooled into one mean: "
                         "analyze each size apart, or pass --pool to pool them anyway")


def _analyze_silos(args, paths) -> int:
    """``granarch analyze`` of silo archives: the avalanche and clogging-arch tables."""
    import pandas as pd

    from ..analysis.silo_stats import silo_summary
    from ..io import silo_archive as S
    from ..io.tables import write_csv, write_json

    def joined(read):
        return pd.concat([read(p).assign(archive=str(p)) for p in paths], ignore_index=True)

    _check_silo_sizes(paths, args)
    if args.output:
        out = Path(args.output)
        if out.exists() and not out.is_dir():
            raise NotADirectoryError(f"-o {out}: exists and is not a folder")
        _refuse_existing([out / n for n in ("clogs.csv", "angles.csv", "exit_times.csv",
                                            "summary.csv", "summary.json")], args.overwrite)
    clogs = joined(S.read_clogs)
    angles = joined(S.read_angles)
    summary = silo_summary(clogs, angles)
    if not args.quiet:
        print(format_silo_summary(summary))
    if args.output:
        write_csv(out / "clogs.csv", clogs)
        write_csv(out / "angles.csv", angles)
        write_csv(out / "exit_times.csv", joined(S.read_exit_times))
        write_csv(out / "summary.csv", summary)
        write_json(out / "summary.json", summary)
        _say(args, f"wrote {out / 'clogs.csv'}, {out / 'angles.csv'}, "
             f"{out / 'exit_times.csv'}, {out / 'summary.csv'}, {out / 'summary.json'}")
    return 0


# --------------------------------------------------------------------------- static
def add_static(p):
    p.add_argument("--overwrite", action="store_true",
                   help="replace arches.csv, disks.csv and structure.json in OUTPUT if they "
                   "exist (default: refuse and exit with 2)")
    p.add_argument("positions", metavar="POSITIONS",
                   help="CSV file with a header x, y[, radius], lengths in disk diameters [d]")
    p.add_argument("--width", type=float, required=True, metavar="W",
                   help="required: box width, the distance between the side walls [d]")
    p.add_argument("--criterion", choices=("random", "lowest"), default="random",
                   help="how to choose each disk's two supports among the pairs of its "
                   "contacts that could hold it (paper Sec. V): random = one such pair at "
                   "random (seeded by --seed), lowest = the pair whose two supporting bodies "
                   "have the lowest mean height (default: random)")
    p.add_argument("--contact-tol", type=float, default=0.02, metavar="GAP",
                   help="largest gap between two surfaces that still counts as a contact "
                   "[d] (default: 0.02)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the random choice of --criterion random (default: 0)")
    p.add_argument("--radius", type=float, default=0.5, metavar="R",
                   help="disk radius when the file has no radius column [d] (default: 0.5)")
    p.add_argument("--left-x", type=float, default=0.0, metavar="X",
                   help="x of the left wall in the file's frame [d] (default: 0)")
    p.add_argument("--base-y", type=float, default=0.0, metavar="Y",
                   help="y of the base in the file's frame [d] (default: 0)")
    p.add_argument("-o", "--output", default="static-output", metavar="DIR",
                   help="folder for arches.csv, disks.csv, structure.json (default: "
                   "./static-output)")


def cmd_static(args) -> int:
    from ..experiments.static_file import analyze_positions_file

    src = _input_file(args.positions, "positions file")
    _float_option("--width", args.width, positive=True)
    _float_option("--contact-tol", args.contact_tol)
    _float_option("--radius", args.radius, positive=True)
    _float_option("--left-x", args.left_x, lo=None)
    _float_option("--base-y", args.base_y, lo=None)
    _int_option("--seed", args.seed, 0)
    r = analyze_positions_file(src, args.width, args.output, criterion=args.criterion,
                               contact_tol=args.contact_tol, seed=args.seed,
                               radius=args.radius, left_x=args.left_x, base_y=args.base_y,
                               overwrite=args.overwrite)
    _say(args, f"{r['n_disks']} disks, {r['n_arches']} arches "
         f"({r['arches_per_disk']:.4f} per disk)")
    top = len(r["n_s"])
    sizes = ", ".join(map(str, range(1, top + 1))) if top <= 3 else f"1, 2, ..., {top}"
    _say(args, f"n(s) for s = {sizes} (s = 1: disks in no arch; s >= 2: arches of s "
         f"disks): {r['n_s']}")
    phi = r["phi_bulk"]
    phi = (f"{phi:.4f}" if math.isfinite(phi) else
           "not measured (the bed is too thin for a bulk slab away from base and surface)")
    _say(args, f"⟨z⟩_support: {r['z_support_direct']:.3f} (contacts), "
         f"{r['z_support_eq1']:.3f} (Eq. 1); φ bulk {phi}")
    _say(args, f"wrote {r['arches_csv']}, {r['disks_csv']}, {r['structure_json']}")
    return 0


# --------------------------------------------------------------------------- image
def add_image(p):
    p.add_argument("photos", metavar="PHOTO", nargs="+",
                   help="photographs of the cell (PNG, TIFF, JPEG), gravity down the image")
    p.add_argument("-o", "--output", default="image-output", metavar="DIR",
                   help="folder for STEM_positions.csv, STEM_arches.csv, STEM_overlay.png per "
                   "photograph and summary.csv (default: ./image-output)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace output files that exist (default: refuse and exit with 2)")
    p.add_argument("--px-per-d", type=float, default=None, metavar="PX",
                   help="pixels per diameter of the largest disks [px] (default: measured)")
    p.add_argument("--lighting", choices=("auto", "back", "front"), default="auto",
                   help="back = dark disks on a bright field, front = bright disks on a dark "
                   "field (default: auto, from the base and the field above the bed)")
    p.add_argument("--box", type=float, nargs=3, default=None, metavar=("X0", "X1", "YBASE"),
                   help="inner edges of the left wall, right wall and base [px] (default: "
                   "detected from the cell's frame)")
    p.add_argument("--radius-classes", default="auto", metavar="R,R,...|auto|none",
                   help="nominal radii [d], comma-separated; auto = cluster the measured "
                   "radii; none = keep them (default: auto)")
    p.add_argument("--contact-tol", type=float, default=None, metavar="GAP",
                   help="largest gap counted as a contact [d] (default: max(0.02, "
                   "3 sqrt(2) sigma_pos) from the detection error)")
    p.add_argument("--criterion", choices=("random", "lowest"), default="random",
                   help="static criterion, as in `granarch static` (default: random)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of --criterion random (default: 0)")


def cmd_image(args) -> int:
    from ..experiments.image_series import analyze_images

    if args.px_per_d is not None:
        _float_option("--px-per-d", args.px_per_d, positive=True)
    if args.contact_tol is not None:
        _float_option("--contact-tol", args.contact_tol)
    _int_option("--seed", args.seed, 0)
    rc = args.radius_classes.strip().lower()
    if rc == "auto":
        classes = "auto"
    elif rc == "none":
        classes = None
    else:
        try:
            classes = [float(v) for v in rc.split(",")]
        except ValueError:
            raise UsageError(f"--radius-classes {args.radius_classes!r}: give auto, none or "
                             "radii in d separated by commas") from None
    progress = None
    if _progress(args):
        from tqdm import tqdm

        progress = lambda it: tqdm(it, desc="photographs", unit="photo")
    summary, failed = analyze_images(
        args.photos, args.output, px_per_d=args.px_per_d, lighting=args.lighting,
        box=args.box, radius_classes=classes, contact_tol=args.contact_tol,
        criterion=args.criterion, seed=args.seed, overwrite=args.overwrite,
        progress=progress)
    ok = summary[summary["status"] == "ok"]
    for _, r in ok.iterrows():
        _say(args, f"{r['image']}: {int(r['n_disks'])} disks, {int(r['n_arches'])} arches, "
             f"{r['px_per_d']:.2f} px per d, contact tol {r['contact_tol']:.3g} d")
    _say(args, f"wrote {len(ok)} of {len(summary)} photographs' files and "
         f"{Path(args.output) / 'summary.csv'}")
    for path, why in failed:
        print(f"{PROG}: error: {path}: {why}", file=sys.stderr)
    return 2 if failed else 0


# --------------------------------------------------------------------------- export
def add_export(p):
    p.add_argument("archive", metavar="ARCHIVE",
                   help="run archive (.h5) holding the tap to export, or a silo archive "
                   "holding the clog to export (with the clogging arch marked)")
    p.add_argument("--tap", type=int, default=-1,
                   help="tap index, 0 the first, negative counted from the end (default: -1, "
                   "the last tap)")
    p.add_argument("--clog", type=int, default=-1,
                   help="silo archives: record index, negative counted from the end; the "
                   "files get a column clogging_arch, 1 for the arch's disks (default: -1)")
    p.add_argument("-o", "--output", default="export", metavar="DIR",
                   help="folder for tap-XXXXX.dump and .bonds (OVITO) and .vtu (ParaView) "
                   "(default: ./export)")
    _add_overwrite_option(p, "the .dump, .bonds and .vtu files of this tap or clog in OUTPUT")


def cmd_export(args) -> int:
    from ..io.archive import n_taps
    from ..io.export import export_clog, export_tap
    from ..io.silo_archive import is_silo_archive, n_clogs

    path = _input_file(args.archive)
    if is_silo_archive(path):
        option, k, n, what, export = "--clog", args.clog, n_clogs(path), "records", export_clog
    else:
        option, k, n, what, export = "--tap", args.tap, n_taps(path), "finished taps", export_tap
    if not -n <= k < n:
        raise UsageError(f"{option} {k}: {path} has {n} {what} "
                         f"(valid: 0..{n - 1} or -{n}..-1)")
    stem = Path(args.output) / f"{option[2:]}-{k % n:05d}"
    _refuse_existing([stem.with_suffix(s) for s in (".dump", ".bonds", ".vtu")],
                     args.overwrite)
    for p in export(path, k, args.output):
        _say(args, f"wrote {p}")
    return 0


# -------------------------------------------------------------------------- figures
def add_figures(p):
    p.add_argument("archives", nargs="+", metavar="ARCHIVE",
                   help="run archives (.h5): annealing ramps give Figs. 3-4, configurations "
                   "at Γ = 0.71 and 4.99 (fixed-Γ runs, else the ramps) Figs. 2, 5-7; or "
                   "silo archives (all of them, of one or more outlet widths): the clog "
                   "with its arch, avalanche sizes, mean avalanche against D, arch shapes, "
                   "breaking by vibration, the discharge curve (docs/silo.md)")
    p.add_argument("-o", "--output", default="figures", metavar="DIR",
                   help="folder for the PNG (200 dpi) and PDF files (default: ./figures)")
    _add_overwrite_option(p, "figures already in OUTPUT")


#: the names of the paper's figures that ``granarch figures`` writes (``NAME.png``, ``.pdf``)
PAPER_FIGURES = ("fig2_snapshots", "fig3_structure", "fig4_arches_per_disk",
                 "fig5_size_distribution", "fig6_spans", "fig7_static_criteria")


def _figure_files(outdir, names) -> list[Path]:
    return [Path(outdir) / f"{name}.{ext}" for name in names for ext in ("png", "pdf")]


def cmd_figures(args) -> int:
    from ..io.silo_archive import is_silo_archive

    paths = [_input_file(a) for a in args.archives]
    silo = [is_silo_archive(p) for p in paths]
    if any(silo):
        if not all(silo):
            raise UsageError("figures: give either run archives or silo archives, not both")
        from ..experiments.silo_figdata import SILO_FIGURES, make_silo_figures

        _refuse_existing(_figure_files(args.output, SILO_FIGURES), args.overwrite)
        written, skipped = make_silo_figures(paths, args.output)
        nothing = "no figure could be made: the silo archives hold no record"
    else:
        from ..experiments.figdata import make_figures

        _refuse_existing(_figure_files(args.output, PAPER_FIGURES), args.overwrite)
        written, skipped = make_figures(paths, args.output)
        nothing = ("no figure could be made: the archives hold no ramp and no "
                   "configuration at Γ = 0.71 or 4.99")
    for name, why in skipped.items():
        _say(args, f"skipped {name}: {why}")
    if not written:
        raise UsageError(nothing)
    for p in written:
        _say(args, f"wrote {p}")
    return 0


# ------------------------------------------------------------------------ reproduce
def add_reproduce(p):
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--quick", dest="preset", action="store_const", const="quick",
                   help="the paper's bed with small statistics (coarse ΔΓ = 0.6, 12 fixed-Γ "
                   "taps): a smoke test of the chain that decides little; minutes, its "
                   "estimate printed before it starts")
    g.add_argument("--standard", dest="preset", action="store_const", const="standard",
                   help="the paper's ΔΓ = 0.0134: one up-and-down cycle on each of 4 "
                   "independent beds, then 100 taps at Γ = 0.71 and 4.99 from each (its "
                   "core-hours are printed before it starts; measured wall time: "
                   "docs/performance.md)")
    g.add_argument("--full", dest="preset", action="store_const", const="full",
                   help="the paper's statistics: 2 cycles on 16 beds, 1000 taps at each "
                   "fixed Γ from each (its core-hours are printed before it starts: use a "
                   "cluster, docs/reproduction.md)")
    g.add_argument("--analyse-only", dest="preset", action="store_const", const="analyse",
                   help="run nothing: recompute the claims, figures and report from the "
                   "archives already in the output folder (of the --standard preset)")
    g.add_argument("--toy", dest="preset", action="store_const", const="toy",
                   help=argparse.SUPPRESS)
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address tcp://host:port of a running Dask scheduler (default: a "
                   "LocalCluster on this machine)")
    p.add_argument("--workers", type=int,
                   help="worker processes of the LocalCluster (default: the smaller of the "
                   "number of runs and the number of cores)")
    p.add_argument("--serial", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--beds", type=int, metavar="B",
                   help="independent beds (depositions), each with its ramp and its fixed-Γ "
                   "runs (default: the preset's, 4 for --standard)")
    p.add_argument("--runs", type=int, help=argparse.SUPPRESS)
    p.add_argument("--fixed-taps", type=int, help=argparse.SUPPRESS)
    p.add_argument("-o", "--output", default="reproduce-output", metavar="DIR",
                   help="folder for the archives, figures, report.md and claims.json; run "
                   "again with the same folder to continue (default: ./reproduce-output)")


#: what ``reproduce --quick`` says last
QUICK_NOTE = ("reproduce --quick is a smoke test: it checks that the whole chain runs, and its "
              "small statistics decide little (most verdicts are inconclusive by design); "
              "`granarch reproduce --standard` decides the claims.")


def reproduce_estimate(preset: str, plan, workers: int | None = None) -> str:
    """The line ``granarch reproduce`` prints before it starts: the plan's core-hours and
    the wall time on the cores free now.

    Parameters
    ----------
    preset : str
        The preset's name.
    plan : granarch.experiments.reproduce.ReproducePlan
        The plan (the preset's, with the command's changes).
    workers : int, optional
        ``--workers`` (default: one per bed, at most the usable cores).

    Returns
    -------
    str
        One line; every number comes from
        :func:`granarch.experiments.reproduce.estimate_core_hours` (the measured rate of each
        tap at its own Γ) and :func:`granarch.experiments.estimate.run_seconds`.
    """
    from ..experiments.estimate import format_duration, run_seconds
    from ..experiments.reproduce import estimate_core_hours

    hours = estimate_core_hours(plan)
    wall, usable, free = run_seconds(hours * 3600, workers or plan.runs)
    return (f"reproduce --{preset}: about {hours:.2g} core-hours of taps, about "
            f"{format_duration(wall)} here ({free:.1f} of {usable} cores free now; plus the "
            "first compilation and the analysis; up to twice that on a slow machine)")


def cmd_reproduce(args) -> int:
    from ..experiments.reproduce import PRESETS, reproduce

    over = {}
    if args.beds is not None:
        _int_option("--beds", args.beds, 2)
        over["runs"] = over["fixed_runs"] = args.beds
    if args.runs is not None:
        over["runs"] = args.runs
    if args.fixed_taps is not None:
        over["fixed_taps"] = args.fixed_taps
    preset = "standard" if args.preset == "analyse" else args.preset
    plan = PRESETS[preset]
    if args.preset != "analyse":
        from dataclasses import replace

        _say(args, reproduce_estimate(preset, replace(plan, **over) if over else plan,
                                      args.workers))
    r = reproduce(args.output, preset, scheduler=args.scheduler, n_workers=args.workers,
                  serial=args.serial, progress=_progress(args),
                  analyse_only=args.preset == "analyse", **over)
    if not args.quiet:
        for c in r["claims"]:
            print(f"[{c.verdict:>12}] {c.claim}: {c.measured}")
        print(f"report: {r['report']} ({r['wall_seconds']:.0f} s)")
        if preset == "quick":
            print(QUICK_NOTE)
    return 0


# ----------------------------------------------------------------------------- main
COMMANDS = {
    "demo": (add_demo, cmd_demo, "deposit a bed, tap it at Γ = 0.71 and 4.99, draw the arches"),
    "deposit": (add_deposit, cmd_deposit, "deposit a bed to rest"),
    "tap": (add_tap, cmd_tap, "tap a saved state at one Γ"),
    "anneal": (add_anneal, cmd_anneal, "annealing ramps of Γ (config TOML)"),
    "fixed": (add_fixed, cmd_fixed, "taps at a fixed Γ (config TOML)"),
    "resume": (add_resume, cmd_resume, "continue an interrupted run or silo"),
    "silo": (add_silo, cmd_silo, "discharge a 2D silo clog after clog (config TOML)"),
    "ensemble": (add_ensemble, cmd_ensemble, "independent runs on Dask"),
    "analyze": (add_analyze, cmd_analyze, "tap table and statistics per Γ of archives"),
    "static": (add_static, cmd_static, "arches of a positions file by a static criterion"),
    "image": (add_image, cmd_image, "arches from photographs of a packing (disk detection)"),
    "export": (add_export, cmd_export,
               "LAMMPS dump + bonds (OVITO) and VTU (ParaView) of one tap or clog"),
    "figures": (add_figures, cmd_figures,
                "the paper's Figs. 2-7 from run archives, or the silo's figures"),
    "reproduce": (add_reproduce, cmd_reproduce, "run everything and write a claims report"),
    "archive": (archive_cmd.add, archive_cmd.run,
                "what an archive is; copy, move, verify, truncate or pack it"),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    def common_options(default):
        common = argparse.ArgumentParser(add_help=False)
        common.add_argument("-q", "--quiet", action="store_true", default=default,
                            help="no progress bars or chatter (default: show them)")
        common.add_argument("-T", "--traceback", action="store_true", default=default,
                            help="show the full traceback on errors (default: a one-line "
                            "message)")
        return common

    # the subcommands' copies must not reset what was given before the subcommand
    common, sub_common = common_options(False), common_options(argparse.SUPPRESS)
    parser = argparse.ArgumentParser(
        prog=PROG, parents=[common],
        description="Tapped 2D granular packings and the arches inside them "
        "(Arevalo, Maza, Pugnaloni, PRE 74, 021303, 2006).",
        epilog="Units are reduced: lengths in disk diameters d, accelerations in g, time in "
        "sqrt(d/g). `granarch COMMAND --help` describes each option, its unit and its "
        "default. Start with `granarch demo`.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (add, func, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_, parents=[sub_common])
        add(p)
        p.set_defaults(func=func)
    return parser


def _input_errors() -> tuple[type[BaseException], ...]:
    from ..io.archive import ArchiveError
    from ..io.config import ConfigError
    from ..io.positions_csv import PositionsFileError

    return (UsageError, ConfigError, ArchiveError, PositionsFileError, FileNotFoundError,
            FileExistsError, IsADirectoryError, NotADirectoryError)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``granarch`` command line; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help, --version (0) and usage errors (2)
        return int(e.code) if isinstance(e.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    from ..engine.interrupt import stop_signals_as_interrupts

    # SIGTERM and SIGHUP stop a command as Ctrl-C does: what is finished is kept
    with stop_signals_as_interrupts():
        return _run_command(args)


def _run_command(args) -> int:
    """``args.func(args)``, its errors and interrupts turned into one line and a status."""
    from ..engine.interrupt import is_interrupt
    from ..engine.simulation import SimulationError

    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as e:
        return _interrupted(args, e)
    except SystemError as e:  # Ctrl-C inside compiled code that was not held back
        if not is_interrupt(e):
            raise
        return _interrupted(args, e)
    except Exception as e:
        if args.traceback:
            traceback.print_exc()
        bad_input = isinstance(e, _input_errors()) or (
            isinstance(e, ValueError) and not isinstance(e, SimulationError))
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        if not bad_input:
            msg = f"{type(e).__name__}: {msg}"
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2 if bad_input else 1


def _interrupted(args, exc: BaseException) -> int:
    """Say what an interrupted command kept; its status, 128 + the signal (130 Ctrl-C, 143
    SIGTERM, 129 SIGHUP)."""
    import signal

    from ..engine.interrupt import exit_status, interrupt_signal

    signum = interrupt_signal(exc)
    by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
    try:
        print(f"{PROG}: interrupted{by}{_interrupted_note(args, exc)}", file=sys.stderr)
    except OSError:  # SIGHUP: the terminal may be gone
        pass
    return exit_status(exc)


def _interrupted_note(args, exc: BaseException) -> str:
    """What an interrupted command kept and how to continue it (one line)."""
    from ..experiments.driver import RunInterrupted
    from ..io.archive import ArchiveError

    def kept(path: Path) -> str:
        from ..experiments.driver import kind_of_archive

        kind = kind_of_archive(path)
        try:
            have, planned = kind.count(path), kind.planned_in(path)
        except (ArchiveError, OSError):
            return ""
        return (f"; {path} keeps its {have} finished {kind.unit} of {planned}: continue "
                f"with `granarch resume {path}`")

    cmd = args.command
    if isinstance(exc, RunInterrupted) and cmd not in ("ensemble", "reproduce", "demo"):
        return kept(exc.path)
    if cmd in ("anneal", "fixed", "tap", "silo") and Path(args.output).is_file():
        return kept(Path(args.output))
    if cmd == "resume":
        return kept(Path(args.archive))
    if cmd in ("ensemble", "reproduce"):
        return (f"; the archives in {args.output} keep their finished taps: run the same "
                "command again to continue (finished runs are kept, interrupted ones "
                "resumed)")
    if cmd == "deposit":
        return "; nothing was written"
    return ""


def entry() -> None:
    """Console-script entry point."""
    try:
        code = main()
    except KeyboardInterrupt as e:  # before main could catch it (e.g. while importing)
        from ..engine.interrupt import exit_status

        print(f"{PROG}: interrupted", file=sys.stderr)
        code = exit_status(e)
    sys.exit(code)


