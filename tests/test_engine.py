"""The DEM engine against conservation laws and simple mechanics, and its bad-input errors.

Reduced units: lengths [d], masses [m], time [sqrt(d/g)].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import granarch as ga
from granarch.engine.simulation import TAP_W

NO_DISSIPATION = ga.ContactParams(gamma_n=0.0, gamma_s=0.0, mu=0.0)


def total_energy(sim: ga.Simulation) -> float:
    """Kinetic + rotational + potential + elastic ``kn xi^2 / 2`` of every contact [m g d]."""
    c = sim.contacts()
    kn = sim.params.kn
    elastic = 0.5 * kn * ((c["overlap"] ** 2).sum() + (c["wall_overlap"] ** 2).sum())
    potential = float((sim.masses * sim.gravity * sim.positions[:, 1]).sum())
    return sim.kinetic_energy() + potential + elastic


def angular_momentum(sim: ga.Simulation) -> float:
    """``sum m (x v_y - y v_x) + I omega`` about the origin [m d sqrt(g d)]."""
    m, x, v = sim.masses, sim.positions, sim.velocities
    inertia = 0.5 * m * sim.radii**2
    return float((m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum() + (inertia * sim.omega).sum())


def _energy_drift(dt: float) -> tuple[float, float]:
    sim = ga.random_initial(40, width=5.0, height=20.0, seed=2, params=NO_DISSIPATION, dt=dt,
                            track_supports=False)
    e0 = total_energy(sim)
    chunk = int(round(0.01 / dt))
    drift, kmax = 0.0, sim.kinetic_energy()
    for _ in range(150):
        sim.run(chunk)
        drift = max(drift, abs(total_energy(sim) - e0))
        kmax = max(kmax, sim.kinetic_energy())
    return drift, kmax


def test_energy_conserved_without_damping():
    """40 disks falling in a box with gravity, no damping, no friction, for 1.5 time units.

    Velocity Verlet is symplectic: the energy error does not drift but oscillates with the
    fast contact motion, with a relative size of order ``(omega dt)^2`` of the energy in
    motion, where ``omega = sqrt(2 kn / m)`` is the disk-disk contact frequency. We bound the
    error by ``(omega dt)^2 K_max`` (K_max the largest kinetic energy) and check the second
    order: halving dt must shrink it at least 3x (4x expected).
    """
    omega = math.sqrt(2 * NO_DISSIPATION.kn / 1.0)
    drift, kmax = _energy_drift(1e-4)
    assert drift <= (omega * 1e-4) ** 2 * kmax
    drift_half, _ = _energy_drift(5e-5)
    assert drift_half <= drift / 3.0


def _gas(params: ga.ContactParams, seed: int = 4) -> ga.Simulation:
    box = ga.Box(width=6.0, walls=False, base=False)
    return ga.random_initial(30, width=6.0, height=8.0, seed=seed, box=box, params=params,
                             gravity=0.0, velocity_std=1.0, track_supports=False)


def test_newtons_third_law_total_contact_force_is_zero():
    sim = _gas(ga.ContactParams())
    p0 = (sim.masses[:, None] * sim.velocities).sum(0)
    seen = 0
    for _ in range(200):
        sim.run(10)
        f = sim.forces
        scale = np.abs(f).max()
        seen += scale > 0
        assert np.abs(f.sum(0)).max() <= 1e-10 * max(scale, 1.0)
    assert seen > 20  # collisions did happen
    p1 = (sim.masses[:, None] * sim.velocities).sum(0)
    np.testing.assert_allclose(p1, p0, atol=1e-10)


def test_angular_momentum_conserved_without_friction():
    sim = _gas(ga.ContactParams(mu=0.0))
    l0 = angular_momentum(sim)
    sim.run(2000)
    assert abs(angular_momentum(sim) - l0) <= 1e-10 * max(1.0, abs(l0))


def test_angular_momentum_with_friction_within_torque_arm_bound():
    """With friction the torque arm of each disk is its radius, not its distance to a common
    contact point: a contact of overlap xi and tangential force f_t changes the total angular
    momentum at the rate ``-xi f_t`` (a property of the model, as in LAMMPS). So
    ``|dL| <= sum over steps and contacts of xi mu |F_n| dt`` with
    ``|F_n| <= kn xi + gamma_n |v_n|``; and friction does act (spins appear).
    """
    params = ga.ContactParams()
    sim = _gas(params)
    l0 = angular_momentum(sim)
    bound = 0.0
    for _ in range(2000):
        sim.run(1)
        c = sim.contacts()
        i, j, xi = c["i"], c["j"], c["overlap"]
        n = sim.positions[i] - sim.positions[j]
        n /= np.linalg.norm(n, axis=1)[:, None]
        vn = np.abs(((sim.velocities[i] - sim.velocities[j]) * n).sum(1))
        bound += float((xi * params.mu * (params.kn * xi + params.gamma_n * vn)).sum()) * sim.dt
    assert np.abs(sim.omega).max() > 1e-3
    assert abs(angular_momentum(sim) - l0) <= 1.5 * bound + 1e-10


def test_free_flight_without_gravity_or_walls():
    box = ga.Box(width=3.0, walls=False, base=False)
    v = np.array([[1.0, -2.0], [-0.5, 0.25]])
    x0 = np.array([[-5.0, 1.0], [8.0, -3.0]])  # outside [0, width]: no walls, no base
    sim = ga.Simulation.from_arrays(x0, v, omega=[1.0, -1.0], box=box, gravity=0.0)
    sim.run(1000)
    np.testing.assert_allclose(sim.positions, x0 + v * sim.time, atol=1e-12)
    np.testing.assert_allclose(sim.omega, [1.0, -1.0])


def test_gravity_free_fall():
    sim = ga.Simulation.from_arrays([[1.0, 50.0]], [[0.0, 1.0]], box=ga.Box(width=2.0))
    sim.run(10_000)
    t = sim.time
    # velocity Verlet is exact for a constant force
    assert sim.positions[0, 1] == pytest.approx(50.0 + t - 0.5 * t * t, abs=1e-9)
    assert sim.velocities[0, 1] == pytest.approx(1.0 - t, abs=1e-12)


def _two_frictional_collisions() -> ga.Simulation:
    # A (spinning) hits B head on; B bounces off the right wall and hits A again
    box = ga.Box(width=4.0, base=False, left_wall=False, right_wall=True)
    return ga.Simulation.from_arrays([[1.0, 5.0], [2.5, 5.0]], [[2.0, 0.0], [0.0, 0.0]],
                                     omega=[3.0, 0.0], box=box, gravity=0.0)


@pytest.mark.slow
def test_contact_history_cleared_on_separation():
    sim = _two_frictional_collisions()
    starts, ends, last_zeta = [], [], None
    in_contact = False
    for _ in range(20_000):
        sim.run(1)
        c = sim.contacts()
        if len(c["i"]):
            if not in_contact:
                starts.append((sim.step_count, int(c["since"][0]), float(c["zeta"][0])))
            last_zeta = float(c["zeta"][0])
            in_contact = True
        elif in_contact:
            ends.append((sim.step_count, last_zeta))
            in_contact = False
            st = sim.state_dict()
            assert len(st["pair_i"]) == 0
    assert len(starts) >= 2 and len(ends) >= 1
    (s1, since1, _), (s2, since2, zeta2) = starts[0], starts[1]
    assert since1 == s1 and since2 == s2  # a new contact starts its own clock
    assert s2 > ends[0][0]
    assert abs(ends[0][1]) > 0  # the first contact did build up shear
    assert zeta2 != ends[0][1]
    # the wall contact is cleared too
    st = sim.state_dict()
    touching = st["wall_since"] >= 0
    assert np.all(st["wall_zeta"][~touching] == 0.0)


def test_contact_history_survives_neighbour_list_rebuilds():
    """The same frictional collision of two disks seen with a tiny skin (the list is rebuilt
    every 0.0125 d of motion, several times during the contact, since the pair translates at
    speed 10) and a huge one (never rebuilt): same shear history."""

    def run(skin: float) -> tuple[list, int]:
        box = ga.Box(width=10.0, walls=False, base=False)
        sim = ga.Simulation.from_arrays([[0.0, 5.0], [1.0, 5.1]],
                                        [[10.5, 0.0], [9.5, 0.0]], omega=[2.0, -1.0],
                                        box=box, gravity=0.0, skin=skin,
                                        adaptive_skin=False, track_supports=False)
        r0 = sim.rebuilds
        zs = []
        for _ in range(150):
            sim.run(1)
            c = sim.contacts()
            zs.append((float(c["zeta"][0]), int(c["since"][0])) if len(c["i"]) else None)
        return zs, sim.rebuilds - r0

    z_small, n_small = run(0.025)
    z_big, n_big = run(5.0)
    assert n_big == 0
    assert n_small >= 5
    assert all(
        (a is None and b is None) or (a[1] == b[1] and a[0] == pytest.approx(b[0], rel=1e-9))
        for a, b in zip(z_small, z_big, strict=True))
    assert sum(z is not None for z in z_small) > 20
    assert any(z is not None and z[0] != 0.0 for z in z_small)


def test_moving_base_carries_resting_disk():
    """Gamma = 0.5 < 1: the base never accelerates downward faster than g, so the disk rides
    it. The half sine starts with a velocity jump ``A w = Gamma / w``: the disk gets a small
    kick, at most ``(1 + e) A w``, and lifts off by at most ``(e A w)^2 / (2 g (1 - Gamma))``
    (about 1e-3 d) before the base catches it. Everything stays far below ``A = 0.125 d``.
    """
    gamma = 0.5
    r = 0.5
    sim = ga.Simulation.from_arrays([[1.0, r - 1e-5]], box=ga.Box(width=2.0))
    sim.run(5000)
    amp = gamma / TAP_W**2
    e = sim.params.restitution(wall=True)
    gap_max = (e * (1 + e) * amp * TAP_W) ** 2 / (2 * (1 - gamma)) + 1e-4
    nsteps = int(round(math.pi / TAP_W / sim.dt))
    tap0 = sim.step_count
    worst = 0.0
    peak = 0.0
    # the lift in chunks, to watch the disk on the way (what Simulation.lift does in one call)
    for _ in range(nsteps // 50):
        sim._kernel(50, track=True, stop=False, amp=amp, tap0=tap0, tap1=tap0 + nsteps)
        base = amp * math.sin(TAP_W * (sim.step_count - tap0) * sim.dt)
        worst = max(worst, abs(sim.positions[0, 1] - (base + r)))
        peak = max(peak, sim.positions[0, 1] - r)
    assert worst <= gap_max
    assert peak == pytest.approx(amp, abs=gap_max)
    # and the public lift does the same: back at rest on the base afterwards
    sim.lift(gamma)
    sim.run(20_000)
    assert sim.positions[0, 1] == pytest.approx(r - 1.0 / sim.params.kn, abs=1e-6)
    assert (sim.left[0], sim.right[0]) == (-1, -1)


def test_settled_bed_stays_settled(small_bed):
    """A bed at rest stays at rest: positions drift < 1e-3 d over 2 more time units
    (except a disk alone on the base, which rolls on without slip: checked too).

    The protocol's rest criterion (supports unchanged for 10^4 steps) is not the same as
    positions at rest: in the fixture bed one disk still creeps ~0.1 d along its unchanged
    supports after ``settle`` returns (see ``test_supports_unchanged_while_creeping``), so
    the bed first relaxes 20 more time units.
    """
    sim = small_bed.copy()
    sim.run(200_000)
    x0 = sim.positions.copy()
    v0 = sim.velocities.copy()
    left, right = sim.left.copy(), sim.right.copy()
    sim.run(20_000)
    c = sim.contacts()
    in_network = np.zeros(sim.n, bool)
    in_network[c["i"]] = in_network[c["j"]] = True
    # the model has no rolling resistance: a disk alone on the base may roll on for ever,
    # at constant speed and without slip (v_x + omega r = 0); every other disk is at rest
    loose = ~in_network
    assert np.abs(sim.positions[in_network] - x0[in_network]).max() < 1e-3
    for i in np.flatnonzero(loose):
        assert (sim.left[i], sim.right[i]) == (-1, -1)
        assert sim.velocities[i, 0] == pytest.approx(v0[i, 0], rel=1e-3, abs=1e-9)
        assert sim.velocities[i, 0] + sim.omega[i] * sim.radii[i] == pytest.approx(0, abs=1e-7)
    np.testing.assert_array_equal(sim.left, left)
    np.testing.assert_array_equal(sim.right, right)
    assert sim.kinetic_energy() < 1e-6 * sim.n


def test_adaptive_skin_follows_the_fastest_disk():
    from granarch.engine.kernel import SKIN_K, SKIN_MIN, choose_skin

    v = np.zeros((3, 2))
    assert choose_skin(v, 0.3, True) == SKIN_MIN
    v[1] = (0.6, 0.8)  # speed 1
    assert choose_skin(v, 0.3, True) == pytest.approx(SKIN_K)
    v[2] = (0.0, -100.0)
    assert choose_skin(v, 0.3, True) == 0.3
    assert choose_skin(np.zeros((3, 2)), 0.3, False) == 0.3


def test_adaptive_skin_misses_no_contact():
    """A falling, colliding bed with the adaptive skin and with a fixed one: the same run to
    rounding (a contact missed by a too short list would change it at once)."""
    out = []
    for adapt in (True, False):
        sim = ga.random_initial(n=60, width=5.0, height=30.0, seed=4, adaptive_skin=adapt)
        sim.run(40_000)
        out.append((sim.positions.copy(), sim.rebuilds, sim.list_skin))
    np.testing.assert_allclose(out[0][0], out[1][0], atol=1e-8)
    assert out[1][2] == 0.3
    assert out[0][2] < 0.3  # the adaptive list did change its skin


def test_settled_bed_lists_few_pairs(small_bed):
    sim = small_bed.copy()
    assert sim.list_skin < 0.05
    sim.run(1000)
    assert sim.list_skin < 0.05


# ---------------------------------------------------------------- bad input


def test_dt_too_large_names_contact_time():
    with pytest.raises(ValueError, match="contact time"):
        ga.Simulation.from_arrays([[1.0, 1.0]], box=ga.Box(width=2.0), dt=1e-3)
    # the limit follows the smallest mass
    tc = ga.ContactParams().contact_time(0.01)
    with pytest.raises(ValueError, match="contact time"):
        ga.Simulation.from_arrays([[1.0, 1.0]], box=ga.Box(width=2.0), masses=[0.01],
                                  dt=tc / 10)


@pytest.mark.parametrize("kwargs, name", [
    ({"kn": -1.0}, "kn"), ({"kn": 0.0}, "kn"), ({"gamma_n": -3.0}, "gamma_n"),
    ({"mu": float("nan")}, "mu"), ({"ks": float("inf")}, "ks"), ({"gamma_s": -1.0}, "gamma_s"),
])
def test_bad_contact_params(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ga.ContactParams(**kwargs)


@pytest.mark.parametrize("kwargs, name", [
    ({"width": -1.0}, "width"), ({"width": float("nan")}, "width"),
    ({"ceiling": -5.0}, "ceiling"),
])
def test_bad_box(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ga.Box(**kwargs)


def test_bad_simulation_settings():
    box = ga.Box(width=2.0)
    for kw, name in [({"dt": -1e-4}, "dt"), ({"gravity": float("nan")}, "gravity"),
                     ({"skin": 0.0}, "skin"), ({"radii": [-0.5]}, "radii"),
                     ({"masses": [0.0]}, "masses")]:
        with pytest.raises(ValueError, match=name):
            ga.Simulation.from_arrays([[1.0, 1.0]], box=box, **kw)


def test_overlapping_initial_disks():
    with pytest.raises(ValueError, match=r"disks 0 and 1 overlap"):
        ga.Simulation.from_arrays([[1.0, 1.0], [1.5, 1.0]], box=ga.Box(width=3.0))


@pytest.mark.parametrize("pos, what", [
    ([[1.0, 0.2]], "below the base"), ([[0.2, 2.0]], "left wall"),
    ([[2.9, 2.0]], "right wall"), ([[1.0, 2e4]], "ceiling"),
])
def test_disk_outside_box(pos, what):
    with pytest.raises(ValueError, match=what):
        ga.Simulation.from_arrays(pos, box=ga.Box(width=3.0))


def test_wrong_shapes():
    box = ga.Box(width=3.0)
    with pytest.raises(ValueError, match="positions"):
        ga.Simulation.from_arrays([[1.0, 1.0, 1.0]], box=box)
    with pytest.raises(ValueError, match="velocities"):
        ga.Simulation.from_arrays([[1.0, 1.0]], velocities=[[1.0, 1.0], [0.0, 0.0]], box=box)
    with pytest.raises(ValueError, match="radii"):
        ga.Simulation.from_arrays([[1.0, 1.0]], radii=[0.5, 0.5], box=box)
    with pytest.raises(ValueError, match="omega"):
        ga.Simulation.from_arrays([[1.0, 1.0]], omega=[[0.0]], box=box)
    with pytest.raises(ValueError, match="positions"):
        ga.Simulation.from_arrays([[np.nan, 1.0]], box=box)


def test_nan_during_run_names_step_and_disk():
    # a spin of 1e308 makes the tangential damping force overflow at the base contact
    sim = ga.Simulation.from_arrays([[1.0, 1.0], [2.0, 0.5]], omega=[0.0, 1e308],
                                    box=ga.Box(width=3.0))
    with pytest.raises(ga.SimulationError, match=r"step \d+.*disk 1"):
        sim.run(100)
    assert sim.step_count < 100


def _escape() -> tuple[str, float]:
    # y = 5 + 10 t - t^2 / 2 crosses the ceiling y = 10 at t = 10 - sqrt(90) = 0.51317
    sim = ga.Simulation.from_arrays([[1.0, 1.0], [2.0, 5.0]], [[0.0, 0.0], [0.0, 10.0]],
                                    box=ga.Box(width=3.0, ceiling=10.0))
    with pytest.raises(ga.SimulationError, match="left the box") as err:
        sim.run(10_000)
    return str(err.value), (10.0 - math.sqrt(90.0)) / 1e-4


def test_escaping_disk_names_step_and_disk():
    msg, _ = _escape()
    assert "disk 1" in msg
    assert int(msg.split("step ")[1].split()[0]) > 0


def test_escape_reported_at_the_step_it_happens():
    msg, step_cross = _escape()
    step = int(msg.split("step ")[1].split()[0])
    assert abs(step - step_cross) <= 2
