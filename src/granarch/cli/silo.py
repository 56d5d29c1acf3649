"""``granarch silo``: discharge a 2D silo clog after clog."""

from __future__ import annotations

from pathlib import Path

from .common import (
    UsageError,
    add_archive_output,
    add_set_option,
    apply_sets,
    check_output,
    float_option,
    int_option,
    load_cfg,
    say,
    show_progress,
)


def add(p) -> None:
    add_set_option(p, "--clogs, --outlet-width, --restart", example="silo.gamma=1.5")
    p.add_argument("config", metavar="CONFIG",
                   help="config (TOML) with a [silo] section (see examples/silo.toml and "
                   "docs/silo.md); the bed section gives the disks and the silo's width; "
                   "its protocol.kind is set to silo")
    p.add_argument("--clogs", type=int,
                   help="records to run, replaces silo.clogs (default: the config's)")
    p.add_argument("--outlet-width", type=float, metavar="D",
                   help="outlet width [d], replaces silo.outlet_width (default: the "
                   "config's)")
    p.add_argument("--restart", choices=("remove", "vibrate", "ramp"),
                   help="how a clog is broken, replaces silo.restart: remove the clogging "
                   "arch's lowest disk, vibrate at silo.gamma, or ramp Γ up (default: the "
                   "config's)")
    add_archive_output(p, "silo archive to write (.h5; its data in FILE.clogs/)")


def run(args) -> int:
    from ..experiments.cli_support import format_silo_run, silo_run_summary
    from ..experiments.silo import run_silo

    over = {}
    if args.clogs is not None:
        over["silo.clogs"] = int_option("--clogs", args.clogs, 1)
    if args.outlet_width is not None:
        over["silo.outlet_width"] = float_option("--outlet-width", args.outlet_width,
                                                  positive=True)
    if args.restart is not None:
        over["silo.restart"] = args.restart
    # a silo run first: the --set keys are keys of a silo config
    cfg = load_cfg(args.config).replace(**{"protocol.kind": "silo"})
    cfg = apply_sets(cfg, args).replace(**{**over, "protocol.kind": "silo"})
    out = Path(args.output)
    if out.suffix != ".h5":
        raise UsageError(f"-o {out}: the silo archive must end in .h5")
    check_output(out, args.overwrite)
    run_silo(cfg, out, progress=show_progress(args), overwrite=args.overwrite)
    t, summary = silo_run_summary(out)
    # the summary is the command's result: printed with --quiet too
    print(format_silo_run(t, summary))
    say(args, f"wrote {out} (tables: `granarch analyze {out} -o DIR`)")
    return 0
