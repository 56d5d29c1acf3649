"""The contact law against analytic mechanics: restitution, Coulomb friction, rolling, static
friction.

Every reference value is derived here from the equations of motion of the model
(Eqs. (2)-(6) of Arevalo, Maza & Pugnaloni 2006), not copied from the code.
Reduced units: lengths [d], masses [m], time [sqrt(d/g)].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import granarch as ga
from granarch.engine.contact import contact_force
from scenes import two_disk_collision

P = ga.ContactParams()  # the paper's: kn 1e5, gamma_n 300, ks 2/3 kn, gamma_s 200, mu 0.5


def analytic_restitution(kn: float, gamma_n: float, meff: float) -> float:
    """Normal restitution of the *unclipped* linear spring-dashpot.

    The overlap obeys ``meff xi'' = -kn xi - gamma_n xi'``: a damped oscillator with
    ``beta = gamma_n / (2 meff)`` and ``omega = sqrt(kn/meff - beta^2)``. The contact lasts
    until the overlap is back to zero, half a period ``pi/omega`` later, and the velocity has
    then shrunk by ``exp(-beta pi / omega)``.
    """
    beta = gamma_n / (2.0 * meff)
    omega = math.sqrt(kn / meff - beta * beta)
    return math.exp(-beta * math.pi / omega)


def test_analytic_values_of_the_paper():
    # disk-disk: meff = m/2; disk-wall: meff = m (the wall has infinite mass)
    e_dd = analytic_restitution(P.kn, P.gamma_n, 0.5)
    e_dw = analytic_restitution(P.kn, P.gamma_n, 1.0)
    assert e_dd == pytest.approx(0.058, abs=0.0005)
    assert e_dw == pytest.approx(0.184, abs=0.0005)
    assert P.restitution() == pytest.approx(e_dd, rel=1e-12)
    assert P.restitution(wall=True) == pytest.approx(e_dw, rel=1e-12)


def _collide_disks(dt: float, v: float = 1.0) -> float:
    # two unit disks that just touch at t = 0, approaching at relative speed v
    sim = two_disk_collision(0.5 * v, dt=dt, track_supports=False)
    sim.run(int(round(0.05 / dt)))  # a contact lasts pi/omega ~ 0.0095
    assert len(sim.contacts()["i"]) == 0
    return float(sim.velocities[1, 0] - sim.velocities[0, 0]) / v


def _collide_wall(dt: float, wall: str, v: float = 1.0, gap: float = 0.0,
                  chunks: int = 1) -> float:
    # a unit disk ``gap`` d from the base (or a side wall) at t = 0, moving into it; run for
    # 0.05 time units after it arrives, in ``chunks`` calls
    if wall == "base":
        box = ga.Box(width=10.0, walls=False, base=True)
        pos, vel, axis, sign = [[5.0, 0.5 + gap]], [[0.0, -v]], 1, 1.0
    elif wall == "left":
        box = ga.Box(width=10.0, base=False, right_wall=False, left_wall=True)
        pos, vel, axis, sign = [[0.5 + gap, 5.0]], [[-v, 0.0]], 0, 1.0
    else:
        box = ga.Box(width=10.0, base=False, right_wall=True, left_wall=False)
        pos, vel, axis, sign = [[9.5 - gap, 5.0]], [[v, 0.0]], 0, -1.0
    sim = ga.Simulation.from_arrays(pos, vel, box=box, dt=dt, gravity=0.0,
                                    track_supports=False)
    steps = int(round((0.05 + gap / v) / dt))
    for k in range(chunks):
        sim.run(steps * (k + 1) // chunks - steps * k // chunks)
    assert len(sim.contacts()["wall"]) == 0
    return sign * float(sim.velocities[0, axis]) / v


def _dt_bound(gamma_n: float, meff: float, e: float, dt: float) -> float:
    """Discretisation error allowed on e_n.

    The contact ends somewhere inside a step; at zero overlap the force is ``gamma_n v_out``,
    a relative acceleration ``gamma_n e v / meff`` acting for up to one step too long or too
    short, so the outgoing velocity is off by up to ``gamma_n e dt / meff`` (relative to v).
    The velocity-Verlet half-kick lag of the damping force adds an error of the same order:
    we allow twice this.
    """
    return 2.0 * gamma_n * e * dt / meff


@pytest.mark.parametrize("dt", [1e-4, 5e-5, 2.5e-5, 1.25e-5])
def test_restitution_matches_damping(dt):
    e_an = analytic_restitution(P.kn, P.gamma_n, 0.5)
    e = _collide_disks(dt)
    assert abs(e - e_an) <= _dt_bound(P.gamma_n, 0.5, e_an, dt)
    # the model is unclipped: a clipped normal force would give e_n ~ 0.217
    assert e < 0.1


def test_restitution_error_shrinks_with_dt():
    e_an = analytic_restitution(P.kn, P.gamma_n, 0.5)
    err_coarse = abs(_collide_disks(1e-4) - e_an)
    err_fine = abs(_collide_disks(6.25e-6) - e_an)
    # 16x smaller step: an O(dt) error shrinks ~16x; ask for at least 5x
    assert err_fine < err_coarse / 5.0
    assert err_coarse > 0.0  # dt = 1e-4 does show the discretisation (about 3e-3)


def test_restitution_independent_of_impact_speed():
    # linear model: e_n does not depend on the impact velocity
    e1 = _collide_disks(2.5e-5, v=0.3)
    e2 = _collide_disks(2.5e-5, v=3.0)
    bound = _dt_bound(P.gamma_n, 0.5, 0.06, 2.5e-5)
    assert abs(e1 - e2) <= 2 * bound


@pytest.mark.parametrize("wall", ["base", "left", "right"])
@pytest.mark.parametrize("dt", [1e-4, 2.5e-5])
def test_wall_restitution_matches_damping(wall, dt):
    e_an = analytic_restitution(P.kn, P.gamma_n, 1.0)
    e = _collide_wall(dt, wall)
    assert abs(e - e_an) <= _dt_bound(P.gamma_n, 1.0, e_an, dt)


@pytest.mark.parametrize("wall", ["base", "left", "right"])
def test_disk_from_afar_meets_the_wall(wall):
    """The wall loop visits only disks near a wall; a disk that starts 3 d away (far outside
    that list) and comes in fast, run in uneven chunks, still bounces off with the wall's
    restitution."""
    dt = 1e-4
    e = _collide_wall(dt, wall, v=2.0, gap=3.0, chunks=13)
    e_an = analytic_restitution(P.kn, P.gamma_n, 1.0)
    assert abs(e - e_an) <= _dt_bound(P.gamma_n, 1.0, e_an, dt)


def test_contact_force_caps_and_rescales_zeta():
    kn, gn, ks, gs, mu, dt = P.kn, P.gamma_n, P.ks, P.gamma_s, P.mu, 1e-4
    # static: small shear, spring below the cap
    fn, ft, z = contact_force(1e-3, 0.0, 0.0, 1e-5, dt, kn, gn, ks, gs, mu)
    assert fn == pytest.approx(kn * 1e-3)
    assert ft == pytest.approx(-ks * 1e-5)
    assert z == pytest.approx(1e-5)
    # sliding: the trial force exceeds mu |fn|; the force sits on the cap, opposing the
    # trial force, and zeta is rescaled so that -ks zeta - gs vt equals the capped force
    for vt, zeta in [(0.5, 1e-3), (-0.5, -1e-3), (0.0, 0.1), (2.0, -0.01)]:
        fn, ft, z = contact_force(1e-3, 0.0, vt, zeta, dt, kn, gn, ks, gs, mu)
        trial = -ks * (zeta + vt * dt) - gs * vt
        assert abs(trial) > mu * abs(fn)
        assert abs(ft) == pytest.approx(mu * abs(fn), rel=1e-12)
        assert np.sign(ft) == np.sign(trial)
        assert -ks * z - gs * vt == pytest.approx(ft, rel=1e-9)
    # unclipped: a fast separating contact has an attractive normal force, and the cap
    # uses |fn|
    fn, ft, _ = contact_force(1e-4, 1.0, 0.5, 0.0, dt, kn, gn, ks, gs, mu)
    assert fn == pytest.approx(kn * 1e-4 - gn * 1.0)
    assert fn < 0
    assert abs(ft) <= mu * abs(fn) * (1 + 1e-12)


def test_sliding_disk_decelerates_at_mu_g_then_rolls_at_two_thirds():
    """A disk put down on the base sliding at v0 without spin.

    While it slides, kinetic friction ``mu m g`` decelerates it, ``v = v0 - mu g t``, and
    spins it up, ``I omega' = -mu m g r`` with ``I = m r^2 / 2``, so the contact-point speed
    ``|omega| r = 2 mu g t``. Sliding stops when ``v = |omega| r``, at ``t* = v0 / (3 mu g)``,
    with ``v = 2 v0 / 3``; a disk rolling on a flat base then keeps that speed.
    """
    r, m, g, v0, dt = 0.5, 1.0, 1.0, 1.0, 1e-4
    y0 = r - m * g / P.kn  # resting overlap
    box = ga.Box(width=100.0, walls=False)
    sim = ga.Simulation.from_arrays([[5.0, y0]], [[v0, 0.0]], box=box, dt=dt,
                                    track_supports=False)
    t_star = v0 / (3 * P.mu * g)
    steps = int(round(1.5 * t_star / dt))
    t = np.empty(steps)
    vx = np.empty(steps)
    for k in range(steps):
        sim.run(1)
        fx, fy = sim.forces[0]
        # the only contact is the base: the tangential force is fx, the normal fy
        assert abs(fx) <= P.mu * abs(fy) * (1 + 1e-9) + 1e-12
        t[k] = sim.time
        vx[k] = sim.velocities[0, 0]
    sliding = (t > 0.05) & (t < 0.9 * t_star)
    slope = np.polyfit(t[sliding], vx[sliding], 1)[0]
    assert slope == pytest.approx(-P.mu * g, rel=0.01)
    assert vx[-1] == pytest.approx(2.0 / 3.0 * v0, rel=0.01)
    # rolling without slipping at the end: contact-point velocity vx + omega r ~ 0
    assert abs(sim.velocities[0, 0] + sim.omega[0] * r) < 1e-3
    # and the transition happened at t*: up to 0.9 t* it still slid, v = v0 - mu g t
    k = np.searchsorted(t, 0.9 * t_star)
    assert vx[k] == pytest.approx(v0 - P.mu * g * t[k], abs=2e-3)


@pytest.mark.parametrize("mu", [0.5, 5e-4])
def test_static_friction_holds_disk_between_walls(mu):
    """A disk squeezed between two side walls (overlap 0.005 d each) hangs on friction.

    Normal force on each wall ``N = kn * 0.005 = 500 mg``. With ``mu = 0.5`` the walls can
    hold ``2 mu N = 500 mg`` > ``mg``: static friction holds the disk, each tangential spring
    taking ``mg/2``, so the disk sinks by ``zeta = mg / (2 ks)`` and stops. With
    ``mu = 5e-4`` the cap is ``2 mu N = 0.5 mg``: the disk slides down at ``g/2``.
    """
    ov = 0.005
    width = 1.0 - 2 * ov
    params = ga.ContactParams(mu=mu)
    box = ga.Box(width=width, base=False)
    sim = ga.Simulation.from_arrays([[width / 2, 5.0]], box=box, params=params,
                                    track_supports=False)
    normal = P.kn * ov
    if 2 * mu * normal > 1.0:
        sim.run(5000)
        y_half = sim.positions[0, 1]
        sim.run(20000)
        sink = 5.0 - sim.positions[0, 1]
        assert sink == pytest.approx(1.0 / (2 * params.ks), rel=0.05)
        assert abs(sim.positions[0, 1] - y_half) < 1e-7
        assert abs(sim.velocities[0, 1]) < 1e-5
    else:
        sim.run(1000)
        v1, t1 = sim.velocities[0, 1], sim.time
        sim.run(10000)
        acc = (sim.velocities[0, 1] - v1) / (sim.time - t1)
        assert acc == pytest.approx(-(1.0 - 2 * mu * normal), rel=0.01)
