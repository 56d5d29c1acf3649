"""Contacts of a packing from its positions: disk-disk, disk-wall and disk-base.

The geometry (what overlaps what, strict inequalities, the threshold) is that of
:mod:`granarch.engine.geometry`; this module only names the result and validates input.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from ..engine.geometry import coincident_centres, overlapping_pairs, wall_contacts
from ..engine.params import Box

__all__ = ["Contacts", "check_box", "contact_tolerance", "find_contacts"]


class Contacts(NamedTuple):
    """The contacts of a packing.

    Attributes
    ----------
    pairs : ndarray of int64, shape (M, 2)
        Disk-disk contacts ``(i, j)``, ``i < j``, sorted lexicographically.
    base, left_wall, right_wall : ndarray of bool, shape (N,)
        Disk ``i`` touches the base / the left wall / the right wall.
    """

    pairs: np.ndarray
    base: np.ndarray
    left_wall: np.ndarray
    right_wall: np.ndarray


def _as_positions(positions, radii) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N, 2) and radii (N,) as contiguous float64 arrays; a scalar radius is
    broadcast. Raises ValueError on bad shapes, non-finite values or radii <= 0."""
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"positions must have shape (N, 2), got {pos.shape}")
    N = pos.shape[0]
    r = np.asarray(radii, dtype=np.float64)
    r = np.full(N, float(r)) if r.ndim == 0 else r
    if r.shape != (N,):
        raise ValueError(f"radii must be a scalar or have shape ({N},), got {r.shape}")
    for name, a in (("positions", pos.reshape(N, -1)), ("radii", r.reshape(N, -1))):
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{name} must be finite: disk {k} has {a[k].tolist()} "
                             f"({int(bad.sum())} such disks)")
    if np.any(r <= 0):
        k = int(np.flatnonzero(r <= 0)[0])
        raise ValueError(f"radii must be > 0: disk {k} has {r[k]!r}")
    coincident_centres(pos)
    return np.ascontiguousarray(pos), np.ascontiguousarray(r)


def contact_tolerance(contact_tol) -> float:
    """``contact_tol`` [d] as a float, refused by name unless a finite number >= 0."""
    if isinstance(contact_tol, bool) or not isinstance(contact_tol, numbers.Real):
        raise ValueError(f"contact_tol must be a number [d], got {contact_tol!r}")
    tol = float(contact_tol)
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"contact_tol must be a finite number >= 0 [d], got {contact_tol!r}")
    return tol


def check_box(box) -> Box:
    """``box`` itself, refused by name unless a :class:`granarch.Box` (the walls and base)."""
    if not isinstance(box, Box):
        raise TypeError(f"box must be a granarch.Box (its walls and base), got {box!r}")
    return box


def find_contacts(positions, radii, box, contact_tol: float = 0.0) -> Contacts:
    """Disk-disk, disk-wall and disk-base contacts.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d] in the box frame (left wall at x = 0).
    radii : float or array_like, shape (N,)
        Disk radii [d]; a scalar for equal disks.
    box : granarch.Box
        The container; walls/base that do not exist make no contacts.
    contact_tol : float
        [d] Contact when the overlap exceeds ``-contact_tol``: ``r_i + r_j - |r_ij| >
        -contact_tol`` for two disks, ``y_i - r_i < base_y + contact_tol`` for the base,
        ``x_i - r_i < contact_tol`` and ``x_i + r_i > width - contact_tol`` for the left and
        right walls (the convention of :mod:`!granarch.engine.geometry`). 0 (the default) is
        the protocol's "overlap > 0"; a positive value accepts small gaps in measured
        positions.

    Returns
    -------
    Contacts
    """
    tol, box = contact_tolerance(contact_tol), check_box(box)
    pos, r = _as_positions(positions, radii)
    # the engine's contact geometry, with the threshold "overlap > -contact_tol"
    threshold = -tol
    pairs, _ = overlapping_pairs(pos, r, threshold)
    return Contacts(pairs, *wall_contacts(pos, r, box, threshold))
