"""``granarch analyze``: the tap table and statistics per Γ of run archives, or the
avalanche and clogging-arch tables of silo archives.

The tables and their formatted text come from :mod:`granarch.experiments.cli_support`
(:func:`~granarch.experiments.cli_support.tap_analysis`,
:func:`~granarch.experiments.cli_support.silo_analysis`,
:func:`~granarch.experiments.cli_support.format_tap_statistics`,
:func:`~granarch.experiments.cli_support.format_silo_summary`).
"""

from __future__ import annotations

from pathlib import Path

from .common import UsageError, add_overwrite_option, input_file, refuse_existing, say


def add(p) -> None:
    p.add_argument("archives", nargs="+", metavar="ARCHIVE",
                   help="run archive(s) (.h5); taps at the same (branch, Γ) are pooled; or "
                   "silo archive(s): avalanches and clogging arches, by outlet width")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="folder for taps.csv, aggregate.csv, aggregate.json (silo archives: "
                   "clogs.csv, angles.csv, exit_times.csv, summary.csv, summary.json) "
                   "(default: print the table only, write nothing)")
    add_overwrite_option(p, "the tables already in OUTPUT")
    p.add_argument("--pool", action="store_true",
                   help="silo archives: pool the records of silos of different sizes "
                   "(bed.n disks) at the same outlet width (default: refuse, since the "
                   "avalanches of a smaller silo are not those of a larger one)")


def run(args) -> int:
    from ..experiments.cli_support import format_tap_statistics, tap_analysis
    from ..io.archive import read_taps
    from ..io.silo_archive import is_silo_archive

    paths = [input_file(a) for a in args.archives]
    silo = [is_silo_archive(p) for p in paths]
    if any(silo):
        if not all(silo):
            raise UsageError("analyze: give either run archives or silo archives, not both")
        return _analyze_silos(args, paths)
    tables = [read_taps(p) for p in paths]
    if not any(len(t) for t in tables):
        raise UsageError("no finished taps in " + ", ".join(map(str, paths)))
    if args.output:
        out = _output_folder(args, silo=False)
    result = tap_analysis(paths, tables)
    if not args.quiet:
        print(format_tap_statistics(result["aggregate.csv"]))
    if args.output:
        _write(args, out, result)
    return 0


def _write(args, out: Path, result) -> None:
    from ..io.tables import write_tables

    written = write_tables(out, result)
    say(args, f"wrote {', '.join(map(str, written))}")


def _output_folder(args, *, silo: bool) -> Path:
    """``-o DIR``, refused when it is a file or (without ``--overwrite``) holds the tables."""
    from ..experiments.cli_support import analyze_outputs

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"-o {out}: exists and is not a folder")
    refuse_existing(analyze_outputs(out, silo), args.overwrite)
    return out


def _check_silo_sizes(paths, args) -> None:
    """UsageError when silo archives of different sizes (bed.n) would be pooled without
    ``--pool``."""
    from ..experiments.cli_support import silo_sizes

    sizes = silo_sizes(paths)
    if len(set(sizes.values())) > 1 and not getattr(args, "pool", False):
        listed = ", ".join(f"{p} ({n} disks)" for p, n in sizes.items())
        raise UsageError(f"analyze: these silos have different sizes: {listed}; their "
                         "records at the same outlet width would be pooled into one mean: "
                         "analyze each size apart, or pass --pool to pool them anyway")


def _analyze_silos(args, paths) -> int:
    """``granarch analyze`` of silo archives: the avalanche and clogging-arch tables."""
    from ..experiments.cli_support import format_silo_summary, silo_analysis

    _check_silo_sizes(paths, args)
    if args.output:
        out = _output_folder(args, silo=True)
    result = silo_analysis(paths, exit_times=bool(args.output))
    if not args.quiet:
        print(format_silo_summary(result["summary.csv"]))
    if args.output:
        _write(args, out, result)
    return 0
