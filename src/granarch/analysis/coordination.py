r"""Coordination and support numbers of a packing, and Eq. (1).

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
for valid support arrays). :func:`granarch.structure` reports both, and the number of disks
without two supports and of supports that are not contacts, the two ways they can differ.
"""

from __future__ import annotations

import numpy as np

from .arches import _as_supports
from .contacts import Contacts

__all__ = ["support_number_direct", "support_number_eq1"]


def _weighted_contacts(contacts: Contacts) -> int:
    """``C``, all contacts with the module's weights (disk-disk 1, wall 1, base 2)."""
    return (contacts.pairs.shape[0]
            + int(np.count_nonzero(contacts.left_wall))
            + int(np.count_nonzero(contacts.right_wall))
            + 2 * int(np.count_nonzero(contacts.base)))


def _support_counts(left, right, contacts: Contacts) -> dict[str, int]:
    """The supporting contacts by kind, their weighted ``total`` (``C_support``) and the
    support relations that are not contacts (``supports_not_in_contacts``)."""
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
