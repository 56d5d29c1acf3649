"""The clogging arch and its shape, on hand-built arches worked out on paper. Reduced units:
lengths [d], angles [deg]."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granarch.analysis.clog import arch_shape, clogging_arch, vertex_angles
from scenes import outlet_arch


def test_three_disk_arch_over_an_outlet_is_the_clogging_arch():
    """The scene of ``scenes.outlet_arch``: L rests on the corner a and M, M on L and R, R on
    M and the corner b, plus a disk on the base left of the outlet (in no arch). Shape by
    hand: span 6.25 - 0.3 - (3.75 + 0.3) = 1.9; the ends at equal height, so the height is
    y_M - y_L = sqrt(0.999^2 - 0.95^2) = 0.309032; aspect ratio 0.309032 / 0.95 = 0.325297;
    the angle at M between L - M = (-0.95, -0.309032) and R - M = (0.95, -0.309032) is
    2 atan(0.95 / 0.309032) = 143.961 deg; no defect."""
    sc = outlet_arch()
    chain = clogging_arch(sc.pos, sc.radii, sc.left, sc.right, sc.outlet)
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
    assert clogging_arch(far, sc.radii, sc.left, sc.right, sc.outlet).size == 0
    left, right = sc.left.copy(), sc.right.copy()
    right[sc.R] = sc.B  # rests on disk B, which is itself not on the base
    left[sc.B], right[sc.B] = -2, -2
    assert clogging_arch(sc.pos, sc.radii, left, right, sc.outlet).size == 0
    right[sc.B] = left[sc.B] = -1  # B on the base, but left of the outlet
    assert clogging_arch(sc.pos, sc.radii, left, right, sc.outlet).size == 0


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


@pytest.mark.parametrize("outlet", [(2.0, 1.0), (1.0,), "ab"])
def test_bad_outlet_is_named(outlet):
    sc = outlet_arch()
    with pytest.raises(ValueError, match="outlet"):
        clogging_arch(sc.pos, sc.radii, sc.left, sc.right, outlet)


def test_bad_chain_is_named():
    with pytest.raises(ValueError, match="chain"):
        arch_shape(np.zeros((3, 2)), [0])
    with pytest.raises(ValueError, match="chain"):
        arch_shape(np.zeros((3, 2)), [0, 5])
