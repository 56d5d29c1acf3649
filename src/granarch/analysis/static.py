"""Static criteria (Sec. V): supporting contacts from positions alone, no deposition history.

For each disk ``i`` every *stabilizing pair* of its contacts is listed:

- two disks ``l``, ``r`` touching ``i`` with ``x_l < x_i < x_r`` whose contact chord passes
  strictly below the centre of ``i`` (:func:`granarch.supports.geometry.stable_on_disks`);
- a side wall touching ``i`` and a disk on the other side of ``i`` passing the wall chord test
  (:func:`granarch.supports.geometry.stable_on_wall_and_disk`); stored as ``(-1, r)`` for the
  left wall, ``(l, -1)`` for the right wall;
- the base alone, ``(-1, -1)``, if ``i`` touches it.

Then one pair is chosen per disk:

- ``"random"``: uniformly among the disk's pairs, with a ``numpy`` Generator seeded by
  ``seed`` (one uniform number per disk, drawn in disk order; deterministic);
- ``"lowest"``: the pair with the lowest *centre of mass*, defined as the mean height of the
  two supporting bodies: a disk at its centre ``y``, a side wall at its contact point, which
  is at the height ``y_i`` of the supported disk, the base at ``base_y`` (so the base alone
  has c.m. ``base_y``). Ties go to the first pair in enumeration order (base, left-wall pairs,
  right-wall pairs, disk-disk pairs; disks by increasing index within each).

Tie tolerance (``tie_tol`` [d], default 0: off). Measured positions decide the side and
chord tests on differences no measurement resolves: a disk stacked on another or on a wall
has ``x`` equal to its neighbour's within 1e-4 d, and a disk between two nearly level
neighbours clears their chord by as little. With ``tie_tol > 0`` both tests get a margin:

- sides: ``l`` may be the left disk when ``x_l < x_i + tie_tol``, ``r`` the right one when
  ``x_r > x_i - tie_tol`` (``l != r``); a side wall pairs with a disk ``j`` when
  ``x_j > x_i - tie_tol`` (left wall) or ``x_j < x_i + tie_tol`` (right wall). A neighbour
  within ``tie_tol`` of vertical counts on either side: its contact normal is within
  ``tie_tol / (r_i + r_j)`` rad of vertical, which any friction holds;
- chord: the centre must lie above the line through the two contact points by more than
  ``tie_tol``, measured perpendicular to it, so that no move of the disks smaller than
  about ``tie_tol`` turns a pair stable or unstable. A stack's lower and upper neighbours
  never pass it, nor do two level neighbours.

Positions that differ by less than the margins then have the same pairs unless a margin
itself is crossed. The photographs' path (:func:`granarch.image_arches`) sets ``tie_tol``
to its contact tolerance; every other caller keeps the plain criterion.

Disks without any stabilizing pair get ``left = right = -2``. The output has the same
conventions as the dynamic support arrays, so every arch statistic applies unchanged.

The candidate enumeration is a Numba kernel over a CSR neighbour list built from a
``cKDTree`` contact search; 10^5 disks take well under a second after compilation.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from ..jit import jit
from ..supports.geometry import contact_point, stable_on_disks, stable_on_wall_and_disk
from .contacts import _as_positions, check_box, contact_tolerance, find_contacts

__all__ = ["CRITERIA", "StabilizingPairs", "stabilizing_pairs", "static_supports"]

CRITERIA = ("random", "lowest")


class StabilizingPairs(NamedTuple):
    """All stabilizing pairs of every disk, in CSR layout.

    Attributes
    ----------
    offsets : ndarray of int64, shape (N + 1,)
        Pairs of disk ``i`` are rows ``offsets[i]:offsets[i + 1]``.
    left, right : ndarray of int64, shape (P,)
        The pairs, in the support-array convention.
    cm : ndarray of float64, shape (P,)
        Centre of mass of each pair [d] (see module docstring).
    """

    offsets: np.ndarray
    left: np.ndarray
    right: np.ndarray
    cm: np.ndarray


@jit(inline="always")
def _clear_of_chord(xi, yi, pxl, pyl, pxr, pyr, tol):
    """True when the centre ``(xi, yi)`` lies above the line through the left contact point
    ``(pxl, pyl)`` and the right one ``(pxr, pyr)`` by more than ``tol`` [d], measured
    perpendicular to it (a degenerate chord, right point not to the right of the left one,
    never stabilises)."""
    den = pxr - pxl
    if den <= 0.0:
        return False
    cross = (yi - pyl) * den - (pyr - pyl) * (xi - pxl)
    return cross > tol * np.sqrt(den * den + (pyr - pyl) * (pyr - pyl))


@jit(inline="always")
def _pair_stable(xi, yi, ri, xl, yl, rl, xr, yr, rr, tol):
    if tol == 0.0:
        return stable_on_disks(xi, yi, ri, xl, yl, rl, xr, yr, rr)
    pxl, pyl = contact_point(xi, yi, ri, xl, yl, rl)
    pxr, pyr = contact_point(xi, yi, ri, xr, yr, rr)
    return _clear_of_chord(xi, yi, pxl, pyl, pxr, pyr, tol)


@jit(inline="always")
def _wall_pair_stable(xi, yi, ri, xj, yj, rj, wall_x, wall_is_left, tol):
    if tol == 0.0:
        return stable_on_wall_and_disk(xi, yi, ri, xj, yj, rj, wall_x, wall_is_left)
    px, py = contact_point(xi, yi, ri, xj, yj, rj)
    if wall_is_left:
        return _clear_of_chord(xi, yi, wall_x, yi, px, py, tol)
    return _clear_of_chord(xi, yi, px, py, wall_x, yi, tol)


@jit
def _enumerate(x, y, r, nb_off, nb_idx, on_base, on_lw, on_rw, width, base_y, tol, fill,
               out_l, out_r, out_cm, counts):
    """Count (``fill`` False) or write (``fill`` True, at ``counts`` offsets) the stabilizing
    pairs of every disk. ``counts`` holds per-disk counts (count pass) or start offsets.
    ``tol`` [d] is the tie tolerance (module docstring); 0 is the plain criterion."""
    N = x.shape[0]
    for i in range(N):
        xi = x[i]
        yi = y[i]
        ri = r[i]
        k = counts[i] if fill else 0
        c = 0
        if on_base[i]:
            if fill:
                out_l[k + c] = -1
                out_r[k + c] = -1
                out_cm[k + c] = base_y
            c += 1
        if on_lw[i]:
            for q in range(nb_off[i], nb_off[i + 1]):
                j = nb_idx[q]
                if x[j] > xi - tol and _wall_pair_stable(xi, yi, ri, x[j], y[j], r[j], 0.0,
                                                         True, tol):
                    if fill:
                        out_l[k + c] = -1
                        out_r[k + c] = j
                        out_cm[k + c] = 0.5 * (yi + y[j])
                    c += 1
        if on_rw[i]:
            for q in range(nb_off[i], nb_off[i + 1]):
                j = nb_idx[q]
                if x[j] < xi + tol and _wall_pair_stable(xi, yi, ri, x[j], y[j], r[j], width,
                                                         False, tol):
                    if fill:
                        out_l[k + c] = j
                        out_r[k + c] = -1
                        out_cm[k + c] = 0.5 * (yi + y[j])
                    c += 1
        for q in range(nb_off[i], nb_off[i + 1]):
            jl = nb_idx[q]
            if not x[jl] < xi + tol:
                continue
            for p in range(nb_off[i], nb_off[i + 1]):
                jr = nb_idx[p]
                if jr == jl or not x[jr] > xi - tol:
                    continue
                if _pair_stable(xi, yi, ri, x[jl], y[jl], r[jl], x[jr], y[jr], r[jr], tol):
                    if fill:
                        out_l[k + c] = jl
                        out_r[k + c] = jr
                        out_cm[k + c] = 0.5 * (y[jl] + y[jr])
                    c += 1
        if not fill:
            counts[i] = c


@jit
def _choose_lowest(offsets, cm, cand_l, cand_r, left, right):
    N = offsets.shape[0] - 1
    for i in range(N):
        a = offsets[i]
        b = offsets[i + 1]
        if b == a:
            continue
        best = a
        for k in range(a + 1, b):
            if cm[k] < cm[best]:
                best = k
        left[i] = cand_l[best]
        right[i] = cand_r[best]


def _neighbour_csr(pairs: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR neighbour lists, neighbours of each disk sorted by index."""
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    off = np.zeros(N + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=N), out=off[1:])
    return off, np.ascontiguousarray(dst, dtype=np.int64)


def _tie_tolerance(tie_tol) -> float:
    """``tie_tol`` [d] as a float, refused by name unless a finite number >= 0."""
    if isinstance(tie_tol, bool) or not isinstance(tie_tol, numbers.Real) \
            or not math.isfinite(tie_tol) or tie_tol < 0:
        raise ValueError(f"tie_tol must be a finite number >= 0 [d], got {tie_tol!r}")
    return float(tie_tol)


def stabilizing_pairs(positions, radii, box, contact_tol: float = 0.0,
                      tie_tol: float = 0.0) -> StabilizingPairs:
    """Every stabilizing pair of every disk, from positions alone.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d], box frame (left wall at x = 0, base at ``box.base_y``).
    radii : float or array_like, shape (N,)
        [d]
    box : granarch.Box
    contact_tol : float
        [d] Contact tolerance (see :func:`granarch.analysis.structure.find_contacts`).
    tie_tol : float
        [d] Tie tolerance of the side and chord tests (module docstring); 0, the default,
        is the plain criterion.

    Returns
    -------
    StabilizingPairs
        Pairs of each disk in enumeration order: the base, left-wall pairs, right-wall
        pairs, disk-disk pairs (by left index, then right index).
    """
    tie_tol = _tie_tolerance(tie_tol)
    pos, r = _as_positions(positions, radii)
    N = pos.shape[0]
    con = find_contacts(pos, r, box, contact_tol)
    nb_off, nb_idx = _neighbour_csr(con.pairs, N)
    x = np.ascontiguousarray(pos[:, 0])
    y = np.ascontiguousarray(pos[:, 1])
    counts = np.zeros(N, dtype=np.int64)
    e_i = np.zeros(0, dtype=np.int64)
    e_f = np.zeros(0, dtype=np.float64)
    args = (x, y, r, nb_off, nb_idx, con.base, con.left_wall, con.right_wall,
            float(box.width), float(box.base_y), tie_tol)
    _enumerate(*args, False, e_i, e_i, e_f, counts)
    offsets = np.zeros(N + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    P = int(offsets[-1])
    cl = np.empty(P, dtype=np.int64)
    cr = np.empty(P, dtype=np.int64)
    cm = np.empty(P, dtype=np.float64)
    _enumerate(*args, True, cl, cr, cm, offsets[:-1].copy())
    return StabilizingPairs(offsets, cl, cr, cm)


def static_supports(
    positions,
    radii,
    box,
    criterion: str = "random",
    seed: int = 0,
    contact_tol: float = 0.0,
    tie_tol: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Support arrays from a static configuration (paper Sec. V).

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d], box frame.
    radii : float or array_like, shape (N,)
        [d]
    box : granarch.Box
    criterion : {"random", "lowest"}
        Random stabilizing pair (a) or lowest stabilizing pair (b); see module docstring.
    seed : int
        Seed of the ``numpy.random.Generator`` for ``"random"`` (ignored by ``"lowest"``).
    contact_tol : float
        [d] Contact tolerance.
    tie_tol : float
        [d] Tie tolerance of the side and chord tests (module docstring): neighbours whose
        ``x`` is within ``tie_tol`` of the disk's count on either side, and a pair
        stabilises only if the centre clears its chord by more than ``tie_tol``. 0, the
        default, is the plain criterion.

    Returns
    -------
    left, right : ndarray of int64, shape (N,)
        ``-2, -2`` for disks with no stabilizing pair.

    Raises
    ------
    ValueError
        Unknown ``criterion``; ``contact_tol`` or ``tie_tol`` not a finite number >= 0;
        positions or radii not finite, radii <= 0, or two disks with the same centre (each
        named).
    TypeError
        ``box`` is not a :class:`granarch.Box`.
    """
    contact_tol, box = contact_tolerance(contact_tol), check_box(box)
    if criterion not in CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}; allowed: {', '.join(CRITERIA)}")
    sp = stabilizing_pairs(positions, radii, box, contact_tol, tie_tol)
    N = sp.offsets.shape[0] - 1
    left = np.full(N, -2, dtype=np.int64)
    right = np.full(N, -2, dtype=np.int64)
    counts = np.diff(sp.offsets)
    if criterion == "lowest":
        _choose_lowest(sp.offsets, sp.cm, sp.left, sp.right, left, right)
    else:
        u = np.random.default_rng(seed).random(N)
        has = counts > 0
        pick = sp.offsets[:-1][has] + np.minimum((u[has] * counts[has]).astype(np.int64),
                                                 counts[has] - 1)
        left[has] = sp.left[pick]
        right[has] = sp.right[pick]
    return left, right
