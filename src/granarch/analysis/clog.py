"""The clogging arch of a silo: the arch that blocks the outlet, and its shape.

Pure functions over arrays. Conventions: the support arrays of
:mod:`granarch.analysis.arches` (``-1`` a wall support: the base, a side wall or, with an
outlet, a corner; ``-2`` none); the silo is a :class:`granarch.Box` with an outlet, the gap
``a < x < b`` in a base at ``y = box.base_y`` (``box.outlet_edges``); its contacts and base
segments come from :mod:`granarch.engine.geometry`. Reduced units: lengths [d], angles [deg].

The clogging arch is the arch (:func:`~granarch.analysis.arches.arch_labels`) whose left end
rests, outside the arch, on the outlet's left corner or on a disk lying on the base left of
the outlet (``x <= a``), and whose right end rests on the right corner or on a disk on the
base right of it (``x >= b``): so it spans the outlet from one side to the other. (A disk on
the flat base is supported by the base alone and is never in an arch itself.) Of several
such arches the lowest (smallest mean height of its centres) is the one that blocks.

Shape (Garcimartín et al., PRE 82, 031306 (2010)), from the chain of centres ``c_0 .. c_{s-1}``
ordered from the left end to the right end:

- span: ``x_{s-1} - x_0``, the horizontal distance of the end centres;
- height: the largest rise of a centre above the line through the two end centres;
- aspect ratio: height over half the span;
- the angle at each inner disk ``k`` between its two arch neighbours, measured on the
  underside of the arch (counter-clockwise from ``c_{k-1} - c_k`` to ``c_{k+1} - c_k``):
  below 180° where the arch bends like a roof, 180° where it is straight, above 180° at a
  *defect*, a disk that sags below its neighbours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..engine.geometry import base_segment_contacts, base_segments, contact_neighbours
from ..engine.params import Box
from .arches import arch_labels, arch_table
from .contacts import contact_tolerance

__all__ = ["ArchShape", "arch_shape", "blocking_arch", "clogging_arch", "vertex_angles"]


def _scene(positions, radii, box):
    """Positions (N, 2), radii (N,) and the outlet's corners ``(a, b)`` of ``box``,
    checked."""
    if not isinstance(box, Box):
        raise TypeError(f"box must be a granarch.Box with an outlet, got {box!r}")
    pos = np.asarray(positions, dtype=np.float64)
    rad = np.asarray(radii, dtype=np.float64)
    (_, a), (b, _) = base_segments(box)  # ValueError without an outlet
    n = pos.shape[0] if pos.ndim == 2 else -1
    if pos.shape != (n, 2) or rad.shape != (n,):
        raise ValueError(f"positions must have shape (N, 2) and radii (N,), got {pos.shape} "
                         f"and {rad.shape}")
    return pos, rad, (a, b)


def _end_rests_beside(end, base, side_left, pos, left, right, corner, a, b):
    """The end disk ``end`` rests on the corner on its side, or on a disk on the base on
    that side of the outlet (its outside support is ``base``); ``corner[end]`` says it
    touches that side's corner from above."""
    if base == -1:
        return bool(corner[end])
    if base >= 0:
        on_base = left[base] == -1 and right[base] == -1
        return bool(on_base and (pos[base, 0] <= a if side_left else pos[base, 0] >= b))
    return False


def clogging_arch(positions, radii, left, right, box: Box, tol: float = 0.0) -> np.ndarray:
    """The disks of the arch that blocks the outlet, in chain order from left to right.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d].
    radii : array_like, shape (N,)
        Disk radii [d].
    left, right : array_like of int, shape (N,)
        Support arrays (:mod:`granarch.analysis.arches`).
    box : granarch.Box
        The silo, with an outlet.
    tol : float
        [d] A ``-1`` support of an end disk is its corner when the disk touches the base
        segment on its side at the corner from above
        (:func:`~granarch.engine.geometry.base_segment_contacts`) with a gap of at most
        ``tol`` (0: touching, the force law's test).

    Returns
    -------
    ndarray of int64, shape (s,)
        The arch's disks from its left end to its right end; empty when no arch spans the
        outlet (the flow is not blocked by an arch).

    Raises
    ------
    TypeError
        ``box`` is not a :class:`granarch.Box`.
    ValueError
        The box has no outlet; shapes that do not match; malformed support arrays.
    """
    pos, rad, (a, b) = _scene(positions, radii, box)
    labels = arch_labels(left, right)
    table = arch_table(labels, pos, left, right)
    lft, rgt = np.asarray(left, np.int64), np.asarray(right, np.int64)
    touch, _ = base_segment_contacts(pos, rad, box, -float(tol))
    # on the corner on its side: the left segment touched right of a is touched at a
    at_a = touch[:, 0] & (pos[:, 0] > a)
    at_b = touch[:, 1] & (pos[:, 0] < b)
    best, best_y = np.zeros(0, np.int64), np.inf
    for row in table.itertuples(index=False):
        if (_end_rests_beside(row.left_end, row.left_base, True, pos, lft, rgt, at_a, a, b)
                and _end_rests_beside(row.right_end, row.right_base, False, pos, lft, rgt,
                                      at_b, a, b)):
            ym = float(pos[row.disks, 1].mean())
            if ym < best_y:
                best, best_y = row.disks, ym
    return np.asarray(best, np.int64)


def blocking_arch(positions, radii, box: Box, *, contact_tol: float = 0.0) -> np.ndarray:
    """The chain of touching disks that closes the outlet from above: the boundary, seen
    from below, of the region open under the outlet.

    Geometry only: the contacts (overlap > 0, or a gap up to ``contact_tol``) and the base
    segments of :mod:`!granarch.engine.geometry`. A walk starts at the disk that touches the
    left part of the base (``[0, a]``, its corner included) from above closest to the corner
    ``a``, and goes from disk to touching disk, always taking the first contact
    counter-clockwise from the one it came from (the region below stays on its right), until
    it reaches a disk that touches the right part of the base (``[b, width]``). The disks
    met are the arch, left end first, without the detours around disks that touch only one
    other; a walk that comes back to a disk on the left part of the base starts the arch
    again there. So its end disks rest on the base or a corner on either side of the outlet,
    and no other disk of it does. A walk that finds no way (a lone disk, a closed loop)
    hands over to the next disk along the left part; none left: empty.

    Unlike :func:`!clogging_arch` this does not need the support rules. A disk that hangs
    below its two neighbours, held by friction (a *defect*: its vertex angle exceeds
    180°), has its centre below its contact chord, so by the paper's chord test it is never
    stable and an arch of the support rules cannot contain it; the blocking chain can.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d].
    radii : array_like, shape (N,)
        Disk radii [d].
    box : granarch.Box
        The silo, with an outlet.
    contact_tol : float
        [d] Largest gap counted as a contact (>= 0): 0 for a simulation's own positions,
        the contact tolerance for measured ones (a photograph's, ``image_arches``).

    Returns
    -------
    ndarray of int64, shape (s,)
        The disks of the chain from its left end to its right end (s = 1: one disk bridges
        the outlet); empty when the outlet is open.

    Raises
    ------
    TypeError
        ``box`` is not a :class:`granarch.Box`.
    ValueError
        The box has no outlet; shapes that do not match.
    """
    pos, rad, _ = _scene(positions, radii, box)
    tol = contact_tolerance(contact_tol)
    n = len(rad)
    empty = np.zeros(0, np.int64)
    if n == 0:
        return empty
    nbrs = contact_neighbours(pos, rad, -tol)
    touch, cx = base_segment_contacts(pos, rad, box, -tol)
    y0 = float(box.base_y)
    # the contact point on each segment, None where the disk does not touch it from above
    left = [(float(cx[i, 0]), y0) if touch[i, 0] else None for i in range(n)]
    right = [(float(cx[i, 1]), y0) if touch[i, 1] else None for i in range(n)]
    starts = [i for i in range(n) if left[i] is not None]
    if not starts:
        return empty
    # from the disk touching the left part closest to the corner; a walk that comes back
    # to the base (or a lone disk) hands over to the next one along the base
    for v in sorted(starts, key=lambda i: (-left[i][0], pos[i, 1])):
        chain = _walk(v, pos, nbrs, left, right, n)
        if chain is not None:
            return chain
    return empty


def _walk(v, pos, nbrs, left, right, n):
    """The walk of :func:`blocking_arch` from ``v``: its simple path, or None."""
    came = np.asarray(left[v])  # where the walk came from: the contact point on the base
    walk = [v]
    seen = set()
    for _ in range(4 * n + 4):
        if right[v] is not None:  # it rests on the base right of the outlet: the end
            return _simple_path(walk)
        if left[v] is not None and len(walk) > 1:  # back on the base left of it: the
            walk = [v]  # arch starts here
        ref = math.atan2(*(came - pos[v])[::-1])
        best, best_turn = None, np.inf
        for w in nbrs[v]:
            d = pos[w] - pos[v]
            # going back the way it came is the last choice (a disk touching only one
            # other is walked around)
            turn = (math.atan2(d[1], d[0]) - ref) % (2.0 * math.pi) or 2.0 * math.pi
            if turn < best_turn:
                best, best_turn = w, turn
        if best is None or (v, best) in seen:  # a lone disk, or around a closed loop
            return None
        seen.add((v, best))
        came, v = pos[v], int(best)
        walk.append(v)
    return None


def _simple_path(walk: list[int]) -> np.ndarray:
    """The walk without its detours: from each disk met again, back to its first visit."""
    path: list[int] = []
    at: dict[int, int] = {}
    for v in walk:
        if v in at:
            for w in path[at[v] + 1:]:
                del at[w]
            del path[at[v] + 1:]
        else:
            at[v] = len(path)
            path.append(v)
    return np.asarray(path, np.int64)


def vertex_angles(chain_positions) -> np.ndarray:
    """The angle [deg] at each inner disk of an arch between its two arch neighbours.

    Parameters
    ----------
    chain_positions : array_like, shape (s, 2)
        Centres [d] of the arch's disks in chain order, left end first.

    Returns
    -------
    ndarray of float64, shape (max(s - 2, 0),)
        At inner disk ``k``, counter-clockwise from ``c_{k-1} - c_k`` to ``c_{k+1} - c_k``,
        in ``[0, 360)``: the angle on the arch's underside (> 180°: a defect).
    """
    c = np.asarray(chain_positions, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"chain_positions must have shape (s, 2), got {c.shape}")
    u = c[:-2] - c[1:-1]
    v = c[2:] - c[1:-1]
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    dot = (u * v).sum(axis=1)
    return np.mod(np.degrees(np.arctan2(cross, dot)), 360.0)


@dataclass(frozen=True)
class ArchShape:
    """The shape of an arch (see the module docstring). Lengths [d], angles [deg].

    Attributes
    ----------
    size : int
        Number of disks s.
    span : float
        Horizontal distance of the end centres [d].
    height : float
        Largest rise of a centre above the line through the end centres [d].
    aspect_ratio : float
        ``height / (span / 2)`` [1]; nan for a zero span.
    angles : numpy.ndarray
        Angle at each inner disk, in chain order [deg] (s - 2 values).
    max_angle : float
        The largest of ``angles`` [deg]; nan when there is no inner disk.
    defects : numpy.ndarray
        Chain positions (1 .. s - 2) of the inner disks whose angle exceeds 180°.
    """

    size: int
    span: float
    height: float
    aspect_ratio: float
    angles: np.ndarray
    max_angle: float
    defects: np.ndarray

    @property
    def n_defects(self) -> int:
        """Number of defects."""
        return int(self.defects.size)


def arch_shape(positions, chain) -> ArchShape:
    """The shape of the arch whose disks are ``chain``.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d].
    chain : array_like of int, shape (s,)
        The arch's disks in chain order, left end first (as :func:`!clogging_arch` and the
        ``disks`` column of :func:`~granarch.analysis.arches.arch_table` give them), s >= 2.

    Returns
    -------
    ArchShape
    """
    pos = np.asarray(positions, dtype=np.float64)
    idx = np.asarray(chain)
    if idx.ndim != 1 or idx.size < 2 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"chain must hold at least two disk indices, got {chain!r}")
    if pos.ndim != 2 or pos.shape[1] != 2 or idx.min() < 0 or idx.max() >= pos.shape[0]:
        raise ValueError(f"chain must index positions of shape (N, 2), got {pos.shape}")
    c = pos[idx]
    (x0, y0), (x1, y1) = c[0], c[-1]
    span = float(x1 - x0)
    # rise above the line through the end centres, perpendicular to x (vertical)
    line = y0 + (y1 - y0) * (c[:, 0] - x0) / span if span != 0.0 else np.full(len(c), y0)
    height = float(np.max(c[:, 1] - line))
    ang = vertex_angles(c)
    return ArchShape(
        size=int(idx.size), span=span, height=height,
        aspect_ratio=height / (0.5 * span) if span != 0.0 else float("nan"),
        angles=ang, max_angle=float(ang.max()) if ang.size else float("nan"),
        defects=np.flatnonzero(ang > 180.0) + 1)
