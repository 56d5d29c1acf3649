"""The base with an outlet: the box's new fields, the contact with the two base segments and
their corners, and disks falling through. Hand calculations in each docstring; reduced
units (lengths [d], masses [m], forces [mg], time [sqrt(d/g)])."""

from __future__ import annotations

import math

import numpy as np
import pytest

import granarch as ga
from granarch.engine.geometry import wall_contacts, wall_overlaps
from granarch.engine.params import ParameterError

KN = 1.0e5


def _sim(pos, box, vel=None, **kw):
    return ga.Simulation.from_arrays(np.atleast_2d(pos), vel, box=box, **kw)


# ---------------------------------------------------------------- the box


def test_box_outlet_geometry_and_slots():
    box = ga.Box(width=10.0, outlet_width=2.5)
    assert box.has_outlet and box.outlet_edges == (3.75, 6.25) and box.wall_slots == 4
    off = ga.Box(width=10.0, outlet_width=2.0, outlet_x=3.0)
    assert off.outlet_edges == (2.0, 4.0)
    closed = ga.Box(width=10.0)
    assert not closed.has_outlet and closed.wall_slots == 3
    # a closed box's dict is today's (archives unchanged), an open one round-trips
    assert "outlet_width" not in closed.to_dict() and "outlet_x" not in closed.to_dict()
    assert ga.Box(**box.to_dict()) == box and ga.Box(**closed.to_dict()) == closed


@pytest.mark.parametrize("kwargs, name", [
    ({"outlet_width": -1.0}, "outlet_width"),
    ({"outlet_width": "wide"}, "outlet_width"),
    ({"outlet_width": 10.0}, "outlet_width"),  # no base left on either side
    ({"outlet_width": 2.0, "outlet_x": 0.5}, "outlet_width"),  # past the left wall
    ({"outlet_x": 11.0}, "outlet_x"),
    ({"outlet_width": 2.0, "base": False}, "outlet_width"),
])
def test_bad_outlet_names_the_field(kwargs, name):
    with pytest.raises(ParameterError, match=rf"Box\.{name}"):
        ga.Box(width=10.0, **kwargs)


def test_closed_box_simulation_keeps_three_slots():
    sim = _sim([[2.0, 0.5]], ga.Box(width=4.0))
    assert sim.state_dict()["wall_zeta"].shape == (1, 3)
    assert sim.state_dict()["box"] == {k: v for k, v in ga.Box(width=4.0).to_dict().items()}


# ---------------------------------------------------------------- contact forces


@pytest.mark.parametrize("side", ["left", "right"])
def test_force_on_a_disk_resting_on_a_corner_passes_through_the_corner(side):
    """A disk at rest touching a corner, new contact: no damping (v = 0) and no tangential
    force (zeta = 0, vt = 0), so F = kn (r - rho) n with n the unit vector from the corner to
    the centre and rho their distance. Outlet [4.5, 5.5]; centre at corner + (0.3, 0.35) for
    the left corner: rho = sqrt(0.09 + 0.1225) = 0.460977, overlap 0.039023, F = 3902.3 mg
    along (0.650791, 0.759257); mirrored for the right corner."""
    box = ga.Box(width=10.0, outlet_width=1.0)
    a, b = box.outlet_edges
    off = np.array([0.3, 0.35]) if side == "left" else np.array([-0.3, 0.35])
    corner = np.array([a if side == "left" else b, 0.0])
    sim = _sim(corner + off, box, overlap_tol=0.05)
    rho = math.hypot(*off)
    expected = KN * (0.5 - rho) * off / rho
    assert np.allclose(sim.forces[0], expected, rtol=1e-12, atol=0)
    assert sim.torques[0] == 0.0  # a normal force through the centre
    # the force's line passes through the corner: F x (corner - centre) = 0
    f = sim.forces[0]
    assert abs(f[0] * (-off[1]) - f[1] * (-off[0])) < 1e-9 * np.linalg.norm(f)
    col = 0 if side == "left" else 3
    assert [int(k) for k in np.flatnonzero(sim._wall_since[0] >= 0)] == [col]
    c = sim.contacts()
    assert c["wall"].tolist() == [col] and np.isclose(c["wall_overlap"][0], 0.5 - rho)


def test_flat_part_of_each_segment_is_the_closed_base():
    """On the flat part of either segment the force is the closed base's, kn (r - y), and
    the contact is held in the segment's own history column (0 left, 3 right)."""
    box = ga.Box(width=10.0, outlet_width=2.0)
    sim = _sim([[2.0, 0.995 - 0.5], [8.0, 0.497]], box)
    closed = _sim([[2.0, 0.995 - 0.5], [8.0, 0.497]], ga.Box(width=10.0))
    assert np.array_equal(sim.forces, closed.forces)
    assert sim._wall_since[0].tolist() == [0, -1, -1, -1]
    assert sim._wall_since[1].tolist() == [-1, -1, -1, 0]


def test_underside_of_a_segment_pushes_down():
    """A disk just below the left segment (centre 0.495 d under it) is pushed down, kn 0.005,
    not up through the floor as the closed base's half plane would."""
    box = ga.Box(width=10.0, outlet_width=2.0)
    sim = _sim([[1.0, -0.495]], box)
    assert np.allclose(sim.forces[0], [0.0, -KN * 0.005], rtol=1e-9)
    ov = wall_overlaps(sim.positions, sim.radii, box)
    assert np.isclose(ov[0, 0], 0.005) and ov[0, 3] < 0


def test_wall_contacts_with_an_outlet():
    box = ga.Box(width=10.0, outlet_width=2.0)  # corners at 4 and 6
    pos = np.array([[1.0, 0.45], [5.0, 0.45], [4.2, 0.2], [5.0, -3.0]])
    base, _, _ = wall_contacts(pos, np.full(4, 0.5), box)
    # flat part, over the outlet (no contact), on the corner, fallen through
    assert base.tolist() == [True, False, True, False]


def test_disk_falls_through_an_outlet_wider_than_it():
    """Outlet of 1.5 d, disk of 1 d dropped from rest at its centre, 1 d above the base: it
    never touches a corner (0.25 d of clearance each side), so it falls freely,
    y = y0 - t^2 / 2, below the base without an error."""
    box = ga.Box(width=10.0, outlet_width=1.5)
    sim = _sim([[5.0, 1.0]], box)
    sim.run(30_000)
    t = sim.time
    assert np.isclose(sim.positions[0, 1], 1.0 - 0.5 * t * t, atol=1e-3)
    assert sim.positions[0, 1] < -2.0
    assert sim.positions[0, 0] == 5.0 and np.all(sim._wall_since < 0)


def test_disk_across_a_narrow_outlet_rests_on_both_corners():
    """Outlet 0.8 d < d: a disk centred over it rests on both corners. At rest each corner
    pushes with kn (r - rho) along the unit vector (+-0.4, h) / rho, rho = sqrt(0.16 + h^2),
    and the two vertical components carry the weight: 2 kn (r - rho) h / rho = m g = 1.
    Solved by the bisection below (h just under 0.3). Frictionless (mu = 0), so that no
    tangential spring loaded during the landing carries part of the weight. The disk stays
    on the axis, the horizontal components cancel."""
    box = ga.Box(width=6.0, outlet_width=0.8)
    sim = _sim([[3.0, 0.35]], box, track_supports=False, params=ga.ContactParams(mu=0.0))
    sim.run(40_000)  # 4 time units: damped to rest (e_n = 0.18 per bounce)

    def excess(h):
        rho = math.hypot(0.4, h)
        return 2.0 * KN * (0.5 - rho) * h / rho - 1.0

    lo, hi = 0.25, math.sqrt(0.25 - 0.16)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) > 0 else (lo, mid)
    h = 0.5 * (lo + hi)
    assert np.isclose(sim.positions[0, 1], h, atol=1e-7)
    assert abs(sim.positions[0, 0] - 3.0) < 1e-12
    assert np.allclose(sim.forces[0], [0.0, 1.0], atol=1e-6)
    assert sorted(np.flatnonzero(sim._wall_since[0] >= 0).tolist()) == [0, 3]


def test_outlet_state_round_trip_is_exact():
    """A copy (state_dict/from_state) of a box with an outlet keeps its four history
    columns, and both continue identically."""
    box = ga.Box(width=6.0, outlet_width=0.8)
    sim = _sim([[3.0, 0.45], [1.0, 0.6]], box)
    sim.run(2000)
    twin = sim.copy()
    assert twin._wall_zeta.shape == (2, 4)
    sim.run(3000)
    twin.run(3000)
    assert np.array_equal(sim.positions, twin.positions)
    assert np.array_equal(sim._wall_zeta, twin._wall_zeta)
