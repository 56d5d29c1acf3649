"""The support rules at an outlet: a corner below a disk's centre is a wall support on its
side, at the corner point. Hand-built scenes (``scenes.outlet_arch``), driven by the time
loop; reduced units (lengths [d], time [sqrt(d/g)])."""

from __future__ import annotations

import math

import numpy as np

import granarch as ga
from scenes import outlet_arch


def _arch_sim(sc, **kw):
    box = ga.Box(width=sc.width, outlet_width=sc.outlet_width)
    assert box.outlet_edges == sc.outlet
    return ga.Simulation.from_arrays(sc.pos, box=box, gravity=0.0, **kw)


def test_three_disk_arch_over_an_outlet_of_2_5_d_is_kept_by_the_rules():
    """Outlet [3.75, 6.25]. L = (4.05, 0.398749) touches the corner a (distance 0.499) and M
    = (5, 0.707781) (distance 0.999); R mirrors L.

    L, case (d) with the corner on the left: the chord from the corner (3.75, 0) to the
    contact point with M, the midpoint (4.525, 0.553265), is at x = 4.05 at height
    0.553265 * 0.30 / 0.775 = 0.214167 < 0.398749: stable, (d1) keeps (corner a, M).
    (With a side wall's point, at the centre's height, the chord would rise to 0.553 >
    0.399: unstable; the corner point is what makes it an arch.)
    M, case (b): contact points (4.525, 0.553265) and (5.475, 0.553265), the chord at x = 5
    is 0.553265 < 0.707781: (b1) keeps (L, R). R mirrors L. B on the flat base: (a1).
    One step (no gravity, tiny overlaps) changes nothing."""
    sc = outlet_arch()
    sim = _arch_sim(sc)
    xl, yl = sc.pos[sc.L]
    px, py = (sc.pos[sc.L] + sc.pos[sc.M]) / 2
    chord = py * (xl - sc.outlet[0]) / (px - sc.outlet[0])
    assert math.isclose(chord, 0.214167, abs_tol=1e-6) and chord < yl < py
    sim.left[:], sim.right[:] = sc.left, sc.right
    sim.run(1)
    assert sim.left.tolist() == sc.left.tolist() and sim.right.tolist() == sc.right.tolist()
    labels = ga.arch_labels(sim.left, sim.right)
    assert labels.tolist() == [0, 1, 1, 1]


def test_the_c1_search_finds_the_corner():
    """L with M as its only (right) support, case (c): (c1) looks on the left for a second
    support passing the chord test with M, and the corner a is one (the chord above);
    mirrored for R with M on its left."""
    sc = outlet_arch()
    sim = _arch_sim(sc)
    left, right = sc.left.copy(), sc.right.copy()
    left[sc.L] = -2
    right[sc.R] = -2
    sim.left[:], sim.right[:] = left, right
    sim.run(1)
    assert (sim.left[sc.L], sim.right[sc.L]) == (-1, sc.M)
    assert (sim.left[sc.R], sim.right[sc.R]) == (sc.M, -1)


def test_a_segment_touched_from_below_is_no_support():
    """A disk under the left segment (fallen through, drifted under the floor) touches it
    from below: that is not the base, and no side support; moving down it stays in the
    air, (-2, -2)."""
    box = ga.Box(width=10.0, outlet_width=2.5)
    sim = ga.Simulation.from_arrays([[3.6, -0.495]], [[0.0, -0.1]], box=box, gravity=0.0)
    assert sim._wall_since[0, 0] >= 0
    sim.run(50)
    assert (sim.left[0], sim.right[0]) == (-2, -2)


def test_disk_on_a_corner_alone_is_not_supported_and_falls_through():
    """A disk dropped onto the corner a of an outlet of 2.5 d, 0.2 d inside the outlet: the
    corner is never a first support ((e) leaves it in the air), the contact pushes it along
    the line from the corner, into the outlet, and it falls through."""
    box = ga.Box(width=10.0, outlet_width=2.5)
    a = box.outlet_edges[0]
    sim = ga.Simulation.from_arrays([[a + 0.2, 1.0]], box=box)
    touched = False
    for _ in range(100):  # 5 time units
        sim.run(500)
        touched = touched or sim._wall_since[0, 0] >= 0
        assert (sim.left[0], sim.right[0]) == (-2, -2)
    assert touched and sim.positions[0, 1] < -2.0 and sim.positions[0, 0] > a + 0.2


def test_disk_on_the_flat_base_beside_the_outlet_is_on_the_base():
    """A disk dropped on the right segment, 0.3 d right of the corner b: it lands on the flat
    part ((e1): left = right = -1) and its contact is held in column 3."""
    box = ga.Box(width=10.0, outlet_width=2.5)
    b = box.outlet_edges[1]
    sim = ga.Simulation.from_arrays([[b + 0.3, 1.0]], box=box)
    sim.run(20_000)
    assert (sim.left[0], sim.right[0]) == (-1, -1)
    assert sim._wall_since[0].tolist()[:3] == [-1, -1, -1] and sim._wall_since[0, 3] >= 0
    assert np.isclose(sim.positions[0, 1], 0.5 - 1.0 / 1.0e5, atol=1e-6)
