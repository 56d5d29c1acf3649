"""``granarch ensemble``: independent runs of one config, on Dask or one after the other."""

from __future__ import annotations

from pathlib import Path

from .common import (
    add_dask_options,
    add_overwrite_option,
    add_set_option,
    add_yes_option,
    apply_sets,
    check_plan,
    int_option,
    load_cfg,
    refuse_existing,
    say,
    show_progress,
)


def add(p) -> None:
    add_set_option(p)
    p.add_argument("config", metavar="CONFIG",
                   help="run config (TOML) of one member; member i gets the i-th child seed "
                   "of the config's seed")
    p.add_argument("--runs", type=int, default=8,
                   help="number of independent runs (default: 8)")
    add_dask_options(p, "--runs", "no Dask: the runs one after the other in this process "
                      "(default: off)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="required: folder for run-XXX.h5, aggregate.csv (clogs.csv for a "
                   "silo config), summaries.json")
    add_overwrite_option(p, "aggregate.csv (clogs.csv) and summaries.json in OUTPUT (the "
                          "run archives of the same config are kept and an interrupted one "
                          "resumed either way)")
    add_yes_option(p)


def run(args) -> int:
    from ..experiments.cli_support import ensemble_outputs, write_ensemble_tables
    from ..experiments.ensemble import run_ensemble

    int_option("--runs", args.runs, 1)
    int_option("--workers", args.workers, 1)
    cfg = apply_sets(load_cfg(args.config), args)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"-o {out}: exists and is not a folder")
    check_plan(cfg, args, args.runs)
    refuse_existing(ensemble_outputs(out, cfg), args.overwrite)
    res = run_ensemble(cfg, out, args.runs, scheduler=args.scheduler, n_workers=args.workers,
                       serial=args.serial, progress=show_progress(args))
    silo = cfg.protocol.kind == "silo"
    table, summaries = write_ensemble_tables(out, res, silo)
    for r in res:
        if silo:
            say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_clogs']} clogs, mean "
                 f"avalanche {r['mean_avalanche']:.1f} -> {r['path']}")
        else:
            say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_taps']} taps -> "
                 f"{r['path']}")
    say(args, f"wrote {table} and {summaries}")
    return 0
