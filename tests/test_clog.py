"""The clogging arch and its shape, on hand-built arches worked out on paper. Reduced units:
lengths [d], angles [deg]."""

from __future__ import annotations

import math

import numpy as np
import pytest

import granarch as ga
from granarch.analysis.clog import arch_shape, blocking_arch, clogging_arch, vertex_angles
from scenes import outlet_arch


def _box(outlet, width=10.0) -> ga.Box:
    """The silo of side walls ``width`` [d] apart with the outlet ``(a, b)`` [d]."""
    a, b = outlet
    return ga.Box(width=width, outlet_width=b - a, outlet_x=0.5 * (a + b))


def test_three_disk_arch_over_an_outlet_is_the_clogging_arch():
    """The scene of ``scenes.outlet_arch``: L rests on the corner a and M, M on L and R, R on
    M and the corner b, plus a disk on the base left of the outlet (in no arch). Shape by
    hand: span 6.25 - 0.3 - (3.75 + 0.3) = 1.9; the ends at equal height, so the height is
    y_M - y_L = sqrt(0.999^2 - 0.95^2) = 0.309032; aspect ratio 0.309032 / 0.95 = 0.325297;
    the angle at M between L - M = (-0.95, -0.309032) and R - M = (0.95, -0.309032) is
    2 atan(0.95 / 0.309032) = 143.961 deg; no defect."""
    sc = outlet_arch()
    chain = clogging_arch(sc.pos, sc.radii, sc.left, sc.right, _box(sc.outlet))
    assert chain.tolist() == [sc.L, sc.M, sc.R]
    sh = arch_shape(sc.pos, chain)
    dy = math.sqrt(0.999**2 - 0.95**2)
    assert sh.size == 3 and math.isclose(sh.span, 1.9, rel_tol=1e-12)
    assert math.isclose(sh.height, dy, rel_tol=1e-12)
    assert math.isclose(sh.aspect_ratio, dy / 0.95, rel_tol=1e-12)
    assert np.allclose(sh.angles, [2 * math.degrees(math.atan2(0.95, dy))], rtol=1e-12)
    assert math.isclose(sh.max_angle, 143.961, abs_tol=1e-3)
    assert sh.n_defects == 0


def test_an_arch_that_does_not_span_the_outlet_is_not_the_clog():
    """The same arch with its right end's wall support (-1) too far from the corner b to be
    it does not span the outlet; nor does one whose right end rests on a disk that is not on
    the base, or on a disk on the base but on the wrong side of the outlet."""
    sc = outlet_arch()
    far = sc.pos.copy()
    far[sc.R] += (0.6, 0.0)  # 0.5 + 0.6 - 0.3 from the corner: no contact
    assert clogging_arch(far, sc.radii, sc.left, sc.right, _box(sc.outlet)).size == 0
    left, right = sc.left.copy(), sc.right.copy()
    right[sc.R] = sc.B  # rests on disk B, which is itself not on the base
    left[sc.B], right[sc.B] = -2, -2
    assert clogging_arch(sc.pos, sc.radii, left, right, _box(sc.outlet)).size == 0
    right[sc.B] = left[sc.B] = -1  # B on the base, but left of the outlet
    assert clogging_arch(sc.pos, sc.radii, left, right, _box(sc.outlet)).size == 0


def test_vertex_angles_roof_straight_defect():
    """A roof corner is 90 deg, a straight line 180, a sag 270 (a defect)."""
    roof = [[0, 0], [1, 1], [2, 0]]
    line = [[0, 0], [1, 0], [2, 0]]
    sag = [[0, 1], [1, 0], [2, 1]]
    assert np.allclose(vertex_angles(roof), [90.0])
    assert np.allclose(vertex_angles(line), [180.0])
    assert np.allclose(vertex_angles(sag), [270.0])
    sh = arch_shape(np.array([[0, 0], [1, 1], [2, 1.5], [3, 1], [4, 2], [5, 0]], float),
                    [0, 1, 2, 3, 4, 5])
    assert sh.defects.tolist() == [3] and sh.max_angle > 180.0
    assert math.isclose(sh.height, 2.0) and math.isclose(sh.aspect_ratio, 0.8)


def test_two_disk_arch_has_no_angles():
    sh = arch_shape(np.array([[0.0, 0.0], [0.9, 0.3]]), [0, 1])
    assert sh.angles.size == 0 and math.isnan(sh.max_angle) and sh.n_defects == 0
    assert math.isclose(sh.height, 0.0, abs_tol=1e-15)


def test_a_box_without_an_outlet_is_named():
    sc = outlet_arch()
    with pytest.raises(ValueError, match="outlet"):
        clogging_arch(sc.pos, sc.radii, sc.left, sc.right, ga.Box(width=10.0))
    with pytest.raises(ValueError, match="outlet"):
        blocking_arch(sc.pos, sc.radii, ga.Box(width=10.0))
    with pytest.raises(TypeError, match="Box"):
        blocking_arch(sc.pos, sc.radii, sc.outlet)


def test_bad_chain_is_named():
    with pytest.raises(ValueError, match="chain"):
        arch_shape(np.zeros((3, 2)), [0])
    with pytest.raises(ValueError, match="chain"):
        arch_shape(np.zeros((3, 2)), [0, 5])


# ---------------------------------------------------------------- the blocking chain
def test_the_blocking_chain_of_the_three_disk_arch():
    """The walk from the disk touching the left part of the base closest to the corner a
    (L on the corner; B at x = 1 is farther) turns counter-clockwise to M, then to R, which
    touches the corner b: the chain is L, M, R, the support rules' arch."""
    sc = outlet_arch()
    chain = blocking_arch(sc.pos, sc.radii, _box(sc.outlet, sc.width))
    assert chain.tolist() == [sc.L, sc.M, sc.R]


def _sagging_chain():
    """Five unit disks over an outlet: E1 on the corner a = 2 at (2.3, 0.398749), 0.499
    from it; P1 0.999 from E1 at 45 deg; C 0.999 from P1 at -20 deg (it hangs below P1);
    P3 and E2 the mirror images of P1 and E1 about x = x_C, the corner b = x_E2 + 0.3."""
    u = 0.999 / math.sqrt(2.0)
    e1 = np.array([2.3, math.sqrt(0.499**2 - 0.3**2)])
    p1 = e1 + [u, u]
    c = p1 + 0.999 * np.array([math.cos(math.radians(-20)), math.sin(math.radians(-20))])
    p3 = np.array([2 * c[0] - p1[0], p1[1]])
    e2 = np.array([2 * c[0] - e1[0], e1[1]])
    return np.array([e1, p1, c, p3, e2]), np.full(5, 0.5), (2.0, e2[0] + 0.3)


def test_a_defect_hangs_in_the_blocking_chain_but_fails_the_chord_test():
    """C hangs below its two neighbours: its vertex angle is 360 - 2 x 70 = 220° (a defect),
    its centre below the chord of its contacts, so no support rule can hold it; the chain
    still closes the outlet, and the shape counts the defect."""
    pos, rad, outlet = _sagging_chain()
    chain = blocking_arch(pos, rad, _box(outlet, 8.0))
    assert chain.tolist() == [0, 1, 2, 3, 4]
    sh = arch_shape(pos, chain)
    assert sh.n_defects == 1 and sh.defects.tolist() == [2]
    assert math.isclose(sh.max_angle, 220.0, abs_tol=1e-9)
    # the centre of C is below the chord through its contact points (midpoints)
    c1, c3 = (pos[1] + pos[2]) / 2, (pos[3] + pos[2]) / 2
    assert pos[2, 1] < 0.5 * (c1[1] + c3[1])


def test_an_open_outlet_and_a_bridging_disk():
    """Two disks on the base on either side of an outlet [2, 4]: nothing closes it. One
    disk of 1 d over an outlet of 0.8 d touches both corners: a chain of one disk. A disk
    hanging from the three-disk arch (touching only M) is walked around and left out."""
    pos = np.array([[1.0, 0.499], [5.0, 0.499]])
    assert blocking_arch(pos, np.full(2, 0.5), _box((2.0, 4.0), 6.0)).size == 0
    one = np.array([[5.0, math.sqrt(0.499**2 - 0.4**2)]])
    assert blocking_arch(one, [0.5], _box((4.6, 5.4))).tolist() == [0]
    sc = outlet_arch()
    hang = np.vstack([sc.pos, sc.pos[sc.M] + [0.0, -0.999]])
    hang[sc.B] = [0.2, 0.499]  # keep B out of the way
    chain = blocking_arch(hang, np.full(5, 0.5), _box(sc.outlet, sc.width))
    assert chain.tolist() == [sc.L, sc.M, sc.R]


def test_the_base_segments_and_contacts_of_the_scene():
    """engine.geometry, which the clogging arch uses: B rests on the flat part of the left
    segment (contact point below its centre), L on the corner a, R on the corner b; M
    touches no segment; the contacts are L-M and M-R. A disk below the base near a corner
    overlaps the segment but does not touch it from above."""
    from granarch.engine.geometry import base_segment_contacts, base_segments, contact_neighbours

    sc = outlet_arch()
    box = _box(sc.outlet)
    assert base_segments(box) == ((0.0, 3.75), (6.25, 10.0))
    touch, x = base_segment_contacts(sc.pos, sc.radii, box)
    assert touch.tolist() == [[True, False], [True, False], [False, False], [False, True]]
    assert x[sc.B, 0] == 1.0 and x[sc.L, 0] == 3.75 and x[sc.R, 1] == 6.25
    assert contact_neighbours(sc.pos, sc.radii) == [[], [sc.M], [sc.L, sc.R], [sc.M]]
    below = base_segment_contacts(np.array([[3.5, -0.2]]), [0.5], box)[0]
    assert not below.any()
    with pytest.raises(ValueError, match="outlet"):
        base_segments(ga.Box(width=10.0))
