"""``granarch resume``: continue an interrupted run or silo from its checkpoint."""

from __future__ import annotations

from .common import input_file, say, show_progress


def add(p) -> None:
    p.add_argument("archive", metavar="ARCHIVE",
                   help="run archive or silo archive (.h5) to continue from its last "
                   "checkpoint; the result is bit-identical to an uninterrupted run")


def run(args) -> int:
    from ..experiments.driver import kind_of_archive, resume_experiment

    path = input_file(args.archive)
    kind = kind_of_archive(path)
    before, planned = kind.count(path), kind.planned_in(path)
    if planned == 0:
        say(args, f"{path} holds a deposit and plans no taps: nothing to resume (tap it "
             f"with `granarch tap {path} --gamma G`)")
        return 0
    resume_experiment(path, progress=show_progress(args))
    say(args, f"{path}: {before} -> {kind.count(path)} of {planned} {kind.unit}")
    return 0
