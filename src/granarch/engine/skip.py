"""The exact skip's rechecks: the support rules on chosen disks, and for each the margin by
which its new state's tests passed.

The rules and the loop that applies them are those of
:func:`granarch.supports.protocol.update_supports` (``_apply_rules``, whose margin half is
compiled only for the rechecks); the margins' bounds and the drift's gates are
:mod:`granarch.supports.margins`; which disks are rechecked when, on one thread or several,
is :mod:`granarch.engine.tracking`.
"""

from __future__ import annotations

from ..jit import jit
from ..supports.protocol import _apply_rules

__all__ = ["recheck_deferred", "recheck_supports"]


@jit
def recheck_supports(pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since, ncon,
                     left, right, width, idx, nidx, airv2, ref_pos, budget2, mode, touch_any,
                     gate2=None, outlet=None):
    """:func:`~granarch.supports.protocol.update_supports` on the disks ``idx[:nidx]``, and for
    each the margin by which its new state's tests passed, for the exact skip of the time loop.

    The outcome of a disk's rules at its fixed point ``(l, r)`` is that of one application of
    the rule of its case, which reads a few tests on the disk itself, its supports and (cases
    (c) and (e)) its touching partners: contacts (touching or not), sides, heights, chords.
    Contacts are not margins: the force pass flags the two disks of every contact that
    starts or ends (disk or wall), and the time loop rechecks them in that step. Each other
    test keeps its outcome while every disk it reads stays within a distance ``eps`` [d] of
    where it is now (bounds below); so, while no contact of the disk starts or ends, its
    state cannot change while those disks stay within ``eps`` of their present positions.
    With ``e_k = |pos_k - ref_pos_k|`` (``ref_pos``: each disk's reference position, which
    the time loop moves only while it rechecks every disk whose tests read it) that holds
    while every disk ``k`` read keeps ``e_k < T = eps - max e_k(now)`` (triangle
    inequality); ``T**2`` is pushed into ``budget2[k]`` (minimum of the pushes) for each such
    ``k``, and the time loop rechecks a disk and the disks whose tests read it (those it
    supports and those in cases (c) and (e) that touch it: all listed partners of it) as
    soon as its ``e_k**2`` reaches ``budget2[k]``. When the disks read have already moved
    more than ``eps`` from their references, a zero budget is pushed instead (they start
    again from where they are at the next step).

    Bounds (each disk moves less than ``eps``): a difference of ``x`` or ``y`` (side and height
    tests) changes by less than ``2 eps``; a contact point moves by less than ``a eps``
    (``a = 1`` for equal disks and walls, see :func:`~granarch.supports.margins._point_factor`),
    and the chord test's cross product by less than ``eps K``
    (:func:`~granarch.supports.margins._chord_slack`).

    ``mode[i]`` is set to 0 (skip until a budget is used up; the tests read only the disk's
    supports), 3 (the same, for tests that read the touching partners: case (c)), 2 (skip;
    state (-2, -2): only the flight test, from ``touch_any[i]``, runs every step; the tests
    read the touching partners) or 1 (recheck every step: no fixed point in the rounds
    allowed, a margin below the rounding slack, or an outcome that depends on the sign of
    the velocity: a disk in the air moving up while it touches a disk below it or the base).

    With an outlet (``outlet``, as in :func:`~granarch.supports.protocol.update_supports`) the
    base and the corners (:func:`~granarch.supports.protocol._outlet_walls`) are read through
    tests on the disk alone, while its contacts with the segments hold: above the base
    (``y_i > base_y``) and, for a segment touched, on which side of its corner (``x_i > a``,
    ``x_i < b``). The base is at rest while the skip runs, so each keeps its outcome while the
    disk moves less than its distance, ``|y_i - base_y|``, ``|x_i - a|``, ``|x_i - b|``, which
    bound ``eps`` in every case whose rule reads the base or a side support ((a), (c), (d),
    (e); not (b)). A corner's contact point is fixed: a chord with it moves with the disk's
    contact point only.

    ``gate2`` (optional): the drift's gates (:func:`~granarch.supports.margins.gate2_of`), set
    to ``GATE_UNKNOWN`` for each disk rechecked and each disk a budget is pushed into: every
    disk whose budget or mode may change (the time loop rechecks a disk whose budget it resets).

    Returns ``(changed, flying)`` as :func:`~granarch.supports.protocol.update_supports`, over
    these disks.
    """
    changed, flying, _ = _apply_rules(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                      wall_since, ncon, left, right, width, 0, nidx, airv2, idx,
                                      ref_pos, budget2, mode, touch_any, outlet, gate2)
    return changed, flying


@jit
def recheck_deferred(pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since, ncon,
                     left, right, width, idx, lo, hi, airv2, ref_pos, budget2, mode, touch_any,
                     gate2, push_j, push_t, outlet=None):
    """:func:`recheck_supports` on the disks ``idx[lo:hi]``, writing only their own state:
    the pushes into the budgets of other disks are listed, ``push_j[k]`` (the disk) and
    ``push_t[k]`` (the squared budget [d²]) for ``k < npush``, for the caller to apply
    (``budget2[j] = min(budget2[j], t)`` and ``gate2[j] = GATE_UNKNOWN``).

    The rules of a disk read no other disk's supports, mode or budget, and the budgets are
    minima of the pushes, in any order: so threads may recheck disjoint sets at once and
    apply their lists after, with the outcome of :func:`recheck_supports` on all of them,
    bit for bit. A disk pushes into at most ``max(2, its listed partners)`` others:
    ``push_j`` and ``push_t`` must hold that many for the disks ``idx[lo:hi]`` together.
    ``outlet``: as in :func:`recheck_supports` (the corners' margins push into no other
    disk).

    Returns ``(changed, flying, npush)``.
    """
    return _apply_rules(pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since, ncon,
                        left, right, width, lo, hi, airv2, idx, ref_pos, budget2, mode,
                        touch_any, outlet, gate2, push_j, push_t)
