"""``granarch reproduce``: run the paper's experiments and write a claims report."""

from __future__ import annotations

import argparse

from .common import add_dask_options, int_option, say, show_progress


def add(p) -> None:
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--quick", dest="preset", action="store_const", const="quick",
                   help="the paper's bed with small statistics (coarse ΔΓ = 0.6, 12 fixed-Γ "
                   "taps): a smoke test of the chain that decides little; minutes, its "
                   "estimate printed before it starts")
    g.add_argument("--standard", dest="preset", action="store_const", const="standard",
                   help="the paper's ΔΓ = 0.0134: one up-and-down cycle on each of 4 "
                   "independent beds, then 100 taps at Γ = 0.71 and 4.99 from each (its "
                   "core-hours are printed before it starts; measured wall time: "
                   "docs/performance.md)")
    g.add_argument("--full", dest="preset", action="store_const", const="full",
                   help="the paper's statistics: 2 cycles on 16 beds, 1000 taps at each "
                   "fixed Γ from each (its core-hours are printed before it starts: use a "
                   "cluster, docs/reproduction.md)")
    g.add_argument("--analyse-only", dest="preset", action="store_const", const="analyse",
                   help="run nothing: recompute the claims, figures and report from the "
                   "archives already in the output folder (of the --standard preset)")
    g.add_argument("--toy", dest="preset", action="store_const", const="toy",
                   help=argparse.SUPPRESS)
    add_dask_options(p, "the number of runs", argparse.SUPPRESS)
    p.add_argument("--beds", type=int, metavar="B",
                   help="independent beds (depositions), each with its ramp and its fixed-Γ "
                   "runs (default: the preset's, 4 for --standard)")
    p.add_argument("--runs", type=int, help=argparse.SUPPRESS)
    p.add_argument("--fixed-taps", type=int, help=argparse.SUPPRESS)
    p.add_argument("-o", "--output", default="reproduce-output", metavar="DIR",
                   help="folder for the archives, figures, report.md and claims.json; run "
                   "again with the same folder to continue (default: ./reproduce-output)")


def run(args) -> int:
    from ..experiments.cli_support import QUICK_NOTE, reproduce_estimate
    from ..experiments.reproduce import PRESETS, reproduce

    over = {}
    if args.beds is not None:
        int_option("--beds", args.beds, 2)
        over["runs"] = over["fixed_runs"] = args.beds
    if args.runs is not None:
        over["runs"] = args.runs
    if args.fixed_taps is not None:
        over["fixed_taps"] = args.fixed_taps
    preset = "standard" if args.preset == "analyse" else args.preset
    plan = PRESETS[preset]
    if args.preset != "analyse":
        from dataclasses import replace

        say(args, reproduce_estimate(preset, replace(plan, **over) if over else plan,
                                      args.workers))
    r = reproduce(args.output, preset, scheduler=args.scheduler, n_workers=args.workers,
                  serial=args.serial, progress=show_progress(args),
                  analyse_only=args.preset == "analyse", **over)
    if not args.quiet:
        for c in r["claims"]:
            print(f"[{c.verdict:>12}] {c.claim}: {c.measured}")
        print(f"report: {r['report']} ({r['wall_seconds']:.0f} s)")
        if preset == "quick":
            print(QUICK_NOTE)
    return 0
