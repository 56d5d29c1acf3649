"""Speed of the disk detection: a 2000-disk bed in a 2400 x 2400 px photograph.

Run: ``python benchmarks/bench_imaging.py`` (one core: the detection is NumPy, SciPy and
scikit-image, single-threaded). Prints the detection time [s], wall clock and CPU (the
process's own time, which a busy machine inflates less), best of three; the target is
<= 2 s.
"""

from __future__ import annotations

import os
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

import granarch as ga  # noqa: E402


def bed(n: int = 2000, width: float = 46.0, seed: int = 0):
    """A dense, non-overlapping monodisperse bed (triangular lattice with vacancies and
    jitter) filling a ``width`` d wide cell; no simulation needed for a timing."""
    rng = np.random.default_rng(seed)
    h = np.sqrt(3) / 2 * 1.002
    pts = []
    row = 0
    while len(pts) < 1.06 * n:
        x0 = 0.5 + (0.5 if row % 2 else 0.0)
        for x in np.arange(x0, width - 0.5, 1.002):
            pts.append((x, 0.5 + row * h))
        row += 1
    pts = np.array(pts)
    keep = rng.choice(len(pts), n, replace=False)
    return pts[np.sort(keep)], ga.Box(width=width)


def main(repeats: int = 3):
    pos, box = bed()
    ppd = 2399 / (box.width + 1.2)  # walls of 0.6 d: the image is 2400 px wide
    top = float(pos[:, 1].max()) + 0.5
    rb = ga.render_bed(pos, 0.5, box, px_per_d=ppd, lighting="back", seed=1,
                       headroom=2399 / ppd - 0.6 - top)  # and 2400 px high
    img = rb.image
    walls, cpus = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        df = ga.detect_disks(img, px_per_d=ppd, lighting="back")
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    print(f"{len(df)} of {len(pos)} disks in a {img.shape[1]} x {img.shape[0]} px image "
          f"({ppd:.1f} px per d): detected in {min(walls):.2f} s wall, {min(cpus):.2f} s CPU "
          f"(best of {repeats}; target <= 2 s)")
    return min(walls), min(cpus)


if __name__ == "__main__":
    main()
