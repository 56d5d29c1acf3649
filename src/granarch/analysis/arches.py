"""Arches: label disks by the arch they belong to, then tabulate the arches (Sec. III).

Conventions (the project's support contract)
--------------------------------------------
``left``, ``right`` : int arrays, shape ``(N,)``. ``k >= 0``: disk ``k`` supports the disk on
that side; ``-1``: a side wall or the base (``left = right = -1``: the base alone;
``left = -1, right = j``: left wall + disk ``j``; ``left = j, right = -1``: disk ``j`` + right
wall); ``-2``: undefined.

Two disks ``i``, ``j`` are *mutually stable* when ``j`` is a support of ``i`` and ``i`` a
support of ``j``. An *arch* is a connected component, of size ``s >= 2``, of the graph whose
edges are the mutually stable pairs. A disk has at most two supports, so at most two mutually
stable partners: the graph has degree <= 2 and its components are chains (a cycle would need
a disk to be supported by its own chain on both sides in a closed loop, which the side rules
make impossible; it is rejected as invalid input).

Label, then tabulate (freud ``Cluster`` / ``ClusterProperties``, skimage ``label`` /
``regionprops_table``): :func:`arch_labels` gives one integer per disk, 0 for "in no arch";
:func:`arch_table` (a pandas DataFrame, one row per arch) and :func:`size_distribution` are
functions of those labels. The columns of the table are NumPy arrays underneath
(``table["span"].to_numpy()`` is a view, no copy).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = [
    "ARCH_TABLE_COLUMNS",
    "arch_labels",
    "arch_table",
    "arches_per_disk",
    "mutual_pairs",
    "size_distribution",
]


def _as_supports(left, right) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert support arrays to int64 of shape (N,)."""
    left = np.asarray(left)
    right = np.asarray(right)
    if left.ndim != 1 or right.shape != left.shape:
        raise ValueError(
            f"left and right must be 1-D arrays of the same shape (N,), got {left.shape} "
            f"and {right.shape}"
        )
    for name, a in (("left", left), ("right", right)):
        if a.size and not np.issubdtype(a.dtype, np.integer):
            if not np.all(np.equal(np.mod(a, 1), 0)):
                raise ValueError(f"{name} must hold integers, got dtype {a.dtype}")
    left = left.astype(np.int64, copy=False)
    right = right.astype(np.int64, copy=False)
    N = left.shape[0]
    idx = np.arange(N)
    for name, a in (("left", left), ("right", right)):
        bad = np.flatnonzero((a < -2) | (a >= N))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"{name}[{i}] = {int(a[i])}: supports must be -2, -1 or a disk index in "
                f"[0, {N})"
            )
        bad = np.flatnonzero(a == idx)
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"{name}[{i}] = {i}: a disk cannot support itself")
    bad = np.flatnonzero((left == right) & (left >= 0))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"disk {i} has disk {int(left[i])} as both its left and its right support"
        )
    return left, right


def _mutual_pairs(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    N = left.shape[0]
    src = np.concatenate([np.arange(N, dtype=np.int64)] * 2)
    dst = np.concatenate([left, right])
    keep = dst >= 0
    src, dst = src[keep], dst[keep]
    fwd = src * N + dst
    mutual = np.isin(fwd, dst * N + src)
    a, b = src[mutual], dst[mutual]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    pairs = np.unique(lo * N + hi) if lo.size else np.zeros(0, dtype=np.int64)
    if N == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return np.stack([pairs // N, pairs % N], axis=1).astype(np.int64)


def mutual_pairs(left, right) -> np.ndarray:
    """Mutually stable pairs of disks.

    Parameters
    ----------
    left, right : array_like of int, shape (N,)
        Support arrays (see module docstring).

    Returns
    -------
    pairs : ndarray of int64, shape (M, 2)
        Rows ``(i, j)`` with ``i < j``, ``j`` a support of ``i`` and ``i`` a support of ``j``,
        sorted lexicographically.
    """
    left, right = _as_supports(left, right)
    return _mutual_pairs(left, right)


def _components(left: np.ndarray, right: np.ndarray):
    """Components of the mutual-stability graph; raises on cycles."""
    N = left.shape[0]
    pairs = _mutual_pairs(left, right)
    if N == 0:
        return pairs, 0, np.zeros(0, dtype=np.int64)
    graph = coo_matrix(
        (np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(N, N)
    )
    ncomp, comp = connected_components(graph, directed=False)
    comp = comp.astype(np.int64)
    nodes = np.bincount(comp, minlength=ncomp)
    edges = np.bincount(comp[pairs[:, 0]], minlength=ncomp)
    cyc = np.flatnonzero(edges >= nodes)
    if cyc.size:
        members = np.flatnonzero(comp == cyc[0])
        raise ValueError(
            "invalid support arrays: the mutual-stability graph has a cycle through disks "
            f"{members.tolist()[:20]}; arches must be open chains"
        )
    return pairs, ncomp, comp


def arch_labels(left, right) -> np.ndarray:
    """Label every disk with the arch it belongs to.

    Parameters
    ----------
    left, right : array_like of int, shape (N,)
        Support arrays: ``k >= 0`` the disk supporting on that side, -1 a side wall or the
        base, -2 undefined (the module's convention).

    Returns
    -------
    labels : ndarray of int64, shape (N,)
        0 for a disk in no arch (it counts in ``n(1)``), ``1..K`` for the ``K`` arches
        (connected components of size >= 2 of the mutual-stability graph). Arches are
        numbered by their smallest disk index: arch 1 holds the lowest-indexed disk that is
        in any arch, and so on. The partition does not depend on the order of the disks;
        permuting the disks only permutes the labels.

    Raises
    ------
    ValueError
        Malformed support arrays, or a cycle in the mutual-stability graph.
    """
    left, right = _as_supports(left, right)
    N = left.shape[0]
    _, ncomp, comp = _components(left, right)
    labels = np.zeros(N, dtype=np.int64)
    if N == 0:
        return labels
    sizes = np.bincount(comp, minlength=ncomp)
    # smallest member of each component: first occurrence scanning disks in index order
    first = np.full(ncomp, N, dtype=np.int64)
    np.minimum.at(first, comp, np.arange(N, dtype=np.int64))
    arch_comps = np.flatnonzero(sizes >= 2)
    order = arch_comps[np.argsort(first[arch_comps], kind="stable")]
    new = np.zeros(ncomp, dtype=np.int64)
    new[order] = np.arange(1, order.size + 1)
    labels = new[comp]
    return labels


def size_distribution(labels) -> np.ndarray:
    """Arch size distribution ``n(s)``.

    Parameters
    ----------
    labels : array_like of int, shape (N,)
        Output of :func:`arch_labels` (0 = in no arch).

    Returns
    -------
    n : ndarray of int64, shape (s_max,)
        ``n[s - 1]`` is the number of arches of ``s`` disks for ``s >= 2`` and ``n[0]`` the
        number of disks in no arch, ``n(1)``. ``s_max`` is the largest arch size (1 when there
        is no arch). So ``sum_s s n(s) = N``.
    """
    labels = np.asarray(labels, dtype=np.int64)
    n1 = int(np.count_nonzero(labels == 0))
    sizes = np.bincount(labels[labels > 0])[1:]
    sizes = sizes[sizes > 0]
    smax = int(sizes.max()) if sizes.size else 1
    n = np.bincount(sizes, minlength=smax + 1)[1:].astype(np.int64)
    n[0] = n1
    return n


def arches_per_disk(labels) -> float:
    """Number of arches divided by the number of disks ``N`` (paper Fig. 4); nan for N = 0."""
    labels = np.asarray(labels, dtype=np.int64)
    if labels.size == 0:
        return float("nan")
    return np.unique(labels[labels > 0]).size / labels.size


#: Columns of :func:`arch_table`: name -> (meaning, unit).
ARCH_TABLE_COLUMNS = {
    "label": ("arch label, as in arch_labels", "-"),
    "size": ("number of disks s", "disks"),
    "left_end": ("index of the end disk with the smaller x", "-"),
    "right_end": ("index of the end disk with the larger x", "-"),
    "left_base": ("support of left_end outside the arch (disk index, -1 wall/base, -2 none)",
                  "-"),
    "right_base": ("support of right_end outside the arch (disk index, -1 wall/base, -2 none)",
                   "-"),
    "span": ("horizontal span |x(right_end) - x(left_end)|", "d"),
    "height": ("max(y) - min(y) over the arch's centres", "d"),
    "disks": ("int64 array of the arch's disk indices in chain order, left to right", "-"),
}


def arch_table(labels, positions, left, right) -> pd.DataFrame:
    """Per-arch properties, one row per arch, as a pandas DataFrame.

    Parameters
    ----------
    labels : array_like of int, shape (N,)
        Output of :func:`arch_labels` for the same ``left``, ``right`` (any relabelling of the
        arches is accepted, 0 must mean "in no arch").
    positions : array_like of float, shape (N, 2)
        Disk centres ``(x, y)`` [d].
    left, right : array_like of int, shape (N,)
        Support arrays.

    Returns
    -------
    table : pandas.DataFrame, K rows
        One row per arch, sorted by label, index ``0..K-1``. Every column is a NumPy array
        underneath (``table["size"].to_numpy()``; dtypes int64, float64 for ``span`` and
        ``height``, object for ``disks``); :data:`!ARCH_TABLE_COLUMNS` lists them with their
        units. Select like ``table[table["size"] == 3]``, ``table.groupby("size")["span"]``.

        - ``label`` : the arch label (dimensionless).
        - ``size`` : number of disks ``s`` [disks].
        - ``left_end``, ``right_end`` : disk indices of the two end disks of the chain, the one
          with the smaller ``x`` first (ties: smaller index first).
        - ``left_base``, ``right_base`` : the support of each end disk that is not its
          neighbour in the chain (the arch's bases, not drawn in the paper's Fig. 2): a disk
          index, -1 for a wall or the base, -2 if undefined.
        - ``span`` : horizontal span ``|x_right_end - x_left_end|`` [d] (Fig. 6).
        - ``height`` : ``max(y) - min(y)`` over the centres of the arch's disks [d], the
          vertical extent of the chain of centres.
        - ``disks`` : object column; each entry an int64 array of the arch's disk indices in
          chain order, from ``left_end`` to ``right_end``.

    Raises
    ------
    ValueError
        Labels inconsistent with the supports, or a cycle of mutually stable disks.
    """
    left, right = _as_supports(left, right)
    N = left.shape[0]
    labels = np.asarray(labels, dtype=np.int64)
    pos = np.asarray(positions, dtype=np.float64)
    if labels.shape != (N,):
        raise ValueError(f"labels must have shape ({N},), got {labels.shape}")
    if pos.shape != (N, 2):
        raise ValueError(f"positions must have shape ({N}, 2), got {pos.shape}")
    pairs, _, _ = _components(left, right)

    la, lb = labels[pairs[:, 0]], labels[pairs[:, 1]]
    bad = np.flatnonzero((la != lb) | (la <= 0))
    if bad.size:
        i, j = pairs[bad[0]]
        raise ValueError(
            f"labels inconsistent with supports: mutually stable disks {i} and {j} carry "
            f"labels {labels[i]} and {labels[j]}"
        )
    nb = np.full((N, 2), -1, dtype=np.int64)
    deg = np.zeros(N, dtype=np.int64)
    for i, j in pairs:
        nb[i, deg[i]] = j
        deg[i] += 1
        nb[j, deg[j]] = i
        deg[j] += 1
    isolated = np.flatnonzero((labels > 0) & (deg == 0))
    if isolated.size:
        i = int(isolated[0])
        raise ValueError(
            f"labels inconsistent with supports: disk {i} has label {labels[i]} but no "
            "mutually stable partner"
        )

    uniq = np.unique(labels[labels > 0])
    K = uniq.size
    cols = {
        "label": uniq.astype(np.int64),
        "size": np.zeros(K, dtype=np.int64),
        "left_end": np.zeros(K, dtype=np.int64),
        "right_end": np.zeros(K, dtype=np.int64),
        "left_base": np.zeros(K, dtype=np.int64),
        "right_base": np.zeros(K, dtype=np.int64),
        "span": np.zeros(K, dtype=np.float64),
        "height": np.zeros(K, dtype=np.float64),
        "disks": np.empty(K, dtype=object),
    }
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], uniq)
    ends_all = np.append(bounds[1:], N)
    for row, lab in enumerate(uniq):
        members = order[bounds[row] : ends_all[row]]
        ends = members[deg[members] == 1]
        if ends.size != 2:
            raise ValueError(
                f"arch {lab} (disks {members.tolist()[:20]}) is not a single open chain"
            )
        a, b = int(ends[0]), int(ends[1])
        if (pos[b, 0], b) < (pos[a, 0], a):
            a, b = b, a
        chain = [a]
        prev, cur = -1, a
        while len(chain) < members.size:
            n0, n1 = nb[cur]
            nxt = int(n1 if n0 == prev else n0)
            if nxt < 0:
                break
            chain.append(nxt)
            prev, cur = cur, nxt
        if len(chain) != members.size or chain[-1] != b:
            raise ValueError(
                f"labels inconsistent with supports: arch {lab} holds disks "
                f"{members.tolist()[:20]} but its chain is {chain[:20]}"
            )
        chain_arr = np.asarray(chain, dtype=np.int64)

        def base_of(end: int, neighbour: int) -> int:
            sup = (int(left[end]), int(right[end]))
            return sup[1] if sup[0] == neighbour else sup[0]

        cols["size"][row] = members.size
        cols["left_end"][row] = a
        cols["right_end"][row] = b
        cols["left_base"][row] = base_of(a, int(chain_arr[1]))
        cols["right_base"][row] = base_of(b, int(chain_arr[-2]))
        cols["span"][row] = abs(pos[b, 0] - pos[a, 0])
        ys = pos[chain_arr, 1]
        cols["height"][row] = ys.max() - ys.min()
        cols["disks"][row] = chain_arr
    return pd.DataFrame(cols, columns=list(ARCH_TABLE_COLUMNS))
