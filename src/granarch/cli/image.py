"""``granarch image``: the arches of photographs of a packing."""

from __future__ import annotations

import sys
from pathlib import Path

from .common import (
    PROG,
    UsageError,
    add_dask_options,
    float_option,
    int_option,
    say,
    show_progress,
)


def add(p) -> None:
    p.add_argument("photos", metavar="PHOTO", nargs="+",
                   help="photographs of the cell (PNG, TIFF, JPEG), gravity down the image")
    p.add_argument("-o", "--output", default="image-output", metavar="DIR",
                   help="folder for STEM_positions.csv, STEM_arches.csv, STEM_overlay.png per "
                   "photograph and summary.csv (default: ./image-output)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace output files that exist (default: refuse and exit with 2)")
    p.add_argument("--px-per-d", type=float, default=None, metavar="PX",
                   help="pixels per diameter of the largest disks [px] (default: measured)")
    p.add_argument("--lighting", choices=("auto", "back", "front"), default="auto",
                   help="back = dark disks on a bright field, front = bright disks on a dark "
                   "field (default: auto, from the base and the field above the bed)")
    p.add_argument("--box", type=float, nargs="+", default=None, metavar="PX",
                   help="X0 X1 YBASE: inner edges of the left wall, right wall and base [px], "
                   "and A B, the edges of an outlet in the base, for a silo (default: "
                   "detected from the cell's frame, an outlet too)")
    p.add_argument("--confidence", type=int, default=0, metavar="N",
                   help="each arch's confidence from N redraws of the centres within their "
                   "errors: a confidence column in STEM_arches.csv, the arches under 0.95 "
                   "dashed on the overlay (default: 0, none)")
    add_dask_options(p, "photographs")
    p.add_argument("--radius-classes", default="auto", metavar="R,R,...|auto|none",
                   help="nominal radii [d], comma-separated; auto = cluster the measured "
                   "radii; none = keep them (default: auto)")
    p.add_argument("--contact-tol", type=float, default=None, metavar="GAP",
                   help="largest gap counted as a contact [d] (default: max(0.02, "
                   "3 sqrt(2) sigma_pos) from the detection error)")
    p.add_argument("--tie-tol", type=float, default=None, metavar="DX",
                   help="tie tolerance of the static criterion's side and chord tests [d] "
                   "(default: the contact tolerance; 0: the plain criterion)")
    p.add_argument("--criterion", choices=("random", "lowest"), default="random",
                   help="static criterion, as in `granarch static` (default: random)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of --criterion random (default: 0)")


def run(args) -> int:
    from ..experiments.image_series import analyze_images

    if args.px_per_d is not None:
        float_option("--px-per-d", args.px_per_d, positive=True)
    if args.contact_tol is not None:
        float_option("--contact-tol", args.contact_tol)
    if args.tie_tol is not None:
        float_option("--tie-tol", args.tie_tol)
    int_option("--seed", args.seed, 0)
    if args.workers is not None:
        int_option("--workers", args.workers, 1)
    int_option("--confidence", args.confidence, 0)
    if args.box is not None and len(args.box) not in (3, 5):
        raise UsageError(f"--box takes 3 numbers (X0 X1 YBASE) or 5 (X0 X1 YBASE A B, with "
                         f"an outlet), got {len(args.box)}")
    rc = args.radius_classes.strip().lower()
    if rc == "auto":
        classes = "auto"
    elif rc == "none":
        classes = None
    else:
        try:
            classes = [float(v) for v in rc.split(",")]
        except ValueError:
            raise UsageError(f"--radius-classes {args.radius_classes!r}: give auto, none or "
                             "radii in d separated by commas") from None
    progress = None
    if show_progress(args):
        from tqdm import tqdm

        progress = lambda it: tqdm(it, desc="photographs", unit="photo")
    summary, failed = analyze_images(
        args.photos, args.output, px_per_d=args.px_per_d, lighting=args.lighting,
        box=args.box, radius_classes=classes, contact_tol=args.contact_tol,
        criterion=args.criterion, seed=args.seed, tie_tol=args.tie_tol,
        overwrite=args.overwrite, progress=progress, scheduler=args.scheduler,
        n_workers=args.workers, confidence=args.confidence)
    ok = summary[summary["status"] == "ok"]
    for _, r in ok.iterrows():
        say(args, f"{r['image']}: {int(r['n_disks'])} disks, {int(r['n_arches'])} arches, "
             f"{r['px_per_d']:.2f} px per d, contact tol {r['contact_tol']:.3g} d, "
             f"tie tol {r['tie_tol']:.3g} d")
    say(args, f"wrote {len(ok)} of {len(summary)} photographs' files and "
         f"{Path(args.output) / 'summary.csv'}")
    for path, why in failed:
        print(f"{PROG}: error: {path}: {why}", file=sys.stderr)
    return 2 if failed else 0
