"""What the ``granarch`` commands share: the usage error, the chatter, the checks of options,
inputs and outputs, the options several commands have, and running a config into an archive.

A command module (``granarch.cli.<command>``) has ``add(parser)`` and ``run(args) -> int``
(:mod:`granarch.cli.runs` has a pair for ``anneal`` and one for ``fixed``) and imports its
helpers from here; :mod:`granarch.cli.main` dispatches to it.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tomllib
from pathlib import Path

__all__ = ["PROG", "UsageError"]

PROG = "granarch"


class UsageError(ValueError):
    """Bad command-line input found after parsing (exit status 2)."""


def say(args, *parts) -> None:
    """Print ``parts`` on stdout unless ``-q``."""
    if not getattr(args, "quiet", False):
        print(*parts)


def show_progress(args) -> bool:
    """Progress bars are shown unless ``-q``."""
    return not getattr(args, "quiet", False)



def check_output(path: Path, overwrite: bool, *, option: str = "-o") -> None:
    """Refuse an output that exists (without ``--overwrite``) or whose folder does not."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option} {path}: the folder {parent} does not exist")
    if path.is_symlink():
        raise UsageError(f"{option} {path}: is a symbolic link; granarch does not write "
                         "through links (give the real path)")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder; give a file name")
    if path.exists() and not overwrite:
        what = ""
        if path.suffix == ".h5":
            from ..experiments.driver import archive_progress
            from ..io.archive import ArchiveError

            with contextlib.suppress(ArchiveError):
                what = f" ({archive_progress(path)}; continue it with `granarch resume {path}`)"
        raise FileExistsError(f"{path} already exists{what}: pass --overwrite to replace it")


def refuse_existing(paths, overwrite: bool) -> None:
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


def add_overwrite_option(p, what: str) -> None:
    """``--overwrite``: replace the files ``what`` names if they exist."""
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace {what} if they exist (default: refuse and exit with 2)")


def add_dask_options(p, runs: str, serial_help: str | None = None) -> None:
    """``--scheduler``, ``--workers`` and ``--serial``: where the independent runs go
    (``runs`` names how many there are, for the default of ``--workers``). Without
    ``serial_help`` there is no ``--serial``: the runs go to Dask only when ``--workers`` or
    ``--scheduler`` is given, and otherwise run one after the other in this process."""
    local = ("a LocalCluster on this machine" if serial_help is not None else
             "in this process, unless --workers is given")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help=f"address tcp://host:port of a running Dask scheduler (default: "
                   f"{local})")
    workers = (f"worker processes of the LocalCluster (default: the smaller of {runs} and "
               "the number of cores)" if serial_help is not None else
               f"the {runs} on a Dask LocalCluster of this many worker processes (default: "
               "none, one after the other in this process)")
    p.add_argument("--workers", type=int, help=workers)
    if serial_help is not None:
        p.add_argument("--serial", action="store_true", help=serial_help)


def not_its_own_start(start: Path, output: str) -> None:
    """UsageError when the output archive is the archive the run starts from."""
    out = Path(output)
    if out.exists() and out.resolve() == start.resolve():
        raise UsageError(f"-o {output} is the start archive itself: --overwrite would delete "
                         "the state the run starts from; write to another file, e.g. "
                         f"-o {out.with_name(out.stem + '-taps.h5')}")


def input_file(path, what: str = "archive") -> Path:
    """``path`` as a Path, or FileNotFoundError "``what`` ``path`` not found"."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} {p} not found")
    return p


def int_option(name: str, value, lo: int) -> int:
    if value is None:
        return value
    if value < lo:
        raise UsageError(f"{name} must be >= {lo}, got {value}")
    return value


def float_option(name: str, value, *, lo: float | None = 0.0, positive: bool = False):
    if value is None:
        return value
    if not math.isfinite(value) or (lo is not None and value < lo) or (positive and value <= 0):
        want = "> 0" if positive else (f">= {lo:g}" if lo is not None else "finite")
        raise UsageError(f"{name} must be finite and {want}, got {value}")
    return value


def add_set_option(p, after: str = "", example: str = "protocol.gamma=4.99") -> None:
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


def add_archive_output(p, what: str = "run archive to write (.h5)") -> None:
    """``-o FILE``, the archive that ``tap``, ``anneal``, ``fixed`` and ``silo`` write, and
    ``--overwrite``."""
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help=f"required: {what}")
    p.add_argument("--overwrite", action="store_true",
                   help="replace OUTPUT if it exists (default: refuse and exit with 2; an "
                   "interrupted run continues with `granarch resume`)")


def add_force_kind_option(p) -> None:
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


def apply_sets(cfg, args):
    from ..io.config import ConfigError

    sets = _parse_sets(getattr(args, "set_values", None))
    if not sets:
        return cfg
    try:
        return cfg.replace(**sets)
    except ConfigError as exc:
        raise ConfigError(f"--set: {exc}") from exc


def load_cfg(path: str):
    from ..io.config import load_config

    return load_config(input_file(path, "config file"))


def add_bed(p):
    """``--n`` and ``--width``: the bed of a new deposition (defaults: the paper's)."""
    p.add_argument("--n", type=int, default=512, metavar="N",
                   help="number of disks (default: 512, the paper's bed)")
    p.add_argument("--width", type=float, default=13.91, metavar="W",
                   help="box width [d] (default: 13.91, the paper's box)")


def force_kind(cfg, kind: str, args, **over):
    """``cfg`` with the ``--set`` values of ``args``, then ``over``, and ``protocol.kind =
    kind``; a config of the other kind (after ``--set``) is refused unless
    ``--force-kind`` is given (and then the command says what it runs)."""
    from ..io.config import PROTOCOL_KINDS

    have = _parse_sets(getattr(args, "set_values", None)).get("protocol.kind",
                                                              cfg.protocol.kind)
    if have not in PROTOCOL_KINDS:
        apply_sets(cfg, args)  # the error that names the key
    if have != kind and not getattr(args, "force_kind", False):
        article = "an" if have[0] in "aeiou" else "a"
        output = getattr(args, "output", None) or f"{have}.h5"
        raise UsageError(
            f"{args.config} is {article} {have} config (protocol.kind is {have!r}), but "
            f"`granarch {kind}` runs "
            f"{'annealing ramps' if kind == 'anneal' else 'taps at a fixed Γ'}: run it with "
            f"`granarch {have} {args.config} -o {output}`, or pass --force-kind to run it "
            f"as {kind}")
    # the --set keys are keys of a run of the command's kind (a silo config has no taps)
    cfg = apply_sets(cfg.replace(**{"protocol.kind": kind}), args)
    cfg = cfg.replace(**{**over, "protocol.kind": kind})
    if have != kind:
        from ..experiments.runner import gamma_schedule

        p = cfg.protocol
        what = (f"{p.taps} taps at Γ = {p.gamma:g}" if kind == "fixed" else
                f"{len(gamma_schedule(cfg))} taps, ramps of Γ from 0 to {p.gamma_max:g} in "
                f"steps of {p.dgamma:g}, {p.cycles} cycles")
        print(f"{PROG}: {args.config} is a {have} config; --force-kind: running it as "
              f"{kind}: {what}", file=sys.stderr)
    return cfg


def add_yes_option(p) -> None:
    p.add_argument("--yes", action="store_true",
                   help="run a plan estimated to take more than a week of one core "
                   "(default: refuse it and exit with 2, saying how long it would take)")


def check_plan(cfg, args, runs: int = 1) -> None:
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


def _not_an_input(out: Path, source: Path, what: str, option: str = "-o") -> None:
    """UsageError when the output is one of the command's inputs (never replaced, even
    with ``--overwrite``)."""
    if out.exists() and source.exists() and os.path.samefile(out, source):
        raise UsageError(f"{option} {out} is {what} the command reads: write the archive to "
                         f"another file, e.g. {option} {out.with_suffix('.h5').name}")


def run_to_archive(run, cfg, args) -> int:
    """Run ``cfg`` into the archive ``args.output`` (anneal and fixed share this)."""
    out = Path(args.output)
    check_plan(cfg, args)
    _not_an_input(out, Path(args.config), "the config")
    check_output(out, args.overwrite)
    run(cfg, out, progress=show_progress(args), overwrite=args.overwrite)
    say(args, f"wrote {out}")
    return 0

