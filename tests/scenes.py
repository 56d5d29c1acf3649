"""Hand-built scenes and shared helpers of the tests, in one place.

Test modules import from here (``from scenes import three_disk_arch``; ``tests/`` is on
``sys.path``), never from each other. Reduced units: lengths [d], masses [m], time
[sqrt(d/g)].
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

import granarch as ga
from granarch.io import archive as A
from granarch.io.config import RunConfig, load_config

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

SC = 0.999  # lattice spacing of the static scenes: neighbours overlap by 0.001 d
H = math.sqrt(3.0) / 2.0


# ---------------------------------------------------------------- support arrays


def three_disk_arch():
    """Disks 0 and 4 sit on the base; 1-2-3 form an arch resting on them.

    Supports (built by hand): 1 on (0, 2), 2 on (1, 3), 3 on (2, 4); 0 and 4 on the base.
    Mutually stable: (1, 2) and (2, 3) -> one arch {1, 2, 3}; 0 and 4 are in no arch.
    Centres: 1 at (1.0, 1.5), 2 at (2.0, 2.0), 3 at (3.0, 1.4): span = 3.0 - 1.0 = 2.0,
    height = 2.0 - 1.4 = 0.6.

    Returns
    -------
    pos : ndarray, shape (5, 2)
    left, right : ndarray of int64, shape (5,)
    """
    pos = np.array([[0.5, 0.5], [1.0, 1.5], [2.0, 2.0], [3.0, 1.4], [3.6, 0.5]])
    left = np.array([-1, 0, 1, 2, -1])
    right = np.array([-1, 2, 3, 4, -1])
    return pos, left, right


def random_supports(rng: np.random.Generator, N: int, max_chain: int, p_undefined: float):
    """Valid supports made of disjoint chains.

    Disks are shuffled and cut into chains (size 1 = a disk in no arch). Each chain gets a
    rank (its position in the cut order). Inside a chain c_0 .. c_{s-1}: c_k's left is
    c_{k-1}, its right c_{k+1}. The free sides (both for s = 1, the outer side of the end
    disks otherwise) point to a wall/base (-1) or a disk of a chain of lower rank. A disk
    never points to a higher-ranked chain, so outside supports are never returned: the
    mutually stable pairs are exactly the chain links. Some free sides are -2 when
    ``p_undefined > 0``.

    Returns
    -------
    left, right : ndarray of int64, shape (N,)
    chains : list of ndarray
        The disks of each chain, in chain order.
    """
    order = rng.permutation(N)
    chains = []
    k = 0
    while k < N:
        s = int(rng.integers(1, max_chain + 1))
        chains.append(order[k : k + s])
        k += s
    left = np.full(N, -9, dtype=np.int64)
    right = np.full(N, -9, dtype=np.int64)
    lower: list[int] = []

    def outside(avoid=-9):
        u = rng.random()
        if u < p_undefined:
            return -2
        if not lower or u < 0.3:
            return -1
        c = int(lower[rng.integers(len(lower))])
        return -1 if c == avoid else c

    for ch in chains:
        s = len(ch)
        if s == 1:
            i = int(ch[0])
            a = outside()
            b = outside(avoid=a)
            if a == -1 and b >= 0 and rng.random() < 0.5:
                a, b = b, a  # disk + right wall instead of left wall + disk
            left[i], right[i] = a, b
        else:
            for m in range(s):
                i = int(ch[m])
                left[i] = int(ch[m - 1]) if m > 0 else outside()
                right[i] = int(ch[m + 1]) if m < s - 1 else outside()
        lower.extend(int(c) for c in ch)
    return left, right, chains


# ---------------------------------------------------------------- positions


def column(n: int = 2, x: float = 2.0, width: float = 5.0):
    """A vertical column of ``n`` unit disks standing on the base at ``x``, each touching
    the one below (spacing 0.999, overlap 0.001 d): every disk but the lowest has its only
    lower contact exactly below it, ``x_k = x_i``, the case where the dynamic rules (on the
    left) and the static criteria (on neither side) differ (docs/supports.md).

    Returns
    -------
    pos : ndarray, shape (n, 2)
    box : granarch.Box
    """
    y = 0.5 * SC + SC * np.arange(n)
    return np.column_stack([np.full(n, float(x)), y]), ga.Box(width=width)


def leaning_pair():
    """Disks 0 and 3 on the base (centres y = 0.4995, 0.0005 overlap), x = 1.0 and 3.0.
    Disks 1 and 2 lean on each other above the gap: x = 1.5005 and 2.4995 (centre distance
    0.999, touching), each at distance 0.999 from its lower disk
    (dy = sqrt(0.999^2 - 0.5005^2) = 0.8646).

    Disk 1 touches only 0 (lower left, elevation -60 deg) and 2 (right, elevation 0):
    chord from the midpoint (1.25025, 0.9318) to (2.0, 1.3641), at x = 1.5005 it is at
    0.9318 + 0.4323 * 0.25025 / 0.74975 = 1.0761 < 1.3641: stable; it is the only pair, so
    both criteria choose it. Disk 2 mirrors it. Disks 0, 3 touch the base (and are 0.5 d
    from the walls): the base alone. 1 and 2 support each other: one arch of two disks,
    span 0.999, bases 0 and 3.
    """
    dy = math.sqrt(SC**2 - 0.5005**2)
    y0 = 0.4995
    pos = np.array([[1.0, y0], [1.5005, y0 + dy], [2.4995, y0 + dy], [3.0, y0]])
    return pos, ga.Box(width=4.0)


def triangular_stack(n=10, rows=8, eps=1e-6):
    """Triangular stack of unit disks on the base in a box of width ``n * SC``.

    Row ``k`` (k = 0 at the bottom) holds ``n`` disks at ``x = (c + 1/2) SC`` touching both
    walls when ``k`` is even, ``n - 1`` disks at ``x = c SC`` (c = 1..n-1) when ``k`` is odd.
    Disks are indexed by the half-unit column ``u = 2 x / SC`` (odd in even rows, even in odd
    rows): neighbours of ``(k, u)`` are ``(k, u +- 2)`` in the row and ``(k -+ 1, u +- 1)``
    below/above.

    Why ``eps``: in a perfect lattice a disk's lower-left and upper-right neighbours (and
    lower-right/upper-left, and left/right) are diametrically opposite, so their contact
    chord passes *exactly* through its centre. "Strictly above" then fails in exact
    arithmetic but floating-point round-off decides it at random (tried: ~10 % of lattice
    sites pass). Row heights ``y_k = (1/2 + k sqrt(3)/2) SC + eps k^2`` stretch the stack by
    at most 1e-4 d; the chord of two opposite neighbours in rows ``k -+ 1`` then passes
    ``eps / 2`` *above* the centre of a disk in row ``k`` (heights of the contact midpoints
    average to ``y_k + eps/2``), so those pairs fail strictly, as in exact arithmetic.
    Same-row pairs keep identical heights, so their chord is exactly horizontal through the
    centre and fails exactly.

    Returns
    -------
    pos : ndarray, shape (N, 2)
    box : granarch.Box
    keys : list of (row, u)
    index : dict (row, u) -> disk index
    """
    xs, ys, keys = [], [], []
    for k in range(rows):
        us = range(1, 2 * n, 2) if k % 2 == 0 else range(2, 2 * n - 1, 2)
        for u in us:
            xs.append(u * SC / 2)
            ys.append((0.5 + k * H) * SC + eps * k * k)
            keys.append((k, u))
    index = {key: i for i, key in enumerate(keys)}
    return np.column_stack([xs, ys]), ga.Box(width=n * SC), keys, index


# ---------------------------------------------------------------- dynamics


def two_disk_collision(speed: float = 0.5, radii=(0.5, 0.5), gap: float = 0.0,
                       centre=(4.5, 5.0), box: ga.Box | None = None,
                       **kwargs) -> ga.Simulation:
    """Two disks on the x axis through ``centre``, ``gap`` [d] apart, moving head on towards
    each other at ``speed`` each [sqrt(g d)] (relative speed ``2 speed``), without gravity,
    in a box with no walls or base.

    ``kwargs`` go to :meth:`granarch.Simulation.from_arrays` (``dt``, ``track_supports``).
    """
    r1, r2 = (float(r) for r in radii)
    cx, cy = centre
    half = 0.5 * (r1 + r2 + gap)
    box = ga.Box(width=10.0, walls=False, base=False) if box is None else box
    return ga.Simulation.from_arrays([[cx - half, cy], [cx + half, cy]],
                                     [[speed, 0.0], [-speed, 0.0]], [r1, r2], box=box,
                                     gravity=0.0, **kwargs)


# ---------------------------------------------------------------- runs and archives

TINY_TOML = EXAMPLES / "tiny.toml"


def tiny_config(**extra) -> RunConfig:
    """``examples/tiny.toml`` (48 disks, a 9-tap anneal), with dotted-key changes."""
    return load_config(TINY_TOML).replace(**extra)


def _flat(cfg: RunConfig) -> dict:
    d = cfg.to_dict()
    seed = d.pop("seed")
    return {"seed": seed, **{f"{s}.{k}": v for s, tab in d.items() for k, v in tab.items()}}


TINY = _flat(tiny_config())  # its settings by dotted key ("bed.n", "seed", ...)

# a silo that clogs within a few time units: 60 disks, 6 d wide, outlet 2 d
TINY_SILO = {"protocol.kind": "silo", "bed.n": 60, "bed.width": 6.0, "bed.height": 20.0,
             "bed.polydispersity": 0.1, "integration.settle_window": 2000,
             "silo.outlet_width": 2.0, "silo.clog_time": 1.0, "silo.chunk": 500,
             "silo.clogs": 3, "silo.max_flow_time": 100.0, "seed": 3}


def tiny_silo_config(**extra) -> RunConfig:
    """The tiny silo (:data:`TINY_SILO`, 3 records), with dotted-key changes."""
    return RunConfig().replace(**{**TINY_SILO, **extra})


def contents(path) -> dict:
    """Everything an archive holds, through the archive API (either schema version)."""
    out = {"config": A.read_config(path).to_toml(), "taps": A.read_taps(path)}
    out.update({f"schedule/{k}": v for k, v in A.read_schedule(path).items()})
    state, nxt = A.load_checkpoint(path)
    out["next_tap"] = nxt
    out.update({f"checkpoint/{k}": v for k, v in state.items()})
    with A._Arc(path) as a:
        for k in ("positions", "omega", "left", "right", "n_s", "arch_size", "arch_span"):
            out[f"taps/{k}"] = a.read(k)
        out["n_s_offsets"] = a.offsets("n_s")
        out["arch_offsets"] = a.offsets("arch_size")
    return out


def assert_same_archives(a, b) -> None:
    """Bit-identical contents (positions, supports, statistics, checkpoint, config)."""
    da, db = contents(a), contents(b)
    assert sorted(da) == sorted(db)
    pd.testing.assert_frame_equal(da.pop("taps"), db.pop("taps"), check_exact=True)
    for k in da:
        x, y = da[k], db[k]
        if isinstance(x, dict | str | int):
            assert x == y, k
            continue
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape, k
        if x.dtype.kind in "fiu":
            assert x.dtype == y.dtype, k
            assert x.tobytes() == y.tobytes(), f"{k} differs"
        else:
            assert x.tolist() == y.tolist(), f"{k} differs"


# ---------------------------------------------------------------- silo


class OutletArch:
    """A three-disk arch over an outlet of 2.5 d (see :func:`outlet_arch`)."""

    def __init__(self):
        self.width, self.outlet_width = 10.0, 2.5
        a, b = 3.75, 6.25
        self.outlet = (a, b)
        y = math.sqrt(0.499**2 - 0.3**2)  # L touches the corner a: 0.499 from it
        ym = y + math.sqrt(0.999**2 - 0.95**2)  # M touches L and R: 0.999 from each
        self.B, self.L, self.M, self.R = 0, 1, 2, 3
        # B: a disk on the base left of the outlet, away from the arch
        self.pos = np.array([[1.0, 0.499], [a + 0.3, y], [5.0, ym], [b - 0.3, y]])
        self.radii = np.full(4, 0.5)
        self.left = np.array([-1, -1, 1, 2])
        self.right = np.array([-1, 2, 3, -1])


def outlet_arch() -> OutletArch:
    """Three unit disks L, M, R over the outlet ``[3.75, 6.25]`` (2.5 d) of a box 10 d wide
    and a disk B on the base at x = 1.

    L at ``(a + 0.3, y)`` with ``y = sqrt(0.499^2 - 0.3^2) = 0.398749`` touches the corner
    ``a`` (overlap 0.001); R mirrored at ``(b - 0.3, y)``; M at ``(5, y + 0.309032)``,
    0.999 from L and R. Supports by hand: L = (corner a, M), M = (L, R), R = (M, corner b),
    B = base; one arch {L, M, R}.
    """
    return OutletArch()
