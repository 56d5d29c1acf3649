"""``granarch anneal`` and ``granarch fixed``: a run config's taps into a run archive (annealing
ramps of Γ, or taps at a fixed Γ)."""

from __future__ import annotations

from .common import (
    add_archive_output,
    add_force_kind_option,
    add_set_option,
    add_yes_option,
    float_option,
    force_kind,
    input_file,
    int_option,
    load_cfg,
    not_its_own_start,
    run_to_archive,
)


def _add_run_options(p, kind: str) -> None:
    """The options ``anneal`` and ``fixed`` share: a config of ``kind``, the archive."""
    if kind == "fixed":
        add_set_option(p, "--gamma, --taps, --start")
    else:
        add_set_option(p, example="protocol.gamma_max=2.0")
    add_force_kind_option(p)
    add_yes_option(p)
    p.add_argument("config", metavar="CONFIG",
                   help=f"run config (TOML; see examples/paper-{kind}.toml and "
                   f"docs/experiments.md); its protocol.kind is set to {kind}")
    add_archive_output(p)


# ---------------------------------------------------------------------------- anneal
def add_anneal(p) -> None:
    _add_run_options(p, "anneal")


def run_anneal(args) -> int:
    from ..experiments.runner import run

    cfg = force_kind(load_cfg(args.config), "anneal", args)
    return run_to_archive(run, cfg, args)


# ----------------------------------------------------------------------------- fixed
def add_fixed(p) -> None:
    _add_run_options(p, "fixed")
    p.add_argument("--gamma", type=float, metavar="Γ",
                   help="tapping amplitude [g], replaces protocol.gamma (default: the "
                   "config's)")
    p.add_argument("--taps", type=int,
                   help="number of taps, replaces protocol.taps (default: the config's)")
    p.add_argument("--start", metavar="ARCHIVE",
                   help="run archive whose last state is the start, replaces "
                   "protocol.start (default: the config's, usually a new deposition)")


def run_fixed(args) -> int:
    from ..experiments.runner import run

    over = {}
    if args.gamma is not None:
        over["protocol.gamma"] = float_option("--gamma", args.gamma)
    if args.taps is not None:
        over["protocol.taps"] = int_option("--taps", args.taps, 1)
    if args.start is not None:
        start = input_file(args.start, "--start archive")
        not_its_own_start(start, args.output)
        over["protocol.start"] = str(start.resolve())
    cfg = force_kind(load_cfg(args.config), "fixed", args, **over)
    return run_to_archive(run, cfg, args)
