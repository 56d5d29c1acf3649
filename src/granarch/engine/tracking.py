"""Support tracking inside the time loop: the paper's rules
(:mod:`granarch.supports.protocol`) on every disk, on threads, or with the exact skip of the
disks whose outcome cannot have changed (its rechecks: :mod:`granarch.engine.skip`).

The skip keeps, per disk, the margin by which the geometric tests of its rules passed (as a
squared displacement budget from a reference position, ``SkipState.budget2``/``sref``). The
drift (:func:`granarch.engine.integrate.drift`) flags the disks whose budget is used up (it
tests only the disks above their gate, ``SkipState.lref[:, 2]``, a bound in the
displacement from the list reference that it computes anyway), the force pass
(:func:`granarch.engine.forces.force_rows`) the disks with a contact that started or ended;
only those, the disks whose tests read a disk whose budget is used up and the few disks
tested every step are rechecked, on the threads when there are many
(:func:`recheck_parallel`). The supports after every step are those of the full rules
(tested bit for bit against :func:`granarch.engine.kernel.exact_every_step`).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..jit import U, jit, specialise
from ..supports.margins import GATE_UNKNOWN
from ..supports.protocol import update_supports
from .forces import EV_SHIFT
from .skip import recheck_deferred, recheck_supports

__all__ = ["SkipState", "recheck_parallel", "set_list_reference", "skip_feedback",
           "skip_state", "supports_parallel", "tracked_step", "tracked_step_one_thread"]


class SkipState(NamedTuple):
    """Per-disk arrays of the exact skip (length 0 when the skip is off)."""

    budget2: np.ndarray  #: (N,) squared displacement [d²] each disk may make from ``sref``
    sref: np.ndarray  #: (N, 2) reference positions [d]
    #: (N,) int8: 0 skip, 1 recheck every step, 2 flight test only, 3 skip; 2 and 3: the
    #: disk's tests read its touching partners (cases e and c)
    mode: np.ndarray
    touch_any: np.ndarray  #: (N,) bool: the disk touched something at its last recheck
    viol: np.ndarray  #: (N,) int64: disks flagged by the drift (first ``nv``)
    rset: np.ndarray  #: (N,) int64: disks to recheck this step
    mark: np.ndarray  #: (N,) int64: stamp of the step a disk was put in ``rset``
    #: (N + 1,) int64: the disks in mode 2 (the flight test's), their number in the last entry
    air: np.ndarray
    air_at: np.ndarray  #: (N,) int64: position of each disk in ``air`` (-1: not in mode 2)
    #: (N, 3) float: the list reference (columns 0, 1, a copy of the time loop's
    #: ``ref_pos`` [d]) and the drift's gate (column 2, [d²], see
    #: :func:`granarch.supports.margins.gate2_of`; ``GATE_UNKNOWN`` or ``GATE_ALWAYS``: the
    #: budget is tested every step). One array: the drift reads both for every disk, one
    #: stream instead of two (the gain: the table of docs/performance.md)
    lref: np.ndarray
    gate2: np.ndarray  #: (N,) float: the gates, a view of ``lref[:, 2]``
    #: (T, 2N) int64 and float: each thread's list of budget pushes into other disks (the
    #: disk, the squared budget [d²]) of :func:`recheck_parallel`; T = 0: one thread
    push_j: np.ndarray
    push_t: np.ndarray
    pout: np.ndarray  #: (T, 3) int64: each thread's changed, flying, pushes listed


@jit
def skip_state(n, threads=1):
    """Fresh skip arrays for ``n`` disks (``n = 0``: the skip is off) and ``threads``
    threads; the list reference is set by :func:`set_list_reference`."""
    lref = np.empty((n, 3))
    nt = threads if threads > 1 and n > 0 else 0
    cap = 2 * n  # pushes a thread may list: with n / 16 disks a part, 32 partners a disk
    return SkipState(np.full(n, np.inf), np.empty((n, 2)), np.zeros(n, np.int8),
                     np.zeros(n, np.bool_), np.empty(n, np.int64), np.empty(n, np.int64),
                     np.full(n, -1, np.int64), np.zeros(n + 1, np.int64),
                     np.full(n, -1, np.int64), lref, lref[:, 2],
                     np.empty((nt, cap), np.int64), np.empty((nt, cap)),
                     np.zeros((nt, 3), np.int64))


@jit
def set_list_reference(sk, ref_pos):
    """Copy the list reference ``ref_pos`` into ``sk.lref`` and mark every gate unknown (the
    gates bound the displacement from it); nothing when the skip is off."""
    lref = sk.lref
    for i in range(lref.shape[0]):
        lref[i, 0] = ref_pos[i, 0]
        lref[i, 1] = ref_pos[i, 1]
        lref[i, 2] = GATE_UNKNOWN


# the per-step functions below are inlined into the time loop (the gain, measured with
# benchmarks/bench_ab.py: the table of docs/performance.md). A function with branches that takes
# arrays counts a reference to each per call, inlined or not (see the margins in
# granarch.supports.protocol._apply_rules); no such call runs once per disk here
@jit(inline="always")
def _update_air(sk, rset, m):
    """Keep ``sk.air`` the list of the disks in mode 2 after the disks ``rset[:m]`` were
    rechecked (only a recheck sets a disk's mode)."""
    air, at, mode = sk.air, sk.air_at, sk.mode
    n = at.shape[0]
    na = air[n]
    for k in range(m):
        i = rset[k]
        if mode[i] == 2:
            if at[i] < 0:
                at[i] = na
                air[na] = i
                na += 1
        elif at[i] >= 0:  # out: the last disk of the list takes its place
            last = air[na - 1]
            air[at[i]] = last
            at[last] = at[i]
            at[i] = -1
            na -= 1
    air[n] = na


@jit(inline="always")
def _part(m, t, nt):
    """Bounds ``lo, hi`` of part ``t`` of ``nt`` equal parts of ``m`` items."""
    return (m * t) // nt, (m * (t + 1)) // nt


@jit(parallel=True)
def recheck_parallel(pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since, ncon,
                     left, right, width, rset, m, airv2, sref, budget2, mode, touch_any, gate2,
                     push_j, push_t, pout, outlet=None):
    """:func:`~granarch.engine.skip.recheck_supports` on the disks ``rset[:m]``, split
    in equal parts over the threads of ``push_j`` (one row each): each thread rechecks its
    part and lists its pushes into other disks' budgets
    (:func:`~granarch.engine.skip.recheck_deferred`), applied here after; the outcome
    is that of one thread, bit for bit. A part whose pushes might not fit in its row is
    rechecked here after, on one thread. ``outlet``: as in
    :func:`~granarch.supports.protocol.update_supports`. Returns ``(changed, flying)``."""
    nt, cap = push_j.shape
    for t in numba.prange(nt):
        lo, hi = _part(m, t, nt)
        room = 0  # at most max(2, listed partners) pushes a disk
        for k in range(lo, hi):
            i = rset[k]
            room += max(2, full_start[i + 1] - full_start[i])
        if room <= cap:
            c, f, npush = recheck_deferred(pos, vel, radius, full_start, full_j, full_p,
                                           pair_since, wall_since, ncon, left, right, width, rset,
                                           lo, hi, airv2, sref, budget2, mode, touch_any, gate2,
                                           push_j[t], push_t[t], outlet)
            pout[t, 0] = c
            pout[t, 1] = 1 if f else 0
            pout[t, 2] = npush
        else:
            pout[t, 2] = -1
    changed = 0
    flying = False
    for t in range(nt):
        npush = pout[t, 2]
        if npush < 0:
            lo, hi = _part(m, t, nt)
            c, f = recheck_supports(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                    wall_since, ncon, left, right, width, rset[lo:hi], hi - lo,
                                    airv2, sref, budget2, mode, touch_any, gate2, outlet)
            changed += c
            flying = flying or f
            continue
        changed += pout[t, 0]
        flying = flying or pout[t, 1] > 0
        pj = push_j[t]
        pt = push_t[t]
        for k in range(npush):
            j = pj[k]
            budget2[j] = min(budget2[j], pt[k])
            gate2[j] = GATE_UNKNOWN
    return changed, flying


@jit(parallel=True)
def supports_parallel(db, out, pos, vel, radius, full_start, full_j, full_p, pair_since, wall_since,
                       ncon, left, right, width, airv2, outlet=None):
    """Support update of each block of disks on its own thread (a disk's rules write only its
    own supports). Returns (changed disks, some unsupported disk still flies)."""
    nt = db.shape[0] - 1
    for t in numba.prange(nt):
        c, fl = update_supports(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                wall_since, ncon, left, right, width, db[t], db[t + 1], airv2,
                                outlet)
        out[t, 0] = c
        out[t, 1] = 1.0 if fl else 0.0
    changed = 0
    flying = False
    for t in range(nt):
        changed += int(out[t, 0])
        flying = flying or out[t, 1] > 0.0
    return changed, flying


# the exact skip gives way to the full rules for SKIP_COOL steps (doubled at each such step
# in a row, up to SKIP_COOL_MAX) when the skip costs more than the rules it saves: when more
# than a 1 / SKIP_HEAVY of the disks would be rechecked in one step (a spike), or when the
# rechecks per step, averaged over the last steps that skipped (weight SKIP_LOAD_RATE, about
# 16 steps), exceed a 1 / SKIP_BUSY of the disks (a bed in motion: in the paper's
# deposition a recheck with its margins and walks costs several plain applications of the
# rules; and a restart after the plain rules rechecks every disk, so the plain rules run
# long enough to pay for it). With the spike test alone, the compaction of the paper's
# deposition costs more tracked than with the full rules every step; with the average at
# 1/24 it costs what the full rules do, and 1/16 and 1/32 differ from 1/24 by less than the
# noise. SKIP_COOL = 256 steps takes less tracked time than 64 in the deposition and in a tap
# at 4.99. Every one of these numbers: the table of docs/performance.md
SKIP_HEAVY = 8
SKIP_BUSY = 24
SKIP_LOAD_RATE = 1.0 / 16.0
SKIP_COOL = 256
SKIP_COOL_MAX = 1024
# with two threads or more the rechecks of a step are split over the threads from this many
# (recheck_parallel): a part of 128 rechecks takes several times what starting a parallel
# region costs (docs/performance.md); not tuned (a bed at rest rechecks far fewer, one that
# falls more)
PAR_RECHECK_MIN = 256
# the rechecks may go to the threads; False in the one-thread loop's copy of the step
# (tracked_step_one_thread), which then compiles without the threaded rechecks
THREADED = True


@jit(inline="always")
def _tracked_supports(pos, vel, radius, nb, wall_since, ncon, ev, left, right, p, sk, nv, stamp,
                      dirty, outlet):
    """The support rules with the exact skip: rechecks only the disks whose outcome may have
    changed (all when ``dirty``; else the disks ``sk.viol[:nv]`` flagged by the drift whose
    budget is used up, with the disks whose tests read them, those in mode 1 and those
    with a contact that started or ended in this step's force pass, ``ev[:n] == stamp``,
    looked for in the blocks whose flag ``ev[n + b]`` is ``stamp``), and runs the flight
    test of the other disks in mode 2 until one flies (see
    :func:`granarch.engine.skip.recheck_supports`).
    ``sk.sref``: each disk's reference position, moved to the disk when its budget is used
    up (all its dependents are then rechecked) and for all disks when ``dirty``. ``stamp``
    (the step) marks the disks already in this step's recheck set. ``outlet``: ``(base_y,
    a, b)`` with an outlet (its corners are side supports), else None, as in
    :func:`~granarch.supports.protocol.update_supports`.

    Returns ``(changed, flying, rechecked)``; ``rechecked < 0``: too many disks to recheck,
    the plain rules ran instead and the margins are stale (the caller must start again with
    ``dirty``).
    """
    full_start, full_j, full_p, pair_since = nb.full_start, nb.full_j, nb.full_p, nb.since
    width = p.width
    airv2 = p.air_speed**2
    sref, budget2, mode, touch_any = sk.sref, sk.budget2, sk.mode, sk.touch_any
    viol, rset, mark = sk.viol, sk.rset, sk.mark
    n = pos.shape[0]
    m = 0
    if dirty:
        for i in range(n):
            budget2[i] = np.inf
            sref[i, 0] = pos[i, 0]
            sref[i, 1] = pos[i, 1]
            rset[i] = i
            mark[i] = stamp
        m = n
    else:
        one = U(1)
        for k in range(nv):
            i = U(viol[k])
            dx = pos[i, 0] - sref[i, 0]
            dy = pos[i, 1] - sref[i, 1]
            if dx * dx + dy * dy >= budget2[i]:
                # the disks whose tests read i, and so pushed into i's budget, are i, the
                # disks i supports and those of cases (c) and (e) that touch i (modes 3, 2;
                # mode 1 is rechecked anyway): they are rechecked, so i's budget and
                # reference start again. A partner in mode 2 or 3 that does not touch i now
                # did not touch it at its last recheck either (a contact that starts or
                # ends rechecks both disks in that step), so it does not read i
                budget2[i] = np.inf
                sref[i, 0] = pos[i, 0]
                sref[i, 1] = pos[i, 1]
                if mark[i] != stamp:
                    mark[i] = stamp
                    rset[m] = i
                    m += 1
                si = np.int64(i)
                for q in range(full_start[i], full_start[i + one]):
                    j = full_j[q]
                    if mark[j] != stamp and (left[j] == si or right[j] == si
                                             or (mode[j] != 0 and pair_since[U(full_p[q])] >= 0)):
                        mark[j] = stamp
                        rset[m] = j
                        m += 1
        for k in range(nv):
            i = viol[k]
            if mode[i] == 1 and mark[i] != stamp:
                mark[i] = stamp
                rset[m] = i
                m += 1
        # the disks with a contact that started or ended in this step's force pass, in the
        # blocks flagged (most steps of a bed at rest have none)
        for b in range(ev.shape[0] - n):
            if ev[n + b] == stamp:
                for i in range(b << EV_SHIFT, min(n, (b + 1) << EV_SHIFT)):
                    if ev[i] == stamp and mark[i] != stamp:
                        mark[i] = stamp
                        rset[m] = i
                        m += 1
        if m * SKIP_HEAVY > n:
            # the same argument types as the time loop's call (an omitted outlet or a
            # literal 0 would compile another version of the rules)
            c, f = update_supports(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                   wall_since, ncon, left, right, width, n - n, n, airv2, outlet)
            return c, f, -1
    changed = 0
    flying = False
    # a restart (dirty) rechecks all n disks, far more than the lists are sized for (the
    # spike test caps the other steps at n / SKIP_HEAVY, so a part at n / 16): one thread
    if THREADED and m >= PAR_RECHECK_MIN and sk.pout.shape[0] > 1 and not dirty:
        changed, flying = recheck_parallel(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                           wall_since, ncon, left, right, width, rset, m, airv2,
                                           sref, budget2, mode, touch_any, sk.gate2, sk.push_j,
                                           sk.push_t, sk.pout, outlet)
    elif m > 0:
        changed, flying = recheck_supports(pos, vel, radius, full_start, full_j, full_p,
                                           pair_since, wall_since, ncon, left, right, width, rset,
                                           m, airv2, sref, budget2, mode, touch_any, sk.gate2,
                                           outlet)
    _update_air(sk, rset, m)  # nothing to do when m = 0
    if not flying and not dirty:
        # the flight test of the skipped disks in the air (mode 2): one in flight is enough
        air = sk.air
        for k in range(air[n]):
            i = air[k]
            if mark[i] != stamp:
                if vel[i, 0] ** 2 + vel[i, 1] ** 2 > airv2 or not touch_any[i]:
                    flying = True
                    break
    return changed, flying, m


@jit(inline="always")
def skip_feedback(nre, n, dirty, cool, cool_len, load):
    """The skip's feedback after a step that tried it: whether the full rules take over.

    Parameters
    ----------
    nre : int
        Disks rechecked in the step; negative: a spike (more than ``n / SKIP_HEAVY``), the
        plain rules ran instead and the margins are stale.
    n : int
        Disks in the bed.
    dirty : bool
        The step was a restart (every disk rechecked): it counts in neither test.
    cool, cool_len, load : int, int, float
        Steps of full rules left, the length of the next such period, and the rechecks per
        step averaged over the steps that skipped (weight ``SKIP_LOAD_RATE``).

    Returns
    -------
    (dirty, cool, cool_len, load)
        After a spike, or when ``load`` exceeds ``n / SKIP_BUSY``, the full rules run for
        ``cool_len`` steps (``dirty``: the margins are stale, the skip restarts after them)
        and the next period is twice as long (up to ``SKIP_COOL_MAX``); a step that skipped
        and stays under both sets the period back to ``SKIP_COOL``.
    """
    if nre < 0:
        return True, cool_len, min(2 * cool_len, SKIP_COOL_MAX), load
    if dirty:
        return False, cool, cool_len, load
    load += (nre - load) * SKIP_LOAD_RATE
    if load * SKIP_BUSY > n:
        return True, cool_len, min(2 * cool_len, SKIP_COOL_MAX), load
    return False, cool, SKIP_COOL, load


@jit(inline="always")
def tracked_step(pos, vel, radius, nb, wall_since, ncon, ev, left, right, p, sk, nv, step, dirty,
                 cool, cool_len, load, outlet):
    """One step of support tracking with the exact skip, and the skip's feedback
    (:func:`skip_feedback`); ``outlet``: ``(base_y, a, b)`` [d] with an outlet at rest, else
    None.

    Returns ``(changed, flying, dirty, cool, cool_len, load)``.
    """
    changed, flying, nre = _tracked_supports(pos, vel, radius, nb, wall_since, ncon, ev, left,
                                             right, p, sk, nv, step, dirty, outlet)
    dirty, cool, cool_len, load = skip_feedback(nre, pos.shape[0], dirty, cool, cool_len, load)
    return changed, flying, dirty, cool, cool_len, load


# the step of the one-thread time loop: the same code without the threaded rechecks
tracked_step_one_thread = jit(inline="always")(specialise(
    tracked_step.py_func, "tracked_step_one_thread",
    _tracked_supports=jit(inline="always")(specialise(
        _tracked_supports.py_func, "_tracked_supports_one_thread", THREADED=False))))
