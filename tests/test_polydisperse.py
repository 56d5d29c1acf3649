"""Unequal disks: masses follow the area, the contact law uses the reduced mass."""

import math

import numpy as np

import granarch as ga
from scenes import two_disk_collision


def _collide(r1, r2, v=1.0, dt=2e-5):
    sim = two_disk_collision(v, (r1, r2), gap=0.05, centre=(0.5 * (r1 + r2 + 0.05), 0.0),
                             box=ga.Box(walls=False, base=False), dt=dt)
    p0 = (sim.masses[:, None] * sim.velocities).sum(0)
    sim.run(int(0.2 / dt))
    assert len(sim.contacts()["i"]) == 0, "the disks must have separated"
    e = -(sim.velocities[1, 0] - sim.velocities[0, 0]) / (-v - v)
    p1 = (sim.masses[:, None] * sim.velocities).sum(0)
    return sim, e, p0, p1


def test_masses_follow_area_and_inertia_is_a_disks():
    sim, _, _, _ = _collide(0.5, 0.3)
    assert np.allclose(sim.masses, [1.0, 0.36])  # (2 r)^2 in units of the d = 1 disk's mass
    assert np.allclose(sim._inv_inertia, 1.0 / (0.5 * sim.masses * sim.radii**2))


def test_unequal_disks_restitution_uses_reduced_mass():
    r1, r2 = 0.5, 0.3
    _, e, p0, p1 = _collide(r1, r2)
    m1, m2 = (2 * r1) ** 2, (2 * r2) ** 2
    meff = m1 * m2 / (m1 + m2)
    p = ga.ContactParams()
    beta = p.gamma_n / (2 * meff)
    omega = math.sqrt(p.kn / meff - beta**2)
    e_theory = math.exp(-beta * math.pi / omega)
    # a lighter pair is damped harder than two unit disks (0.058): the reduced mass matters
    assert e_theory < p.restitution(1.0)
    assert abs(e - e_theory) < 0.01
    assert np.allclose(p0, p1, atol=1e-10)  # momentum conserved


def test_time_step_rule_uses_the_smallest_mass():
    box = ga.Box(walls=False, base=False)
    p = ga.ContactParams()
    small = 0.05  # radius: mass 0.01
    tc = min(p.contact_time(0.01), p.contact_time(0.01, wall=True))
    try:
        ga.Simulation.from_arrays([[0, 0], [3, 0]], radii=[0.5, small], box=box,
                                  dt=tc / 10)
    except ValueError as err:
        assert "smallest mass" in str(err)
    else:
        raise AssertionError("dt above 1/20 of the light disk's contact time was accepted")


def test_polydisperse_bed_deposits_with_valid_supports():
    rng = np.random.default_rng(5)
    radii = rng.uniform(0.4, 0.6, 60)
    sim = ga.random_initial(60, 6.0, 40.0, seed=5, radii=radii, dt=5e-5)
    rep = sim.settle(300)
    assert rep.steps > 0
    c = sim.contacts()
    pairs = set(zip(c["i"].tolist(), c["j"].tolist(), strict=True))
    for i in range(sim.n):
        for s in (sim.left[i], sim.right[i]):
            if s >= 0:  # every disk support is a real contact
                assert (min(i, s), max(i, s)) in pairs
    # most disks end on two supports; the rest are held by friction (see docs/supports.md)
    assert len(rep.unsupported) < 0.25 * sim.n
    stats = ga.structure(sim)
    assert 0.6 < stats["phi_bulk"] < 0.92
