"""The supporting-contact protocol of Sec. III (the paper's nL/nR arrays), as a kernel.

``left[i]``/``right[i]`` hold the left/right supporting disk of disk ``i``; ``-1`` is a wall or
the base (``left = right = -1``: the base alone; ``-1`` on one side only: that side wall),
``-2`` undefined. All start at ``-2``. The rules are cases (a)-(f) as stated in full in
``docs/supports.md``; the code names each case where it applies it.

The rules for disk ``i`` read only ``i``'s own support state, the positions and the contacts
of ``i`` (never another disk's supports), so "repeat the sweep until nothing changes" is
exactly "repeat the rules for each disk until its state is a fixed point": the kernel does
that disk by disk, in one pass, which gives the same result as repeated global sweeps.

Choices where the paper is silent (stated with the rules in ``docs/supports.md``):

- "``k`` right of ``i``" is ``x_k > x_i``; "left of" is its negation, ``x_k <= x_i``, so a
  disk exactly above another is on its left and no rule can swap sides back and forth.
- (c1)/(e2) several candidates: the oldest contact wins (smallest contact start step), then
  the lowest index; a wall counts with index -1.
- (c) a disk with one disk support that touches the base goes to (a): the base alone is
  stable, and otherwise a disk that slides from one support down to the floor would never
  be counted as supported.
- (b4) when *both* supports changed side they are swapped (the chord is checked next round).
- (b5) equal heights: the right support is dropped.
- (f) ``-1`` on one side with ``-2`` on the other never arises from the rules; if a user sets
  it, both become ``-2``.
- Kernel layout: the rules are a pure function of plain numbers (:func:`_rule`); the two
  searches that need the contact list, (c1) and (e2), run in the calling loop. Helpers that
  take arrays keep reference counting in the hot loop (what that costs: the table of
  ``docs/performance.md``).
- A disk whose rules do not reach a fixed point in 8 rounds keeps its last state (never seen;
  guards against an endless loop on degenerate geometry).

The exact skip of the time loop rechecks chosen disks with the same loop, which then also
computes each disk's margin (:mod:`granarch.engine.skip`, with the bounds of
:mod:`granarch.supports.margins`): that half is written out in the loop, after the rules,
and compiled only for the rechecks.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import U, jit
from .geometry import stable_on_disks, stable_on_point_and_disk
from .margins import (
    EPS_CAP,
    GATE_UNKNOWN,
    RESET,
    SAFE,
    SLACK,
    _disks_chord_slack,
    _wall_chord_slack,
)

ONE = U(1)  # unsigned indices in the hot loop (see granarch.jit.U)

UNDEFINED = -2
WALL = -1
MAX_ROUNDS = 8

# what _rule asks the caller to do next
DONE, SEARCH_LEFT, SEARCH_RIGHT, SEARCH_BELOW = 0, 1, 2, 3


@jit(inline="always")
def _chord_ok(xi, yi, ri, lft, rgt, xl, yl, rl, xr, yr, rr, wpts):
    """Chord test on (lft, rgt); either may be a wall support (-1), whose contact point is
    ``wpts[:2]`` on the left, ``wpts[2:]`` on the right (see :func:`_outlet_walls`)."""
    if lft >= 0 and rgt >= 0:
        return stable_on_disks(xi, yi, ri, xl, yl, rl, xr, yr, rr)
    if lft == WALL:
        return stable_on_point_and_disk(xi, yi, ri, xr, yr, rr, wpts[0], wpts[1], True)
    return stable_on_point_and_disk(xi, yi, ri, xl, yl, rl, wpts[2], wpts[3], False)


@jit(inline="always")
def _outlet_walls(i, xi, yi, wall_since, t_lw, t_rw, age_lw, age_rw, wpts, outlet):
    """The base and the side supports of disk ``i`` with an outlet, ``outlet = (base_y, a,
    b)`` (history column 0: the segment ``[0, a]``, column 3: ``[b, width]``).

    The base is the flat part of a segment touched from above (a disk over the outlet is
    not on the base). A corner touched below the centre is a wall support at the corner
    point, on the side it is on: the corner at ``a`` is on the left of a disk with
    ``x > a``, the one at ``b`` on the right of a disk with ``x < b``; it stands in for a
    side wall touched on the same side (age and point).

    Returns ``(on_base, t_lw, t_rw, age_lw, age_rw, wpts)``.
    """
    base_y, a, b = outlet
    above = yi > base_y
    seg_l = wall_since[i, 0] >= 0
    seg_r = wall_since[i, 3] >= 0
    on_base = above and ((seg_l and not xi > a) or (seg_r and not xi < b))
    wlx, wly, wrx, wry = wpts
    if above and seg_l and xi > a:
        t_lw = True
        age_lw = wall_since[i, 0]
        wlx = a
        wly = base_y
    if above and seg_r and xi < b:
        t_rw = True
        age_rw = wall_since[i, 3]
        wrx = b
        wry = base_y
    return on_base, t_lw, t_rw, age_lw, age_rw, (wlx, wly, wrx, wry)


@jit(inline="always")
def _rule(lft, rgt, xi, yi, ri, vy, on_base, t_lw, t_rw,
          tl, xl, yl, rl, tr, xr, yr, rr, wpts):
    """One application of the rule of the current case, on plain numbers.

    ``tl``/``tr``: the current left/right support (a disk) is still touching; ``xl, yl, rl``
    and ``xr, yr, rr``: its centre and radius (meaningless when the support is not a disk);
    ``t_lw``/``t_rw``: touching the left/right wall (or an outlet's corner on that side),
    whose contact points are ``wpts``; ``on_base``: touching the base.

    Returns ``(action, left, right)``: ``DONE`` with the new state, or a search the caller
    must run: ``SEARCH_LEFT``/``SEARCH_RIGHT`` (c1: the second support on that side),
    ``SEARCH_BELOW`` (e2).
    """
    # (a) on the base
    if lft == WALL and rgt == WALL:
        if on_base:
            return DONE, lft, rgt
        return DONE, UNDEFINED, UNDEFINED
    # (b) two disks
    if lft >= 0 and rgt >= 0:
        if not tl and not tr:  # (b2)
            return DONE, UNDEFINED, UNDEFINED
        if tl != tr:  # (b3) one lost; the other must still be on its side and below
            if tr:
                if xr > xi and yr < yi:
                    return DONE, UNDEFINED, rgt
                return DONE, UNDEFINED, UNDEFINED
            if not (xl > xi) and yl < yi:
                return DONE, lft, UNDEFINED
            return DONE, UNDEFINED, UNDEFINED
        r_ok = xr > xi
        l_ok = not (xl > xi)
        if r_ok and l_ok:
            if _chord_ok(xi, yi, ri, lft, rgt, xl, yl, rl, xr, yr, rr, wpts):  # (b1)
                return DONE, lft, rgt
            if yr >= yl:  # (b5) drop the higher
                return DONE, lft, UNDEFINED
            return DONE, UNDEFINED, rgt
        if l_ok:  # (b4) both on the left: keep the lower
            if yr < yl:
                return DONE, rgt, UNDEFINED
            return DONE, lft, UNDEFINED
        if r_ok:  # (b4) mirrored: both on the right
            if yl < yr:
                return DONE, UNDEFINED, lft
            return DONE, UNDEFINED, rgt
        return DONE, rgt, lft  # (b4) both changed side: swap
    # (d) right wall and a left disk
    if rgt == WALL and lft >= 0:
        if not tl:  # (d2), (d3) disk lost: a wall is never a first support
            return DONE, UNDEFINED, UNDEFINED
        if not t_rw:  # (d3) wall lost
            if not (xl > xi) and yl < yi:
                return DONE, lft, UNDEFINED
            return DONE, UNDEFINED, UNDEFINED
        if xl > xi:  # (d4)
            return DONE, UNDEFINED, lft
        if _chord_ok(xi, yi, ri, lft, WALL, xl, yl, rl, xr, yr, rr, wpts):  # (d1)
            return DONE, lft, rgt
        return DONE, UNDEFINED, UNDEFINED  # (d5)
    # (d) mirrored: left wall and a right disk
    if lft == WALL and rgt >= 0:
        if not tr:
            return DONE, UNDEFINED, UNDEFINED
        if not t_lw:
            if xr > xi and yr < yi:
                return DONE, UNDEFINED, rgt
            return DONE, UNDEFINED, UNDEFINED
        if not (xr > xi):
            return DONE, rgt, UNDEFINED
        if _chord_ok(xi, yi, ri, WALL, rgt, xl, yl, rl, xr, yr, rr, wpts):
            return DONE, lft, rgt
        return DONE, UNDEFINED, UNDEFINED
    # (c) one disk, on the right
    if rgt >= 0 and lft == UNDEFINED:
        if not tr:  # (c3)
            return DONE, UNDEFINED, UNDEFINED
        if not (xr > xi):  # (c2)
            return DONE, rgt, UNDEFINED
        if on_base:  # choice: the base alone is stable
            return DONE, WALL, WALL
        return SEARCH_LEFT, lft, rgt  # (c1)
    # (c) mirrored: one disk, on the left
    if lft >= 0 and rgt == UNDEFINED:
        if not tl:
            return DONE, UNDEFINED, UNDEFINED
        if xl > xi:
            return DONE, UNDEFINED, lft
        if on_base:
            return DONE, WALL, WALL
        return SEARCH_RIGHT, lft, rgt
    # (e) in the air, only on the way down
    if lft == UNDEFINED and rgt == UNDEFINED:
        if not (vy < 0.0):
            return DONE, lft, rgt
        if on_base:  # (e1)
            return DONE, WALL, WALL
        return SEARCH_BELOW, lft, rgt  # (e2)
    # (f) never arises from the rules
    return DONE, UNDEFINED, UNDEFINED


@jit(inline="always")
def _touch(xi, yi, ri, xj, yj, rj):
    """Overlap > 0, the same test as the force loop's."""
    dx = xi - xj
    dy = yi - yj
    rs = ri + rj
    return dx * dx + dy * dy < rs * rs


@jit
def update_supports(pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since, ncon,
                    left, right, width, lo, hi, airv2, outlet=None):
    """Apply the protocol to every disk until each disk's state is a fixed point.

    Parameters
    ----------
    pos, vel : (N, 2) float arrays
        Current centres [d] and velocities [sqrt(g d)].
    radius : (N,) float array
    full_start, full_j, full_p : arrays
        Symmetric neighbour list (CSR) with, per entry, the index of the pair in the half
        list (see :func:`granarch.engine.neighbours.build_verlet`).
    pair_since : (M,) int array
        Step at which each pair's contact began (-1 not in contact); the age of a contact.
    wall_since : (N, 3) int array, (N, 4) with an outlet
        Start step of the contact with the base, left wall, right wall (-1: not touching);
        with an outlet, column 0 is the base's left segment and column 3 its right one.
    ncon : (N,) int32 array
        Number of disks each disk touches (the force pass counts them at these positions,
        with the same overlap test): a disk that touches none, or only its support, skips
        the searches of (c1) and (e2) and the partner loop of the flight test.
    left, right : (N,) int64 arrays
        Support state, updated in place.
    width : float
        Position of the right wall [d].
    lo, hi : int
        Update disks ``lo:hi`` (a thread's block; ``0, N`` for all).
    airv2 : float
        Square of the air speed [g d]: see ``flying``.
    outlet : tuple of float, optional
        ``(base_y, a, b)`` for a base with an outlet between ``x = a`` and ``x = b``
        [d] (``wall_since`` then has a fourth column, the right segment): its corners are
        side supports (:func:`_outlet_walls`).

    Returns
    -------
    changed : int
        Number of disks whose supports changed.
    flying : bool
        Some disk with no support at all that did not change is in flight: it moves faster
        than the air speed or touches nothing (the settling clock must not run).

    Notes
    -----
    "Touching" a support is tested from the positions with the force loop's own overlap
    test (the pair's index is not at hand); the searches (c1, e2), which walk the neighbour
    list, read the pair's contact start ``pair_since`` that the force loop has just set with that
    test at these positions, and ``ncon`` lets a disk with no further contact skip them.
    """
    changed, flying, _ = _apply_rules(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                      wall_since, ncon, left, right, width, lo, hi, airv2, None,
                                      None, None, None, None, outlet)
    return changed, flying


@jit
def _apply_rules(pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since, ncon, left,
                 right, width, lo, hi, airv2, idx, ref_pos, budget2, mode, touch_any,
                 outlet=None, gate2=None, push_j=None, push_t=None):
    """The rules of :func:`update_supports` on disks ``lo:hi`` (``idx`` None) or on the disks
    ``idx[lo:hi]``, then with the margins of :func:`granarch.engine.skip.recheck_supports`
    (``idx`` given; the version without is compiled without that code). The margin half is
    the exact skip's, written out here with the bounds of :mod:`granarch.supports.margins`
    (see the comment that opens it). Returns ``(changed, flying, pushes listed in
    push_j)``."""
    changed = 0
    flying = False
    npush = 0
    one = ONE
    for ii in range(U(lo), U(hi)):
        if idx is None:
            i = ii
        else:
            i = U(idx[ii])
        l0 = left[i]
        r0 = right[i]
        lft = l0
        rgt = r0
        if (idx is None and outlet is None and lft == UNDEFINED and rgt == UNDEFINED
                and ncon[i] == 0 and wall_since[i, 0] < 0):
            # fast path (e) in the air touching no disk nor the base (most disks of a bed in
            # flight): nothing to find, only the flight test
            if not flying:
                flying = (vel[i, 0] ** 2 + vel[i, 1] ** 2 > airv2
                          or not (wall_since[i, 1] >= 0 or wall_since[i, 2] >= 0))
            continue
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
        fast = False
        if lft >= 0 and rgt >= 0:
            # fast path for the common case (b1), same tests as _rule: nothing changes
            ul = U(lft)
            ur = U(rgt)
            xl = pos[ul, 0]
            xr = pos[ur, 0]
            if xr > xi and not (xl > xi):
                yl = pos[ul, 1]
                rl = radius[ul]
                yr = pos[ur, 1]
                rr = radius[ur]
                if (_touch(xi, yi, ri, xl, yl, rl) and _touch(xi, yi, ri, xr, yr, rr)
                        and stable_on_disks(xi, yi, ri, xl, yl, rl, xr, yr, rr)):
                    if idx is None:
                        continue
                    fast = True
        vy = vel[i, 1]
        on_base = wall_since[i, 0] >= 0
        t_lw = wall_since[i, 1] >= 0
        t_rw = wall_since[i, 2] >= 0
        age_lw = wall_since[i, 1]
        age_rw = wall_since[i, 2]
        wpts = (0.0, yi, width, yi)  # a side wall's contact point: at the centre's height
        if outlet is not None:
            on_base, t_lw, t_rw, age_lw, age_rw, wpts = _outlet_walls(
                i, xi, yi, wall_since, t_lw, t_rw, age_lw, age_rw, wpts, outlet)
        if lft == WALL and rgt == WALL and on_base:  # fast path (a1)
            if idx is None:
                continue
            fast = True
        elif (min(lft, rgt) == UNDEFINED and max(lft, rgt) >= 0 and ncon[i] == 1
              and not on_base and not (t_lw if rgt >= 0 else t_rw)):
            # fast path (c) with no second contact (the one disk contact must be the
            # support): the support still touches and is on its side, nothing to find
            k = U(max(lft, rgt))
            xk = pos[k, 0]
            if ((xk > xi) == (rgt >= 0)
                    and _touch(xi, yi, ri, xk, pos[k, 1], radius[k])):
                if idx is None:
                    continue
                fast = True
        elif lft == UNDEFINED and rgt == UNDEFINED and not on_base and ncon[i] == 0:
            # (e) touching no disk, with an outlet: nothing to find, only the flight test
            if not flying:
                flying = vel[i, 0] ** 2 + vy * vy > airv2 or not (t_lw or t_rw)
            if idx is None:
                continue
            fast = True
        fixed = fast
        if not fast:
            for _ in range(MAX_ROUNDS):
                xl = yl = rl = xr = yr = rr = 0.0
                tl = tr = False
                if lft >= 0:
                    xl = pos[U(lft), 0]
                    yl = pos[U(lft), 1]
                    rl = radius[U(lft)]
                    tl = _touch(xi, yi, ri, xl, yl, rl)
                if rgt >= 0:
                    xr = pos[U(rgt), 0]
                    yr = pos[U(rgt), 1]
                    rr = radius[U(rgt)]
                    tr = _touch(xi, yi, ri, xr, yr, rr)
                action, nl, nr = _rule(lft, rgt, xi, yi, ri, vy, on_base, t_lw, t_rw,
                                       tl, xl, yl, rl, tr, xr, yr, rr, wpts)
                if action == SEARCH_LEFT or action == SEARCH_RIGHT:
                    # (c1): oldest contact on the other side that passes the chord test, then
                    # the lowest index; the side wall has index -1 and wins ties of age
                    k_right = action == SEARCH_LEFT
                    best = UNDEFINED
                    best_age = -1
                    if t_lw if k_right else t_rw:
                        if k_right:
                            ok = _chord_ok(xi, yi, ri, WALL, rgt, xl, yl, rl, xr, yr, rr, wpts)
                        else:
                            ok = _chord_ok(xi, yi, ri, lft, WALL, xl, yl, rl, xr, yr, rr, wpts)
                        if ok:
                            best = WALL
                            best_age = age_lw if k_right else age_rw
                    # the support touches i: a candidate needs a second disk contact
                    q1 = full_start[i + one] if ncon[i] > 1 else full_start[i]
                    for q in range(full_start[i], q1):
                        # touching: the force pass's contact start at these positions, the
                        # same overlap test as _touch
                        if pair_since[U(full_p[q])] < 0:
                            continue
                        j = full_j[q]
                        xj = pos[U(j), 0]
                        if j == lft or j == rgt or (xj > xi) == k_right:
                            continue
                        yj = pos[U(j), 1]
                        rj = radius[U(j)]
                        if k_right:
                            ok = stable_on_disks(xi, yi, ri, xj, yj, rj, xr, yr, rr)
                        else:
                            ok = stable_on_disks(xi, yi, ri, xl, yl, rl, xj, yj, rj)
                        if not ok:
                            continue
                        # the age only for a candidate that passes: a disk stuck in (c)
                        # repeats this search every step, mostly in vain
                        age = pair_since[U(full_p[q])]
                        if best == UNDEFINED or age < best_age or (age == best_age and j < best):
                            best = j
                            best_age = age
                    if k_right:
                        nl = best
                    else:
                        nr = best
                elif action == SEARCH_BELOW:
                    # (e2): the oldest contact with a disk below i, then the lowest index
                    best = UNDEFINED
                    best_age = -1
                    q1 = full_start[i + one] if ncon[i] > 0 else full_start[i]
                    for q in range(full_start[i], q1):
                        if pair_since[U(full_p[q])] < 0:  # not touching (as in the c1 search)
                            continue
                        j = full_j[q]
                        uj = U(j)
                        if not (pos[uj, 1] < yi):
                            continue
                        age = pair_since[U(full_p[q])]
                        if best == UNDEFINED or age < best_age or (age == best_age and j < best):
                            best = j
                            best_age = age
                    if best >= 0:
                        if pos[U(best), 0] > xi:
                            nr = best
                        else:
                            nl = best
                if nl == lft and nr == rgt:
                    fixed = True
                    break
                lft = nl
                rgt = nr
            if lft != l0 or rgt != r0:
                left[i] = lft
                right[i] = rgt
                changed += 1
            elif lft == UNDEFINED and rgt == UNDEFINED and not flying:
                # in flight: fast, or touching nothing at all (at the top of its flight a disk
                # is slow but still in the air; a disk at rest always touches something)
                flying = vel[i, 0] ** 2 + vy * vy > airv2 or not (on_base or t_lw or t_rw
                                                                  or ncon[i] > 0)
        if idx is not None:
            # the margin of i at its new state, and its pushes (see the exact skip's
            # recheck_supports, granarch.engine.skip; the bounds: supports/margins.py).
            # Touching or not (disks, base, walls) is not a margin: the force pass flags both
            # disks of a contact that starts or ends and the time loop rechecks them; a
            # partner touches i when its pair's pair_since is set (the force pass's overlap test at
            # these positions, as in the searches above). What is left are sides, heights and
            # chords, of the supports and (cases c, e) of the touching partners. Written out
            # here, not in a helper: a function, inlined or not, that takes arrays counts a
            # reference to each per call (a recheck with the ten arrays of a helper against one
            # written out: the table of docs/performance.md)
            cap = EPS_CAP * ri
            eps = cap
            newmode = 1
            partners = False  # the tests read the touching partners (cases c, e)
            # the wall supports' points move with the centre's height (aql, aqr = 1) or, an
            # outlet's corner, not at all (0); eo: the margin of the outlet's tests (the base
            # and the corners read through the disk's position alone, see
            # granarch.engine.skip.recheck_supports)
            aql = 1.0
            aqr = 1.0
            eo = np.inf
            if outlet is not None:
                base_y, oa, ob = outlet
                sl = wall_since[i, 0] >= 0
                sr = wall_since[i, U(3)] >= 0
                if sl or sr:  # touching no segment, the outlet's tests read nothing
                    eo = abs(yi - base_y)
                    if yi > base_y:
                        if sl:
                            eo = min(eo, abs(xi - oa))
                            if xi > oa:
                                aql = 0.0
                        if sr:
                            eo = min(eo, abs(xi - ob))
                            if xi < ob:
                                aqr = 0.0
            xl = yl = rl = xr = yr = rr = 0.0
            if lft >= 0:
                xl = pos[U(lft), 0]
                yl = pos[U(lft), 1]
                rl = radius[U(lft)]
            if rgt >= 0:
                xr = pos[U(rgt), 0]
                yr = pos[U(rgt), 1]
                rr = radius[U(rgt)]
            if not fixed:  # no fixed point in the rounds allowed: mode 1, recheck every step
                pass
            elif lft == WALL and rgt == WALL:
                # (a): on the base, no test but the contact: no margin at all (no cap: the
                # cap bounds the contact points of chords)
                eps = np.inf
                newmode = 0
            elif lft >= 0 and rgt >= 0:  # (b1): sides, chord
                eps = min(eps, 0.5 * (xr - xi), 0.5 * (xi - xl),
                          _disks_chord_slack(xi, yi, ri, xl, yl, rl, xr, yr, rr, cap, True))
                newmode = 0
            elif lft >= 0 and rgt == WALL:  # (d1): left disk and right wall
                eps = min(eps, 0.5 * (xi - xl),
                          _wall_chord_slack(xi, yi, ri, xl, yl, rl, wpts[2], wpts[3], aqr, False,
                                            cap, True))
                newmode = 0
            elif lft == WALL and rgt >= 0:  # (d1) mirrored
                eps = min(eps, 0.5 * (xr - xi),
                          _wall_chord_slack(xi, yi, ri, xr, yr, rr, wpts[0], wpts[1], aql, True,
                                            cap, True))
                newmode = 0
            elif (lft == UNDEFINED) != (rgt == UNDEFINED):  # (c): one disk k, (c1) found nothing
                k_right = rgt >= 0
                # k on its side; a side wall touched on the other side fails the chord
                if k_right:
                    eps = min(eps, 0.5 * (xr - xi))
                    if t_lw:
                        eps = min(eps, _wall_chord_slack(xi, yi, ri, xr, yr, rr, wpts[0],
                                                         wpts[1], aql, True, cap, False))
                else:
                    eps = min(eps, 0.5 * (xi - xl))
                    if t_rw:
                        eps = min(eps, _wall_chord_slack(xi, yi, ri, xl, yl, rl, wpts[2],
                                                         wpts[3], aqr, False, cap, False))
                for q in range(full_start[i], full_start[i + one]):
                    j = full_j[q]
                    if j == lft or j == rgt or pair_since[U(full_p[q])] < 0:
                        continue
                    uj = U(j)
                    xj = pos[uj, 0]
                    yj = pos[uj, 1]
                    rj = radius[uj]
                    # a touching partner is no candidate while on the wrong side or failing the
                    # chord: the larger of the margins of what holds now
                    m = 0.0
                    if k_right:
                        if xj > xi:
                            m = 0.5 * (xj - xi)
                        ch = _disks_chord_slack(xi, yi, ri, xj, yj, rj, xr, yr, rr, cap, False)
                    else:
                        if not (xj > xi):
                            m = 0.5 * (xi - xj)
                        ch = _disks_chord_slack(xi, yi, ri, xl, yl, rl, xj, yj, rj, cap, False)
                    eps = min(eps, max(m, ch))
                partners = True
                newmode = 3
            elif lft == UNDEFINED and rgt == UNDEFINED:  # (e): in the air
                # a touching partner must stay not below; touching the base or a disk below while
                # moving up: the outcome waits on the sign of vy, recheck every step. No chord:
                # a disk that touches no disk has no margin at all (in flight it is never
                # rechecked; a contact that starts flags it)
                eps = np.inf
                anyt = t_lw or t_rw
                below = on_base
                for q in range(full_start[i], full_start[i + one]):
                    if pair_since[U(full_p[q])] >= 0:
                        yj = pos[U(full_j[q]), 1]
                        anyt = True
                        if yj < yi:
                            below = True
                        eps = min(eps, 0.5 * (yj - yi))
                if not below:
                    touch_any[i] = anyt
                    newmode = 2
                partners = True
            if newmode != 1 and not (lft >= 0 and rgt >= 0):
                eps = min(eps, eo)  # the rule reads the base or a side support; (b) neither
            # what the disks read have moved since the reference, and the rounding slack (an
            # infinite margin, no test: nothing to bound and nothing to push)
            dx = pos[i, 0] - ref_pos[i, 0]
            dy = pos[i, 1] - ref_pos[i, 1]
            e2 = dx * dx + dy * dy
            if newmode != 1 and eps < np.inf:
                if partners:
                    for q in range(full_start[i], full_start[i + one]):
                        uj = U(full_j[q])
                        if pair_since[U(full_p[q])] >= 0:
                            dx = pos[uj, 0] - ref_pos[uj, 0]
                            dy = pos[uj, 1] - ref_pos[uj, 1]
                            e2 = max(e2, dx * dx + dy * dy)
                else:
                    if lft >= 0:
                        dx = xl - ref_pos[U(lft), 0]
                        dy = yl - ref_pos[U(lft), 1]
                        e2 = max(e2, dx * dx + dy * dy)
                    if rgt >= 0:
                        dx = xr - ref_pos[U(rgt), 0]
                        dy = yr - ref_pos[U(rgt), 1]
                        e2 = max(e2, dx * dx + dy * dy)
            t = SAFE * eps - math.sqrt(e2) - SLACK
            push = True
            if gate2 is not None:  # its mode or budget may change: the drift sets it again
                gate2[i] = GATE_UNKNOWN
            if newmode == 1 or not (t > 0.0):
                mode[i] = 1
                # a margin used up by what the disks read had moved before: a zero budget makes
                # them all start again from where they are next step (and i is rechecked then);
                # no margin at all: nothing to push
                push = newmode != 1 and SAFE * eps > RESET * SLACK
                t = 0.0
            else:
                mode[i] = newmode
            if push and t < np.inf:
                # a budget pushed into unknowns the disk's gate; with push_j the pushes into
                # other disks are listed for the caller instead (see engine.skip.recheck_deferred)
                t2 = t * t
                budget2[i] = min(budget2[i], t2)
                q0 = full_start[i]
                for r in range(full_start[i + one] - q0 if partners else 2):
                    if partners:  # the touching partners
                        q = q0 + r
                        if pair_since[U(full_p[q])] < 0:
                            continue
                        kp = full_j[q]
                    else:  # the supports
                        kp = lft if r == 0 else rgt
                        if kp < 0:
                            continue
                    uk = U(kp)
                    if push_j is not None:
                        push_j[npush] = uk
                        push_t[npush] = t2
                        npush += 1
                    else:
                        budget2[uk] = min(budget2[uk], t2)
                        if gate2 is not None:
                            gate2[uk] = GATE_UNKNOWN
    return changed, flying, npush
