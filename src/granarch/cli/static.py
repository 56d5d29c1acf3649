"""``granarch static``: the arches of a positions file by a static criterion."""

from __future__ import annotations

import math

from .common import float_option, input_file, int_option, say


def add(p) -> None:
    p.add_argument("--overwrite", action="store_true",
                   help="replace arches.csv, disks.csv and structure.json in OUTPUT if they "
                   "exist (default: refuse and exit with 2)")
    p.add_argument("positions", metavar="POSITIONS",
                   help="CSV file with a header x, y[, radius], lengths in disk diameters [d]")
    p.add_argument("--width", type=float, required=True, metavar="W",
                   help="required: box width, the distance between the side walls [d]")
    p.add_argument("--criterion", choices=("random", "lowest"), default="random",
                   help="how to choose each disk's two supports among the pairs of its "
                   "contacts that could hold it (paper Sec. V): random = one such pair at "
                   "random (seeded by --seed), lowest = the pair whose two supporting bodies "
                   "have the lowest mean height (default: random)")
    p.add_argument("--contact-tol", type=float, default=0.02, metavar="GAP",
                   help="largest gap between two surfaces that still counts as a contact "
                   "[d] (default: 0.02)")
    p.add_argument("--tie-tol", type=float, default=0.0, metavar="DX",
                   help="tie tolerance of the side and chord tests [d]: a neighbour within DX "
                   "of vertical counts on either side, a centre within DX of a chord fails "
                   "it; 0 is the paper's plain criterion; `granarch image` uses its contact "
                   "tolerance, pass it here to find the same arches (default: 0)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the random choice of --criterion random (default: 0)")
    p.add_argument("--radius", type=float, default=0.5, metavar="R",
                   help="disk radius when the file has no radius column [d] (default: 0.5)")
    p.add_argument("--left-x", type=float, default=0.0, metavar="X",
                   help="x of the left wall in the file's frame [d] (default: 0)")
    p.add_argument("--base-y", type=float, default=0.0, metavar="Y",
                   help="y of the base in the file's frame [d] (default: 0)")
    p.add_argument("--outlet-width", type=float, default=0.0, metavar="D",
                   help="width of an outlet in the base, a silo's [d]: a disk may rest on "
                   "its corners or hang into it (default: 0, no outlet)")
    p.add_argument("--outlet-x", type=float, default=None, metavar="X",
                   help="centre of the outlet, box frame [d] (default: the middle of the "
                   "base)")
    p.add_argument("-o", "--output", default="static-output", metavar="DIR",
                   help="folder for arches.csv, disks.csv, structure.json (default: "
                   "./static-output)")


def run(args) -> int:
    from ..experiments.static_file import analyze_positions_file

    src = input_file(args.positions, "positions file")
    float_option("--width", args.width, positive=True)
    float_option("--contact-tol", args.contact_tol)
    float_option("--tie-tol", args.tie_tol)
    float_option("--radius", args.radius, positive=True)
    float_option("--left-x", args.left_x, lo=None)
    float_option("--base-y", args.base_y, lo=None)
    int_option("--seed", args.seed, 0)
    float_option("--outlet-width", args.outlet_width)
    float_option("--outlet-x", args.outlet_x, lo=None)
    r = analyze_positions_file(src, args.width, args.output, criterion=args.criterion,
                               contact_tol=args.contact_tol, seed=args.seed,
                               radius=args.radius, left_x=args.left_x, base_y=args.base_y,
                               overwrite=args.overwrite, tie_tol=args.tie_tol,
                               outlet_width=args.outlet_width, outlet_x=args.outlet_x)
    say(args, f"{r['n_disks']} disks, {r['n_arches']} arches "
         f"({r['arches_per_disk']:.4f} per disk)")
    top = len(r["n_s"])
    sizes = ", ".join(map(str, range(1, top + 1))) if top <= 3 else f"1, 2, ..., {top}"
    say(args, f"n(s) for s = {sizes} (s = 1: disks in no arch; s >= 2: arches of s "
         f"disks): {r['n_s']}")
    phi = r["phi_bulk"]
    phi = (f"{phi:.4f}" if math.isfinite(phi) else
           "not measured (the bed is too thin for a bulk slab away from base and surface)")
    say(args, f"⟨z⟩_support: {r['z_support_direct']:.3f} (contacts), "
         f"{r['z_support_eq1']:.3f} (Eq. 1); φ bulk {phi}")
    say(args, f"wrote {r['arches_csv']}, {r['disks_csv']}, {r['structure_json']}")
    return 0
