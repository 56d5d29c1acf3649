"""The ``granarch`` command: a thin table of subcommands over the library (ASE style).

Each subcommand is ``add_<name>(parser)`` + ``cmd_<name>(args) -> int``; :func:`main` parses,
dispatches and turns exceptions into one-line messages::

    granarch: error: <message>

Exit status: 0 success; 2 bad usage or bad input (unknown option, malformed config, positions
file or archive, a file that is missing or already there); 1 a failure while running (e.g. a
tap that did not settle). ``--traceback`` shows the full traceback instead; ``--quiet`` turns
progress bars and chatter off.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from .. import __version__

__all__ = ["main", "entry", "build_parser", "UsageError"]

PROG = "granarch"


class UsageError(ValueError):
    """Bad command-line input found after parsing (exit status 2)."""


def _say(args, *parts) -> None:
    if not getattr(args, "quiet", False):
        print(*parts)


def _progress(args) -> bool:
    return not getattr(args, "quiet", False)


def _write_table_csv(path: Path, cols: dict) -> Path:
    keys = list(cols)
    n = len(cols[keys[0]]) if keys else 0
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for i in range(n):
            w.writerow([_cell(cols[k][i]) for k in keys])
    return path


def _cell(v):
    import numpy as np

    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v


def _check_output(path: Path, overwrite: bool) -> None:
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists (pass --overwrite to replace it)")


def _load_cfg(path: str):
    from ..io.config import load_config

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file {p} not found")
    return load_config(p)


# ----------------------------------------------------------------------------- demo
def add_demo(p):
    p.add_argument("-o", "--output", default="demo-output", help="output folder "
                   "[default: ./demo-output]")
    p.add_argument("--n", type=int, default=512, help="number of disks [512]")
    p.add_argument("--width", type=float, default=13.91, help="box width [d] [13.91]")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--taps", type=int, default=3, help="taps at each Γ [3]")
    p.add_argument("--gammas", type=float, nargs="+", default=[0.71, 4.99],
                   help="tapping amplitudes [g] [0.71 4.99]")


def cmd_demo(args) -> int:
    from ..experiments.demo import run_demo

    if args.n < 2 or args.taps < 1:
        raise UsageError("--n must be >= 2 and --taps >= 1")
    _say(args, f"granarch demo: depositing {args.n} disks in a {args.width:g} d wide box, "
         f"then {args.taps} taps at Γ = {', '.join(f'{g:g}' for g in args.gammas)}")
    r = run_demo(args.output, n=args.n, width=args.width, seed=args.seed, taps=args.taps,
                 gammas=args.gammas, progress=_progress(args))
    print(r["table"])
    _say(args, f"\nsnapshot with the arches drawn: {r['snapshot']}")
    _say(args, f"archives: {', '.join(str(p) for p in r['archives'])}")
    where = Path(r["exports"][0]).parent.parent
    _say(args, f"OVITO and ParaView files (LAMMPS dump + bonds, VTU): {where}")
    _say(args, f"done in {r['wall_seconds']:.0f} s")
    return 0


# -------------------------------------------------------------------------- deposit
def add_deposit(p):
    p.add_argument("-o", "--output", required=True,
                   help="out.h5 (a run archive with the deposit as its start state, usable "
                   "as --start), out.npz (all state arrays) or out.csv (x, y, radius)")
    p.add_argument("--n", type=int, default=512)
    p.add_argument("--width", type=float, default=13.91, help="[d]")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--overwrite", action="store_true")


def cmd_deposit(args) -> int:
    import numpy as np

    from ..io.config import RunConfig

    out = Path(args.output)
    if out.suffix not in (".h5", ".npz", ".csv"):
        raise UsageError(f"-o {out}: the output must end in .h5, .npz or .csv")
    _check_output(out, args.overwrite)
    cfg = RunConfig().replace(**{"bed.n": args.n, "bed.width": args.width, "seed": args.seed,
                                 "protocol.kind": "fixed", "protocol.taps": 1})
    from ..experiments.runner import start_state

    sim = start_state(cfg, progress=_progress(args))
    rep = sim.last_settle
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".h5":
        from ..io import archive as A

        if out.exists():
            out.unlink()
        initial = {"positions": sim.positions.copy(), "velocities": sim.velocities.copy(),
                   "omega": sim.omega.copy(), "left": sim.left.copy(),
                   "right": sim.right.copy()}
        A.create_archive(out, cfg, [], sim.radii, initial, sim.state_dict(),
                         version=__version__)
    elif out.suffix == ".npz":
        np.savez(out, positions=sim.positions, velocities=sim.velocities, omega=sim.omega,
                 radii=sim.radii, left=sim.left, right=sim.right, width=args.width)
    else:
        with open(out, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["x", "y", "radius"])
            for (x, y), r in zip(sim.positions, sim.radii, strict=True):
                w.writerow([repr(float(x)), repr(float(y)), repr(float(r))])
    _say(args, f"deposited {sim.n} disks: {rep.steps} steps, {rep.sim_time:.1f} sqrt(d/g), "
         f"{rep.wall_seconds:.1f} s wall; {len(rep.unsupported)} disks without two supports")
    _say(args, f"wrote {out}")
    return 0


# ------------------------------------------------------------------------------ tap
def add_tap(p):
    p.add_argument("start", help="archive whose last state is tapped (e.g. from deposit)")
    p.add_argument("--gamma", type=float, required=True, help="peak acceleration [g]")
    p.add_argument("--taps", type=int, default=1)
    p.add_argument("-o", "--output", required=True, help="run archive to write (.h5)")
    p.add_argument("--overwrite", action="store_true")


def cmd_tap(args) -> int:
    from ..experiments.runner import run
    from ..io.archive import read_config

    start = Path(args.start)
    if not start.is_file():
        raise FileNotFoundError(f"archive {start} not found")
    cfg = read_config(start).replace(**{"protocol.kind": "fixed", "protocol.gamma": args.gamma,
                                        "protocol.taps": args.taps,
                                        "protocol.start": str(start.resolve())})
    out = Path(args.output)
    run(cfg, out, progress=_progress(args), overwrite=args.overwrite)
    return _print_taps(args, out)


def _print_taps(args, path: Path) -> int:
    from ..io.archive import read_taps

    t = read_taps(path)
    if not args.quiet:
        print(f"{'tap':>5} {'Γ [g]':>7} {'branch':>12} {'⟨z⟩':>6} {'zs(dir)':>7} "
              f"{'zs(Eq1)':>7} {'φ bulk':>7} {'arch/N':>7}")
        for j in range(len(t["tap"])):
            print(f"{t['tap'][j]:5d} {t['gamma'][j]:7.4g} {t['branch'][j]:>12} "
                  f"{t['z_mean'][j]:6.3f} {t['z_support_direct'][j]:7.3f} "
                  f"{t['z_support_eq1'][j]:7.3f} {t['phi_bulk'][j]:7.4f} "
                  f"{t['arches_per_disk'][j]:7.4f}")
        print(f"wrote {path}")
    return 0


# ------------------------------------------------------------------ anneal / fixed
def add_anneal(p):
    p.add_argument("config", help="run config (TOML)")
    p.add_argument("-o", "--output", required=True, help="run archive to write (.h5)")
    p.add_argument("--overwrite", action="store_true")


def cmd_anneal(args) -> int:
    from ..experiments.runner import run

    cfg = _load_cfg(args.config).replace(**{"protocol.kind": "anneal"})
    return _run_to_archive(run, cfg, args)


def _run_to_archive(run, cfg, args) -> int:
    """Run ``cfg`` into the archive ``args.output`` (anneal and fixed share this)."""
    out = Path(args.output)
    run(cfg, out, progress=_progress(args), overwrite=args.overwrite)
    _say(args, f"wrote {out}")
    return 0


def add_fixed(p):
    p.add_argument("config", help="run config (TOML)")
    p.add_argument("-o", "--output", required=True, help="run archive to write (.h5)")
    p.add_argument("--gamma", type=float, help="override protocol.gamma [g]")
    p.add_argument("--taps", type=int, help="override protocol.taps")
    p.add_argument("--start", help="archive whose last state is the start (protocol.start)")
    p.add_argument("--overwrite", action="store_true")


def cmd_fixed(args) -> int:
    from ..experiments.runner import run

    over = {"protocol.kind": "fixed"}
    if args.gamma is not None:
        over["protocol.gamma"] = args.gamma
    if args.taps is not None:
        over["protocol.taps"] = args.taps
    if args.start is not None:
        start = Path(args.start)
        if not start.is_file():
            raise FileNotFoundError(f"--start archive {start} not found")
        over["protocol.start"] = str(start.resolve())
    cfg = _load_cfg(args.config).replace(**over)
    return _run_to_archive(run, cfg, args)


def add_resume(p):
    p.add_argument("archive", help="run archive to continue")


def cmd_resume(args) -> int:
    from ..experiments.runner import n_done, resume

    path = Path(args.archive)
    if not path.is_file():
        raise FileNotFoundError(f"archive {path} not found")
    before = n_done(path)
    resume(path, progress=_progress(args))
    after = n_done(path)
    _say(args, f"{path}: {before[0]} -> {after[0]} of {after[1]} taps")
    return 0


# ------------------------------------------------------------------------- ensemble
def add_ensemble(p):
    p.add_argument("config", help="member run config (TOML)")
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--scheduler", help="Dask scheduler address tcp://host:port "
                   "[default: a LocalCluster on this machine]")
    p.add_argument("--workers", type=int, help="workers of the LocalCluster")
    p.add_argument("--serial", action="store_true", help="no Dask, one run after the other")
    p.add_argument("-o", "--output", required=True, help="output folder")


def cmd_ensemble(args) -> int:
    from ..experiments.ensemble import aggregate, run_ensemble

    if args.runs < 1:
        raise UsageError(f"--runs must be >= 1, got {args.runs}")
    cfg = _load_cfg(args.config)
    out = Path(args.output)
    res = run_ensemble(cfg, out, args.runs, scheduler=args.scheduler, n_workers=args.workers,
                       serial=args.serial, progress=_progress(args))
    agg = aggregate([r["path"] for r in res])
    _write_table_csv(out / "aggregate.csv", agg)
    (out / "summaries.json").write_text(json.dumps(_jsonable(res), indent=2))
    for r in res:
        _say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_taps']} taps -> {r['path']}")
    _say(args, f"wrote {out / 'aggregate.csv'} and {out / 'summaries.json'}")
    return 0


def _jsonable(obj):
    from ..experiments.static_file import to_jsonable

    return to_jsonable(obj)


# -------------------------------------------------------------------------- analyze
def add_analyze(p):
    p.add_argument("archives", nargs="+", help="run archive(s)")
    p.add_argument("-o", "--output", help="folder for taps.csv, aggregate.csv, aggregate.json")


def cmd_analyze(args) -> int:
    import numpy as np

    from ..experiments.ensemble import aggregate
    from ..io.archive import read_taps

    paths = [Path(a) for a in args.archives]
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"archive {p} not found")
    tables = [read_taps(p) for p in paths]
    if not any(len(t["tap"]) for t in tables):
        raise UsageError("no finished taps in " + ", ".join(map(str, paths)))
    agg = aggregate(paths)
    stats = ("z_mean", "z_support_direct", "z_support_eq1", "phi_bulk", "arches_per_disk")
    if not args.quiet:
        print(f"{'branch':>12} {'Γ [g]':>7} {'taps':>5} " +
              " ".join(f"{s:>20}" for s in stats))
        for i in range(len(agg["gamma"])):
            cells = []
            for s in stats:
                m, e = agg[f"{s}_mean"][i], agg[f"{s}_sem"][i]
                cells.append(f"{m:10.4f} ± {e:7.4f}" if np.isfinite(e) else f"{m:20.4f}")
            print(f"{agg['branch'][i]:>12} {agg['gamma'][i]:7.4g} {agg['n_taps'][i]:5d} "
                  + " ".join(f"{c:>20}" for c in cells))
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        cols = {}
        for p, t in zip(paths, tables, strict=True):
            n = len(t["tap"])
            for k, v in {"archive": [str(p)] * n, **t}.items():
                cols.setdefault(k, []).extend(list(v))
        _write_table_csv(out / "taps.csv", cols)
        _write_table_csv(out / "aggregate.csv", agg)
        (out / "aggregate.json").write_text(json.dumps(_jsonable(agg), indent=2))
        _say(args, f"wrote {out / 'taps.csv'}, {out / 'aggregate.csv'}, "
             f"{out / 'aggregate.json'}")
    return 0


# --------------------------------------------------------------------------- static
def add_static(p):
    p.add_argument("positions", help="CSV with header x, y[, radius] [d]")
    p.add_argument("--width", type=float, required=True, help="box width [d]")
    p.add_argument("--criterion", choices=("random", "lowest"), default="random")
    p.add_argument("--contact-tol", type=float, default=0.02, help="contact gap [d] [0.02]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--radius", type=float, default=0.5, help="radius without a column [d]")
    p.add_argument("--left-x", type=float, default=0.0, help="left wall in the file [d]")
    p.add_argument("--base-y", type=float, default=0.0, help="base in the file [d]")
    p.add_argument("-o", "--output", default="static-output", help="output folder")


def cmd_static(args) -> int:
    from ..experiments.static_file import analyze_positions_file

    src = Path(args.positions)
    if not src.is_file():
        raise FileNotFoundError(f"positions file {src} not found")
    r = analyze_positions_file(src, args.width, args.output, criterion=args.criterion,
                               contact_tol=args.contact_tol, seed=args.seed,
                               radius=args.radius, left_x=args.left_x, base_y=args.base_y)
    _say(args, f"{r['n_disks']} disks, {r['n_arches']} arches "
         f"({r['arches_per_disk']:.4f} per disk), n(s) = {r['n_s']}")
    _say(args, f"⟨z⟩_support: {r['z_support_direct']:.3f} (contacts), "
         f"{r['z_support_eq1']:.3f} (Eq. 1); φ bulk {r['phi_bulk']}")
    _say(args, f"wrote {r['arches_csv']}, {r['disks_csv']}, {r['structure_json']}")
    return 0


# --------------------------------------------------------------------------- export
def add_export(p):
    p.add_argument("archive")
    p.add_argument("--tap", type=int, default=-1, help="tap index (negative: from the end)")
    p.add_argument("-o", "--output", default="export", help="output folder")


def cmd_export(args) -> int:
    from ..io.export import export_tap

    path = Path(args.archive)
    if not path.is_file():
        raise FileNotFoundError(f"archive {path} not found")
    from ..io.archive import n_taps

    n = n_taps(path)
    if not -n <= args.tap < n:
        raise UsageError(f"--tap {args.tap}: {path} has {n} finished taps "
                         f"(valid: 0..{n - 1} or -{n}..-1)")
    for p in export_tap(path, args.tap, args.output):
        _say(args, f"wrote {p}")
    return 0


# -------------------------------------------------------------------------- figures
def add_figures(p):
    p.add_argument("archives", nargs="+", help="run archives (ramps and/or fixed-Γ runs)")
    p.add_argument("-o", "--output", default="figures", help="output folder")


def cmd_figures(args) -> int:
    from ..plots import make_figures

    paths = [Path(a) for a in args.archives]
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"archive {p} not found")
    written = make_figures(paths, args.output)
    if not written:
        raise UsageError("no figure could be made: the archives hold no ramp and no "
                         "configuration at Γ = 0.71 or 4.99")
    for p in written:
        _say(args, f"wrote {p}")
    return 0


# ------------------------------------------------------------------------ reproduce
def add_reproduce(p):
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--quick", dest="preset", action="store_const", const="quick",
                   help="small statistics, < 10 min on 2 cores")
    g.add_argument("--full", dest="preset", action="store_const", const="full",
                   help="the paper's statistics (days on a laptop: use a cluster)")
    g.add_argument("--toy", dest="preset", action="store_const", const="toy",
                   help=argparse.SUPPRESS)
    p.add_argument("--scheduler", help="Dask scheduler address tcp://host:port")
    p.add_argument("--workers", type=int, help="workers of the LocalCluster")
    p.add_argument("--serial", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--runs", type=int, help=argparse.SUPPRESS)
    p.add_argument("--fixed-taps", type=int, help=argparse.SUPPRESS)
    p.add_argument("-o", "--output", default="reproduce-output", help="output folder")


def cmd_reproduce(args) -> int:
    from ..experiments.reproduce import reproduce

    over = {}
    if args.runs is not None:
        over["runs"] = args.runs
    if args.fixed_taps is not None:
        over["fixed_taps"] = args.fixed_taps
    r = reproduce(args.output, args.preset, scheduler=args.scheduler, n_workers=args.workers,
                  serial=args.serial, progress=_progress(args), **over)
    if not args.quiet:
        for c in r["claims"]:
            print(f"[{c['verdict']:>12}] {c['claim']}: {c['measured']}")
        print(f"report: {r['report']} ({r['wall_seconds']:.0f} s)")
    return 0


# ----------------------------------------------------------------------------- main
COMMANDS = {
    "demo": (add_demo, cmd_demo, "deposit a bed, tap it at Γ = 0.71 and 4.99, draw the arches"),
    "deposit": (add_deposit, cmd_deposit, "deposit a bed to rest"),
    "tap": (add_tap, cmd_tap, "tap a saved state at one Γ"),
    "anneal": (add_anneal, cmd_anneal, "annealing ramps of Γ (config TOML)"),
    "fixed": (add_fixed, cmd_fixed, "taps at a fixed Γ (config TOML)"),
    "resume": (add_resume, cmd_resume, "continue an interrupted run"),
    "ensemble": (add_ensemble, cmd_ensemble, "independent runs on Dask"),
    "analyze": (add_analyze, cmd_analyze, "tap table and statistics per Γ of archives"),
    "static": (add_static, cmd_static, "arches of a positions file by a static criterion"),
    "export": (add_export, cmd_export,
               "LAMMPS dump + bonds (OVITO) and VTU (ParaView) of one tap"),
    "figures": (add_figures, cmd_figures, "the paper's Figs. 2-7 from archives"),
    "reproduce": (add_reproduce, cmd_reproduce, "run everything and write a claims report"),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    def common_options(default):
        common = argparse.ArgumentParser(add_help=False)
        common.add_argument("-q", "--quiet", action="store_true", default=default,
                            help="no progress bars or chatter")
        common.add_argument("-T", "--traceback", action="store_true", default=default,
                            help="show the full traceback on errors")
        return common

    # the subcommands' copies must not reset what was given before the subcommand
    common, sub_common = common_options(False), common_options(argparse.SUPPRESS)
    parser = argparse.ArgumentParser(
        prog=PROG, parents=[common],
        description="Tapped 2D granular packings and the arches inside them "
        "(Arevalo, Maza, Pugnaloni, PRE 74, 021303, 2006).")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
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
    from ..engine.simulation import SimulationError

    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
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


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
