"""The threaded force loop computes the same physics as the serial one."""

import numpy as np

import granarch as ga


def _bed(n=600, width=30.0, seed=4):
    sim = ga.random_initial(n, width, 40.0, seed, velocity_std=0.5)
    sim.run(3000)  # disks collide, walls and base in use
    return sim


def test_two_threads_match_one_thread():
    a = _bed()
    b = a.copy()
    b.threads = 2
    a.run(2000)
    b.run(2000)
    # the same forces up to the order of floating-point sums: trajectories agree closely
    assert np.abs(a.positions - b.positions).max() < 1e-8
    assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)


def test_two_threads_are_deterministic():
    a = _bed()
    a.threads = 2
    b = a.copy()
    b.threads = 2
    a.run(1500)
    b.run(1500)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.omega, b.omega)
