"""Arch labelling and tabulation (paper Sec. III): hand-built arches and invariants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from granarch.analysis.arches import (
    arch_labels,
    arch_table,
    arches_per_disk,
    mutual_pairs,
    size_distribution,
)

# ---------------------------------------------------------------- hand-built cases


def _three_disk_arch():
    """Disks 0 and 4 sit on the base; 1-2-3 form an arch resting on them.

    Supports (built by hand): 1 on (0, 2), 2 on (1, 3), 3 on (2, 4); 0 and 4 on the base.
    Mutually stable: (1, 2) and (2, 3) -> one arch {1, 2, 3}; 0 and 4 are in no arch.
    Centres: 1 at (1.0, 1.5), 2 at (2.0, 2.0), 3 at (3.0, 1.4): span = 3.0 - 1.0 = 2.0,
    height = 2.0 - 1.4 = 0.6.
    """
    pos = np.array([[0.5, 0.5], [1.0, 1.5], [2.0, 2.0], [3.0, 1.4], [3.6, 0.5]])
    left = np.array([-1, 0, 1, 2, -1])
    right = np.array([-1, 2, 3, 4, -1])
    return pos, left, right


def test_hand_built_three_disk_arch():
    pos, left, right = _three_disk_arch()
    labels = arch_labels(left, right)
    assert labels.tolist() == [0, 1, 1, 1, 0]
    t = arch_table(labels, pos, left, right)
    assert t["label"].tolist() == [1]
    assert t["size"].tolist() == [3]
    assert t["left_end"].tolist() == [1]
    assert t["right_end"].tolist() == [3]
    assert t["left_base"].tolist() == [0]
    assert t["right_base"].tolist() == [4]
    assert t["span"][0] == pytest.approx(2.0)
    assert t["height"][0] == pytest.approx(0.6)
    assert t["disks"][0].tolist() == [1, 2, 3]
    assert size_distribution(labels).tolist() == [2, 0, 1]
    assert arches_per_disk(labels) == pytest.approx(1 / 5)
    assert mutual_pairs(left, right).tolist() == [[1, 2], [2, 3]]


def test_three_disk_arch_with_shuffled_indices_and_wall_base():
    """Same arch, disks renumbered so index order is not x order; the left end leans on the
    left wall (left = -1) instead of a disk. new index of old disk k: perm[k]."""
    pos, left, right = _three_disk_arch()
    left = left.copy()
    left[1] = -1  # disk 1 now leans on the left wall
    perm = np.array([2, 4, 0, 3, 1])
    inv = np.argsort(perm)
    pos2 = pos[inv]
    m = lambda a: np.where(a >= 0, perm[np.maximum(a, 0)], a)
    left2, right2 = m(left)[inv], m(right)[inv]
    labels = arch_labels(left2, right2)
    t = arch_table(labels, pos2, left2, right2)
    assert t["size"].tolist() == [3]
    assert t["disks"][0].tolist() == [perm[1], perm[2], perm[3]] == [4, 0, 3]
    assert t["left_end"][0] == 4 and t["right_end"][0] == 3
    assert t["left_base"][0] == -1
    assert t["right_base"][0] == perm[4]
    # arch numbered by smallest member index: only one arch, label 1
    assert set(labels[[4, 0, 3]]) == {1} and labels[2] == 0 and labels[1] == 0


def test_two_arches_numbered_by_smallest_index():
    # arch A = {5, 6}, arch B = {1, 3}; B holds the smallest index -> label 1
    left = np.array([-1, 0, -1, 1, -1, 4, 5, -1])
    right = np.array([-1, 3, -1, 2, -1, 6, 7, -1])
    labels = arch_labels(left, right)
    assert labels.tolist() == [0, 1, 0, 1, 0, 2, 2, 0]
    assert size_distribution(labels).tolist() == [4, 2]


def test_no_arch_gives_n1_equal_N():
    left = np.array([-1, 0, 1])
    right = np.array([-1, -1, 0])  # 1 on (0, wall), 2 on (1, 0): nobody supports its support
    labels = arch_labels(left, right)
    assert labels.tolist() == [0, 0, 0]
    assert size_distribution(labels).tolist() == [3]
    t = arch_table(labels, np.zeros((3, 2)), left, right)
    assert t["size"].size == 0 and t["disks"].size == 0


def test_cycle_of_mutually_stable_disks_is_rejected():
    # every disk supported by the other two: triangle in the mutual-stability graph
    left = np.array([1, 0, 0])
    right = np.array([2, 2, 1])
    with pytest.raises(ValueError, match="cycle"):
        arch_labels(left, right)
    with pytest.raises(ValueError, match="cycle"):
        arch_table(np.array([1, 1, 1]), np.zeros((3, 2)), left, right)


@pytest.mark.parametrize(
    "left, right, msg",
    [
        ([0, -1], [1, -1], "itself"),
        ([1, -1], [1, -1], "both its left and its right"),
        ([-3, -1], [-1, -1], "supports must be"),
        ([2, -1], [-1, -1], "supports must be"),
        ([-1, -1, -1], [-1, -1], "same shape"),
    ],
)
def test_malformed_supports_are_rejected(left, right, msg):
    with pytest.raises(ValueError, match=msg):
        arch_labels(np.array(left), np.array(right))


def test_arch_table_rejects_inconsistent_labels():
    pos, left, right = _three_disk_arch()
    with pytest.raises(ValueError, match="inconsistent"):
        arch_table(np.array([0, 1, 2, 2, 0]), pos, left, right)
    with pytest.raises(ValueError, match="inconsistent"):
        arch_table(np.array([3, 1, 1, 1, 0]), pos, left, right)


# ---------------------------------------------------------------- random valid states


def _random_state(rng: np.random.Generator, N: int, max_chain: int, p_undefined: float):
    """Valid supports made of disjoint chains.

    Disks are shuffled and cut into chains (size 1 = a disk in no arch). Each chain gets a
    rank (its position in the cut order). Inside a chain c_0 .. c_{s-1}: c_k's left is
    c_{k-1}, its right c_{k+1}. The free sides (both for s = 1, the outer side of the end
    disks otherwise) point to a wall/base (-1) or a disk of a chain of lower rank. A disk
    never points to a higher-ranked chain, so outside supports are never returned: the
    mutually stable pairs are exactly the chain links. Some free sides are -2 when
    ``p_undefined > 0``.
    """
    order = rng.permutation(N)
    chains = []
    k = 0
    while k < N:
        s = int(rng.integers(1, max_chain + 1))
        chains.append(order[k : k + s])
        k += s
    left = np.full(N, -9, dtype=np.int64)
    right = np.full(N, -9, dtype=np.int64)
    lower: list[int] = []

    def outside(avoid=-9):
        u = rng.random()
        if u < p_undefined:
            return -2
        if not lower or u < 0.3:
            return -1
        c = int(lower[rng.integers(len(lower))])
        return -1 if c == avoid else c

    for ch in chains:
        s = len(ch)
        if s == 1:
            i = int(ch[0])
            a = outside()
            b = outside(avoid=a)
            if a == -1 and b >= 0 and rng.random() < 0.5:
                a, b = b, a  # disk + right wall instead of left wall + disk
            left[i], right[i] = a, b
        else:
            for m in range(s):
                i = int(ch[m])
                left[i] = int(ch[m - 1]) if m > 0 else outside()
                right[i] = int(ch[m + 1]) if m < s - 1 else outside()
        lower.extend(int(c) for c in ch)
    return left, right, chains


states = st.builds(
    lambda seed, N, mc, pu: (np.random.default_rng(seed), N, mc, pu),
    st.integers(0, 2**32 - 1),
    st.integers(1, 60),
    st.integers(1, 7),
    st.sampled_from([0.0, 0.1]),
)


@settings(max_examples=150, deadline=None)
@given(states)
def test_arches_are_exactly_the_built_chains(state):
    rng, N, mc, pu = state
    left, right, chains = _random_state(rng, N, mc, pu)
    labels = arch_labels(left, right)
    pos = rng.random((N, 2)) * 10
    t = arch_table(labels, pos, left, right)
    built = sorted(tuple(sorted(c.tolist())) for c in chains if len(c) >= 2)
    found = sorted(tuple(sorted(d.tolist())) for d in t["disks"])
    assert found == built
    # every arch is a simple chain of mutually stable links, ordered like the built chain
    mp = {tuple(p) for p in mutual_pairs(left, right).tolist()}
    by_set = {tuple(sorted(c.tolist())): c.tolist() for c in chains if len(c) >= 2}
    for row, d in enumerate(t["disks"]):
        d = d.tolist()
        assert len(set(d)) == len(d) == t["size"][row]
        for a, b in zip(d[:-1], d[1:], strict=True):
            assert (min(a, b), max(a, b)) in mp
        c = by_set[tuple(sorted(d))]
        assert d == c or d == c[::-1]
        assert pos[d[0], 0] <= pos[d[-1], 0]
        assert t["span"][row] == pytest.approx(abs(pos[d[-1], 0] - pos[d[0], 0]))
    assert len(mp) == sum(len(c) - 1 for c in chains)
    # sum_s s n(s) = N
    n = size_distribution(labels)
    assert int(np.sum(np.arange(1, n.size + 1) * n)) == N
    # labels 1..K, numbered by smallest member
    K = int(labels.max())
    assert sorted(set(labels[labels > 0].tolist())) == list(range(1, K + 1))
    firsts = [int(np.flatnonzero(labels == k)[0]) for k in range(1, K + 1)]
    assert firsts == sorted(firsts)


@settings(max_examples=100, deadline=None)
@given(states, st.integers(0, 2**32 - 1))
def test_labels_invariant_under_permutation_of_disks(state, pseed):
    rng, N, mc, pu = state
    left, right, _ = _random_state(rng, N, mc, pu)
    perm = np.random.default_rng(pseed).permutation(N)  # old index k -> new index perm[k]
    inv = np.argsort(perm)
    m = lambda a: np.where(a >= 0, perm[np.maximum(a, 0)], a)
    left2, right2 = m(left)[inv], m(right)[inv]
    lab = arch_labels(left, right)
    lab2 = arch_labels(left2, right2)[perm]  # back in the old order
    assert np.array_equal(lab == 0, lab2 == 0)
    pairs = {(a, b) for a, b in zip(lab.tolist(), lab2.tolist(), strict=True) if a > 0}
    # a bijection between the two labellings
    assert len(pairs) == len({a for a, _ in pairs}) == len({b for _, b in pairs})
    assert np.array_equal(size_distribution(lab), size_distribution(lab2))
