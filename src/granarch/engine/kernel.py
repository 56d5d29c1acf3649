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
3     error code: 0 none, 1 non-finite value, 2 disk left the box, 3 too many contacts
4     disk of the error
5     step of the error
6     disks whose supports changed in the last step
====  =======================================================

Float parameters ``fpar``: dt, gravity, kn, gamma_n, ks, gamma_s, mu, width, base_y,
ceiling, skin, tap amplitude A, tap angular frequency w, air speed. Integer flags
``ipar``: has_base, has_left, has_right, track supports, stop when settled, settle window,
tap start step,
tap end step, force a rebuild now.
"""

from __future__ import annotations

import math

import numpy as np

from ..supports.protocol import update_supports
from .contact import contact_force
from .jit import jit
from .neighbours import build_verlet

ERR_NONE, ERR_NONFINITE, ERR_ESCAPED, ERR_CONTACTS = 0, 1, 2, 3

# indices into fpar / ipar
(F_DT, F_G, F_KN, F_GN, F_KS, F_GS, F_MU, F_W, F_BASE, F_CEIL, F_SKIN, F_AMP, F_OMEGA,
 F_AIRV) = range(14)
I_BASE, I_LEFT, I_RIGHT, I_TRACK, I_STOP, I_WINDOW, I_TAP0, I_TAP1, I_REBUILD = range(9)


@jit(inline="always")
def wall_motion(step, dt, amp, w, tap0, tap1):
    """Vertical offset [d] and velocity [sqrt(g d)] of base and walls at ``step``: half a
    sine period ``A sin(w t')`` for ``tap0 <= step <= tap1``, else at rest."""
    if step < tap0 or step > tap1 or amp == 0.0:
        return 0.0, 0.0
    tt = (step - tap0) * dt
    return amp * math.sin(w * tt), amp * w * math.cos(w * tt)


@jit
def compute_forces(pos, vel, omega, force, torque, radius, nb_start, nb_j, nb_zeta, nb_t0,
                   wall_zeta, wall_t0, con_n, con_j, con_t0, step, dt_hist, fpar, ipar,
                   wall_y, wall_v, istate):
    """Contact forces [mg] and torques [mg d] at the current positions (gravity excluded).

    ``dt_hist`` is the time over which shear displacements are integrated (``dt`` in the
    loop, 0 for the first evaluation of a new state). Records per-disk contact lists for the
    support protocol when tracking is on. Returns False on contact-list overflow.
    """
    n = pos.shape[0]
    kn = fpar[F_KN]
    gn = fpar[F_GN]
    ks = fpar[F_KS]
    gs = fpar[F_GS]
    mu = fpar[F_MU]
    width = fpar[F_W]
    track = ipar[I_TRACK] != 0
    has_base = ipar[I_BASE] != 0
    has_left = ipar[I_LEFT] != 0
    has_right = ipar[I_RIGHT] != 0
    cap = con_j.shape[1]
    ok = True
    for i in range(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        torque[i] = 0.0
    if track:
        for i in range(n):
            con_n[i] = 0
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
        vxi = vel[i, 0]
        vyi = vel[i, 1]
        wi = omega[i]
        fxi = 0.0
        fyi = 0.0
        ti = 0.0
        for p in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[p]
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
                force[j, 0] -= fx
                force[j, 1] -= fy
                torque[j] -= rj * ft
                if track:
                    ci = con_n[i]
                    cj = con_n[j]
                    if ci < cap and cj < cap:
                        con_j[i, ci] = j
                        con_t0[i, ci] = nb_t0[p]
                        con_n[i] = ci + 1
                        con_j[j, cj] = i
                        con_t0[j, cj] = nb_t0[p]
                        con_n[j] = cj + 1
                    else:
                        ok = False
                        istate[4] = i
            elif nb_t0[p] >= 0:
                nb_t0[p] = -1
                nb_zeta[p] = 0.0
        # walls: infinite mass and diameter, same contact law; normal n points into the disk
        if has_base:
            ov = ri - (yi - wall_y)
            if ov > 0.0:
                if wall_t0[i, 0] < 0:
                    wall_t0[i, 0] = step
                    wall_zeta[i, 0] = 0.0
                vt = -vxi - ri * wi  # n = (0, 1), s = (-1, 0)
                fn, ft, z = contact_force(ov, vyi - wall_v, vt, wall_zeta[i, 0], dt_hist,
                                          kn, gn, ks, gs, mu)
                wall_zeta[i, 0] = z
                fxi -= ft
                fyi += fn
                ti -= ri * ft
            elif wall_t0[i, 0] >= 0:
                wall_t0[i, 0] = -1
                wall_zeta[i, 0] = 0.0
        if has_left:
            ov = ri - xi
            if ov > 0.0:
                if wall_t0[i, 1] < 0:
                    wall_t0[i, 1] = step
                    wall_zeta[i, 1] = 0.0
                vt = (vyi - wall_v) - ri * wi  # n = (1, 0), s = (0, 1)
                fn, ft, z = contact_force(ov, vxi, vt, wall_zeta[i, 1], dt_hist,
                                          kn, gn, ks, gs, mu)
                wall_zeta[i, 1] = z
                fxi += fn
                fyi += ft
                ti -= ri * ft
            elif wall_t0[i, 1] >= 0:
                wall_t0[i, 1] = -1
                wall_zeta[i, 1] = 0.0
        if has_right:
            ov = ri - (width - xi)
            if ov > 0.0:
                if wall_t0[i, 2] < 0:
                    wall_t0[i, 2] = step
                    wall_zeta[i, 2] = 0.0
                vt = -(vyi - wall_v) - ri * wi  # n = (-1, 0), s = (0, -1)
                fn, ft, z = contact_force(ov, -vxi, vt, wall_zeta[i, 2], dt_hist,
                                          kn, gn, ks, gs, mu)
                wall_zeta[i, 2] = z
                fxi -= fn
                fyi -= ft
                ti -= ri * ft
            elif wall_t0[i, 2] >= 0:
                wall_t0[i, 2] = -1
                wall_zeta[i, 2] = 0.0
        force[i, 0] += fxi
        force[i, 1] += fyi
        torque[i] += ti
    return ok


@jit
def run_steps(pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, ref_pos,
              nb_start, nb_j, nb_zeta, nb_t0, wall_zeta, wall_t0, con_n, con_j, con_t0,
              left, right, istate, fpar, ipar, nsteps):
    """Advance ``nsteps`` velocity-Verlet steps (fewer if settled or on error).

    All arrays are updated in place except the Verlet list, which a rebuild replaces: the
    (possibly new) list is returned as ``(nb_start, nb_j, nb_zeta, nb_t0, steps_done)``.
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
    half = 0.5 * dt
    airv2 = fpar[F_AIRV] ** 2
    trigger = (0.5 * skin) ** 2
    xlo = -np.inf
    xhi = np.inf
    done = 0
    if ipar[I_REBUILD] != 0:
        nb_start, nb_j, nb_zeta, nb_t0 = build_verlet(pos, radius, skin, nb_start, nb_j,
                                                     nb_zeta, nb_t0)
        ref_pos[:, :] = pos
        istate[2] += 1
    for _ in range(nsteps):
        step = istate[0] + 1
        wall_y, wall_v = wall_motion(step, dt, amp, w, tap0, tap1)
        wall_y += base0
        maxd = 0.0
        bad = -1
        for i in range(n):
            vx = vel[i, 0] + half * force[i, 0] * inv_mass[i]
            vy = vel[i, 1] + half * (force[i, 1] * inv_mass[i] - g)
            omega[i] += half * torque[i] * inv_inertia[i]
            x = pos[i, 0] + dt * vx
            y = pos[i, 1] + dt * vy
            vel[i, 0] = vx
            vel[i, 1] = vy
            pos[i, 0] = x
            pos[i, 1] = y
            ddx = x - ref_pos[i, 0]
            ddy = y - ref_pos[i, 1]
            dd = ddx * ddx + ddy * ddy
            if dd > maxd:
                maxd = dd
            ri = radius[i]
            if has_left:
                xlo = -ri
            if has_right:
                xhi = width + ri
            inside = x > xlo and x < xhi and y < ceiling
            if has_base:
                inside = inside and y > wall_y - ri
            if not inside and bad < 0:
                bad = i
        if bad >= 0 or not (maxd < np.inf):
            for i in range(n):
                if not (math.isfinite(pos[i, 0]) and math.isfinite(pos[i, 1])
                        and math.isfinite(omega[i])):
                    istate[3] = ERR_NONFINITE
                    istate[4] = i
                    break
            if istate[3] == ERR_NONE:
                istate[3] = ERR_ESCAPED
                istate[4] = bad
            istate[5] = step
            istate[0] = step
            done += 1
            break
        if maxd > trigger:
            nb_start, nb_j, nb_zeta, nb_t0 = build_verlet(pos, radius, skin, nb_start, nb_j,
                                                         nb_zeta, nb_t0)
            ref_pos[:, :] = pos
            istate[2] += 1
        ok = compute_forces(pos, vel, omega, force, torque, radius, nb_start, nb_j, nb_zeta,
                            nb_t0, wall_zeta, wall_t0, con_n, con_j, con_t0, step, dt, fpar,
                            ipar, wall_y, wall_v, istate)
        for i in range(n):
            vel[i, 0] += half * force[i, 0] * inv_mass[i]
            vel[i, 1] += half * (force[i, 1] * inv_mass[i] - g)
            omega[i] += half * torque[i] * inv_inertia[i]
        istate[0] = step
        done += 1
        if not ok:
            istate[3] = ERR_CONTACTS
            istate[5] = step
            break
        if track:
            changed = update_supports(pos, vel, radius, con_n, con_j, con_t0, wall_t0, left,
                                      right, width)
            istate[6] = changed
            if changed == 0:
                # a disk with no support at all that still flies keeps the clock at zero, so
                # a bed in free flight after a strong tap is never taken as settled
                for i in range(n):
                    if left[i] == -2 and right[i] == -2:
                        if vel[i, 0] ** 2 + vel[i, 1] ** 2 > airv2:
                            changed = 1
                            break
            if changed > 0:
                istate[1] = 0
            else:
                istate[1] += 1
            if stop and istate[1] >= window:
                break
    return nb_start, nb_j, nb_zeta, nb_t0, done
