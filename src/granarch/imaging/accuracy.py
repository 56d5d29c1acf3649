"""Scoring a detection against ground truth: matched disks and identical arches."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

__all__ = ["arch_agreement", "arches_held", "match_disks"]


def match_disks(detected, true, max_dist: float = 0.25):
    """One-to-one matching of detected to true centres (same units, e.g. d).

    Parameters
    ----------
    detected, true : array_like, shape (M, 2) and (N, 2)
    max_dist : float
        Largest distance of a match (> 0).

    Returns
    -------
    det_idx, true_idx : ndarray of int64
        Matched pairs (minimum total distance among the candidates within ``max_dist``).
    """
    a = np.asarray(detected, float).reshape(-1, 2)
    b = np.asarray(true, float).reshape(-1, 2)
    if not max_dist > 0:
        raise ValueError(f"max_dist must be > 0, got {max_dist!r}")
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    sp = cKDTree(a).sparse_distance_matrix(cKDTree(b), max_dist, output_type="coo_matrix")
    big = 1e6
    cost = np.full((a.shape[0], b.shape[0]), big)
    cost[sp.row, sp.col] = sp.data
    r, c = linear_sum_assignment(cost)
    ok = cost[r, c] < big
    return r[ok].astype(np.int64), c[ok].astype(np.int64)


def arches_held(arches, among) -> np.ndarray:
    """Whether each arch of ``arches`` is an arch of ``among``: the same set of disks.

    Parameters
    ----------
    arches, among : iterable of iterables of int
        Each arch as its disk indices (one numbering for both; ``arch_table(...)["disks"]``).

    Returns
    -------
    ndarray of bool, shape (len(arches),)
    """
    sets = {frozenset(int(i) for i in a) for a in among}
    return np.array([frozenset(int(i) for i in a) in sets for a in arches], bool)


def arch_agreement(arches_a, arches_b) -> float:
    """Fraction of the arches of ``b`` that are arches of ``a``: the same set of disks.

    Parameters
    ----------
    arches_a, arches_b : iterable of iterables of int
        Each arch as its disk indices (one numbering for both; ``arch_table(...)["disks"]``).

    Returns
    -------
    float
        In [0, 1]; 1.0 when ``b`` has no arch and ``a`` none either, 0.0 when only ``a`` has.
    """
    a = list(arches_a)
    b = {frozenset(int(i) for i in s) for s in arches_b}
    if not b:
        return 1.0 if not a else 0.0
    return float(arches_held(b, a).mean())
