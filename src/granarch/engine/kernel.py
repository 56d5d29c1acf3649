"""The compiled time loop: velocity-Verlet steps, Verlet-list rebuilds on a displacement
trigger, prescribed wall motion, and the support protocol after every position update.

Python calls :func:`run_steps` once per chunk of many steps (a tap, a settle window, a
progress tick); nothing here is called per step from Python. The pieces live by concept:

- :mod:`granarch.engine.forces`: the contact forces of pairs and walls;
- :mod:`granarch.engine.integrate`: half kicks, drifts, wall motion, the skin;
- :mod:`granarch.engine.tracking`: the support rules in the loop (with the exact skip);
- :mod:`granarch.engine.neighbours`: the Verlet list (:class:`VerletList`);
- :mod:`granarch.engine.records`: the disks' and the walls' arrays as the named records the
  force pass, the drift and the kick take (:class:`~granarch.engine.records.Disks`,
  :class:`~granarch.engine.records.WallContacts`), built here from the loop's arguments;
- :mod:`granarch.engine.runparams`: the loop's parameters (:class:`RunParams`) and the
  indices ``S_*`` of the integer state ``istate`` it updates in place.
"""

from __future__ import annotations

import contextlib
import functools
import math

import numpy as np

from ..jit import jit, specialise
from ..supports.protocol import update_supports
from .forces import (
    compute_forces,
    compute_forces_parallel,
    ev_size,
    force_rows,
    partition,
    wall_candidates,
)
from .integrate import (
    SKIN_K,
    SKIN_MIN,
    choose_skin,
    drift,
    drift_parallel,
    kick_parallel,
    wall_motion,
)
from .neighbours import VerletList, build_verlet
from .records import Disks, WallContacts
from .runparams import S_CHANGED, S_ERROR, S_ERROR_DISK, S_ERROR_STEP, S_REBUILDS, S_STEP, S_STILL
from .tracking import (
    SKIP_COOL,
    set_list_reference,
    skip_state,
    supports_parallel,
    tracked_step,
    tracked_step_one_thread,
)

__all__ = ["ERR_ESCAPED", "ERR_NONE", "ERR_NONFINITE", "SERIAL_BLOCK", "SKIN_K", "SKIN_MIN",
           "VerletList",
           "build_verlet", "choose_skin", "compute_forces", "exact_every_step",
           "rebuild_list", "run_steps", "wall_motion"]

ERR_NONE, ERR_NONFINITE, ERR_ESCAPED = 0, 1, 2

# the variant of the time loop being compiled (see _variant): the module's values are never
# compiled; in each variant they are constants, and the branches they rule out are not compiled
THREADED = False  # the forces, drift, kick and supports on threads (p.threads > 1)
OUTLET = False  # the base has an outlet: the rules see its corners (p.has_outlet)

# disks per block of the one-thread force pass (a block's disks, pairs and lists, about
# 300 kB, stay in a 512 kB L2 cache until their support rules have run)
SERIAL_BLOCK = 1024


@jit
def rebuild_list(pos, vel, radius, ref_pos, nb, istate, fstate, skin, adapt):
    """A new Verlet list at the current positions, with the skin of
    :func:`~granarch.engine.integrate.choose_skin` (kept in ``fstate[0]``), the pair history
    carried over, the displacement reference reset and the rebuild counted."""
    cur = choose_skin(vel, skin, adapt)
    nb = build_verlet(pos, radius, cur, nb.start, nb.j, nb.zeta, nb.since)
    ref_pos[:, :] = pos
    istate[S_REBUILDS] += 1
    fstate[0] = cur
    return nb


@jit
def _error(pos, omega, radius, xlo, xhi, ylo, ceiling, acc):
    """``(code, disk)`` of the first bad disk after a drift (disk -1: none found): a
    non-finite position or spin (``acc``, the sum of the displacements, is then not finite),
    else a centre beyond a wall by its radius or above the ceiling."""
    n = pos.shape[0]
    if not (acc < np.inf):  # a NaN or an infinity anywhere poisons the sum
        for i in range(n):
            if not (math.isfinite(pos[i, 0]) and math.isfinite(pos[i, 1])
                    and math.isfinite(omega[i])):
                return ERR_NONFINITE, i
        return ERR_NONFINITE, -1
    for i in range(n):
        x = pos[i, 0]
        y = pos[i, 1]
        ri = radius[i]
        if x < xlo - ri or x > xhi + ri or y < ylo - ri or y > ceiling:
            return ERR_ESCAPED, i
    return ERR_ESCAPED, -1


def _time_loop(pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, ref_pos, nb,
               wall_zeta, wall_since, left, right, istate, fstate, p, nsteps, exact=False):
    """Advance ``nsteps`` velocity-Verlet steps (fewer if settled or on error).

    Parameters
    ----------
    pos, vel, omega, force, torque : arrays
        Centres [d], velocities [sqrt(g d)], spins [sqrt(g/d)], forces [mg] and torques
        [mg d] at the current positions; updated in place.
    radius, inv_mass, inv_inertia : (N,) arrays
        Radii [d], inverse masses [1/m] and inverse moments of inertia [1/(m d²)].
    ref_pos : (N, 2) array
        Positions at the last list rebuild (the displacement trigger).
    nb : VerletList
        The list in hand, with the pair history.
    wall_zeta, wall_since : (N, 3) arrays, (N, 4) with an outlet
        Shear displacement and start step of each disk's base, left and right wall contact
        (with an outlet, column 0 is the base's left segment and column 3 its right one).
    left, right : (N,) int64
        The supports, updated in place when ``p.track``.
    istate : (7,) int64
        Step counter and the other counters ``S_*`` of :mod:`~granarch.engine.runparams`.
    fstate : (1,) float
        The skin [d] of the list in hand (updated at each rebuild).
    p : RunParams
        Everything else (time step, contact law, box, tap, switches).
    nsteps : int
        Steps to run.
    exact : bool
        Debug switch (see :func:`exact_every_step`): the full support rules on every disk
        at every step instead of the exact skip.

    Returns
    -------
    (VerletList, int)
        The list in hand at the end (a rebuild replaces it) and the steps done.

    Notes
    -----
    Support tracking skips, exactly, the disks whose rules cannot have changed their outcome
    (:mod:`granarch.engine.tracking`): the supports after every step are those of the full
    rules. The skip is off while the walls move (a tap), and starts again from a full check
    at each call and when a tap ends; a contact that starts or ends rechecks its disks.
    """
    n = pos.shape[0]
    disks = Disks(pos, vel, omega, force, torque, radius, inv_mass, inv_inertia)
    walls = WallContacts(wall_zeta, wall_since)
    dt = p.dt
    g = p.g
    base0 = p.base_y
    airv2 = p.air_speed**2
    nthreads = p.threads
    if p.rebuild:
        nb = rebuild_list(pos, vel, radius, ref_pos, nb, istate, fstate, p.skin, p.adapt)
    cur = fstate[0]  # the skin of the list in hand
    trigger = (0.5 * cur) ** 2
    # wall candidates: valid while the base rests at base0 and until the disks have moved
    # 1.5 skin (rebuilt at every Verlet rebuild, i.e. before they move skin / 2 from the
    # reference, at each call and when a tap ends: at most skin / 2 + skin / 2 < 1.5 skin)
    wall_list = wall_candidates(pos, radius, wall_since, base0, p.width, 1.5 * cur, p.has_base,
                                p.has_left, p.has_right)
    if THREADED:  # rows in one block per thread, the disks in equal blocks
        bounds, cross_p = partition(nb.start, nb.j, nthreads)
        cross = np.zeros((nb.j.shape[0], 3))  # reactions across blocks
        db = (n * np.arange(nthreads + 1)) // nthreads
        out = np.zeros((nthreads, 4))
        wb = bounds
    else:
        # one thread: the force pass runs in blocks of rows, each followed by the support
        # rules of its disks while their data are still in cache (after block k every
        # contact of its disks has been computed and they have been kicked: the rules read
        # nothing else)
        nsb = (n + SERIAL_BLOCK - 1) // SERIAL_BLOCK
        sb = np.minimum(np.arange(nsb + 1) * SERIAL_BLOCK, n)
        wb = sb
    wbounds = np.searchsorted(wall_list, wb)  # each block's first wall candidate
    ncon = np.zeros(n, np.int32)  # disk contacts of each disk, counted by the force pass
    # last step at which a contact of each disk started or ended, and of any disk of each
    # block of 2**EV_SHIFT disks (after them; see force_rows)
    ev = np.full(ev_size(n), -1, np.int64)
    # the exact skip of the support rules (arrays of length 0 when off)
    skip = p.track and not exact
    sk = skip_state(n if skip else 0, nthreads)
    set_list_reference(sk, ref_pos)
    dirty = True
    cool = 0  # steps of full rules left after the skip gave way (see skip_feedback)
    cool_len = SKIP_COOL
    load = 0.0  # rechecks per step, averaged over the last steps that skipped
    # box limits of the centres: infinite where a wall is absent
    xlo_w = 0.0 if p.has_left else -np.inf
    xhi_w = p.width if p.has_right else np.inf
    base_limit = p.has_base and not OUTLET  # with an outlet a disk may fall through the base
    done = 0
    for _ in range(nsteps):
        step = istate[S_STEP] + 1
        wall_y, wall_v = wall_motion(step, p)
        wall_y += base0
        ylo_w = wall_y if base_limit else -np.inf
        if OUTLET:  # the outlet's corners, side supports of the rules (see update_supports)
            corners = (wall_y, p.out_a, p.out_b)
        else:
            corners = None
        # this step skips (the walls at rest, margins not stale) or runs the full rules
        moving = step >= p.tap0 and step <= p.tap1
        if moving or cool > 0:
            dirty = True
        use_skip = skip and not moving and cool == 0
        if cool > 0:
            cool -= 1
        flag = use_skip and not dirty  # the drift flags the disks to recheck
        nv = 0
        if THREADED:
            if flag:
                maxd, acc, nout, nv = drift_parallel(db, out, disks, sk.lref, dt, g, xlo_w,
                                                     xhi_w, ylo_w, p.ceiling, sk.budget2,
                                                     sk.mode, sk.viol, sk.sref)
            else:
                maxd, acc, nout, nv = drift_parallel(db, out, disks, ref_pos, dt, g, xlo_w,
                                                     xhi_w, ylo_w, p.ceiling, None, None, None,
                                                     None)
        elif flag:
            maxd, acc, nout, nv = drift(0, n, disks, sk.lref, dt, g, xlo_w, xhi_w, ylo_w,
                                        p.ceiling, True, sk.budget2, sk.mode, sk.viol, sk.sref)
        else:
            maxd, acc, nout, nv = drift(0, n, disks, ref_pos, dt, g, xlo_w, xhi_w, ylo_w,
                                        p.ceiling, True, None, None, None, None)
        code, bad = ERR_NONE, -1
        if not (acc < np.inf) or nout > 0:
            code, bad = _error(pos, omega, radius, xlo_w, xhi_w, ylo_w, p.ceiling, acc)
        if bad >= 0:
            istate[S_ERROR] = code
            istate[S_ERROR_DISK] = bad
            istate[S_ERROR_STEP] = step
            istate[S_STEP] = step
            done += 1
            break
        if maxd > trigger:
            nb = rebuild_list(pos, vel, radius, ref_pos, nb, istate, fstate, p.skin, p.adapt)
            set_list_reference(sk, ref_pos)
            cur = fstate[0]
            trigger = (0.5 * cur) ** 2
            if THREADED:
                bounds, cross_p = partition(nb.start, nb.j, nthreads)
                cross = np.zeros((nb.j.shape[0], 3))
                wb = bounds
            wall_list = wall_candidates(pos, radius, wall_since, base0, p.width, 1.5 * cur,
                                        p.has_base, p.has_left, p.has_right)
            wbounds = np.searchsorted(wall_list, wb)
        elif step == p.tap1 + 1:  # the tap has ended: the base is back at base0
            dirty = True
            wall_list = wall_candidates(pos, radius, wall_since, base0, p.width, 1.5 * cur,
                                        p.has_base, p.has_left, p.has_right)
            wbounds = np.searchsorted(wall_list, wb)
        # during a tap the base moves: the walls are checked against every disk
        use_list = step < p.tap0 or step > p.tap1
        changed = 0
        flying = False
        full = p.track and not use_skip  # the full rules on every disk this step
        if THREADED:
            compute_forces_parallel(bounds, wbounds, cross_p, cross, disks, nb, walls, wall_list,
                                    use_list, step, dt, p, wall_y, wall_v, ncon, ev)
            kick_parallel(db, disks, dt, g)
            if full:
                changed, flying = supports_parallel(db, out, pos, vel, radius, nb.full_start,
                                                    nb.full_j, nb.full_p, nb.since, wall_since,
                                                    ncon, left, right, p.width, airv2, corners)
        else:  # forces, second half kick and supports in one pass, block by block
            ncon[:] = 0
            for b in range(nsb):
                wl0 = wbounds[b] if use_list else -1
                force_rows(sb[b], sb[b + 1], False, None, disks, nb, walls, wall_list, wl0,
                           wbounds[b + 1], step, dt, g, p, wall_y, wall_v, ncon, ev)
                if full:
                    c, f = update_supports(pos, vel, radius, nb.full_start, nb.full_j,
                                           nb.full_p, nb.since, wall_since, ncon, left, right,
                                           p.width, sb[b], sb[b + 1], airv2, corners)
                    changed += c
                    flying = flying or f
        if use_skip:
            if THREADED:  # with the rechecks on threads
                changed, flying, dirty, cool, cool_len, load = tracked_step(
                    pos, vel, radius, nb, wall_since, ncon, ev, left, right, p, sk, nv, step,
                    dirty, cool, cool_len, load, corners)
            else:
                changed, flying, dirty, cool, cool_len, load = tracked_step_one_thread(
                    pos, vel, radius, nb, wall_since, ncon, ev, left, right, p, sk, nv, step,
                    dirty, cool, cool_len, load, corners)
        istate[S_STEP] = step
        done += 1
        if p.track:
            istate[S_CHANGED] = changed
            # a disk with no support at all that still flies (fast, or touching nothing) keeps
            # the clock at zero, so a bed in flight after a strong tap is never settled
            if flying:
                changed = 1
            if changed > 0:
                istate[S_STILL] = 0
            else:
                istate[S_STILL] += 1
            if p.stop and istate[S_STILL] >= p.window:
                break
    return nb, done


@functools.cache
def _variant(threaded: bool, outlet: bool, exact: bool):
    """The time loop compiled for one kind of run, at its first use: a run on one thread
    compiles none of the threaded kernels, a box without an outlet none of the corners'
    rules (each variant is cached on disk under its own name).

    The ``exact`` variant (:func:`exact_every_step`) is compiled in this process, never
    taken from the disk cache: a cached copy of it, compiled by a process that had the
    normal loop's callees from the cache, crashed the process that loaded it
    (segmentation fault, numba 0.68.1)."""
    name = "run_steps" + ("_threads" if threaded else "") + ("_outlet" if outlet else "")
    loop = specialise(_time_loop, name + ("_exact" if exact else ""), THREADED=threaded,
                      OUTLET=outlet)
    return jit(loop, cache=False) if exact else jit(loop)


def _run_steps(pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, ref_pos, nb,
               wall_zeta, wall_since, left, right, istate, fstate, p, nsteps, exact=False):
    loop = _variant(p.threads > 1, bool(p.has_outlet), bool(exact))
    return loop(pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, ref_pos, nb,
                wall_zeta, wall_since, left, right, istate, fstate, p, nsteps, exact)


_run_steps.__doc__ = _time_loop.__doc__
_run_steps.__name__ = _run_steps.__qualname__ = "run_steps"
run_steps = _run_steps


@contextlib.contextmanager
def exact_every_step():
    """Debug switch: inside the ``with`` block every run of the time loop applies the full
    support rules to every disk every step (no skip), as a reference for the skip.

    Examples
    --------
    >>> from granarch.engine import kernel
    >>> with kernel.exact_every_step():  # doctest: +SKIP
    ...     sim.run(1000)
    """
    global run_steps
    compiled = run_steps

    def exact(*args):
        return _run_steps(*args, True)

    run_steps = exact
    try:
        yield
    finally:
        run_steps = compiled
