"""Neighbour search: a cell list builds a Verlet list with a skin.

The Verlet list is stored in CSR form, one row per disk ``i`` holding the partners
``j > i`` whose centres are closer than ``r_i + r_j + skin``. It is rebuilt only when some
disk has moved more than ``skin / 2`` since the last build (the displacement trigger lives in
the time loop). The tangential history of every pair (shear displacement ``zeta`` and the
step at which the contact began, ``since``; ``-1`` when not in contact) is carried over from the
old list to the new one, so contact history survives rebuilds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..jit import jit

__all__ = ["VerletList", "build_verlet"]


class VerletList(NamedTuple):
    """The Verlet list in CSR form with the pair history (see :func:`build_verlet`)."""

    start: np.ndarray  #: (N+1,) int64: row starts of the half list
    j: np.ndarray  #: (M,) int64: partner ``j > i`` of each pair
    zeta: np.ndarray  #: (M,) float: shear displacement of each pair [d]
    since: np.ndarray  #: (M,) int64: step at which the contact began (-1: not in contact)
    full_start: np.ndarray  #: (N+1,) int32: row starts of the symmetric list
    full_j: np.ndarray  #: (2M,) int32: every partner of ``i``, both ways
    full_p: np.ndarray  #: (2M,) int32: the pair of each entry in the half list


@jit
def build_verlet(pos, radius, skin, old_start, old_j, old_zeta, old_since):
    """Build the Verlet list with a cell list and transfer the pair history.

    Parameters
    ----------
    pos : (N, 2) float array
        Centres [d].
    radius : (N,) float array
        Radii [d].
    skin : float
        Verlet skin [d].
    old_start, old_j, old_zeta, old_since : arrays
        The previous list (CSR row starts (N+1,), partners, shear displacement, contact start
        step). Pass a list with ``old_start`` all zero for none.

    Returns
    -------
    VerletList
        The half list (``start``, ``j``, ``zeta``, ``since``) and the same pairs as a symmetric
        list (``full_*``: every partner of ``i``, both ways), each entry pointing to its pair
        ``p`` in the half list: the support protocol searches the contacts of one disk there
        (32-bit: only the few disks that search read it, each from a cold cache line; the
        gain of half the bytes is in the table of ``docs/performance.md``).
    """
    n = pos.shape[0]
    rmax = 0.0
    xmin = np.inf
    xmax = -np.inf
    ymin = np.inf
    ymax = -np.inf
    for i in range(n):
        x = pos[i, 0]
        y = pos[i, 1]
        if radius[i] > rmax:
            rmax = radius[i]
        xmin = min(xmin, x)
        xmax = max(xmax, x)
        ymin = min(ymin, y)
        ymax = max(ymax, y)
    cs = 2.0 * rmax + skin
    # keep the grid at most ~4 cells a disk (a few disks far away must not blow it up)
    while True:
        ncx = int((xmax - xmin) / cs) + 1
        ncy = int((ymax - ymin) / cs) + 1
        if ncx * ncy <= 4 * n + 16:
            break
        cs *= 1.5
    ncell = ncx * ncy
    cell = np.empty(n, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        cx = int((pos[i, 0] - xmin) / cs)
        cy = int((pos[i, 1] - ymin) / cs)
        c = cy * ncx + cx
        cell[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    members = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        members[fill[c]] = i
        fill[c] += 1

    cap = 4 * n + 16
    start = np.empty(n + 1, np.int64)
    nbr = np.empty(cap, np.int64)
    m = 0
    for i in range(n):
        start[i] = m
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radius[i]
        cx = cell[i] % ncx
        cy = cell[i] // ncx
        for oy in range(-1, 2):
            yy = cy + oy
            if yy < 0 or yy >= ncy:
                continue
            for ox in range(-1, 2):
                xx = cx + ox
                if xx < 0 or xx >= ncx:
                    continue
                c = yy * ncx + xx
                for q in range(count[c], count[c + 1]):
                    j = members[q]
                    if j <= i:
                        continue
                    dx = xi - pos[j, 0]
                    dy = yi - pos[j, 1]
                    rc = ri + radius[j] + skin
                    if dx * dx + dy * dy < rc * rc:
                        if m == cap:
                            cap *= 2
                            grown = np.empty(cap, np.int64)
                            grown[:m] = nbr[:m]
                            nbr = grown
                        nbr[m] = j
                        m += 1
    start[n] = m
    nbr = nbr[:m].copy()
    zeta = np.zeros(m, np.float64)
    since = np.full(m, -1, np.int64)
    # history transfer: rows are short, a linear search of the old row is cheapest
    for i in range(n):
        a = old_start[i]
        b = old_start[i + 1]
        if a == b:
            continue
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            for q in range(a, b):
                if old_j[q] == j:
                    if old_since[q] >= 0:
                        zeta[p] = old_zeta[q]
                        since[p] = old_since[q]
                    break
    full_start = np.zeros(n + 1, np.int32)
    for i in range(n):
        full_start[i + 1] += start[i + 1] - start[i]
        for p in range(start[i], start[i + 1]):
            full_start[nbr[p] + 1] += 1
    for i in range(n):
        full_start[i + 1] += full_start[i]
    fill = full_start[:-1].copy()
    full_j = np.empty(2 * m, np.int32)
    full_p = np.empty(2 * m, np.int32)
    for i in range(n):
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            full_j[fill[i]] = j
            full_p[fill[i]] = p
            fill[i] += 1
            full_j[fill[j]] = i
            full_p[fill[j]] = p
            fill[j] += 1
    return VerletList(start, nbr, zeta, since, full_start, full_j, full_p)
