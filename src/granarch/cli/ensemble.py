"""``granarch ensemble``: independent runs of one config, on Dask or one after the other."""

from __future__ import annotations

from pathlib import Path

from .common import (
    _add_dask_options,
    _add_overwrite_option,
    _add_set_option,
    _add_yes_option,
    _apply_sets,
    _check_plan,
    _int_option,
    _load_cfg,
    _progress,
    _refuse_existing,
    _say,
)


def add(p) -> None:
    _add_set_option(p)
    p.add_argument("config", metavar="CONFIG",
                   help="run config (TOML) of one member; member i gets the i-th child seed "
                   "of the config's seed")
    p.add_argument("--runs", type=int, default=8,
                   help="number of independent runs (default: 8)")
    _add_dask_options(p, "--runs", "no Dask: the runs one after the other in this process "
                      "(default: off)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="required: folder for run-XXX.h5, aggregate.csv (clogs.csv for a "
                   "silo config), summaries.json")
    _add_overwrite_option(p, "aggregate.csv (clogs.csv) and summaries.json in OUTPUT (the "
                          "run archives of the same config are kept and an interrupted one "
                          "resumed either way)")
    _add_yes_option(p)


def run(args) -> int:
    from ..experiments.cli_support import ensemble_outputs, write_ensemble_tables
    from ..experiments.ensemble import run_ensemble

    _int_option("--runs", args.runs, 1)
    _int_option("--workers", args.workers, 1)
    cfg = _apply_sets(_load_cfg(args.config), args)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"-o {out}: exists and is not a folder")
    _check_plan(cfg, args, args.runs)
    _refuse_existing(ensemble_outputs(out, cfg), args.overwrite)
    res = run_ensemble(cfg, out, args.runs, scheduler=args.scheduler, n_workers=args.workers,
                       serial=args.serial, progress=_progress(args))
    silo = cfg.protocol.kind == "silo"
    table, summaries = write_ensemble_tables(out, res, silo)
    for r in res:
        if silo:
            _say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_clogs']} clogs, mean "
                 f"avalanche {r['mean_avalanche']:.1f} -> {r['path']}")
        else:
            _say(args, f"run {r['run']:3d} seed {r['seed']}: {r['n_taps']} taps -> "
                 f"{r['path']}")
    _say(args, f"wrote {table} and {summaries}")
    return 0
