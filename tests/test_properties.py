"""Property tests (hypothesis) of the analysis over random support arrays and random
packings: arches are chains of mutually stable pairs, the identities behind Eq. (1), the
invariants of the static criteria, and a bulk packing fraction that is NaN (with a warning)
exactly when its slab cannot be measured."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granarch as ga
from granarch.analysis.arches import arch_labels, mutual_pairs, size_distribution
from granarch.analysis.static import static_supports
from granarch.analysis.structure import (
    BulkSlabWarning,
    Contacts,
    packing_fractions,
    support_number_direct,
    support_number_eq1,
)


def contact_point(pi, ri, pj, rj):
    """Where the radical line of two circles crosses the line of centres (from ``i``)."""
    d = pj - pi
    D = math.hypot(*d)
    return pi + (D * D + ri * ri - rj * rj) / (2.0 * D) / D * d


def centre_above_chord(pi, pl, pr) -> bool:
    """Is ``pi`` strictly above the segment ``pl``-``pr`` at ``x = pi[0]``, within it?"""
    if not pl[0] < pi[0] < pr[0]:
        return False
    return bool(pi[1] > pl[1] + (pr[1] - pl[1]) * (pi[0] - pl[0]) / (pr[0] - pl[0]))


SETTINGS = settings(max_examples=40)


# ---------------------------------------------------------------------- random supports
@st.composite
def chains_and_supports(draw, max_n=40):
    """Random support arrays with known arches: disks cut into chains (consecutive disks of
    a chain mutually stable), every other support the base/a wall or a disk that the
    supported disk does not support back (no accidental mutual pair); no disk is supported
    twice by the same disk and none is undefined."""
    n = draw(st.integers(1, max_n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    order = rng.permutation(n)
    cuts = np.sort(rng.choice(np.arange(1, n), size=rng.integers(0, n), replace=False)) \
        if n > 1 else np.array([], int)
    chains = [c for c in np.split(order, cuts)]
    left = np.full(n, -3)
    right = np.full(n, -3)
    for c in chains:
        for a, b in zip(c[:-1], c[1:], strict=True):
            right[a], left[b] = b, a
    for i in range(n):
        for side in (left, right):
            if side[i] != -3:
                continue
            other = right if side is left else left
            cands = [-1] + [j for j in range(n) if j != i and j != other[i]
                            and left[j] != i and right[j] != i]
            side[i] = cands[rng.integers(0, len(cands))]
    return left.astype(np.int64), right.astype(np.int64), chains


def _contacts(left, right) -> Contacts:
    """Contacts holding exactly the supports (base for ``-1, -1``, a wall for one -1)."""
    n = len(left)
    pairs = {(min(i, int(k)), max(i, int(k))) for i in range(n) for k in (left[i], right[i])
             if k >= 0}
    arr = np.array(sorted(pairs), np.int64).reshape(-1, 2)
    return Contacts(arr, (left == -1) & (right == -1), (left == -1) & (right >= 0),
                    (right == -1) & (left >= 0))


@SETTINGS
@given(chains_and_supports())
def test_labels_are_the_chains(data):
    left, right, chains = data
    n = len(left)
    labels = arch_labels(left, right)
    arches = [set(c.tolist()) for c in chains if len(c) >= 2]
    assert labels.max(initial=0) == len(arches)
    got = [set(np.flatnonzero(labels == k).tolist()) for k in range(1, labels.max(initial=0) + 1)]
    assert sorted(map(sorted, got)) == sorted(map(sorted, arches))
    # every disk of an arch has one or two partners in it, the ends one: a chain
    pairs = mutual_pairs(left, right)
    deg = np.bincount(pairs.ravel(), minlength=n)
    for k, members in enumerate(got, start=1):
        d = deg[list(members)]
        assert d.max() <= 2 and np.count_nonzero(d == 1) == 2
        assert len(pairs[labels[pairs[:, 0]] == k]) == len(members) - 1
    assert np.all(labels[deg == 0] == 0)
    ns = size_distribution(labels)
    assert (np.arange(1, len(ns) + 1) * ns).sum() == n


@SETTINGS
@given(chains_and_supports())
def test_eq1_equals_the_direct_count_when_every_support_is_a_contact(data):
    """Eq. (1): with two supports per disk, all of them contacts, 2 C_support / N =
    2 (1 + sum_s n(s) / N), because the contacts are the 2N support slots less one per
    mutually stable pair, and sum_s n(s) is N less one per pair (arches are chains)."""
    left, right, _ = data
    n = len(left)
    ns = size_distribution(arch_labels(left, right))
    m = len(mutual_pairs(left, right))
    assert ns.sum() == n - m
    direct = support_number_direct(left, right, _contacts(left, right))
    assert direct == pytest.approx(support_number_eq1(ns, n))
    assert direct == pytest.approx(2.0 * (2 * n - m) / n)


@SETTINGS
@given(chains_and_supports(), st.integers(0, 2**32 - 1))
def test_undefined_supports_only_lower_the_direct_count(data, seed):
    left, right, _ = data
    rng = np.random.default_rng(seed)
    full = support_number_direct(left, right, _contacts(left, right))
    cut = rng.random(len(left)) < 0.3
    l2, r2 = left.copy(), right.copy()
    l2[cut] = -2
    assert support_number_direct(l2, r2, _contacts(left, right)) <= full + 1e-12


# ---------------------------------------------------------------------- random packings
@st.composite
def packings(draw):
    """A jittered triangular stack of unit disks with random holes, resting on the base."""
    cols = draw(st.integers(2, 7))
    rows = draw(st.integers(1, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    h = math.sqrt(3.0) / 2.0
    pts = []
    for r in range(rows):
        for c in range(cols - (r % 2)):
            pts.append((0.5 + c + 0.5 * (r % 2), 0.5 + r * h * 0.999))
    pos = np.array(pts) + rng.normal(0.0, draw(st.sampled_from([0.0, 0.002, 0.01])),
                                     (len(pts), 2))
    keep = rng.random(len(pos)) > draw(st.sampled_from([0.0, 0.1, 0.3]))
    keep[: cols] = True  # the bottom row
    pos = pos[keep]
    pos[:, 1] = np.maximum(pos[:, 1], 0.5)
    pos[:, 0] = np.clip(pos[:, 0], 0.5, cols - 0.5)
    return pos, ga.Box(width=float(cols))


def _touches(pos, box, tol):
    r = 0.5
    return {"base": pos[:, 1] - r < box.base_y + tol, "left": pos[:, 0] - r < tol,
            "right": pos[:, 0] + r > box.width - tol}


@SETTINGS
@given(packings(), st.sampled_from(["random", "lowest"]), st.integers(0, 1000))
def test_static_criteria_invariants(packing, criterion, seed):
    pos, box = packing
    tol = 0.02
    left, right = static_supports(pos, 0.5, box, criterion, seed=seed, contact_tol=tol)
    n = len(pos)
    assert left.shape == right.shape == (n,)
    # a disk has two supports or none
    assert np.array_equal(left == -2, right == -2)
    touch = _touches(pos, box, tol)
    for i in np.flatnonzero(left != -2):
        a, b = int(left[i]), int(right[i])
        for k in (a, b):
            if k >= 0:  # a disk support is a contact
                assert k != i and np.linalg.norm(pos[i] - pos[k]) <= 1.0 + tol + 1e-12
        if a == -1 and b == -1:
            assert touch["base"][i]
        elif a == -1:
            assert touch["left"][i]
        elif b == -1:
            assert touch["right"][i]
        else:  # two disks: one on each side, the centre above the chord of the contacts
            pl = contact_point(pos[i], 0.5, pos[a], 0.5)
            pr = contact_point(pos[i], 0.5, pos[b], 0.5)
            assert pl[0] < pr[0]
            assert centre_above_chord(pos[i], pl, pr)
    # the arches of a static assignment are chains (arch_labels rejects anything else)
    ns = size_distribution(arch_labels(left, right))
    assert (np.arange(1, len(ns) + 1) * ns).sum() == n
    # the criteria pick among the same stabilizing pairs: the same disks get supports
    other = static_supports(pos, 0.5, box, "lowest" if criterion == "random" else "random",
                            seed=seed + 1, contact_tol=tol)
    assert np.array_equal(other[0] == -2, left == -2)
    # and the same inputs give the same supports
    again = static_supports(pos, 0.5, box, criterion, seed=seed, contact_tol=tol)
    assert np.array_equal(again[0], left) and np.array_equal(again[1], right)


# ---------------------------------------------------------------------- phi_bulk
@SETTINGS
@given(st.integers(1, 12), st.floats(0.0, 4.0), st.floats(0.0, 4.0))
def test_phi_bulk_is_nan_with_a_warning_exactly_when_the_slab_is_too_thin(rows, lo, hi):
    x, y = np.meshgrid(np.arange(6) + 0.5, np.arange(rows) + 0.5)
    pos = np.column_stack([x.ravel(), y.ravel()])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        pf = packing_fractions(pos, 0.5, ga.Box(width=6.0), bulk=(lo, hi))
    thick = (pf["bed_top"] - hi) - lo
    warned = [x for x in w if issubclass(x.category, BulkSlabWarning)]
    if thick >= 1.0:
        assert not warned and 0.0 < pf["phi_bulk"] <= 1.0
    else:
        assert math.isnan(pf["phi_bulk"]) and len(warned) == 1
        assert "phi_bulk is NaN" in str(warned[0].message)


def test_phi_bulk_of_a_20_disk_bed_is_not_measured():
    """The issue's case: 20 disks in the paper's box are under two rows: no bulk."""
    rng = np.random.default_rng(0)
    x = np.concatenate([np.arange(13) + 0.5, np.arange(7) * 1.9 + 1.0])
    y = np.concatenate([np.full(13, 0.5), np.full(7, 1.36)])
    pos = np.column_stack([x, y + rng.normal(0, 1e-4, 20)])
    with pytest.warns(BulkSlabWarning, match="less than one disk diameter"):
        pf = packing_fractions(pos, 0.5, ga.Box(width=13.91))
    assert math.isnan(pf["phi_bulk"]) and 0 < pf["phi_bed"] < 1
    with pytest.raises(ValueError, match="bulk distances"):
        packing_fractions(pos, 0.5, ga.Box(width=13.91), bulk=(-1.0, 2.0))
