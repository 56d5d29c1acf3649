"""The supporting-contact protocol of Sec. III (the paper's nL/nR arrays), as a kernel.

``left[i]``/``right[i]`` hold the left/right supporting disk of disk ``i``; ``-1`` is a wall or
the base (``left = right = -1``: the base alone; ``-1`` on one side only: that side wall),
``-2`` undefined. All start at ``-2``. The rules are cases (a)-(e) of
``shared/spec/support-protocol.md``; the code names each case where it applies it.

The rules for disk ``i`` read only ``i``'s own support state, the positions and the contacts
of ``i`` (never another disk's supports), so "repeat the sweep until nothing changes" is
exactly "repeat the rules for each disk until its state is a fixed point": the kernel does
that disk by disk, in one pass, which gives the same result as repeated global sweeps.

Choices where the paper is silent (also in ``docs/supports.md``):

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
  take arrays keep reference counting in the hot loop (measured: several times slower).
- A disk whose rules do not reach a fixed point in 8 rounds keeps its last state (never seen;
  guards against an endless loop on degenerate geometry).
"""

from __future__ import annotations

import numpy as np

from ..engine.jit import jit
from .geometry import stable_on_disks, stable_on_wall_and_disk

# unsigned indices in the hot loop: no negative-index wrap-around (see engine/kernel.py)
U = np.uint64
ONE = np.uint64(1)

UNDEFINED = -2
WALL = -1
MAX_ROUNDS = 8

# what _rule asks the caller to do next
DONE, SEARCH_LEFT, SEARCH_RIGHT, SEARCH_BELOW = 0, 1, 2, 3


@jit(inline="always")
def _chord_ok(xi, yi, ri, lft, rgt, xl, yl, rl, xr, yr, rr, width):
    """Chord test on (lft, rgt); either may be a side wall (-1)."""
    if lft >= 0 and rgt >= 0:
        return stable_on_disks(xi, yi, ri, xl, yl, rl, xr, yr, rr)
    if lft == WALL:
        return stable_on_wall_and_disk(xi, yi, ri, xr, yr, rr, 0.0, True)
    return stable_on_wall_and_disk(xi, yi, ri, xl, yl, rl, width, False)


@jit(inline="always")
def _rule(lft, rgt, xi, yi, ri, vy, on_base, t_lw, t_rw,
          tl, xl, yl, rl, tr, xr, yr, rr, width):
    """One application of the rule of the current case, on plain numbers.

    ``tl``/``tr``: the current left/right support (a disk) is still touching; ``xl, yl, rl``
    and ``xr, yr, rr``: its centre and radius (meaningless when the support is not a disk);
    ``t_lw``/``t_rw``: touching the left/right wall; ``on_base``: touching the base.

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
            if _chord_ok(xi, yi, ri, lft, rgt, xl, yl, rl, xr, yr, rr, width):  # (b1)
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
        if _chord_ok(xi, yi, ri, lft, WALL, xl, yl, rl, xr, yr, rr, width):  # (d1)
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
        if _chord_ok(xi, yi, ri, WALL, rgt, xl, yl, rl, xr, yr, rr, width):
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
def update_supports(pos, vel, radius, full_start, full_j, full_p, nb_t0, wall_t0, left, right,
                    width, lo, hi, airv2):
    """Apply the protocol to every disk until each disk's state is a fixed point.

    Parameters
    ----------
    pos, vel : (N, 2) float arrays
        Current centres [d] and velocities [sqrt(g d)].
    radius : (N,) float array
    full_start, full_j, full_p : arrays
        Symmetric neighbour list (CSR) with, per entry, the index of the pair in the half
        list (see :func:`granarch.engine.neighbours.build_verlet`).
    nb_t0 : (M,) int array
        Step at which each pair's contact began (-1 not in contact); the age of a contact.
    wall_t0 : (N, 3) int array
        Start step of the contact with the base, left wall, right wall (-1: not touching).
    left, right : (N,) int64 arrays
        Support state, updated in place.
    width : float
        Position of the right wall [d].
    lo, hi : int
        Update disks ``lo:hi`` (a thread's block; ``0, N`` for all).
    airv2 : float
        Square of the air speed [g d]: see ``flying``.

    Returns
    -------
    changed : int
        Number of disks whose supports changed.
    flying : bool
        Some disk with no support at all that did not change is in flight: it moves faster
        than the air speed or touches nothing (the settling clock must not run).

    Notes
    -----
    "Touching" is tested from the positions with the force loop's own overlap test, so no
    contact bookkeeping is needed in the force loop; only the rare searches (c1, e2) walk the
    neighbour list.
    """
    changed = 0
    flying = False
    one = ONE
    for i in range(U(lo), U(hi)):
        l0 = left[i]
        r0 = right[i]
        lft = l0
        rgt = r0
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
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
                    continue
        vy = vel[i, 1]
        on_base = wall_t0[i, 0] >= 0
        t_lw = wall_t0[i, 1] >= 0
        t_rw = wall_t0[i, 2] >= 0
        if lft == WALL and rgt == WALL and on_base:  # fast path (a1)
            continue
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
                                   tl, xl, yl, rl, tr, xr, yr, rr, width)
            if action == SEARCH_LEFT or action == SEARCH_RIGHT:
                # (c1): oldest contact on the other side that passes the chord test, then the
                # lowest index; the side wall has index -1 and wins ties of age
                k_right = action == SEARCH_LEFT
                best = UNDEFINED
                best_age = -1
                wall_k = 1 if k_right else 2
                if wall_t0[i, wall_k] >= 0:
                    if k_right:
                        ok = _chord_ok(xi, yi, ri, WALL, rgt, xl, yl, rl, xr, yr, rr, width)
                    else:
                        ok = _chord_ok(xi, yi, ri, lft, WALL, xl, yl, rl, xr, yr, rr, width)
                    if ok:
                        best = WALL
                        best_age = wall_t0[i, wall_k]
                for q in range(full_start[i], full_start[i + one]):
                    j = full_j[q]
                    xj = pos[U(j), 0]
                    if j == lft or j == rgt or (xj > xi) == k_right:
                        continue
                    yj = pos[U(j), 1]
                    rj = radius[U(j)]
                    if not _touch(xi, yi, ri, xj, yj, rj):
                        continue
                    if k_right:
                        ok = stable_on_disks(xi, yi, ri, xj, yj, rj, xr, yr, rr)
                    else:
                        ok = stable_on_disks(xi, yi, ri, xl, yl, rl, xj, yj, rj)
                    if not ok:
                        continue
                    # the age only for a candidate that passes: a disk stuck in (c) repeats
                    # this search every step, mostly in vain
                    age = nb_t0[U(full_p[q])]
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
                for q in range(full_start[i], full_start[i + one]):
                    j = full_j[q]
                    uj = U(j)
                    if not (pos[uj, 1] < yi):
                        continue
                    if not _touch(xi, yi, ri, pos[uj, 0], pos[uj, 1], radius[uj]):
                        continue
                    age = nb_t0[U(full_p[q])]
                    if best == UNDEFINED or age < best_age or (age == best_age and j < best):
                        best = j
                        best_age = age
                if best >= 0:
                    if pos[U(best), 0] > xi:
                        nr = best
                    else:
                        nl = best
            if nl == lft and nr == rgt:
                break
            lft = nl
            rgt = nr
        if lft != l0 or rgt != r0:
            left[i] = lft
            right[i] = rgt
            changed += 1
        elif lft == UNDEFINED and rgt == UNDEFINED and not flying:
            # in flight: fast, or touching nothing at all (at the top of its flight a disk is
            # slow but still in the air; a disk at rest always touches something)
            flying = vel[i, 0] ** 2 + vy * vy > airv2 or not (on_base or t_lw or t_rw)
            if flying and not (vel[i, 0] ** 2 + vy * vy > airv2):
                for q in range(full_start[i], full_start[i + one]):
                    uj = U(full_j[q])
                    if _touch(xi, yi, ri, pos[uj, 0], pos[uj, 1], radius[uj]):
                        flying = False
                        break
    return changed, flying
