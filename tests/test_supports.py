"""The support protocol (Sec. III, Fig. 1; stated in docs/supports.md) on hand-built
scenes driven through the dynamics, where the answer is known.

Disk indices in the scenes: base disks first, the moving disk(s) last.
Reduced units: lengths [d], masses [m], time [sqrt(d/g)].
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import granarch as ga
from conftest import record, transitions

H = 0.5 * math.sqrt(3.0)  # height of the top disk above two touching unit disks


def _assert_air_only_on_way_down(traj, i):
    """A disk in the air (-2, -2) may only gain a support on a step where it moves down."""
    L, R, V = traj["left"][:, i], traj["right"][:, i], traj["vel"][:, i, 1]
    for k in range(1, len(L)):
        if L[k - 1] == -2 and R[k - 1] == -2 and (L[k] != -2 or R[k] != -2):
            assert V[k] < 0, f"disk {i} gained a support at record {k} moving up"


def test_disk_dropped_on_base_case_a():
    sim = ga.Simulation.from_arrays([[1.0, 2.0]], box=ga.Box(width=2.0))
    traj = record(sim, 30_000, 10)
    seq = transitions(traj, 0)
    assert seq[1] == (-1, -1)
    assert set(seq) <= {(-2, -2), (-1, -1)}  # bounces: (a) -> air -> (a)
    assert (sim.left[0], sim.right[0]) == (-1, -1)
    _assert_air_only_on_way_down(traj, 0)


@pytest.mark.slow
def test_disk_into_notch_e_c_b():
    # two base disks held by the side walls (box 2 d wide), disk 2 dropped a little right
    # of the notch: it meets the right disk (1) first -> (c) right = 1, then the left one
    sim = ga.Simulation.from_arrays([[0.5, 0.5], [1.5, 0.5], [1.05, 0.5 + H + 0.3]],
                                    box=ga.Box(width=2.0))
    traj = record(sim, 50_000, 1)
    seq = transitions(traj, 2)
    assert seq[0] == (-2, -2)
    assert seq[1] == (-2, 1)  # (e2): the first disk below, on the right
    assert set(seq) <= {(-2, -2), (-2, 1), (0, -2), (0, 1)}
    assert (0, 1) in seq  # (c1) -> (b)
    assert (sim.left[2], sim.right[2]) == (0, 1)
    assert abs(sim.positions[2, 0] - 1.0) < 1e-3  # it sits in the notch
    _assert_air_only_on_way_down(traj, 2)


@pytest.mark.slow
def test_lost_support_b3_then_c3():
    # disk 2 rests in the notch of 0 (against the left wall) and 1; then 1 is knocked away
    sim = ga.Simulation.from_arrays([[0.5, 0.5], [1.5, 0.5], [1.0, 0.5 + H + 0.02]],
                                    box=ga.Box(width=5.0))
    sim.run(10_000)
    assert (sim.left[2], sim.right[2]) == (0, 1)
    sim.velocities[1] = [3.0, 0.0]
    traj = record(sim, 30_000, 1)
    seq = transitions(traj, 2, start=(0, 1))
    # (b3): the right support is lost, the left one is still left of and below: kept;
    # (c3): then the left one is lost too; it ends on the base
    assert seq[1] == (0, -2)
    assert seq[2] == (-2, -2)
    assert (sim.left[2], sim.right[2]) == (-1, -1)
    _assert_air_only_on_way_down(traj, 2)


@pytest.mark.slow
def test_disk_rolls_off_single_support_c3():
    sim = ga.Simulation.from_arrays([[0.5, 0.5], [0.85, 2.0]], box=ga.Box(width=5.0))
    traj = record(sim, 40_000, 1)
    seq = transitions(traj, 1)
    assert seq[1] == (0, -2)  # lands on the right shoulder of disk 0: left = 0 (e2 -> c)
    assert (-1, -1) in seq  # ... rolls off (c3) and reaches the base (a)
    assert seq.index((-1, -1)) > seq.index((0, -2))
    assert set(seq) <= {(-2, -2), (0, -2), (-1, -1)}
    assert sim.positions[1, 0] > 1.5
    _assert_air_only_on_way_down(traj, 1)


@pytest.mark.slow
def test_disk_against_side_wall_case_d():
    # disk 0 on the base against the right wall; disk 1 against the left wall lands on it
    sim = ga.Simulation.from_arrays([[1.3, 0.5], [0.5, 1.3]], box=ga.Box(width=1.8))
    traj = record(sim, 20_000, 1)
    seq = transitions(traj, 1)
    assert seq[:3] == [(-2, -2), (-2, 0), (-1, 0)]  # (e2) then (c1) with the left wall
    assert (sim.left[1], sim.right[1]) == (-1, 0)
    # the wall chord rule: the contact point with 0 is below the centre of 1
    assert (sim.positions[0, 1] + sim.positions[1, 1]) / 2 < sim.positions[1, 1]


def test_disk_on_its_way_up_is_not_counted():
    # disk 1 starts touching disk 0 from above but moving up (a bounce): case (e) skips it
    y1 = 0.5 + math.sqrt(1 - 0.3**2) - 0.005
    sim = ga.Simulation.from_arrays([[1.0, 0.5], [1.3, y1]], [[0.0, 0.0], [0.0, 1.0]],
                                    box=ga.Box(width=3.0))
    traj = record(sim, 20_000, 1)
    up = np.flatnonzero(traj["vel"][:, 1, 1] < 0)[0]  # first record moving down
    assert up > 100
    assert np.all(traj["left"][:up, 1] == -2) and np.all(traj["right"][:up, 1] == -2)
    # but once it comes down onto disk 0 it is counted
    assert (traj["left"][up:, 1] == 0).any()
    _assert_air_only_on_way_down(traj, 1)


def test_two_disks_lean_on_each_other_mutually_stable():
    # a bridge of two disks over the gap between two base disks held by the side walls:
    # 2 rests on 0 and leans on 3, 3 rests on 1 and leans on 2
    sim = ga.Simulation.from_arrays([[0.5, 0.5], [3.1, 0.5], [1.3, 1.15], [2.3, 1.15]],
                                    box=ga.Box(width=3.6))
    sim.settle(max_time=20.0)
    assert (sim.left[2], sim.right[2]) == (0, 3)
    assert (sim.left[3], sim.right[3]) == (2, 1)
    labels = ga.arch_labels(sim.left, sim.right)
    assert labels[0] == labels[1] == 0
    assert labels[2] == labels[3] != 0
    assert ga.size_distribution(labels)[1] == 1  # one arch of size 2


def test_tracking_off_leaves_supports_undefined():
    sim = ga.Simulation.from_arrays([[1.0, 2.0]], box=ga.Box(width=2.0), track_supports=False)
    sim.run(20_000)
    assert (sim.left[0], sim.right[0]) == (-2, -2)
