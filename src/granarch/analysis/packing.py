"""Packing fraction of a bed: the whole bed and a bulk slab away from base and surface.

Areas are exact (circular segments); the overlaps of soft disks (~1e-3 d) are not
subtracted.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .contacts import _as_positions

__all__ = ["BulkSlabWarning", "disk_slab_area", "packing_fractions"]


def _area_below(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Area of a disk of radius ``r`` below the line ``y = y_c + t r`` (``t`` clipped to
    [-1, 1]): ``r^2 (t sqrt(1 - t^2) + arcsin t + pi/2)``."""
    t = np.clip(t, -1.0, 1.0)
    return r * r * (t * np.sqrt(1.0 - t * t) + np.arcsin(t) + np.pi / 2.0)


def disk_slab_area(y, r, y_lo: float, y_hi: float) -> np.ndarray:
    """Area [d^2] of each disk inside the horizontal slab ``y_lo <= y <= y_hi``, exactly.

    Parameters
    ----------
    y : array_like, shape (N,)
        Heights of the centres [d].
    r : float or array_like, shape (N,)
        Radii [d].
    y_lo, y_hi : float
        Slab bounds [d]; an empty slab (``y_hi <= y_lo``) gives zeros.

    Returns
    -------
    ndarray, shape (N,)
        ``A(y_hi) - A(y_lo)`` with ``A(h)`` the area of the disk below ``y = h``
        (circular-segment formula).
    """
    y = np.asarray(y, dtype=np.float64)
    r = np.broadcast_to(np.asarray(r, dtype=np.float64), y.shape)
    if y_hi <= y_lo:
        return np.zeros_like(y)
    return _area_below(r, (y_hi - y) / r) - _area_below(r, (y_lo - y) / r)


class BulkSlabWarning(UserWarning):
    """The bulk slab of :func:`packing_fractions` is too thin to measure: ``phi_bulk`` is
    NaN."""


def packing_fractions(positions, radii, box, bulk: tuple[float, float] = (2.0, 2.0)) -> dict:
    """Packing fraction of the whole bed and of a bulk slab.

    The bed top is ``h_top = max_i (y_i + r_i)``, the top of the highest disk; the bed height
    is ``h_top - base_y``. The whole-bed fraction is ``sum_i pi r_i^2 / (W (h_top - base_y))``
    with ``W = box.width``. The bulk slab spans the box width between ``base_y + bulk[0]``
    and ``h_top - bulk[1]``, away from the base and from the free surface; each disk counts
    by its exact area inside the slab (:func:`!disk_slab_area`). Overlaps between soft disks
    (and with the walls, ~1e-3 d) are not subtracted. A slab thinner than the largest disk
    diameter cannot be measured (a 0.1 d slab through the middle of one row reads 0.99):
    ``phi_bulk`` is then NaN and a :class:`!BulkSlabWarning` says why.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        [d]
    radii : float or array_like, shape (N,)
        [d]
    box : granarch.Box
    bulk : (float, float)
        Distances [d] of the slab from the base and from the bed top (finite, >= 0).

    Returns
    -------
    dict
        ``phi_bed``, ``phi_bulk`` (NaN, with a :class:`!BulkSlabWarning`, for a slab thinner
        than the largest disk diameter), ``bed_top``, ``bulk_lo``, ``bulk_hi`` [d].
    """
    pos, r = _as_positions(positions, radii)
    try:
        lo_d, hi_d = (float(b) for b in bulk)
    except (TypeError, ValueError):
        raise ValueError(f"bulk must be two distances [d], got {bulk!r}") from None
    if not (math.isfinite(lo_d) and math.isfinite(hi_d) and lo_d >= 0 and hi_d >= 0):
        raise ValueError(f"bulk distances must be finite and >= 0, got {bulk!r}")
    if pos.shape[0] == 0:
        nan = float("nan")
        return {"phi_bed": nan, "phi_bulk": nan, "bed_top": nan, "bulk_lo": nan, "bulk_hi": nan}
    top = float(np.max(pos[:, 1] + r))
    W = float(box.width)
    phi_bed = float(np.sum(np.pi * r * r) / (W * (top - box.base_y)))
    y_lo, y_hi = box.base_y + lo_d, top - hi_d
    dmax = 2.0 * float(np.max(r))
    if y_hi - y_lo >= dmax:
        phi_bulk = float(np.sum(disk_slab_area(pos[:, 1], r, y_lo, y_hi)) / (W * (y_hi - y_lo)))
    else:
        phi_bulk = float("nan")
        warnings.warn(
            f"phi_bulk is NaN: the bulk slab [{y_lo:.4g}, {y_hi:.4g}] d is "
            f"{max(y_hi - y_lo, 0.0):.3g} d thick, less than one disk diameter ({dmax:.3g} d): "
            f"the bed ({top - box.base_y:.3g} d high) is too low for a slab "
            f"{lo_d:g} d above the base and {hi_d:g} d below its top",
            BulkSlabWarning, stacklevel=2)
    return {"phi_bed": phi_bed, "phi_bulk": phi_bulk, "bed_top": top, "bulk_lo": y_lo,
            "bulk_hi": y_hi}
