"""``granarch tap``: tap the last state of a run archive at one Γ."""

from __future__ import annotations

from pathlib import Path

from .common import (
    add_archive_output,
    check_output,
    float_option,
    input_file,
    int_option,
    not_its_own_start,
    show_progress,
)


def add(p) -> None:
    p.add_argument("start", metavar="START",
                   help="run archive (.h5) whose last state is tapped, e.g. from "
                   "`granarch deposit -o bed.h5`")
    p.add_argument("--gamma", type=float, required=True, metavar="Γ",
                   help="required: peak acceleration Γ of the half-sine lift [g]")
    p.add_argument("--taps", type=int, default=1,
                   help="number of taps, each a lift then settling (default: 1)")
    add_archive_output(p)


def run(args) -> int:
    from ..experiments.runner import run
    from ..io.archive import read_config

    start = input_file(args.start)
    float_option("--gamma", args.gamma)
    int_option("--taps", args.taps, 1)
    out = Path(args.output)
    not_its_own_start(start, args.output)
    check_output(out, args.overwrite)
    cfg = read_config(start).replace(**{"protocol.kind": "fixed", "protocol.gamma": args.gamma,
                                        "protocol.taps": args.taps,
                                        "protocol.start": str(start.resolve())})
    run(cfg, out, progress=show_progress(args), overwrite=args.overwrite)
    return _print_taps(args, out)


def _print_taps(args, path: Path) -> int:
    from ..experiments.cli_support import format_taps
    from ..io.archive import read_taps

    t = read_taps(path)
    if not args.quiet:
        print(format_taps(t))
        print(f"wrote {path}")
    return 0
