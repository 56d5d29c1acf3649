r"""Structure of a packing: contacts, coordination, support number, packing fraction, and
the arch statistics of Secs. III-IV.

Counting convention for base and wall contacts
----------------------------------------------
Every contact is a pair of bodies; a body is a disk, a side wall or the base. Coordination
numbers are ``<z> = 2 C / N``: ``C`` contacts, each with two ends, over the ``N`` disks
(walls and the base are not counted in ``N``). The weight of a contact in ``C``:

- disk-disk: 1;
- disk-side wall: 1;
- disk-base: **2**. The base alone stabilises a disk, taking the place of *both* supports
  (``left = right = -1``); it is counted as the two supporting contacts it stands for.

The same weights are used for the mean coordination number ``<z>`` (all contacts) and the
support number ``<z>_support`` (the contacts that support at least one of their two disks),
so ``<z>_support <= <z>`` whenever every support is a contact.

Derivation of Eq. (1) under this convention
-------------------------------------------
Let every disk have two supports, each support being a disk, a wall (weight 1) or, for
``left = right = -1``, the base (counted as the two supports). There are ``2N`` support
*relations* "``k`` supports ``i``". Split them into ``R_dd`` disk-on-disk relations and
``R_w`` relations on a wall or the base, ``R_dd + R_w = 2N``.

- A disk-disk contact that supports at least one of its disks carries one relation, or two
  when the disks are mutually stable. With ``M`` mutually stable pairs the number of
  supporting disk-disk contacts is ``R_dd - M``.
- With the weights above, supporting wall and base contacts number exactly ``R_w``
  (a wall contact carries one relation, a base contact two and is counted twice).

So ``C_support = 2N - M``. Arches are chains: an arch of ``s`` disks holds ``s - 1`` mutually
stable pairs, and ``M = sum_{s>=2} (s - 1) n(s) = (N - n(1)) - sum_{s>=2} n(s)
= N - sum_{s>=1} n(s)`` (using ``sum_s s n(s) = N``). Hence

.. math:: \langle z\rangle_{support} = \frac{2 C_{support}}{N}
          = 2\Big[1 + \frac{1}{N}\sum_{s\ge 1} n(s)\Big],

which is Eq. (1). The direct count equals Eq. (1) exactly when every disk has two supports,
every support is a contact, and the mutual-stability graph is made of chains (always true
for valid support arrays). :func:`structure` reports both, and the number of disks without two
supports and of supports that are not contacts, the two ways they can differ.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, NamedTuple

import numpy as np

from ..engine.geometry import overlapping_pairs, wall_contacts
from .arches import _as_supports, arch_labels, arch_table, arches_per_disk, size_distribution

__all__ = [
    "Contacts",
    "disk_slab_area",
    "find_contacts",
    "packing_fractions",
    "structure",
    "support_number_direct",
    "support_number_eq1",
]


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
        Disk centres [d].
    radii : float or array_like, shape (N,)
        Disk radii [d].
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


def _support_counts(left, right, contacts: Contacts) -> dict[str, int]:
    N = left.shape[0]
    pairs = contacts.pairs
    i, j = pairs[:, 0], pairs[:, 1]
    sup = (left[i] == j) | (right[i] == j) | (left[j] == i) | (right[j] == i)
    n_dd = int(np.count_nonzero(sup))
    wall_l = (left == -1) & (right >= 0)
    wall_r = (right == -1) & (left >= 0)
    on_base = (left == -1) & (right == -1)
    n_lw = int(np.count_nonzero(wall_l & contacts.left_wall))
    n_rw = int(np.count_nonzero(wall_r & contacts.right_wall))
    n_base = int(np.count_nonzero(on_base & contacts.base))
    # support relations that the contact list does not hold
    keyset = pairs[:, 0] * max(N, 1) + pairs[:, 1]
    missing = 0
    for a in (left, right):
        idx = np.flatnonzero(a >= 0)
        lo = np.minimum(idx, a[idx])
        hi = np.maximum(idx, a[idx])
        missing += int(np.count_nonzero(~np.isin(lo * max(N, 1) + hi, keyset)))
    missing += int(np.count_nonzero(wall_l & ~contacts.left_wall))
    missing += int(np.count_nonzero(wall_r & ~contacts.right_wall))
    missing += 2 * int(np.count_nonzero(on_base & ~contacts.base))
    return {
        "disk_disk": n_dd,
        "left_wall": n_lw,
        "right_wall": n_rw,
        "base": n_base,
        "total": n_dd + n_lw + n_rw + 2 * n_base,
        "supports_not_in_contacts": missing,
    }


def support_number_direct(left, right, contacts: Contacts) -> float:
    """Support number counted from the contacts: ``2 C_support / N``.

    ``C_support`` counts the contacts that support at least one of their two disks, with the
    module's weights (disk-disk 1, disk-wall 1, disk-base 2). A disk-disk contact ``(i, j)``
    supports when ``j`` is a support of ``i`` or ``i`` of ``j``; a left-wall contact of ``i``
    when ``left[i] = -1, right[i] >= 0`` (mirror for the right wall); a base contact when
    ``left[i] = right[i] = -1``.

    Parameters
    ----------
    left, right : array_like of int, shape (N,)
    contacts : Contacts

    Returns
    -------
    float
        nan for ``N = 0``.
    """
    left, right = _as_supports(left, right)
    N = left.shape[0]
    if N == 0:
        return float("nan")
    return 2.0 * _support_counts(left, right, contacts)["total"] / N


def support_number_eq1(n_s, N: int) -> float:
    """Support number from the arch size distribution, Eq. (1):
    ``2 [1 + (1/N) sum_s n(s)]`` (``n_s[0]`` = ``n(1)``, the disks in no arch)."""
    if N == 0:
        return float("nan")
    return 2.0 * (1.0 + float(np.sum(n_s)) / N)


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
    by its exact area inside the slab (:func:`disk_slab_area`). Overlaps between soft disks
    (and with the walls, ~1e-3 d) are not subtracted. A slab thinner than the largest disk
    diameter cannot be measured (a 0.1 d slab through the middle of one row reads 0.99):
    ``phi_bulk`` is then NaN and a :class:`BulkSlabWarning` says why.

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
        ``phi_bed``, ``phi_bulk`` (NaN, with a :class:`BulkSlabWarning`, for a slab thinner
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


def _quadratic_fit(n_s: np.ndarray) -> np.ndarray | None:
    s = np.arange(1, n_s.size + 1)
    ok = n_s > 0
    if np.count_nonzero(ok) < 3:
        return None
    return np.polyfit(s[ok], np.log(n_s[ok]), 2)


def structure(
    obj: Any = None,
    *,
    positions=None,
    radii=None,
    left=None,
    right=None,
    box=None,
    contact_tol: float = 0.0,
    bulk: tuple[float, float] = (2.0, 2.0),
    contacts: Contacts | None = None,
) -> dict:
    """Structural statistics of one packing (paper Figs. 3-6).

    Parameters
    ----------
    obj : object, optional
        Anything with attributes ``positions, radii, left, right, box`` (a Simulation); the
        keyword arrays, when given, take precedence.
    positions : array_like, shape (N, 2)
        Disk centres [d].
    radii : float or array_like, shape (N,)
        [d]
    left, right : array_like of int, shape (N,)
        Support arrays.
    box : granarch.Box
    contact_tol : float
        [d] Contact tolerance, see :func:`find_contacts`.
    bulk : (float, float)
        Slab for ``phi_bulk`` [d]: from ``bulk[0]`` above the base to ``bulk[1]`` below the
        bed top (see :func:`packing_fractions`).
    contacts : Contacts, optional
        Precomputed contacts (otherwise :func:`find_contacts`).

    Returns
    -------
    dict
        - ``N``; ``labels`` (N,); ``n_s`` n(s), index 0 = s 1; ``n_arches``;
          ``arches_per_disk``; ``table`` (:func:`arch_table`).
        - ``z_mean``: mean coordination number ``2 C / N`` over all contacts, module weights
          (disk-disk 1, wall 1, base 2); ``z_mean_disk_disk``: disk-disk contacts only.
        - ``z_support_direct``: ``2 C_support / N`` from the contacts;
          ``z_support_eq1``: Eq. (1) from ``n_s``; equal when ``n_without_two_supports``
          and ``supports_not_in_contacts`` are 0.
        - ``support_contacts``: the counts behind ``z_support_direct``.
        - ``n_without_two_supports``: disks with a -2 in ``left`` or ``right``.
        - ``phi_bed``, ``phi_bulk``, ``bed_top``, ``bulk_lo``, ``bulk_hi``.
        - ``spans_by_size``: dict ``s -> ndarray`` of horizontal spans [d].
        - ``mean_span_by_size``: dict ``s -> float``.
        - ``ln_ns_quadratic_fit``: ``np.polyfit(s, ln n(s), 2)`` over the ``s`` with
          ``n(s) > 0``, coefficients highest power first (paper Fig. 5); None with fewer than
          three such ``s``.
    """

    def pick(name, value):
        if value is not None:
            return value
        if obj is None or not hasattr(obj, name):
            raise ValueError(f"structure() needs {name!r}: pass it or an object that has it")
        return getattr(obj, name)

    positions = pick("positions", positions)
    radii = pick("radii", radii)
    left = pick("left", left)
    right = pick("right", right)
    box = pick("box", box)
    pos, r = _as_positions(positions, radii)
    left, right = _as_supports(left, right)
    N = pos.shape[0]
    if left.shape[0] != N:
        raise ValueError(f"support arrays have {left.shape[0]} disks, positions {N}")
    if contacts is None:
        contacts = find_contacts(pos, r, box, contact_tol)

    labels = arch_labels(left, right)
    n_s = size_distribution(labels)
    table = arch_table(labels, pos, left, right)
    counts = _support_counts(left, right, contacts)
    C_all = (
        contacts.pairs.shape[0]
        + int(np.count_nonzero(contacts.left_wall))
        + int(np.count_nonzero(contacts.right_wall))
        + 2 * int(np.count_nonzero(contacts.base))
    )
    nan = float("nan")
    spans: dict[int, np.ndarray] = {}
    size, span = table["size"].to_numpy(), table["span"].to_numpy()  # plain arrays, not Series
    for s in np.unique(size):
        spans[int(s)] = span[size == s]
    out = {
        "N": N,
        "labels": labels,
        "n_s": n_s,
        "n_arches": int(table["label"].size),
        "arches_per_disk": arches_per_disk(labels),
        "table": table,
        "z_mean": 2.0 * C_all / N if N else nan,
        "z_mean_disk_disk": 2.0 * contacts.pairs.shape[0] / N if N else nan,
        "z_support_direct": 2.0 * counts["total"] / N if N else nan,
        "z_support_eq1": support_number_eq1(n_s, N),
        "support_contacts": counts,
        "n_without_two_supports": int(np.count_nonzero((left == -2) | (right == -2))),
        "spans_by_size": spans,
        "mean_span_by_size": {s: float(v.mean()) for s, v in spans.items()},
        "ln_ns_quadratic_fit": _quadratic_fit(n_s),
    }
    out.update(packing_fractions(pos, r, box, bulk))
    return out
