"""Structural statistics of one packing (paper Figs. 3-6), composed from one module per
concept:

- :mod:`.contacts`: :class:`Contacts`, :func:`find_contacts` (contacts from positions);
- :mod:`.coordination`: the weights of base and wall contacts, :func:`support_number_direct`,
  :func:`support_number_eq1` and the derivation of Eq. (1);
- :mod:`.packing`: :func:`packing_fractions`, :func:`disk_slab_area`,
  :class:`BulkSlabWarning`;
- :mod:`.arches` and :mod:`.stats`: arch labels, tables, n(s) and its per-configuration fit.

:func:`structure` collects them; every name above is importable from here too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .arches import _as_supports, arch_labels, arch_table, arches_per_disk, size_distribution
from .contacts import Contacts, _as_positions, check_box, contact_tolerance, find_contacts
from .coordination import (
    _support_counts,
    _weighted_contacts,
    support_number_direct,
    support_number_eq1,
)
from .packing import BulkSlabWarning, disk_slab_area, packing_fractions
from .static import static_supports
from .stats import ln_ns_lstsq

__all__ = [
    "BulkSlabWarning",
    "Contacts",
    "disk_slab_area",
    "find_contacts",
    "packing_fractions",
    "structure",
    "support_number_direct",
    "support_number_eq1",
]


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
        - ``z_mean``: mean coordination number ``2 C / N`` over all contacts, with the
          weights of :mod:`!granarch.analysis.coordination` (disk-disk 1, wall 1, base 2);
          ``z_mean_disk_disk``: disk-disk contacts only.
        - ``z_support_direct``: ``2 C_support / N`` from the contacts;
          ``z_support_eq1``: Eq. (1) from ``n_s``; equal when ``n_without_two_supports``
          and ``supports_not_in_contacts`` are 0.
        - ``support_contacts``: the counts behind ``z_support_direct``.
        - ``n_without_two_supports``: disks with a -2 in ``left`` or ``right``.
        - ``phi_bed``, ``phi_bulk``, ``bed_top``, ``bulk_lo``, ``bulk_hi``.
        - ``spans_by_size``: dict ``s -> ndarray`` of horizontal spans [d].
        - ``mean_span_by_size``: dict ``s -> float``.
        - ``ln_ns_quadratic_fit``: ``np.polyfit(s, ln n(s), 2)`` over the ``s`` with
          ``n(s) > 0``, coefficients highest power first; None with fewer than three such
          ``s`` (:func:`!granarch.analysis.stats.ln_ns_lstsq`, one configuration; ensembles
          use :func:`!granarch.analysis.stats.ns_polyfit`).
    """

    def pick(name, value):
        if value is not None:
            return value
        if obj is None or not hasattr(obj, name):
            raise ValueError(f"structure() needs {name!r}: pass it or an object that has it")
        return getattr(obj, name)

    contact_tol = contact_tolerance(contact_tol)
    positions = pick("positions", positions)
    radii = pick("radii", radii)
    left = pick("left", left)
    right = pick("right", right)
    box = check_box(pick("box", box))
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
    C_all = _weighted_contacts(contacts)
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
        "ln_ns_quadratic_fit": ln_ns_lstsq(n_s),
    }
    out.update(packing_fractions(pos, r, box, bulk))
    return out


def static_arches(positions, radii, box, *, criterion: str = "random", seed: int = 0,
                  contact_tol: float = 0.02, tie_tol: float = 0.0):
    """Arches of a packing known only from its positions: the static supports by
    ``criterion`` (:func:`granarch.static_supports`), their labels and arch table, and the
    :func:`structure` of the packing with those supports. What ``granarch static`` and the
    photographs' path both report.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        [d] Box frame.
    radii : array_like, shape (N,)
        [d]
    box : granarch.Box
    criterion : {"random", "lowest"}
    seed : int
        Seed of the random criterion.
    contact_tol : float
        [d] Gap below which two bodies touch.
    tie_tol : float
        [d] Tie tolerance of the side and chord tests (:func:`granarch.static_supports`);
        0, the default, is the plain criterion.

    Returns
    -------
    left, right, labels : ndarray of int64, shape (N,)
    table : dict of columns (:func:`granarch.arch_table`)
    st : dict
        :func:`structure`.
    """
    pos = np.asarray(positions, float)
    rad = np.asarray(radii, float)
    left, right = static_supports(pos, rad, box, criterion=criterion, seed=seed,
                                  contact_tol=contact_tol, tie_tol=tie_tol)
    labels = arch_labels(left, right)
    table = arch_table(labels, pos, left, right)
    contacts = find_contacts(pos, rad, box, contact_tol)
    st = structure(positions=pos, radii=rad, left=left, right=right, box=box,
                   contact_tol=contact_tol, contacts=contacts)
    return left, right, labels, table, st
