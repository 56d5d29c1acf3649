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
from scenes import random_supports, three_disk_arch

# ---------------------------------------------------------------- hand-built cases


def test_hand_built_three_disk_arch():
    pos, left, right = three_disk_arch()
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
    pos, left, right = three_disk_arch()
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
    pos, left, right = three_disk_arch()
    with pytest.raises(ValueError, match="inconsistent"):
        arch_table(np.array([0, 1, 2, 2, 0]), pos, left, right)
    with pytest.raises(ValueError, match="inconsistent"):
        arch_table(np.array([3, 1, 1, 1, 0]), pos, left, right)


# ---------------------------------------------------------------- random valid states


states = st.builds(
    lambda seed, N, mc, pu: (np.random.default_rng(seed), N, mc, pu),
    st.integers(0, 2**32 - 1),
    st.integers(1, 60),
    st.integers(1, 7),
    st.sampled_from([0.0, 0.1]),
)


@settings(max_examples=150)
@given(states)
def test_arches_are_exactly_the_built_chains(state):
    rng, N, mc, pu = state
    left, right, chains = random_supports(rng, N, mc, pu)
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


@settings(max_examples=100)
@given(states, st.integers(0, 2**32 - 1))
def test_labels_invariant_under_permutation_of_disks(state, pseed):
    rng, N, mc, pu = state
    left, right, _ = random_supports(rng, N, mc, pu)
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


# ---------------------------------------------------------------- the table as a DataFrame


def test_arch_table_is_a_dataframe_over_numpy_columns():
    """Two arches: {1, 2, 3} (the hand-built one) and {6, 7} on the right; the DataFrame
    selects, groups and hands back plain NumPy arrays that agree with n(s)."""
    import pandas as pd

    from granarch.analysis.arches import ARCH_TABLE_COLUMNS

    pos, left, right = three_disk_arch()
    pos = np.vstack([pos, [[5.0, 0.5], [5.5, 1.4], [6.5, 1.4], [7.0, 0.5]]])
    left = np.concatenate([left, [-1, 5, 6, -1]])
    right = np.concatenate([right, [-1, 7, 8, -1]])
    labels = arch_labels(left, right)
    t = arch_table(labels, pos, left, right)
    assert isinstance(t, pd.DataFrame)
    assert list(t.columns) == list(ARCH_TABLE_COLUMNS)
    assert t.index.tolist() == [0, 1]
    assert {c: str(t[c].dtype) for c in ("label", "size", "span", "height")} == {
        "label": "int64", "size": "int64", "span": "float64", "height": "float64"}
    assert isinstance(np.asarray(t["size"]), np.ndarray)
    # per-size counts from the table are n(s) for s >= 2
    n = size_distribution(labels)
    counts = t.groupby("size").size()
    assert {int(s): int(c) for s, c in counts.items()} == {
        s: int(n[s - 1]) for s in range(2, n.size + 1) if n[s - 1]}
    # the idiom of the callers: spans of the arches of one size
    assert t["span"][t["size"] == 2].tolist() == pytest.approx([1.0])
    assert t.loc[t["size"] == 3, "disks"].iloc[0].tolist() == [1, 2, 3]


def test_empty_arch_table_keeps_its_columns_and_dtypes():
    t = arch_table(np.zeros(2, dtype=int), np.zeros((2, 2)), [-1, -1], [-1, -1])
    assert len(t) == 0
    assert str(t["size"].dtype) == "int64" and str(t["span"].dtype) == "float64"
