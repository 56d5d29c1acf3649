"""``granarch deposit``: deposit a bed to rest and write it as an archive, arrays or CSV."""

from __future__ import annotations

from pathlib import Path

from .common import UsageError, add_bed, check_output, float_option, int_option, say, show_progress


def add(p) -> None:
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="required: out.h5 (a run archive with the deposit as its start "
                   "state, usable as `tap START` or `fixed --start`), out.npz (all state "
                   "arrays) or out.csv (x, y, radius [d])")
    add_bed(p)
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the random initial positions and velocities (default: 1)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace OUTPUT if it exists (default: refuse and exit with 2)")


def run(args) -> int:
    from ..experiments.cli_support import deposit_config, write_deposit
    from ..experiments.runner import start_state

    out = Path(args.output)
    if out.suffix not in (".h5", ".npz", ".csv"):
        raise UsageError(f"-o {out}: the output must end in .h5, .npz or .csv")
    int_option("--n", args.n, 1)
    float_option("--width", args.width, positive=True)
    int_option("--seed", args.seed, 0)
    check_output(out, args.overwrite)
    cfg = deposit_config(args.n, args.width, args.seed)
    sim = start_state(cfg, progress=show_progress(args))
    rep = sim.last_settle
    write_deposit(out, sim, cfg)
    say(args, f"deposited {sim.n} disks: {rep.steps} steps, {rep.sim_time:.1f} sqrt(d/g), "
         f"{rep.wall_seconds:.1f} s wall; {len(rep.unsupported)} disks without two supports")
    say(args, f"wrote {out}")
    return 0
