"""The threaded force loop computes the same physics as the serial one."""

import numpy as np
import pytest

import granarch as ga


def _bed(n=600, width=30.0, seed=4):
    sim = ga.random_initial(n, width, 40.0, seed, velocity_std=0.5)
    sim.run(3000)  # disks collide, walls and base in use
    return sim


def _same_run_on_two_threads(a: ga.Simulation, steps: int = 2000) -> None:
    b = a.copy()
    b.threads = 2
    a.run(steps)
    b.run(steps)
    # the same forces up to the order of floating-point sums: trajectories agree closely
    assert np.abs(a.positions - b.positions).max() < 1e-8
    assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)


def test_two_threads_match_one_thread():
    _same_run_on_two_threads(_bed())


@pytest.mark.slow
def test_blocked_serial_pass_matches_two_threads():
    """More disks than one block of the one-thread force pass (its support rules run block
    by block): the same run as the two-thread path, whose rules run after the whole pass."""
    from granarch.engine.kernel import SERIAL_BLOCK

    a = ga.random_initial(2 * SERIAL_BLOCK + 500, 130.0, 30.0, 4, velocity_std=0.5)
    a.run(20_000)  # the lowest layers land
    _same_run_on_two_threads(a)
    assert (a.left != -2).sum() > 200  # the protocol did assign supports


def test_two_threads_are_deterministic():
    a = _bed()
    a.threads = 2
    b = a.copy()
    b.threads = 2
    a.run(1500)
    b.run(1500)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.omega, b.omega)


def test_renumbered_bed_is_the_same_bed():
    a = _bed(n=300, width=15.0)
    order = np.random.default_rng(1).permutation(a.n)
    b = a.renumbered(order)
    inv = np.empty_like(order)
    inv[order] = np.arange(a.n)
    # supports map through the permutation (walls and undefined stay as they are)
    for x, y in ((a.left, b.left), (a.right, b.right)):
        mapped = np.where(y >= 0, order[np.maximum(y, 0)], y)
        np.testing.assert_array_equal(mapped, x[order])
    ca, cb = a.contacts(), b.contacts()
    pa = {(i, j): z for i, j, z in zip(ca["i"], ca["j"], ca["zeta"], strict=True)}
    pb = {tuple(sorted((int(order[i]), int(order[j])))): z
          for i, j, z in zip(cb["i"], cb["j"], cb["zeta"], strict=True)}
    assert pa.keys() == pb.keys() and all(pa[k] == pb[k] for k in pa)  # history kept
    a.run(1500)
    b.run(1500)
    # the same dynamics up to the order of floating-point sums
    assert np.abs(a.positions[order] - b.positions).max() < 1e-8


def test_spatial_order_keeps_neighbours_close():
    from granarch.engine.simulation import spatial_order

    a = _bed(n=600, width=60.0)
    b = a.renumbered()
    assert np.array_equal(np.sort(spatial_order(a.positions)), np.arange(a.n))
    c = b.contacts()
    gap_b = np.median(np.abs(c["i"] - c["j"]))
    ca = a.contacts()
    assert gap_b < 0.25 * np.median(np.abs(ca["i"] - ca["j"]))
    import pytest

    with pytest.raises(ValueError, match="permutation"):
        a.renumbered(np.zeros(a.n, int))
