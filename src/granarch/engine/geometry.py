"""Contact geometry from positions: which disks overlap each other or a wall, written once.

Used to validate a new simulation (:meth:`granarch.Simulation.from_arrays`), to check a
positions file (:func:`granarch.read_positions_csv`) and to find the contacts of a packing
(:func:`granarch.find_contacts`, and through it the static criteria). The callers only word
their errors.

Convention (reduced units, lengths [d]; left wall at ``x = 0``, right wall at
``x = box.width``, base at ``y = box.base_y``): the *overlap* of two disks is
``r_i + r_j - |x_j - x_i|``, of a disk and the base ``r_i - (y_i - base_y)``, of a disk and
the left/right wall ``r_i - x_i`` / ``r_i - (width - x_i)``. A pair is selected when its
overlap is strictly larger than a threshold ``t``:

- contacts: ``t = -contact_tol`` (0, the default, is the force law's "overlap > 0"; a
  positive tolerance accepts small gaps in measured positions);
- validation: ``t = overlap_tol`` (a new state may overlap by at most ``overlap_tol``).

With an outlet in the base (``box.has_outlet``) the base is two segments ``[0, a]`` and
``[b, width]`` (``a, b = box.outlet_edges``); the overlap of a disk with a segment is
``r_i`` minus the distance of its centre from the segment's closest point (the foot of the
perpendicular or the corner), as in the force loop.

For the walls the test is written on the disk's extent, ``y_i - r_i < base_y - t``,
``x_i - r_i < -t``, ``x_i + r_i > width + t``. The compiled kernels test touching with
squared distances, ``|x_j - x_i|^2 < (r_i + r_j)^2``: the same convention in other
arithmetic, which can differ from the one here only for a gap within rounding of zero.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .params import Box

__all__ = ["base_segment_contacts", "base_segments", "coincident_centres", "contact_neighbours",
           "overlapping_pairs", "wall_contacts", "wall_overlaps"]


def overlapping_pairs(positions: np.ndarray, radii: np.ndarray,
                      threshold: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Disk pairs whose overlap is larger than ``threshold``.

    Parameters
    ----------
    positions : ndarray of float64, shape (N, 2)
        Disk centres [d].
    radii : ndarray of float64, shape (N,)
        Disk radii [d], > 0.
    threshold : float
        [d] A pair is listed when ``r_i + r_j - |x_j - x_i| > threshold``; negative values
        list pairs with a gap smaller than ``-threshold``.

    Returns
    -------
    pairs : ndarray of int64, shape (M, 2)
        ``(i, j)`` with ``i < j``, sorted lexicographically.
    overlap : ndarray of float64, shape (M,)
        The overlap of each pair [d].
    """
    pos = np.asarray(positions, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    if pos.shape[0] < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    # every listed pair is closer than 2 r_max - threshold; the margin covers rounding
    reach = 2.0 * float(r.max()) + max(-float(threshold), 0.0) + 1e-12
    cand = cKDTree(pos).query_pairs(reach, output_type="ndarray")
    cand = np.sort(cand.astype(np.int64).reshape(-1, 2), axis=1)
    i, j = cand[:, 0], cand[:, 1]
    overlap = r[i] + r[j] - np.hypot(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1])
    keep = overlap > threshold
    pairs, overlap = cand[keep], overlap[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], overlap[order]


def wall_contacts(positions: np.ndarray, radii: np.ndarray, box: Box,
                  threshold: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disks whose overlap with the base, the left and the right wall is above ``threshold``.

    Parameters
    ----------
    positions : ndarray of float64, shape (N, 2)
        Disk centres [d].
    radii : ndarray of float64, shape (N,)
        Disk radii [d].
    box : granarch.Box
        The container; a wall or base that is absent touches nothing.
    threshold : float
        [d] Same meaning as in :func:`overlapping_pairs`: ``-contact_tol`` for contacts,
        ``overlap_tol`` for "crosses the wall by more than the tolerance".

    Returns
    -------
    base, left, right : ndarray of bool, shape (N,)
        ``y_i - r_i < base_y - threshold`` (with an outlet: the overlap with either base
        segment is above ``threshold``), ``x_i - r_i < -threshold``,
        ``x_i + r_i > width + threshold`` (each False where that wall is absent).
    """
    pos = np.asarray(positions, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    x, y = pos[:, 0], pos[:, 1]
    t = float(threshold)
    none = np.zeros(pos.shape[0], dtype=bool)
    if box.has_outlet:  # either segment of the base
        ov = wall_overlaps(pos, r, box)
        base = np.maximum(ov[:, 0], ov[:, 3]) > t
    else:
        base = (y - r < box.base_y - t) if box.has_base else none
    left = (x - r < -t) if box.has_left else none.copy()
    right = (x + r > box.width + t) if box.has_right else none.copy()
    return base, left, right


def wall_overlaps(positions: np.ndarray, radii: np.ndarray, box: Box) -> np.ndarray:
    """Overlap [d] of every disk with each wall, in the columns of the wall contact history.

    Parameters
    ----------
    positions : ndarray of float64, shape (N, 2)
        Disk centres [d].
    radii : ndarray of float64, shape (N,)
        Disk radii [d].
    box : granarch.Box
        The container (present or not, every wall gets its column).

    Returns
    -------
    overlap : ndarray of float64, shape (N, box.wall_slots)
        Columns: the base (with an outlet its left segment ``[0, a]``), the left wall, the
        right wall, and with an outlet the right segment ``[b, width]``. The closed base is
        a half plane, ``r - (y - base_y)``; a segment's overlap is ``r`` minus the distance
        to its closest point, so a disk below the segment by more than ``r`` does not touch
        it. Positive: touching.
    """
    pos = np.asarray(positions, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    x, y = pos[:, 0], pos[:, 1]
    dy = y - box.base_y
    cols = [r - dy, r - x, r - (box.width - x)]
    if box.has_outlet:
        a, b = box.outlet_edges
        flat = (dy >= 0.0)
        for k, dx in ((0, np.maximum(x - a, 0.0)), (3, np.minimum(x - b, 0.0))):
            # the closed base's formula on the flat part from above, as the force loop
            ov = np.where((dx == 0.0) & flat, r - dy, r - np.hypot(dx, dy))
            if k == 0:
                cols[0] = ov
            else:
                cols.append(ov)
    return np.stack(cols, axis=1)


def contact_neighbours(positions: np.ndarray, radii: np.ndarray,
                       threshold: float = 0.0) -> list[list[int]]:
    """The disks each disk touches (overlap above ``threshold``, :func:`overlapping_pairs`),
    as neighbour lists.

    Parameters
    ----------
    positions : ndarray of float64, shape (N, 2)
        Disk centres [d].
    radii : ndarray of float64, shape (N,)
        Disk radii [d].
    threshold : float
        [d] As in :func:`overlapping_pairs`.

    Returns
    -------
    list of list of int
        ``N`` lists; list ``i`` holds the disks touching disk ``i`` in increasing order.
    """
    pairs, _ = overlapping_pairs(positions, radii, threshold)
    nbrs: list[list[int]] = [[] for _ in range(np.asarray(positions).shape[0])]
    for i, j in pairs.tolist():
        nbrs[i].append(j)
        nbrs[j].append(i)
    for v in nbrs:
        v.sort()
    return nbrs


def base_segments(box: Box) -> tuple[tuple[float, float], tuple[float, float]]:
    """The two segments of a base with an outlet, as x ranges [d] at ``box.base_y``:
    ``(0, a)`` left of the outlet and ``(b, width)`` right of it, with
    ``(a, b) = box.outlet_edges``; ``a`` and ``b`` are the outlet's corners.

    Raises
    ------
    ValueError
        The box has no outlet in its base.
    """
    if not box.has_outlet:
        raise ValueError("the box has no outlet in its base (Box.outlet_width = 0): its base "
                         "is not two segments")
    a, b = (float(v) for v in box.outlet_edges)
    return (0.0, a), (b, float(box.width))


def base_segment_contacts(positions: np.ndarray, radii: np.ndarray, box: Box,
                          threshold: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Which disks touch each base segment of a box with an outlet from above, and where.

    A disk touches a segment from above when its centre is above the base and its overlap
    with the segment (:func:`wall_overlaps`, columns 0 and 3: ``r`` minus the distance to
    the segment's closest point) is above ``threshold``. The contact point is that closest
    point: the foot of the perpendicular on the flat part, or the corner.

    Parameters
    ----------
    positions : ndarray of float64, shape (N, 2)
        Disk centres [d].
    radii : ndarray of float64, shape (N,)
        Disk radii [d].
    box : granarch.Box
        A box with an outlet (:func:`base_segments`).
    threshold : float
        [d] As in :func:`overlapping_pairs` (``-tol`` accepts gaps up to ``tol``).

    Returns
    -------
    touch : ndarray of bool, shape (N, 2)
        Column 0: touches the left segment ``[0, a]`` from above; column 1: the right one,
        ``[b, width]``.
    x : ndarray of float64, shape (N, 2)
        The x [d] of the closest point of each segment (at ``y = box.base_y``): ``min(x_i,
        a)`` on the left, ``max(x_i, b)`` on the right; ``a`` or ``b`` at a corner.

    Raises
    ------
    ValueError
        The box has no outlet.
    """
    (_, a), (b, _) = base_segments(box)
    pos = np.asarray(positions, dtype=np.float64)
    ov = wall_overlaps(pos, radii, box)
    above = pos[:, 1] > box.base_y
    touch = np.stack([above & (ov[:, 0] > threshold), above & (ov[:, 3] > threshold)], axis=1)
    x = np.stack([np.minimum(pos[:, 0], a), np.maximum(pos[:, 0], b)], axis=1)
    return touch, x


def coincident_centres(pos: np.ndarray, what: str = "disks") -> None:
    """Refuse two disks with the same centre (their contact normal is undefined).

    Parameters
    ----------
    pos : ndarray, shape (N, 2)
        Centres [d], finite.
    what : str
        How the message names the two (``"disks"``).

    Raises
    ------
    ValueError
        Naming the two disks and their centre.
    """
    if pos.shape[0] < 2:
        return
    order = np.lexsort((pos[:, 1], pos[:, 0]))
    same = np.flatnonzero((pos[order[1:]] == pos[order[:-1]]).all(axis=1))
    if same.size:
        i, j = sorted((int(order[same[0]]), int(order[same[0] + 1])))
        raise ValueError(f"positions: {what} {i} and {j} have the same centre "
                         f"({pos[i, 0]:g}, {pos[i, 1]:g}); {same.size} such pairs")
