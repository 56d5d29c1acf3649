"""Integration: velocity-Verlet half kicks and drifts, the prescribed motion of the walls,
and the skin of the next Verlet list.

A step of the time loop (:mod:`granarch.engine.kernel`) is: half kick and drift
(:func:`drift`, which also measures the displacements that trigger a list rebuild and flags
the disks whose support rules must be rechecked), forces at the new positions
(:mod:`granarch.engine.forces`), and the second half kick (fused into the one-thread force
pass, or :func:`kick`).
"""

from __future__ import annotations

import math

import numba

from ..jit import U, jit
from ..supports.margins import GATE_UNKNOWN, gate2_of

__all__ = ["SKIN_K", "SKIN_MIN", "choose_skin", "drift", "drift_parallel", "kick",
           "kick_parallel", "wall_motion"]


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
def wall_motion(step, p):
    """Vertical offset [d] and velocity [sqrt(g d)] of base and walls at ``step`` under the
    tap law ``p.law`` (see :data:`~granarch.engine.runparams.TAP_LAWS`) for
    ``p.tap0 <= step <= p.tap1``, else at rest."""
    if step < p.tap0 or step > p.tap1 or p.amp == 0.0:
        return 0.0, 0.0
    tt = (step - p.tap0) * p.dt
    w = p.wall_w
    if p.law == 0:  # A sin(w t)
        return p.amp * math.sin(w * tt), p.amp * w * math.cos(w * tt)
    return p.amp * (1.0 - math.cos(w * tt)), p.amp * w * math.sin(w * tt)  # A (1 - cos)


@jit
def drift(lo, hi, disks, ref_pos, dt, g, xlo_w, xhi_w, ylo_w, ceiling, zero, budget2, mode, viol,
          sref):
    """Half kick and drift of disks ``lo:hi`` of ``disks`` (:class:`~granarch.engine.records.Disks`,
    updated in place; then, with ``zero``, their forces are set to zero for the next force
    pass). Returns the largest squared displacement since the last
    rebuild (from ``ref_pos``), the sum of them (non-finite if any value is), the number of
    box-limit violations, and (with ``budget2`` given; None compiles a version without) the
    number of disks written to ``viol[lo:]``: those whose squared displacement from
    ``sref`` reached their skip budget ``budget2`` or whose ``mode`` asks for a recheck
    every step (1; see :func:`granarch.engine.skip.recheck_supports`). With
    ``budget2`` given, ``ref_pos`` is the skip's ``lref``, (N, 3): column 2 holds the
    gates, the squared displacements from the reference below which the test is skipped
    (:func:`granarch.supports.margins.gate2_of`)."""
    pos, vel, omega, radius = disks.pos, disks.vel, disks.omega, disks.radius
    force, torque = disks.force, disks.torque
    inv_mass, inv_inertia = disks.inv_mass, disks.inv_inertia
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
        # under its gate a disk cannot have used up its budget (the test is skipped); a
        # gate unknown since the budget or a reference moved is set here
        if budget2 is not None:
            if dd >= ref_pos[i, 2]:
                sx = x - sref[i, 0]
                sy = y - sref[i, 1]
                if sx * sx + sy * sy >= budget2[i] or mode[i] == 1:
                    viol[U(lo) + U(nv)] = i
                    nv += 1
                elif ref_pos[i, 2] == GATE_UNKNOWN:
                    ref_pos[i, 2] = gate2_of(budget2[i], ref_pos[i, 0], ref_pos[i, 1],
                                             sref[i, 0], sref[i, 1])
    return maxd, acc, nout, nv


@jit
def kick(lo, hi, disks, dt, g):
    """Second half kick of disks ``lo:hi`` of ``disks`` (a
    :class:`~granarch.engine.records.Disks`)."""
    vel, omega, force, torque = disks.vel, disks.omega, disks.force, disks.torque
    inv_mass, inv_inertia = disks.inv_mass, disks.inv_inertia
    half = 0.5 * dt
    for i in range(U(lo), U(hi)):
        vel[i, 0] += half * force[i, 0] * inv_mass[i]
        vel[i, 1] += half * (force[i, 1] * inv_mass[i] - g)
        omega[i] += half * torque[i] * inv_inertia[i]


@jit(parallel=True)
def drift_parallel(db, out, disks, ref_pos, dt, g, xlo_w, xhi_w, ylo_w, ceiling, budget2, mode,
                   viol, sref):
    """:func:`drift` on blocks of disks; the disks to recheck end up in ``viol[:nv]``."""
    nt = db.shape[0] - 1
    for t in numba.prange(nt):
        a, b, c, d = drift(db[t], db[t + 1], disks, ref_pos, dt, g, xlo_w, xhi_w, ylo_w,
                           ceiling, False, budget2, mode, viol, sref)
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
def kick_parallel(db, disks, dt, g):
    """:func:`kick` on blocks of disks ``db[t]:db[t+1]``, one thread each."""
    for t in numba.prange(db.shape[0] - 1):
        kick(db[t], db[t + 1], disks, dt, g)
