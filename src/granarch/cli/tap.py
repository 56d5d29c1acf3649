"""``granarch tap``: tap the last state of a run archive at one Γ."""

from __future__ import annotations

from pathlib import Path

from .common import (
    _add_archive_output,
    _check_output,
    _float_option,
    _input_file,
    _int_option,
    _not_its_own_start,
    _progress,
)


def add(p) -> None:
    p.add_argument("start", metavar="START",
                   help="run archive (.h5) whose last state is tapped, e.g. from "
                   "`granarch deposit -o bed.h5`")
    p.add_argument("--gamma", type=float, required=True, metavar="Γ",
                   help="required: peak acceleration Γ of the half-sine lift [g]")
    p.add_argument("--taps", type=int, default=1,
                   help="number of taps, each a lift then settling (default: 1)")
    _add_archive_output(p)


def run(args) -> int:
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
    from ..experiments.cli_support import format_taps
    from ..io.archive import read_taps

    t = read_taps(path)
    if not args.quiet:
        print(format_taps(t))
        print(f"wrote {path}")
    return 0
