"""``granarch figures``: the paper's Figs. 2-7 from run archives, or the silo's figures."""

from __future__ import annotations

from .common import UsageError, add_overwrite_option, input_file, refuse_existing, say


def add(p) -> None:
    p.add_argument("archives", nargs="+", metavar="ARCHIVE",
                   help="run archives (.h5): annealing ramps give Figs. 3-4, configurations "
                   "at Γ = 0.71 and 4.99 (fixed-Γ runs, else the ramps) Figs. 2, 5-7; or "
                   "silo archives (all of them, of one or more outlet widths): the clog "
                   "with its arch, avalanche sizes, mean avalanche against D, arch shapes, "
                   "breaking by vibration, the discharge curve (docs/silo.md)")
    p.add_argument("-o", "--output", default="figures", metavar="DIR",
                   help="folder for the PNG (200 dpi) and PDF files (default: ./figures)")
    add_overwrite_option(p, "figures already in OUTPUT")


def run(args) -> int:
    from ..experiments.cli_support import PAPER_FIGURES, figure_files
    from ..io.silo_archive import is_silo_archive

    paths = [input_file(a) for a in args.archives]
    silo = [is_silo_archive(p) for p in paths]
    if any(silo):
        if not all(silo):
            raise UsageError("figures: give either run archives or silo archives, not both")
        from ..experiments.silo_figdata import SILO_FIGURES, make_silo_figures

        refuse_existing(figure_files(args.output, SILO_FIGURES), args.overwrite)
        written, skipped = make_silo_figures(paths, args.output)
        nothing = "no figure could be made: the silo archives hold no record"
    else:
        from ..experiments.figdata import make_figures
        from ..io.archive import n_taps

        if not any(n_taps(p) for p in paths):
            raise UsageError("no finished taps in " + ", ".join(map(str, paths)))
        refuse_existing(figure_files(args.output, PAPER_FIGURES), args.overwrite)
        written, skipped = make_figures(paths, args.output)
        nothing = ("no figure could be made: the archives hold no ramp and no "
                   "configuration at Γ = 0.71 or 4.99")
    for name, why in skipped.items():
        say(args, f"skipped {name}: {why}")
    if not written:
        raise UsageError(nothing)
    for p in written:
        say(args, f"wrote {p}")
    return 0
