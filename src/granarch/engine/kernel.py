"""The compiled time loop: velocity-Verlet, one pair loop for disk-disk and disk-wall
contacts, Verlet-list rebuilds on a displacement trigger, prescribed wall motion, and the
support protocol after every position update.

Python calls :func:`run_steps` once per chunk of many steps (a tap, a settle window, a
progress tick); nothing here is called per step from Python.

Integer state ``istate`` (int64 array, updated in place):

====  =======================================================
0     step counter (time = step * dt)
1     steps since the supports last changed (settling counter)
2     number of Verlet-list rebuilds
3     error code: 0 none, 1 non-finite value, 2 disk left the box
4     disk of the error
5     step of the error
6     disks whose supports changed in the last step
====  =======================================================

Float parameters ``fpar``: dt, gravity, kn, gamma_n, ks, gamma_s, mu, width, base_y,
ceiling, skin (the largest), tap amplitude A, tap angular frequency w, air speed. Integer
flags ``ipar``: has_base, has_left, has_right, track supports, stop when settled, settle
window, tap start step, tap end step, force a rebuild now, threads of the force loop (1:
serial), adaptive skin.
"""

from __future__ import annotations

import contextlib
import math

import numba
import numpy as np

from ..jit import jit
from ..supports.protocol import recheck_supports, update_supports
from .contact import contact_force
from .neighbours import build_verlet

ERR_NONE, ERR_NONFINITE, ERR_ESCAPED = 0, 1, 2

# disks per block of the one-thread force pass (a block's disks, pairs and lists, about
# 300 kB, stay in a 512 kB L2 cache until their support rules have run)
SERIAL_BLOCK = 1024

# Hot loops index with unsigned integers: a signed index makes Numba emit the negative-index
# wrap-around (a shift, a mask and an add per access) and keeps shapes in registers; casting
# made the pair loop 18 % faster (measured at 512 disks). Mixed int64/uint64 arithmetic
# promotes to float in Numba, so only cast values are combined with each other.
U = np.uint64

# indices into fpar / ipar
(F_DT, F_G, F_KN, F_GN, F_KS, F_GS, F_MU, F_W, F_BASE, F_CEIL, F_SKIN, F_AMP, F_OMEGA,
 F_AIRV) = range(14)
(I_BASE, I_LEFT, I_RIGHT, I_TRACK, I_STOP, I_WINDOW, I_TAP0, I_TAP1, I_REBUILD,
 I_THREADS, I_ADAPT) = range(11)

# adaptive skin [d]: SKIN_K sqrt(v_max) between SKIN_MIN and the simulation's skin; the
# minimum of (rebuild cost ~ v_max / skin) + (pair cost ~ skin), both measured at 512 disks
SKIN_MIN = 0.01
SKIN_K = 0.07


@jit
def choose_skin(vel, skin_max, adapt):
    """Skin [d] of the next Verlet list: ``skin_max``, or with ``adapt`` the cheapest for the
    fastest disk's speed (any skin is exact: the list is rebuilt before a disk can move half
    of it)."""
    if not adapt:
        return skin_max
    v2 = 0.0
    for i in range(U(0), U(vel.shape[0])):
        v2 = max(v2, vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1])
    return min(skin_max, max(SKIN_MIN, SKIN_K * math.sqrt(math.sqrt(v2))))


@jit(inline="always")
def wall_motion(step, dt, amp, w, tap0, tap1):
    """Vertical offset [d] and velocity [sqrt(g d)] of base and walls at ``step``: half a
    sine period ``A sin(w t')`` for ``tap0 <= step <= tap1``, else at rest."""
    if step < tap0 or step > tap1 or amp == 0.0:
        return 0.0, 0.0
    tt = (step - tap0) * dt
    return amp * math.sin(w * tt), amp * w * math.cos(w * tt)


@jit
def wall_candidates(pos, radius, wall_t0, base_y, width, margin, has_base, has_left,
                    has_right):
    """Disks within ``margin`` [d] of a present wall (base at rest at ``base_y``), or with
    wall history to clear, in increasing order: the only disks the wall loop must visit
    until the disks have moved ``margin`` (the caller rebuilds the list before that)."""
    n = pos.shape[0]
    keep = np.empty(n, np.int64)
    m = 0
    for i in range(U(0), U(n)):
        x = pos[i, 0]
        ri = radius[i]
        if ((has_base and pos[i, 1] - ri - base_y < margin) or (has_left and x - ri < margin)
                or (has_right and width - x - ri < margin)
                or ((wall_t0[i, 0] & wall_t0[i, 1] & wall_t0[i, 2]) >= 0)):
            keep[m] = i
            m += 1
    return keep[:m].copy()


@jit
def _force_rows(lo, hi, zero, cross, pos, vel, omega, force, torque, radius, inv_mass,
                inv_inertia, nb_start, nb_j, nb_zeta, nb_t0, wall_zeta, wall_t0, wall_list,
                wl_lo, wl_hi, step, dt_hist, g, fpar, ipar, wall_y, wall_v):
    """Contact forces [mg] and torques [mg d] of the walls on disks ``lo:hi`` and of the pairs
    in rows ``lo:hi`` of the half Verlet list (gravity excluded).

    The walls act on the disks ``wall_list[wl_lo:wl_hi]`` (which must hold every disk of
    ``lo:hi`` that may touch a wall), or on every disk of ``lo:hi`` when ``wl_lo < 0``.

    The reaction on a partner ``j >= hi`` (another thread's disk) goes to ``cross[p]``
    instead of ``force[j]``, so threads never write the same disk; ``cross=None`` (one
    thread) compiles a version without that test.

    With ``inv_mass`` given (one thread only) the second half kick of velocity-Verlet is done
    here too, row by row: partners are later rows (``j > i``), so when row ``i`` ends no other
    contact can add to ``force[i]`` and nothing later reads disk ``i``; the result is the same
    as a separate kick, bit for bit, without a second pass over the disks (which at large N
    comes from main memory). ``inv_mass=None`` compiles a version without it.

    With ``zero`` the forces of disks ``lo:hi`` are set to zero first; without, the caller
    has zeroed every disk (blocks of rows run one after the other add to later blocks).

    ``dt_hist`` is the time over which shear displacements are integrated (``dt`` in the
    loop, 0 for the first evaluation of a new state). Updates the pair and wall history
    (shear displacement, contact start step) in place.
    """
    kn = fpar[F_KN]
    gn = fpar[F_GN]
    ks = fpar[F_KS]
    gs = fpar[F_GS]
    mu = fpar[F_MU]
    width = fpar[F_W]
    half = 0.5 * fpar[F_DT]
    has_base = ipar[I_BASE] != 0
    has_left = ipar[I_LEFT] != 0
    has_right = ipar[I_RIGHT] != 0
    one = U(1)
    ulo = U(lo)
    uhi = U(hi)
    if zero:
        for i in range(ulo, uhi):
            force[i, 0] = 0.0
            force[i, 1] = 0.0
            torque[i] = 0.0
    # walls first and in their own loop: inside the pair loop their code slows the pairs
    # (measured), and the fused kick needs each disk's force complete at the end of its row
    if has_base or has_left or has_right:
        ylo = wall_y if has_base else -np.inf
        xlo = 0.0 if has_left else -np.inf
        xhi = width if has_right else np.inf
        use_list = wl_lo >= 0
        k0 = U(wl_lo) if use_list else ulo
        k1 = U(wl_hi) if use_list else uhi
        for k in range(k0, k1):
            i = U(wall_list[k]) if use_list else k
            xi = pos[i, 0]
            yi = pos[i, 1]
            ri = radius[i]
            # one branch: in contact now or in the last step (history to drop)
            if not ((yi - ri < ylo) | (xi - ri < xlo) | (xi + ri > xhi)
                    | ((wall_t0[i, 0] & wall_t0[i, 1] & wall_t0[i, 2]) >= 0)):
                continue
            vxi = vel[i, 0]
            vyi = vel[i, 1]
            wi = omega[i]
            fxi = 0.0
            fyi = 0.0
            ti = 0.0
            # infinite mass and diameter, same contact law; normal n points into the disk,
            # (tx, ty) is the tangent along which vt is measured
            for w in range(3):  # base, left wall, right wall
                if w == 0:
                    if not has_base:
                        continue
                    ov = ri - (yi - wall_y)
                    vn = vyi - wall_v
                    vt = -vxi - ri * wi
                    nx, ny, tx, ty = 0.0, 1.0, -1.0, 0.0
                elif w == 1:
                    if not has_left:
                        continue
                    ov = ri - xi
                    vn = vxi
                    vt = (vyi - wall_v) - ri * wi
                    nx, ny, tx, ty = 1.0, 0.0, 0.0, 1.0
                else:
                    if not has_right:
                        continue
                    ov = ri - (width - xi)
                    vn = -vxi
                    vt = -(vyi - wall_v) - ri * wi
                    nx, ny, tx, ty = -1.0, 0.0, 0.0, -1.0
                uw = U(w)
                if ov > 0.0:
                    if wall_t0[i, uw] < 0:
                        wall_t0[i, uw] = step
                        wall_zeta[i, uw] = 0.0
                    fn, ft, z = contact_force(ov, vn, vt, wall_zeta[i, uw], dt_hist, kn, gn, ks,
                                              gs, mu)
                    wall_zeta[i, uw] = z
                    fxi += fn * nx + ft * tx
                    fyi += fn * ny + ft * ty
                    ti -= ri * ft
                elif wall_t0[i, uw] >= 0:
                    wall_t0[i, uw] = -1
                    wall_zeta[i, uw] = 0.0
            force[i, 0] += fxi
            force[i, 1] += fyi
            torque[i] += ti
    for i in range(ulo, uhi):
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
        vxi = vel[i, 0]
        vyi = vel[i, 1]
        wi = omega[i]
        fxi = 0.0
        fyi = 0.0
        ti = 0.0
        for pp in range(nb_start[i], nb_start[i + one]):
            p = U(pp)
            j = U(nb_j[p])
            dx = xi - pos[j, 0]
            dy = yi - pos[j, 1]
            rj = radius[j]
            rs = ri + rj
            d2 = dx * dx + dy * dy
            if d2 < rs * rs:
                d = math.sqrt(d2)
                nx = dx / d
                ny = dy / d
                dvx = vxi - vel[j, 0]
                dvy = vyi - vel[j, 1]
                vn = dvx * nx + dvy * ny
                vt = -dvx * ny + dvy * nx - (ri * wi + rj * omega[j])
                if nb_t0[p] < 0:
                    nb_t0[p] = step
                    nb_zeta[p] = 0.0
                fn, ft, z = contact_force(rs - d, vn, vt, nb_zeta[p], dt_hist, kn, gn, ks, gs, mu)
                nb_zeta[p] = z
                fx = fn * nx - ft * ny
                fy = fn * ny + ft * nx
                fxi += fx
                fyi += fy
                ti -= ri * ft
                if cross is None:  # serial: pruned at compile time, no branch in the loop
                    force[j, 0] -= fx
                    force[j, 1] -= fy
                    torque[j] -= rj * ft
                elif j < uhi:
                    force[j, 0] -= fx
                    force[j, 1] -= fy
                    torque[j] -= rj * ft
                else:
                    cross[p, 0] = fx
                    cross[p, 1] = fy
                    cross[p, 2] = rj * ft
            else:
                if nb_t0[p] >= 0:
                    nb_t0[p] = -1
                    nb_zeta[p] = 0.0
                if cross is not None:
                    if j >= uhi:
                        cross[p, 0] = 0.0
                        cross[p, 1] = 0.0
                        cross[p, 2] = 0.0
        fxi += force[i, 0]
        fyi += force[i, 1]
        ti += torque[i]
        force[i, 0] = fxi
        force[i, 1] = fyi
        torque[i] = ti
        if inv_mass is not None:  # the fused second half kick (pruned at compile time)
            vel[i, 0] = vxi + half * fxi * inv_mass[i]
            vel[i, 1] = vyi + half * (fyi * inv_mass[i] - g)
            omega[i] = wi + half * ti * inv_inertia[i]


@jit
def compute_forces(pos, vel, omega, force, torque, radius, nb_start, nb_j, nb_zeta, nb_t0,
                   wall_zeta, wall_t0, step, dt_hist, fpar, ipar, wall_y, wall_v):
    """All contact forces [mg] and torques [mg d] at the current positions, one thread,
    walls checked on every disk.

    ``dt_hist`` is the time over which shear displacements are integrated (``dt`` in the
    loop, 0 for the first evaluation of a new state).
    """
    _force_rows(0, pos.shape[0], True, None, pos, vel, omega, force, torque, radius, None, None,
                nb_start, nb_j, nb_zeta, nb_t0, wall_zeta, wall_t0, nb_j, -1, -1, step,
                dt_hist, 0.0, fpar, ipar, wall_y, wall_v)


@jit
def partition(nb_start, nb_j, nthreads):
    """Split the rows of the half list into ``nthreads`` blocks of about equal pair counts,
    and list the pairs whose partner lies in a later block (their reactions are added after
    the parallel loop)."""
    n = nb_start.shape[0] - 1
    m = nb_start[n]
    bounds = np.empty(nthreads + 1, np.int64)
    bounds[0] = 0
    t = 1
    for i in range(n):
        if t < nthreads and nb_start[i] >= (m * t) // nthreads:
            bounds[t] = i
            t += 1
    while t <= nthreads:
        bounds[t] = n
        t += 1
    ncross = 0
    for b in range(nthreads):
        for p in range(nb_start[bounds[b]], nb_start[bounds[b + 1]]):
            if nb_j[p] >= bounds[b + 1]:
                ncross += 1
    cross_p = np.empty(ncross, np.int64)
    k = 0
    for b in range(nthreads):
        for p in range(nb_start[bounds[b]], nb_start[bounds[b + 1]]):
            if nb_j[p] >= bounds[b + 1]:
                cross_p[k] = p
                k += 1
    return bounds, cross_p


@jit(parallel=True)
def compute_forces_parallel(bounds, wbounds, cross_p, cross, pos, vel, omega, force, torque,
                            radius, nb_start, nb_j, nb_zeta, nb_t0, wall_zeta, wall_t0,
                            wall_list, use_list, step, dt_hist, fpar, ipar, wall_y, wall_v):
    """:func:`compute_forces` on ``len(bounds) - 1`` threads (same result up to the order of
    floating-point sums); block ``t`` owns rows ``bounds[t]:bounds[t+1]`` and, when
    ``use_list``, the wall candidates ``wall_list[wbounds[t]:wbounds[t+1]]``."""
    nt = bounds.shape[0] - 1
    for t in numba.prange(nt):
        wl0 = wbounds[t] if use_list else -1
        _force_rows(bounds[t], bounds[t + 1], True, cross, pos, vel, omega, force, torque,
                    radius, None, None, nb_start, nb_j, nb_zeta, nb_t0, wall_zeta, wall_t0,
                    wall_list, wl0, wbounds[t + 1], step, dt_hist, 0.0, fpar, ipar, wall_y, wall_v)
    for k in range(cross_p.shape[0]):
        p = U(cross_p[k])
        j = U(nb_j[p])
        force[j, 0] -= cross[p, 0]
        force[j, 1] -= cross[p, 1]
        torque[j] -= cross[p, 2]


@jit
def _drift(lo, hi, pos, vel, omega, force, torque, inv_mass, inv_inertia, ref_pos, radius,
           dt, g, xlo_w, xhi_w, ylo_w, ceiling, zero, budget2, mode, viol, sref):
    """Half kick and drift of disks ``lo:hi`` (then, with ``zero``, their forces are set to
    zero for the next force pass). Returns the largest squared displacement since the last
    rebuild, the sum of them (non-finite if any value is), the number of box-limit
    violations, and (with ``budget2`` given; None compiles a version without) the number of
    disks written to ``viol[lo:]``: those whose squared displacement from ``sref`` reached
    their skip budget ``budget2`` or whose ``mode`` asks for a test every step (see
    :func:`granarch.supports.protocol.recheck_supports`)."""
    half = 0.5 * dt
    maxd = 0.0
    acc = 0.0
    nout = 0
    nv = 0
    for i in range(U(lo), U(hi)):
        vx = vel[i, 0] + half * force[i, 0] * inv_mass[i]
        vy = vel[i, 1] + half * (force[i, 1] * inv_mass[i] - g)
        omega[i] += half * torque[i] * inv_inertia[i]
        if zero:
            force[i, 0] = 0.0
            force[i, 1] = 0.0
            torque[i] = 0.0
        x = pos[i, 0] + dt * vx
        y = pos[i, 1] + dt * vy
        vel[i, 0] = vx
        vel[i, 1] = vy
        pos[i, 0] = x
        pos[i, 1] = y
        ddx = x - ref_pos[i, 0]
        ddy = y - ref_pos[i, 1]
        dd = ddx * ddx + ddy * ddy
        acc += dd
        if dd > maxd:
            maxd = dd
        ri = radius[i]
        # counted, not branched on: a disk whose centre is beyond a wall by its radius
        nout += (x < xlo_w - ri) + (x > xhi_w + ri) + (y < ylo_w - ri) + (y > ceiling)
        if budget2 is not None:
            sx = x - sref[i, 0]
            sy = y - sref[i, 1]
            if sx * sx + sy * sy >= budget2[i] or mode[i] != 0:
                viol[U(lo) + U(nv)] = i
                nv += 1
    return maxd, acc, nout, nv


@jit
def _kick(lo, hi, vel, omega, force, torque, inv_mass, inv_inertia, dt, g):
    """Second half kick of disks ``lo:hi``."""
    half = 0.5 * dt
    for i in range(U(lo), U(hi)):
        vel[i, 0] += half * force[i, 0] * inv_mass[i]
        vel[i, 1] += half * (force[i, 1] * inv_mass[i] - g)
        omega[i] += half * torque[i] * inv_inertia[i]


@jit(parallel=True)
def _drift_parallel(db, out, pos, vel, omega, force, torque, inv_mass, inv_inertia, ref_pos,
                    radius, dt, g, xlo_w, xhi_w, ylo_w, ceiling, budget2, mode, viol, sref):
    """:func:`_drift` on blocks of disks; the disks to recheck end up in ``viol[:nv]``."""
    nt = db.shape[0] - 1
    for t in numba.prange(nt):
        a, b, c, d = _drift(db[t], db[t + 1], pos, vel, omega, force, torque, inv_mass,
                            inv_inertia, ref_pos, radius, dt, g, xlo_w, xhi_w, ylo_w, ceiling,
                            False, budget2, mode, viol, sref)
        out[t, 0] = a
        out[t, 1] = b
        out[t, 2] = c
        out[t, 3] = d
    maxd = 0.0
    acc = 0.0
    nout = 0
    nv = 0
    for t in range(nt):
        maxd = max(maxd, out[t, 0])
        acc += out[t, 1]
        nout += int(out[t, 2])
        if viol is not None:
            # each block wrote from its first disk on: close the gaps
            for k in range(int(out[t, 3])):
                viol[nv] = viol[db[t] + k]
                nv += 1
    return maxd, acc, nout, nv


@jit(parallel=True)
def _kick_parallel(db, vel, omega, force, torque, inv_mass, inv_inertia, dt, g):
    for t in numba.prange(db.shape[0] - 1):
        _kick(db[t], db[t + 1], vel, omega, force, torque, inv_mass, inv_inertia, dt, g)


@jit(parallel=True)
def _supports_parallel(db, out, pos, vel, radius, full_start, full_j, full_p, nb_t0, wall_t0,
                       left, right, width, airv2):
    """Support update of each block of disks on its own thread (a disk's rules write only its
    own supports). Returns (changed disks, some unsupported disk still flies)."""
    nt = db.shape[0] - 1
    for t in numba.prange(nt):
        c, fl = update_supports(pos, vel, radius, full_start, full_j, full_p, nb_t0, wall_t0,
                                left, right, width, db[t], db[t + 1], airv2)
        out[t, 0] = c
        out[t, 1] = 1.0 if fl else 0.0
    changed = 0
    flying = False
    for t in range(nt):
        changed += int(out[t, 0])
        flying = flying or out[t, 1] > 0.0
    return changed, flying


# the exact skip gives way to the full rules for SKIP_COOL steps (doubled at each such step
# in a row, up to SKIP_COOL_MAX) when more than a 1 / SKIP_HEAVY of the disks would be
# rechecked (a bed in motion: a recheck with margins costs a few plain ones)
SKIP_HEAVY = 4
SKIP_COOL = 64
SKIP_COOL_MAX = 1024
# nor does it pay while the Verlet list is rebuilt often (a falling or flowing bed: each
# rebuild starts it again from a full check with margins): it waits until the last rebuild
# is SKIP_GAP steps old or came SKIP_GAP steps after the one before
SKIP_GAP = 1000


@jit
def _tracked_supports(pos, vel, radius, full_start, full_j, full_p, nb_t0, wall_t0, left,
                      right, width, airv2, sref, budget2, mode, touch_any, viol, nv, rset,
                      mark, stamp, base_y, has_base, has_left, has_right, dirty):
    """The support rules with the exact skip: rechecks only the disks whose outcome may have
    changed (all when ``dirty``; else the disks ``viol[:nv]`` flagged by the drift whose
    budget is used up, with all their listed partners, and those in mode 1), and runs the
    flight test of the disks in mode 2 (see
    :func:`granarch.supports.protocol.recheck_supports`). ``sref``: each disk's reference
    position, moved to the disk when its budget is used up (all its dependents are then
    rechecked) and for all disks when ``dirty``.

    Returns ``(changed, flying, rechecked)``; ``rechecked < 0``: too many disks to recheck,
    the plain rules ran instead and the margins are stale (the caller must start again with
    ``dirty``).
    """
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
                # every disk whose tests read i is i or a listed partner of i: all are
                # rechecked, so i's budget and reference start again
                budget2[i] = np.inf
                sref[i, 0] = pos[i, 0]
                sref[i, 1] = pos[i, 1]
                if mark[i] != stamp:
                    mark[i] = stamp
                    rset[m] = i
                    m += 1
                for q in range(full_start[i], full_start[i + one]):
                    j = full_j[q]
                    if mark[j] != stamp:
                        mark[j] = stamp
                        rset[m] = j
                        m += 1
        for k in range(nv):
            i = viol[k]
            if mode[i] == 1 and mark[i] != stamp:
                mark[i] = stamp
                rset[m] = i
                m += 1
        if m * SKIP_HEAVY > n:
            c, f = update_supports(pos, vel, radius, full_start, full_j, full_p, nb_t0,
                                   wall_t0, left, right, width, 0, n, airv2)
            return c, f, -1
    changed = 0
    flying = False
    if m > 0:
        changed, flying = recheck_supports(pos, vel, radius, full_start, full_j, full_p,
                                           nb_t0, wall_t0, left, right, width, rset, m, airv2,
                                           sref, budget2, mode, touch_any, base_y, has_base,
                                           has_left, has_right)
    if not flying and not dirty:
        # the flight test of the skipped disks in the air (mode 2)
        for k in range(nv):
            i = viol[k]
            if mode[i] == 2 and mark[i] != stamp:
                if vel[i, 0] ** 2 + vel[i, 1] ** 2 > airv2 or not touch_any[i]:
                    flying = True
                    break
    return changed, flying, m


@jit
def run_steps(pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, ref_pos,
              nb_start, nb_j, nb_zeta, nb_t0, full_start, full_j, full_p, wall_zeta, wall_t0,
              left, right, istate, fstate, fpar, ipar, nsteps, exact=False):
    """Advance ``nsteps`` velocity-Verlet steps (fewer if settled or on error).

    ``fstate[0]`` is the skin [d] of the current Verlet list (updated at each rebuild).

    Support tracking skips, exactly, the disks whose rules cannot have changed their outcome
    (see :func:`granarch.supports.protocol.recheck_supports`): the supports after every step
    are those of the full rules. ``exact`` (a debug switch, see :func:`exact_every_step`)
    runs the full rules on every disk every step instead. The skip is off while the walls
    move (a tap), and starts again from a full check at each call, after each Verlet rebuild
    and when a tap ends.

    All arrays are updated in place except the Verlet list, which a rebuild replaces: the
    (possibly new) list is returned as the seven arrays of
    :func:`~granarch.engine.neighbours.build_verlet` followed by the number of steps done.
    """
    n = pos.shape[0]
    dt = fpar[F_DT]
    g = fpar[F_G]
    width = fpar[F_W]
    base0 = fpar[F_BASE]
    ceiling = fpar[F_CEIL]
    skin = fpar[F_SKIN]
    amp = fpar[F_AMP]
    w = fpar[F_OMEGA]
    has_base = ipar[I_BASE] != 0
    has_left = ipar[I_LEFT] != 0
    has_right = ipar[I_RIGHT] != 0
    track = ipar[I_TRACK] != 0
    stop = ipar[I_STOP] != 0
    window = ipar[I_WINDOW]
    tap0 = ipar[I_TAP0]
    tap1 = ipar[I_TAP1]
    airv2 = fpar[F_AIRV] ** 2
    adapt = ipar[I_ADAPT] != 0
    cur = fstate[0]  # the skin of the list in hand
    done = 0
    nthreads = ipar[I_THREADS]
    if ipar[I_REBUILD] != 0:
        cur = choose_skin(vel, skin, adapt)
        nb_start, nb_j, nb_zeta, nb_t0, full_start, full_j, full_p = build_verlet(
            pos, radius, cur, nb_start, nb_j, nb_zeta, nb_t0)
        ref_pos[:, :] = pos
        istate[2] += 1
        fstate[0] = cur
    trigger = (0.5 * cur) ** 2
    nblk = max(nthreads, 1)
    bounds, cross_p = partition(nb_start, nb_j, nblk)
    # wall candidates: valid while the base rests at base0 and until the disks have moved
    # 1.5 skin (rebuilt at every Verlet rebuild, i.e. before they move skin / 2 from the
    # reference, at each call and when a tap ends: at most skin / 2 + skin / 2 < 1.5 skin)
    wall_list = wall_candidates(pos, radius, wall_t0, base0, width, 1.5 * cur, has_base,
                                has_left, has_right)
    wbounds = np.searchsorted(wall_list, bounds)
    # one thread: the force pass runs in blocks of rows, each followed by the support rules
    # of its disks while their data are still in cache (after block k every contact of its
    # disks has been computed and they have been kicked: the rules read nothing else)
    nsb = (n + SERIAL_BLOCK - 1) // SERIAL_BLOCK
    sb = np.empty(nsb + 1, np.int64)
    for t in range(nsb + 1):
        sb[t] = min(n, t * SERIAL_BLOCK)
    swb = np.searchsorted(wall_list, sb)
    cross = np.zeros((nb_j.shape[0] if nthreads > 1 else 0, 3))  # reactions across blocks
    db = np.empty(nblk + 1, np.int64)  # equal blocks of disks for the per-disk stages
    for t in range(nblk + 1):
        db[t] = (n * t) // nblk
    out = np.zeros((nblk, 4))
    # the exact skip of the support rules: per-disk budgets and modes, the disks flagged by
    # the drift, the disks to recheck and their stamps (arrays of length 0 when off)
    skip = track and not exact
    ns = n if skip else 0
    budget2 = np.full(ns, np.inf)
    sref = np.empty((ns, 2))
    smode = np.zeros(ns, np.int8)
    touch_any = np.zeros(ns, np.bool_)
    viol = np.empty(ns, np.int64)
    rset = np.empty(ns, np.int64)
    mark = np.full(ns, -1, np.int64)
    dirty = True
    cool = 0  # steps of full rules left after a step with too many rechecks
    cool_len = SKIP_COOL
    since = SKIP_GAP  # steps since the last rebuild (none yet in this call: as if long ago)
    gap = SKIP_GAP  # steps between the last two rebuilds
    for _ in range(nsteps):
        step = istate[0] + 1
        wall_y, wall_v = wall_motion(step, dt, amp, w, tap0, tap1)
        wall_y += base0
        # box limits of the centres: infinite where a wall is absent
        xlo_w = 0.0 if has_left else -np.inf
        xhi_w = width if has_right else np.inf
        ylo_w = wall_y if has_base else -np.inf
        # this step skips (the walls at rest, margins not stale) or runs the full rules
        moving = step >= tap0 and step <= tap1
        if moving or cool > 0:
            dirty = True
        use_skip = skip and not moving and cool == 0 and max(since, gap) >= SKIP_GAP
        since += 1
        if cool > 0:
            cool -= 1
        nv = 0
        if nthreads > 1:
            if use_skip and not dirty:
                maxd, acc, nout, nv = _drift_parallel(db, out, pos, vel, omega, force, torque,
                                                      inv_mass, inv_inertia, ref_pos, radius,
                                                      dt, g, xlo_w, xhi_w, ylo_w, ceiling,
                                                      budget2, smode, viol, sref)
            else:
                maxd, acc, nout, nv = _drift_parallel(db, out, pos, vel, omega, force, torque,
                                                      inv_mass, inv_inertia, ref_pos, radius,
                                                      dt, g, xlo_w, xhi_w, ylo_w, ceiling,
                                                      None, None, None, None)
        elif use_skip and not dirty:
            maxd, acc, nout, nv = _drift(0, n, pos, vel, omega, force, torque, inv_mass,
                                         inv_inertia, ref_pos, radius, dt, g, xlo_w, xhi_w,
                                         ylo_w, ceiling, True, budget2, smode, viol, sref)
        else:
            maxd, acc, nout, nv = _drift(0, n, pos, vel, omega, force, torque, inv_mass,
                                         inv_inertia, ref_pos, radius, dt, g, xlo_w, xhi_w,
                                         ylo_w, ceiling, True, None, None, None, None)
        bad = -1
        code = ERR_NONE
        if not (acc < np.inf):  # a NaN or an infinity anywhere poisons the sum
            code = ERR_NONFINITE
            for i in range(n):
                if not (math.isfinite(pos[i, 0]) and math.isfinite(pos[i, 1])
                        and math.isfinite(omega[i])):
                    bad = i
                    break
        elif nout > 0:
            code = ERR_ESCAPED
            for i in range(n):
                x = pos[i, 0]
                y = pos[i, 1]
                ri = radius[i]
                if (x < xlo_w - ri or x > xhi_w + ri or y < ylo_w - ri or y > ceiling):
                    bad = i
                    break
        if bad >= 0:
            istate[3] = code
            istate[4] = bad
            istate[5] = step
            istate[0] = step
            done += 1
            break
        rebuilt = False
        if maxd > trigger:
            cur = choose_skin(vel, skin, adapt)
            nb_start, nb_j, nb_zeta, nb_t0, full_start, full_j, full_p = build_verlet(
                pos, radius, cur, nb_start, nb_j, nb_zeta, nb_t0)
            ref_pos[:, :] = pos
            istate[2] += 1
            fstate[0] = cur
            trigger = (0.5 * cur) ** 2
            if nthreads > 1:
                bounds, cross_p = partition(nb_start, nb_j, nthreads)
                cross = np.zeros((nb_j.shape[0], 3))
            rebuilt = True
        if rebuilt:
            dirty = True  # new reference positions and partners: the margins start again
            gap = since
            since = 0
            use_skip = use_skip and gap >= SKIP_GAP
        if rebuilt or step == tap1 + 1:
            dirty = True
            wall_list = wall_candidates(pos, radius, wall_t0, base0, width, 1.5 * cur,
                                        has_base, has_left, has_right)
            wbounds = np.searchsorted(wall_list, bounds)
            swb = np.searchsorted(wall_list, sb)
        # during a tap the base moves: the walls are checked against every disk
        use_list = step < tap0 or step > tap1
        if nthreads > 1:
            compute_forces_parallel(bounds, wbounds, cross_p, cross, pos, vel, omega, force,
                                    torque, radius, nb_start, nb_j, nb_zeta, nb_t0, wall_zeta,
                                    wall_t0, wall_list, use_list, step, dt, fpar, ipar, wall_y,
                                    wall_v)
            _kick_parallel(db, vel, omega, force, torque, inv_mass, inv_inertia, dt, g)
            if use_skip:
                changed, flying, nre = _tracked_supports(
                    pos, vel, radius, full_start, full_j, full_p, nb_t0, wall_t0, left, right,
                    width, airv2, sref, budget2, smode, touch_any, viol, nv, rset, mark,
                    step, base0, has_base, has_left, has_right, dirty)
                if nre < 0:
                    dirty = True
                    cool = cool_len
                    cool_len = min(2 * cool_len, SKIP_COOL_MAX)
                elif not dirty:
                    cool_len = SKIP_COOL
                dirty = nre < 0
            elif track:
                changed, flying = _supports_parallel(db, out, pos, vel, radius, full_start,
                                                     full_j, full_p, nb_t0, wall_t0, left,
                                                     right, width, airv2)
        else:  # forces, second half kick and supports in one pass, block by block
            changed = 0
            flying = False
            for b in range(nsb):
                wl0 = swb[b] if use_list else -1
                _force_rows(sb[b], sb[b + 1], False, None, pos, vel, omega, force, torque,
                            radius, inv_mass, inv_inertia, nb_start, nb_j, nb_zeta, nb_t0,
                            wall_zeta, wall_t0, wall_list, wl0, swb[b + 1], step, dt, g, fpar,
                            ipar, wall_y, wall_v)
                if track and not use_skip:
                    c, f = update_supports(pos, vel, radius, full_start, full_j, full_p,
                                           nb_t0, wall_t0, left, right, width, sb[b],
                                           sb[b + 1], airv2)
                    changed += c
                    flying = flying or f
            if use_skip:
                changed, flying, nre = _tracked_supports(
                    pos, vel, radius, full_start, full_j, full_p, nb_t0, wall_t0, left, right,
                    width, airv2, sref, budget2, smode, touch_any, viol, nv, rset, mark,
                    step, base0, has_base, has_left, has_right, dirty)
                if nre < 0:
                    dirty = True
                    cool = cool_len
                    cool_len = min(2 * cool_len, SKIP_COOL_MAX)
                elif not dirty:
                    cool_len = SKIP_COOL
                dirty = nre < 0
        istate[0] = step
        done += 1
        if track:
            istate[6] = changed
            # a disk with no support at all that still flies (fast, or touching nothing) keeps
            # the clock at zero, so a bed in flight after a strong tap is never settled
            if flying:
                changed = 1
            if changed > 0:
                istate[1] = 0
            else:
                istate[1] += 1
            if stop and istate[1] >= window:
                break
    return nb_start, nb_j, nb_zeta, nb_t0, full_start, full_j, full_p, done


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
        return compiled(*args, True)

    run_steps = exact
    try:
        yield
    finally:
        run_steps = compiled
