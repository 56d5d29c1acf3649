"""Contacts, support number (Eq. 1), packing fraction and arch statistics."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from granarch import Box
from granarch.analysis.arches import arch_labels, size_distribution
from granarch.analysis.structure import (
    BulkSlabWarning,
    Contacts,
    disk_slab_area,
    find_contacts,
    packing_fractions,
    structure,
    support_number_direct,
    support_number_eq1,
)
from scenes import column, random_supports, three_disk_arch


def test_find_contacts_by_hand():
    """0-1: centre distance sqrt(0.99^2 + 0.11^2) = 0.9961, overlap 0.004; 1-2: distance
    1.01, a 0.01 gap (a contact only with contact_tol > 0.01); 0 overlaps the left wall and
    the base by 0.01; 2 has x + r = 2.99, a contact with the right wall at x = 3 only with
    contact_tol > 0.01."""
    pos = np.array([[0.49, 0.49], [1.48, 0.6], [2.49, 0.6]])
    box = Box(width=3.0)
    c = find_contacts(pos, 0.5, box)
    assert c.pairs.tolist() == [[0, 1]]
    assert c.base.tolist() == [True, False, False]
    assert c.left_wall.tolist() == [True, False, False]
    assert c.right_wall.tolist() == [False, False, False]
    c = find_contacts(pos, 0.5, box, contact_tol=0.02)
    assert c.pairs.tolist() == [[0, 1], [1, 2]]
    assert c.right_wall.tolist() == [False, False, True]
    c = find_contacts(pos, 0.5, Box(width=3.0, walls=False, base=False), contact_tol=0.02)
    assert not c.base.any() and not c.left_wall.any() and not c.right_wall.any()


@pytest.mark.parametrize("y_lo, y_hi", [(-5, 5), (0.0, 5), (-0.3, 0.2), (0.1, 0.4), (2, 3)])
def test_disk_slab_area_matches_quadrature(y_lo, y_hi):
    r, yc = 0.5, 0.0

    def width(y):
        return 2.0 * math.sqrt(max(r * r - (y - yc) ** 2, 0.0))

    lo, hi = max(y_lo, yc - r), min(y_hi, yc + r)
    expect = quad(width, lo, hi)[0] if hi > lo else 0.0
    assert disk_slab_area(np.array([yc]), r, y_lo, y_hi)[0] == pytest.approx(expect, abs=1e-9)


def test_disk_slab_area_full_and_half():
    a = disk_slab_area(np.array([1.0, 1.0, 5.0]), np.array([0.5, 0.7, 0.5]), 1.0, 3.0)
    assert a[0] == pytest.approx(math.pi * 0.25 / 2)
    assert a[1] == pytest.approx(math.pi * 0.49 / 2)
    assert a[2] == 0.0


def test_packing_fraction_of_a_square_array():
    """Square array of unit disks, 10 columns x 12 rows, spacing 1, box width 10. Bed top =
    12, bed fraction = pi/4 exactly. The slab [2, 10] cuts rows only through whole-disk
    halves (row centres at half-integers, slab bounds at integers): pi/4 as well."""
    x, y = np.meshgrid(np.arange(10) + 0.5, np.arange(12) + 0.5)
    pos = np.column_stack([x.ravel(), y.ravel()])
    pf = packing_fractions(pos, 0.5, Box(width=10.0), bulk=(2.0, 2.0))
    assert pf["bed_top"] == pytest.approx(12.0)
    assert pf["phi_bed"] == pytest.approx(math.pi / 4)
    assert (pf["bulk_lo"], pf["bulk_hi"]) == pytest.approx((2.0, 10.0))
    assert pf["phi_bulk"] == pytest.approx(math.pi / 4)
    pf = packing_fractions(pos, 0.5, Box(width=10.0), bulk=(2.25, 1.75))
    assert pf["phi_bulk"] == pytest.approx(math.pi / 4)  # any slab of integer height
    pf = packing_fractions(pos, 0.5, Box(width=10.0), bulk=(6.0, 6.0))
    assert math.isnan(pf["phi_bulk"])


def _contacts_from_supports(rng, left, right, n_extra):
    """Contacts that hold every support, plus ``n_extra`` non-supporting disk-disk contacts
    and non-supporting wall contacts on some base disks."""
    N = left.size
    pairs = set()
    for i in range(N):
        for k in (left[i], right[i]):
            if k >= 0:
                pairs.add((min(i, k), max(i, k)))
    for _ in range(n_extra):
        a, b = rng.integers(N, size=2)
        if a != b:
            pairs.add((min(a, b), max(a, b)))
    pairs = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    base = (left == -1) & (right == -1)
    lw = ((left == -1) & (right >= 0)) | (base & (rng.random(N) < 0.2))
    rw = (right == -1) & (left >= 0)
    return Contacts(pairs, base, lw, rw)


@settings(max_examples=150)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.integers(1, 7), st.integers(0, 20))
def test_eq1_equals_direct_support_count(seed, N, max_chain, n_extra):
    """Eq. (1) under the base-counts-twice convention: exact whenever every disk has two
    supports, every support is a contact, and arches are chains."""
    rng = np.random.default_rng(seed)
    left, right, _ = random_supports(rng, N, max_chain, 0.0)
    con = _contacts_from_supports(rng, left, right, n_extra)
    n_s = size_distribution(arch_labels(left, right))
    assert support_number_direct(left, right, con) == pytest.approx(
        support_number_eq1(n_s, N), rel=1e-12
    )


def test_eq1_by_hand_three_disk_arch():
    """Arch 1-2-3 on base disks 0, 4: n(1) = 2, n(3) = 1, Eq. (1): 2 (1 + 3/5) = 3.2.
    Direct: disk-disk support contacts 0-1, 1-2, 2-3, 3-4 (4) + base contacts 0, 4 counted
    twice (4) = 8 contacts, 2 * 8 / 5 = 3.2."""
    _, left, right = three_disk_arch()
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [0, 4]])  # 0-4: non-supporting
    f = np.zeros(5, dtype=bool)
    con = Contacts(pairs, np.array([True, False, False, False, True]), f, f)
    assert support_number_direct(left, right, con) == pytest.approx(3.2)
    assert support_number_eq1(size_distribution(arch_labels(left, right)), 5) == 3.2


def test_structure_reports_missing_supports():
    """Disk 2 has one support undefined (its other one, disk 0 at distance 0.92, touches);
    disk 1 claims the left wall but is 0.1 d away from it: one support that is not a
    contact."""
    pos = np.array([[0.5, 0.4995], [0.6, 1.4], [1.2, 1.1]])
    left = np.array([-1, -1, 0])
    right = np.array([-1, 0, -2])
    with pytest.warns(BulkSlabWarning):  # three disks: no bulk slab to measure φ in
        s = structure(positions=pos, radii=0.5, left=left, right=right, box=Box(width=3.0))
    assert s["n_without_two_supports"] == 1
    assert s["support_contacts"]["supports_not_in_contacts"] == 1


def test_structure_accepts_a_simulation_like_object():
    x, y = np.meshgrid(np.arange(6) + 0.5, np.arange(8) * 0.999 + 0.4995)
    pos = np.column_stack([x.ravel(), y.ravel()])
    N = pos.shape[0]
    # hand supports: nothing is mutually stable (every disk on the one below, bottom row on
    # the base): chain-free, n(1) = N
    left = np.where(np.arange(N) < 6, -1, np.arange(N) - 6)
    right = np.full(N, -1)
    sim = SimpleNamespace(positions=pos, radii=np.full(N, 0.5), left=left, right=right,
                          box=Box(width=6.0))
    a = structure(sim)
    b = structure(positions=pos, radii=0.5, left=left, right=right, box=Box(width=6.0))
    assert a["n_s"].tolist() == b["n_s"].tolist() == [N]
    assert a["z_support_eq1"] == pytest.approx(4.0)
    assert a["phi_bed"] == pytest.approx(b["phi_bed"])
    with pytest.raises(ValueError, match="positions"):
        structure(left=left, right=right)


def test_quadratic_fit_of_ln_ns_passes_through_three_points():
    # labels with n(1) = 7, n(2) = 3, n(3) = 1: 7 + 6 + 3 = 16 disks
    labels = np.array([0] * 7 + [1, 1, 2, 2, 3, 3, 4, 4, 4])
    assert size_distribution(labels).tolist() == [7, 3, 1]
    left = np.full(16, -1)
    right = np.full(16, -1)
    for a, b in [(7, 8), (9, 10), (11, 12), (13, 14), (14, 15)]:
        left[b], right[a] = a, b
    pos = np.column_stack([np.arange(16.0), np.ones(16)])
    with pytest.warns(BulkSlabWarning):  # one row of disks: no bulk slab
        s = structure(positions=pos, radii=0.5, left=left, right=right, box=Box(width=20.0))
    c = s["ln_ns_quadratic_fit"]
    assert np.polyval(c, [1, 2, 3]) == pytest.approx(np.log([7, 3, 1]))
    assert s["spans_by_size"][2].tolist() == [1.0, 1.0, 1.0]
    assert s["spans_by_size"][3].tolist() == [2.0]
    assert s["n_arches"] == 4 and s["arches_per_disk"] == pytest.approx(4 / 16)


# ---------------------------------------------------------------- one contact geometry


def test_contacts_validation_and_files_share_one_convention(tmp_path):
    """Two disks overlapping by 0.02 d: a contact (overlap > 0); refused by the simulation
    and by the positions reader with a tolerance of 0.01 d, accepted with 0.03 d. A disk
    crossing the left wall by 0.02 d: a wall contact, refused and accepted the same way."""
    import granarch as ga

    pos = np.array([[2.0, 3.0], [2.98, 3.0], [0.48, 6.0]])
    box = Box(width=5.0)
    con = find_contacts(pos, 0.5, box)
    assert con.pairs.tolist() == [[0, 1]] and con.left_wall.tolist() == [False, False, True]
    csv = tmp_path / "p.csv"
    csv.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in pos.tolist()))
    for tol, ok in ((0.01, False), (0.03, True)):
        for read in (lambda t: ga.Simulation.from_arrays(pos, box=box, overlap_tol=t),
                     lambda t: ga.read_positions_csv(csv, width=5.0, overlap_tol=t)):
            if ok:
                read(tol)
            else:
                with pytest.raises(ValueError, match="overlap|wall"):
                    read(tol)


def test_contact_needs_a_strictly_positive_overlap():
    """Disks (and a wall) at exactly zero overlap do not touch; a contact_tol accepts the gap."""
    pos, box = column(2)
    pos = pos * (1.0 / 0.999)  # spacing exactly 1 d: the pair touches with zero overlap
    pos[:, 1] += 0.5 - pos[0, 1]  # and the bottom disk just touches the base
    con = find_contacts(pos, 0.5, box)
    assert con.pairs.size == 0 and not con.base.any()
    con = find_contacts(pos, 0.5, box, contact_tol=1e-9)
    assert con.pairs.tolist() == [[0, 1]] and con.base.tolist() == [True, False]
