"""The ``granarch`` command: a dispatcher over one module per subcommand (ASE style).

Each subcommand is a module of :mod:`granarch.cli` with ``add(parser)`` and
``run(args) -> int`` (``anneal`` and ``fixed`` share :mod:`granarch.cli.runs`), registered in
:data:`COMMANDS`; the helpers they share are in :mod:`granarch.cli.common`, and the library
work they call (tables, archives, formatted text) is in :mod:`granarch.experiments` and
:mod:`granarch.io`, so that nothing the CLI computes is unavailable from Python.
:func:`main` parses, dispatches and turns exceptions into one-line messages::

    granarch: error: <message>

Exit status: 0 success; 2 bad usage or bad input (unknown option, malformed config, positions
file or archive, a file that is missing or already there); 1 a failure while running (e.g. a
tap that did not settle); 130 interrupted (Ctrl-C), with one line saying what was kept and
how to continue. ``--traceback`` shows the full traceback instead; ``--quiet`` turns
progress bars and chatter off.
"""

from __future__ import annotations

import argparse
import sys
import threading
import traceback
from collections.abc import Sequence
from pathlib import Path

from .. import __version__
from ..experiments.cli_support import (  # noqa: F401  (the names granarch.cli.main had)
    PAPER_FIGURES,
    QUICK_NOTE,
    SILO_COLUMNS,
    TAP_COLUMNS,
    format_silo_summary,
    format_tap_statistics,
    reproduce_estimate,
)
from . import (
    analyze,
    archive_cmd,
    demo,
    deposit,
    ensemble,
    export,
    figures,
    image,
    reproduce,
    resume,
    runs,
    silo,
    static,
    tap,
)
from .analyze import _check_silo_sizes  # noqa: F401
from .common import PROG, UsageError

__all__ = ["main", "entry", "build_parser", "UsageError", "COMMANDS"]

#: ``{name: (add(parser), run(args) -> int, one-line help)}``, in the order of ``--help``
COMMANDS = {
    "demo": (demo.add, demo.run,
             "deposit a bed, tap it at Γ = 0.71 and 4.99, draw the arches"),
    "deposit": (deposit.add, deposit.run, "deposit a bed to rest"),
    "tap": (tap.add, tap.run, "tap a saved state at one Γ"),
    "anneal": (runs.add_anneal, runs.run_anneal, "annealing ramps of Γ (config TOML)"),
    "fixed": (runs.add_fixed, runs.run_fixed, "taps at a fixed Γ (config TOML)"),
    "resume": (resume.add, resume.run, "continue an interrupted run or silo"),
    "silo": (silo.add, silo.run, "discharge a 2D silo clog after clog (config TOML)"),
    "ensemble": (ensemble.add, ensemble.run, "independent runs on Dask"),
    "analyze": (analyze.add, analyze.run, "tap table and statistics per Γ of archives"),
    "static": (static.add, static.run, "arches of a positions file by a static criterion"),
    "image": (image.add, image.run, "arches from photographs of a packing (disk detection)"),
    "export": (export.add, export.run,
               "LAMMPS dump + bonds (OVITO) and VTU (ParaView) of one tap or clog"),
    "figures": (figures.add, figures.run,
                "the paper's Figs. 2-7 from run archives, or the silo's figures"),
    "reproduce": (reproduce.add, reproduce.run, "run everything and write a claims report"),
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

    from ..engine.interrupt import STOP_SIGNALS, exit_status, interrupt_signal

    signum = interrupt_signal(exc)
    by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
    # the command is stopping: a second signal must not cut the line that says what it kept
    old = {}
    if threading.current_thread() is threading.main_thread():
        old = {s: signal.signal(s, signal.SIG_IGN) for s in STOP_SIGNALS}
    try:
        print(f"{PROG}: interrupted{by}{_interrupted_note(args, exc)}", file=sys.stderr)
    except OSError:  # SIGHUP: the terminal may be gone
        pass
    finally:
        for s, h in old.items():
            signal.signal(s, h)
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


if __name__ == "__main__":  # python -m granarch.cli.main
    entry()
