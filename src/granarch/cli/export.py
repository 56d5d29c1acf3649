"""``granarch export``: LAMMPS dump + bonds (OVITO) and VTU (ParaView) of one tap or clog."""

from __future__ import annotations

from .common import UsageError, add_overwrite_option, input_file, refuse_existing, say


def add(p) -> None:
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
    add_overwrite_option(p, "the .dump, .bonds and .vtu files of this tap or clog in OUTPUT")


def run(args) -> int:
    from ..experiments.cli_support import export_targets
    from ..io.archive import n_taps
    from ..io.export import export_clog, export_tap
    from ..io.silo_archive import is_silo_archive, n_clogs

    path = input_file(args.archive)
    if is_silo_archive(path):
        option, k, n, what, export = "--clog", args.clog, n_clogs(path), "records", export_clog
    else:
        option, k, n, what, export = "--tap", args.tap, n_taps(path), "finished taps", export_tap
    if not -n <= k < n:
        raise UsageError(f"{option} {k}: {path} has {n} {what} "
                         f"(valid: 0..{n - 1} or -{n}..-1)")
    refuse_existing(export_targets(args.output, k, n, option == "--clog"), args.overwrite)
    for p in export(path, k, args.output):
        say(args, f"wrote {p}")
    return 0
