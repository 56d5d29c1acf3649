"""Contacts of a packing from its positions: disk-disk, disk-wall and disk-base.

The geometry (what overlaps what, strict inequalities, the threshold) is that of
:mod:`granarch.engine.geometry`; this module only names the result and validates input.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..engine.geometry import overlapping_pairs, wall_contacts

__all__ = ["Contacts", "find_contacts"]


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
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(r))):
        raise ValueError("positions and radii must be finite")
    if np.any(r <= 0):
        raise ValueError("radii must be > 0")
    return np.ascontiguousarray(pos), np.ascontiguousarray(r)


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
        right walls (the convention of :mod:`granarch.engine.geometry`). 0 (the default) is
        the protocol's "overlap > 0"; a positive value accepts small gaps in measured
        positions.

    Returns
    -------
    Contacts
    """
    pos, r = _as_positions(positions, radii)
    # the engine's contact geometry, with the threshold "overlap > -contact_tol"
    threshold = -float(contact_tol)
    pairs, _ = overlapping_pairs(pos, r, threshold)
    return Contacts(pairs, *wall_contacts(pos, r, box, threshold))
