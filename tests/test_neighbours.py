"""The cell-list Verlet list finds exactly the pairs an O(N^2) search finds."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from granarch.engine.neighbours import build_verlet


def brute_force_pairs(pos: np.ndarray, radius: np.ndarray, cutoff_extra: float) -> set:
    """All pairs ``i < j`` closer than ``r_i + r_j + cutoff_extra``: an O(N^2) reference."""
    d = pos[:, None, :] - pos[None, :, :]
    dist = np.sqrt((d**2).sum(-1))
    rc = radius[:, None] + radius[None, :] + cutoff_extra
    i, j = np.nonzero(np.triu(dist < rc, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _verlet_pairs(pos: np.ndarray, radius: np.ndarray, skin: float) -> set:
    n = len(pos)
    empty = (np.zeros(n + 1, np.int64), np.zeros(0, np.int64), np.zeros(0),
             np.zeros(0, np.int64))
    out = build_verlet(pos, radius, skin, *empty)
    start, nbr = out[0], out[1]
    rows = np.repeat(np.arange(n), np.diff(start))
    pairs = {(min(a, b), max(a, b)) for a, b in zip(rows.tolist(), nbr.tolist(), strict=True)}
    assert len(pairs) == len(nbr)  # no pair twice
    return pairs


@settings(max_examples=40)
@given(n=st.integers(1, 300), seed=st.integers(0, 2**32 - 1),
       skin=st.floats(0.01, 1.0), spread=st.floats(0.1, 3.0), poly=st.floats(0.0, 0.9))
def test_cell_list_matches_brute_force(n, seed, skin, spread, poly):
    rng = np.random.default_rng(seed)
    radius = 0.5 * (1.0 + poly * (rng.random(n) - 0.5))
    side = spread * np.sqrt(n)
    pos = rng.random((n, 2)) * [side, 2 * side] - [0.3 * side, 0.0]
    assert _verlet_pairs(pos, radius, skin) == brute_force_pairs(pos, radius, skin)


def test_cell_list_with_far_outlier():
    # one disk very far away must not break the grid
    rng = np.random.default_rng(0)
    pos = np.vstack([rng.random((200, 2)) * 10, [[1e5, -3e4]]])
    radius = np.full(201, 0.5)
    assert _verlet_pairs(pos, radius, 0.3) == brute_force_pairs(pos, radius, 0.3)


def test_history_transferred_by_pair_not_by_slot():
    rng = np.random.default_rng(1)
    pos = rng.random((80, 2)) * 6
    radius = np.full(80, 0.5)
    n = len(pos)
    empty = (np.zeros(n + 1, np.int64), np.zeros(0, np.int64), np.zeros(0),
             np.zeros(0, np.int64))
    start, nbr, zeta, t0 = build_verlet(pos, radius, 0.3, *empty)[:4]
    zeta = rng.normal(size=len(nbr))
    t0 = np.where(rng.random(len(nbr)) < 0.5, rng.integers(0, 100, len(nbr)), -1)
    rows = np.repeat(np.arange(n), np.diff(start))
    old = {(int(a), int(b)): (z, t) for a, b, z, t in zip(rows, nbr, zeta, t0, strict=True)}
    # a different skin gives a different list layout; the history must follow the pairs
    s2, n2, z2, t2 = build_verlet(pos, radius, 0.6, start, nbr, zeta, t0)[:4]
    rows2 = np.repeat(np.arange(n), np.diff(s2))
    for a, b, z, t in zip(rows2, n2, z2, t2, strict=True):
        zo, to = old.get((int(a), int(b)), (0.0, -1))
        if to >= 0:
            assert (z, t) == (zo, to)
        else:
            assert (z, t) == (0.0, -1)
