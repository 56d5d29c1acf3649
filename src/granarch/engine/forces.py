"""Contact forces: the paper's contact law (:func:`~granarch.engine.contact.contact_force`)
summed over the pairs of the half Verlet list and the walls, on one thread or several.

Every function here reads positions and velocities and writes forces, torques and the
contact history (shear displacement ``zeta`` and start step ``since`` of each pair and of each
disk's wall contacts); the time loop (:mod:`granarch.engine.kernel`) calls them once per
step. The walls are the base (at ``wall_y``, moving with velocity ``wall_v`` during a tap)
and the two side walls at x = 0 and x = width, all of infinite mass and diameter.

With an outlet (``p.has_outlet``) the base is two segments, ``[0, out_a]`` (history column
0) and ``[out_b, width]`` (column 3): a disk touches each at its closest point, the foot of
the perpendicular or the corner, from above or below, with the same law; the flat part seen
from above is computed exactly as the closed base.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..jit import U, jit
from .contact import contact_force
from .neighbours import VerletList
from .records import Disks, WallContacts

__all__ = ["EV_SHIFT", "compute_forces", "compute_forces_parallel", "ev_size", "force_rows",
           "partition", "wall_candidates"]

# the contact events are flagged per disk and per block of 2**EV_SHIFT disks, so that the
# skip finds them without a scan of the bed (what the scan of one flag per disk costs: the
# table of docs/performance.md)
EV_SHIFT = 6


@jit(inline="always")
def ev_size(n):
    """Length of the event flags of ``n`` disks: one per disk, one per block of
    ``2**EV_SHIFT`` disks after them."""
    return n + ((n + (1 << EV_SHIFT) - 1) >> EV_SHIFT)


@jit
def wall_candidates(pos, radius, wall_since, base_y, width, margin, has_base, has_left,
                    has_right):
    """Disks within ``margin`` [d] of a present wall (base at rest at ``base_y``), or with
    wall history to clear, in increasing order: the only disks the wall loop must visit
    until the disks have moved ``margin`` (the caller rebuilds the list before that)."""
    n = pos.shape[0]
    last = U(wall_since.shape[1] - 1)  # column 3 with an outlet, else column 2 again
    keep = np.empty(n, np.int64)
    m = 0
    for i in range(U(0), U(n)):
        x = pos[i, 0]
        ri = radius[i]
        if ((has_base and pos[i, 1] - ri - base_y < margin) or (has_left and x - ri < margin)
                or (has_right and width - x - ri < margin)
                or ((wall_since[i, 0] & wall_since[i, 1] & wall_since[i, 2]
                     & wall_since[i, last]) >= 0)):
            keep[m] = i
            m += 1
    return keep[:m].copy()


@jit(inline="always")
def _outlet_wall_forces(i, xi, yi, ri, vxi, vyi, wi, wall_zeta, wall_since, step, dt_hist, p,
                        wall_y, wall_v, ev, nd):
    """Force [mg] and torque [mg d] of the walls on disk ``i`` when the base has an outlet:
    the segments ``[0, out_a]`` (history column 0) and ``[out_b, width]`` (column 3),
    touched at their closest point, and the side walls (columns 1, 2). Same law and sign
    conventions as the closed box in :func:`force_rows`: n points into the disk, (tx, ty)
    is the tangent along which vt is measured. A contact that starts or ends is flagged in
    ``ev`` (None: not flagged) as in :func:`force_rows`, ``nd`` the number of disks."""
    fxi = 0.0
    fyi = 0.0
    ti = 0.0
    for w in range(4):  # left segment, left wall, right wall, right segment
        if w == 0 or w == 3:
            # offset from the segment's closest point in x: 0 on its flat part
            dx = 0.0
            if w == 0 and xi > p.out_a:
                dx = xi - p.out_a
            elif w == 3 and xi < p.out_b:
                dx = xi - p.out_b
            dy = yi - wall_y
            if dx == 0.0 and dy >= 0.0:  # the flat part from above: the closed base
                ov = ri - (yi - wall_y)
                vn = vyi - wall_v
                vt = -vxi - ri * wi
                nx, ny, tx, ty = 0.0, 1.0, -1.0, 0.0
            else:
                # a corner, or the segment's underside: normal from the closest point
                d2 = dx * dx + dy * dy
                ov = -1.0
                nx = ny = tx = ty = vn = vt = 0.0
                if d2 < ri * ri:
                    dd = math.sqrt(d2)
                    ov = ri - dd
                    nx = dx / dd
                    ny = dy / dd
                    tx = -ny
                    ty = nx
                    vn = vxi * nx + (vyi - wall_v) * ny
                    vt = -vxi * ny + (vyi - wall_v) * nx - ri * wi
        elif w == 1:
            if not p.has_left:
                continue
            ov = ri - xi
            vn = vxi
            vt = (vyi - wall_v) - ri * wi
            nx, ny, tx, ty = 1.0, 0.0, 0.0, 1.0
        else:
            if not p.has_right:
                continue
            ov = ri - (p.width - xi)
            vn = -vxi
            vt = -(vyi - wall_v) - ri * wi
            nx, ny, tx, ty = -1.0, 0.0, 0.0, -1.0
        uw = U(w)
        if ov > 0.0:
            if wall_since[i, uw] < 0:
                wall_since[i, uw] = step
                wall_zeta[i, uw] = 0.0
                if ev is not None:
                    ev[i] = step
                    ev[nd + (i >> EV_SHIFT)] = step
            fn, ft, z = contact_force(ov, vn, vt, wall_zeta[i, uw], dt_hist, p.kn, p.gn, p.ks,
                                      p.gs, p.mu)
            wall_zeta[i, uw] = z
            fxi += fn * nx + ft * tx
            fyi += fn * ny + ft * ty
            ti -= ri * ft
        elif wall_since[i, uw] >= 0:
            wall_since[i, uw] = -1
            wall_zeta[i, uw] = 0.0
            if ev is not None:
                ev[i] = step
                ev[nd + (i >> EV_SHIFT)] = step
    return fxi, fyi, ti


@jit
def force_rows(lo, hi, zero, cross, disks, nb, walls, wall_list, wl_lo, wl_hi, step, dt_hist,
               kick_g, p, wall_y, wall_v, ncon=None, ev=None):
    """Contact forces [mg] and torques [mg d] of the walls on disks ``lo:hi`` and of the pairs
    in rows ``lo:hi`` of the half Verlet list (gravity excluded).

    ``disks`` (:class:`~granarch.engine.records.Disks`): their forces and torques are written
    here; ``nb`` (:class:`~granarch.engine.neighbours.VerletList`): the half list and the
    pairs' history, ``walls`` (:class:`~granarch.engine.records.WallContacts`) the walls',
    both updated in place.

    The walls act on the disks ``wall_list[wl_lo:wl_hi]`` (which must hold every disk of
    ``lo:hi`` that may touch a wall), or on every disk of ``lo:hi`` when ``wl_lo < 0``.

    The reaction on a partner ``j >= hi`` (another thread's disk) goes to ``cross[p]``
    instead of ``force[j]``, so threads never write the same disk; ``cross=None`` (one
    thread) compiles a version without that test.

    With ``kick_g`` given (gravity [g]; one thread only) the second half kick of
    velocity-Verlet is done here too, row by row: partners are later rows (``j > i``), so
    when row ``i`` ends no other contact can add to ``force[i]`` and nothing later reads
    disk ``i``; the result is the same as a separate kick, bit for bit, without a second pass
    over the disks (which at large N comes from main memory). ``kick_g=None`` compiles a
    version without it.

    With ``zero`` the forces of disks ``lo:hi`` are set to zero first; without, the caller
    has zeroed every disk (blocks of rows run one after the other add to later blocks).

    ``dt_hist`` is the time over which shear displacements are integrated (``dt`` in the
    loop, 0 for the first evaluation of a new state). Updates the pair and wall history
    (shear displacement, contact start step) in place.

    With ``ncon`` given (zeroed by the caller, or here with ``zero``) each touching pair adds
    one to ``ncon`` of both its disks, of ``i`` only for a partner of another thread: the
    disk contacts the support rules read (:func:`granarch.supports.protocol.update_supports`).
    With ``ev`` given ((``ev_size(N)``,) int), ``ev[i] = step`` for each disk with a contact
    (disk or wall) that starts or ends at this step, the disks whose support rules the
    exact skip must recheck, and ``ev[N + (i >> EV_SHIFT)] = step`` for the block of each
    (the skip looks for them only in the blocks flagged; the other threads' disks and
    blocks may be written too, always with the same value).
    """
    pos, vel, omega, radius = disks.pos, disks.vel, disks.omega, disks.radius
    force, torque = disks.force, disks.torque
    inv_mass, inv_inertia = disks.inv_mass, disks.inv_inertia
    nb_start, nb_j, nb_zeta, pair_since = nb.start, nb.j, nb.zeta, nb.since
    wall_zeta, wall_since = walls.zeta, walls.since
    kn = p.kn
    gn = p.gn
    ks = p.ks
    gs = p.gs
    mu = p.mu
    width = p.width
    half = 0.5 * p.dt
    has_base = p.has_base
    has_left = p.has_left
    has_right = p.has_right
    has_outlet = p.has_outlet
    last = U(wall_since.shape[1] - 1)  # column 3 with an outlet, else column 2 again
    one = U(1)
    ulo = U(lo)
    uhi = U(hi)
    nd = U(pos.shape[0])  # ev[nd + (i >> EV_SHIFT)]: a contact of block i started or ended
    if zero:
        for i in range(ulo, uhi):
            force[i, 0] = 0.0
            force[i, 1] = 0.0
            torque[i] = 0.0
            if ncon is not None:
                ncon[i] = 0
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
                    | ((wall_since[i, 0] & wall_since[i, 1] & wall_since[i, 2]
                        & wall_since[i, last]) >= 0)):
                continue
            vxi = vel[i, 0]
            vyi = vel[i, 1]
            wi = omega[i]
            fxi = 0.0
            fyi = 0.0
            ti = 0.0
            if has_outlet:
                fxi, fyi, ti = _outlet_wall_forces(i, xi, yi, ri, vxi, vyi, wi, wall_zeta,
                                                   wall_since, step, dt_hist, p, wall_y, wall_v,
                                                   ev, nd)
            else:  # the closed box: this loop as it always was (same machine code)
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
                        if wall_since[i, uw] < 0:
                            wall_since[i, uw] = step
                            wall_zeta[i, uw] = 0.0
                            if ev is not None:
                                ev[i] = step
                                ev[nd + (i >> EV_SHIFT)] = step
                        fn, ft, z = contact_force(ov, vn, vt, wall_zeta[i, uw], dt_hist, kn, gn, ks,
                                                  gs, mu)
                        wall_zeta[i, uw] = z
                        fxi += fn * nx + ft * tx
                        fyi += fn * ny + ft * ty
                        ti -= ri * ft
                    elif wall_since[i, uw] >= 0:
                        wall_since[i, uw] = -1
                        wall_zeta[i, uw] = 0.0
                        if ev is not None:
                            ev[i] = step
                            ev[nd + (i >> EV_SHIFT)] = step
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
                if pair_since[p] < 0:
                    pair_since[p] = step
                    nb_zeta[p] = 0.0
                    if ev is not None:
                        ev[i] = step
                        ev[j] = step
                        ev[nd + (i >> EV_SHIFT)] = step
                        ev[nd + (U(j) >> EV_SHIFT)] = step
                fn, ft, z = contact_force(rs - d, vn, vt, nb_zeta[p], dt_hist, kn, gn, ks, gs, mu)
                nb_zeta[p] = z
                fx = fn * nx - ft * ny
                fy = fn * ny + ft * nx
                fxi += fx
                fyi += fy
                ti -= ri * ft
                if ncon is not None:
                    ncon[i] += 1
                    if cross is None or j < uhi:  # else added after the parallel loop
                        ncon[j] += 1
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
                if pair_since[p] >= 0:
                    pair_since[p] = -1
                    nb_zeta[p] = 0.0
                    if ev is not None:
                        ev[i] = step
                        ev[j] = step
                        ev[nd + (i >> EV_SHIFT)] = step
                        ev[nd + (U(j) >> EV_SHIFT)] = step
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
        if kick_g is not None:  # the fused second half kick (pruned at compile time)
            vel[i, 0] = vxi + half * fxi * inv_mass[i]
            vel[i, 1] = vyi + half * (fyi * inv_mass[i] - kick_g)
            omega[i] = wi + half * ti * inv_inertia[i]


@jit
def compute_forces(pos, vel, omega, force, torque, radius, nb_start, nb_j, nb_zeta, pair_since,
                   wall_zeta, wall_since, step, dt_hist, p, wall_y, wall_v):
    """All contact forces [mg] and torques [mg d] at the current positions, one thread,
    walls checked on every disk.

    ``dt_hist`` is the time over which shear displacements are integrated (``dt`` in the
    loop, 0 for the first evaluation of a new state). Takes the arrays a ``Simulation``
    holds (the half list's four) and builds the records of :func:`force_rows` from them.
    """
    disks = Disks(pos, vel, omega, force, torque, radius, None, None)  # no kick: no masses
    nb = VerletList(nb_start, nb_j, nb_zeta, pair_since, None, None, None)  # the half list
    force_rows(0, pos.shape[0], True, None, disks, nb, WallContacts(wall_zeta, wall_since),
               nb_j, -1, -1, step, dt_hist, None, p, wall_y, wall_v)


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
def compute_forces_parallel(bounds, wbounds, cross_p, cross, disks, nb, walls, wall_list,
                            use_list, step, dt_hist, p, wall_y, wall_v, ncon, ev):
    """:func:`compute_forces` on ``len(bounds) - 1`` threads (same result up to the order of
    floating-point sums); block ``t`` owns rows ``bounds[t]:bounds[t+1]`` and, when
    ``use_list``, the wall candidates ``wall_list[wbounds[t]:wbounds[t+1]]``; the records
    ``disks``, ``nb``, ``walls``, contact counts ``ncon`` and events ``ev`` as in
    :func:`force_rows`."""
    nt = bounds.shape[0] - 1
    for t in numba.prange(nt):
        wl0 = wbounds[t] if use_list else -1
        force_rows(bounds[t], bounds[t + 1], True, cross, disks, nb, walls, wall_list, wl0,
                   wbounds[t + 1], step, dt_hist, None, p, wall_y, wall_v, ncon, ev)
    force, torque, nb_j, pair_since = disks.force, disks.torque, nb.j, nb.since
    for k in range(cross_p.shape[0]):
        p = U(cross_p[k])
        j = U(nb_j[p])
        force[j, 0] -= cross[p, 0]
        force[j, 1] -= cross[p, 1]
        torque[j] -= cross[p, 2]
        if pair_since[p] >= 0:
            ncon[j] += 1
