"""The silo protocol: opening the outlet, disks that leave (re-inserted or removed), the clog
rule and the avalanche record. Reduced units: lengths [d], time [sqrt(d/g)]."""

from __future__ import annotations

import numpy as np
import pytest

import granarch as ga
from granarch.protocol.silo import Silo, open_outlet


def _bed(pos, width=10.0, **kw):
    kw.setdefault("settle_window", 2000)
    return ga.Simulation.from_arrays(np.asarray(pos, float), box=ga.Box(width=width), **kw)


def test_open_outlet_moves_the_base_history_to_the_segments():
    """Three disks resting on a closed base 10 d wide; an outlet [4, 6] opens under the
    middle one: the left disk keeps its base contact in column 0, the right one's moves to
    column 3 (the right segment), the middle one's lid contact is gone and it falls."""
    sim = _bed([[1.0, 0.5], [5.0, 0.5], [9.0, 0.5]])
    sim.run(200)
    since = sim._wall_since[:, 0].copy()
    assert np.all(since >= 0)
    opened = open_outlet(sim, 2.0)
    assert opened.box.outlet_edges == (4.0, 6.0)
    assert opened._wall_since[:, [0, 3]].tolist() == [[since[0], -1], [-1, -1], [-1, since[2]]]
    assert opened.forces[1, 1] == 0.0  # nothing holds the middle disk up any more
    assert opened.stable_steps == 0
    opened.run(20_000)
    assert opened.positions[1, 1] < -1.0 and opened.positions[0, 1] > 0.4


@pytest.mark.parametrize("kwargs, name", [
    ({"exit_depth": -1.0}, "exit_depth"), ({"clog_time": 0.0}, "clog_time"),
    ({"chunk": 0}, "chunk"), ({"insert_band": "x"}, "insert_band"), ({"seed": -2}, "seed"),
    ({"reinsert": 1}, "reinsert"),
])
def test_bad_silo_arguments_are_named(kwargs, name):
    sim = open_outlet(_bed([[1.0, 0.5]]), 2.0)
    with pytest.raises((ValueError, TypeError), match=name):
        Silo(sim, **kwargs)


def test_silo_needs_an_outlet_and_tracking():
    with pytest.raises(ValueError, match="no outlet"):
        Silo(_bed([[1.0, 0.5]]))
    with pytest.raises(ValueError, match="track"):
        Silo(open_outlet(_bed([[1.0, 0.5]], track_supports=False), 2.0))
    with pytest.raises(ValueError, match="already has an outlet"):
        open_outlet(open_outlet(_bed([[1.0, 0.5]]), 2.0), 1.0)


def test_a_disk_across_a_narrow_outlet_is_a_clog_of_size_zero():
    """Outlet 0.8 d under a disk of 1 d: it cannot leave; once its supports have been
    unchanged for the window and T_c has passed with no exit, the flow has clogged, with an
    avalanche of no disk."""
    sim = open_outlet(_bed([[5.0, 0.5]]), 0.8)
    silo = Silo(sim, clog_time=0.5, chunk=500)
    av = silo.run(max_time=20.0)
    assert av.clogged and av.size == 0 and av.duration == 0.0
    assert av.end - av.start >= 0.5
    assert silo.sim.stable_steps >= silo.sim.settle_window


def test_removed_disk_is_counted_and_the_rest_clogs():
    """A disk over an outlet of 1.5 d falls through and is removed; the one on the base
    stays: an avalanche of one disk, then the clog. Free fall from 0.5 d above the base to
    the centre from 1 d above the base to exit_depth = 1 d below it takes sqrt(2 * 2) = 2,
    found at the end of the chunk (0.05 time units) that contains it."""
    sim = open_outlet(_bed([[1.0, 0.5], [5.0, 1.0]]), 1.5)
    silo = Silo(sim, reinsert=False, exit_depth=1.0, clog_time=0.5, chunk=500)
    av = silo.run(max_time=20.0)
    assert av.clogged and av.size == 1 and silo.exits == 1 and silo.sim.n == 1
    assert 2.0 <= av.duration <= 2.0 + 0.05 + 1e-9
    assert silo.sim.positions[0, 0] == 1.0


def test_reinserted_disk_comes_back_at_rest_above_the_bed():
    """With re-insertion the falling disk is put back above the highest disk at rest, so the
    load is constant and the flow never stops (no clog within the time allowed)."""
    sim = open_outlet(_bed([[1.0, 0.5], [5.0, 1.0]]), 1.5)
    silo = Silo(sim, exit_depth=1.0, clog_time=0.5, chunk=500, seed=4)
    av = silo.run(max_time=2.1)  # the first exit, at t = 2 (the chunk ending at 2.05)
    assert av.size == 1 and not av.clogged and silo.sim.n == 2
    x, y = silo.sim.positions[1]
    # put back in the band [top + r, top + r + 2] above the top of disk 0 (y = 1), and it
    # has fallen for at most 0.05 since
    assert 1.5 - 0.01 <= y <= 3.5 and 0.5 <= x <= 9.5
    assert silo.sim.left[1] == -2 and silo.sim.right[1] == -2


def test_discharge_is_reproducible_bit_for_bit():
    """A filled silo discharged twice from the same state with the same seed: the same
    avalanche and the same positions, bit for bit; another seed re-inserts elsewhere."""
    base = Silo.fill(24, 4.0, 1.6, seed=2, sim_kwargs={"settle_window": 2000}, clog_time=1.0,
                     chunk=500)
    runs = []
    for seed in (7, 7, 8):
        silo = Silo(base.sim.copy(), clog_time=1.0, chunk=500, seed=seed)
        runs.append((silo.run(max_time=6.0), silo.sim.positions.copy(), silo.exits))
    (a1, p1, e1), (a2, p2, e2), (a3, p3, _) = runs
    assert e1 > 0 and a1 == a2 and np.array_equal(p1, p2)
    assert not np.array_equal(p1, p3)
    assert base.sim.box.has_outlet and base.sim.n == 24


def test_reinsertion_band_ignores_disks_still_falling():
    """Disk 0 rests on the base, disk 1 was re-inserted earlier and still falls high above
    (touching nothing), disk 2 has left through the outlet: disk 2 goes back in the band
    above the bed (disk 0, top at y = 1), not above the falling disk 1 (else each
    re-insertion goes above the last and the band climbs without end)."""
    box = ga.Box(width=10.0, outlet_width=1.5)
    sim = ga.Simulation.from_arrays(np.array([[1.0, 0.5], [8.0, 50.0], [5.0, -5.0]]), box=box,
                                    settle_window=2000)
    sim.run(200)
    silo = Silo(sim, exit_depth=1.0, seed=4)
    assert silo._left_silo().tolist() == [2]
    new = silo._free_positions(np.array([2]))
    top = sim.positions[0, 1] + 0.5
    assert top + 0.5 <= new[0, 1] <= top + 0.5 + silo.insert_band


def test_a_full_band_sends_the_disk_to_the_band_above():
    """The band above the bed is full of disks still falling (a fast discharge): the next
    disk goes in the lowest band with room, not nowhere and not ever higher."""
    box = ga.Box(width=10.0, outlet_width=1.5)
    far = [[0.5 + (k % 10), 40.0 + 2 * (k // 10)] for k in range(20)]
    pos = np.array([[1.0, 0.5], *far, [5.0, -5.0]])
    sim = ga.Simulation.from_arrays(pos, box=box, settle_window=2000)
    sim.run(200)  # disk 0 rests on the base: the bed, its top at y = 1
    grid = [[0.5 + (k % 10), 2.0 + (k // 10)] for k in range(20)]  # rows at y = 2 and 3
    sim.place(np.arange(1, 21), grid)  # falling disks: they touch nothing
    silo = Silo(sim, exit_depth=1.0, seed=4, insert_band=2.0)
    top = sim.positions[0, 1] + 0.5
    new = silo._free_positions(np.array([21]))
    # the first band (centres top + 0.5 .. top + 2.5) has no room; the second has
    assert top + 0.5 + 2.0 <= new[0, 1] <= top + 0.5 + 4.0
    d = np.hypot(*(sim.positions[:21] - new[0]).T)
    assert d.min() >= 1.0 - 1e-12  # no overlap
