"""``granarch demo``: deposit a bed, tap it at a few Γ, draw the arches, export the files."""

from __future__ import annotations

from pathlib import Path

from .common import UsageError, add_bed, add_overwrite_option, refuse_existing, say, show_progress


def add(p) -> None:
    p.add_argument("-o", "--output", default="demo-output", metavar="DIR",
                   help="folder for the archives, the snapshot PNG and the OVITO/ParaView "
                   "files, created if missing (default: ./demo-output)")
    add_bed(p)
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the random initial state; the same seed gives the same "
                   "bed and taps (default: 1)")
    p.add_argument("--taps", type=int, default=3,
                   help="taps at each Γ; a few taps do not reach the steady state, "
                   "`granarch fixed examples/paper-fixed.toml` does (default: 3)")
    p.add_argument("--gammas", type=float, nargs="+", default=[0.71, 4.99], metavar="Γ",
                   help="tapping amplitudes Γ, the peak acceleration of the lift [g], "
                   "applied in this order to the same bed (default: 0.71 4.99)")
    add_overwrite_option(p, "the archives, exports and snapshot in OUTPUT")


def run(args) -> int:
    from ..experiments.demo import run_demo

    if args.n < 2 or args.taps < 1:
        raise UsageError("--n must be >= 2 and --taps >= 1")
    from ..experiments.demo import demo_outputs

    refuse_existing(demo_outputs(args.output, args.gammas), args.overwrite)
    say(args, f"granarch demo: depositing {args.n} disks in a {args.width:g} d wide box, "
         f"then {args.taps} taps at Γ = {', '.join(f'{g:g}' for g in args.gammas)}")
    r = run_demo(args.output, n=args.n, width=args.width, seed=args.seed, taps=args.taps,
                 gammas=args.gammas, progress=show_progress(args), overwrite=True)
    print(r["table"])
    say(args, f"\nsnapshot with the arches drawn: {r['snapshot']}")
    say(args, f"archives: {', '.join(str(p) for p in r['archives'])}")
    where = Path(r["exports"][0]).parent.parent
    say(args, f"OVITO and ParaView files (LAMMPS dump + bonds, VTU): {where}")
    say(args, f"done in {r['wall_seconds']:.0f} s")
    return 0
