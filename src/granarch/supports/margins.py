"""The exact skip's margins, as numbers: how far the disks a support test reads may move
before its outcome can change, and the drift's gates on the budgets.

The rules (:mod:`granarch.supports.protocol`) compute a rechecked disk's margin with these,
written out in their loop (``_apply_rules``); the rechecks that ask for it, and what the
margins bound, are :func:`granarch.engine.skip.recheck_supports`; the drift
(:func:`granarch.engine.integrate.drift`) keeps the gates (:func:`gate2_of`).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import jit
from .geometry import contact_point

__all__ = ["EPS_CAP", "GATE_ALWAYS", "GATE_UNKNOWN", "RESET", "SAFE", "SLACK", "gate2_of"]

# skip margins: a test within SLACK [d] of flipping is never trusted (rounding of the
# positions and of the tests is below 1e-12 d for coordinates up to 1e4 d); the margin of a
# disk with a chord or a side test (cases b, c, d) is at most EPS_CAP r_i, which keeps the
# contact points' bound linear
SLACK = 1e-9
EPS_CAP = 0.05
SAFE = 0.999
RESET = 100.0

# the gate (gate2_of) of a disk whose budget, mode or reference moved since the drift last
# set it, and of one whose budget test must run every step (no room for a gate)
GATE_UNKNOWN = -1.0
GATE_ALWAYS = -2.0


@jit(inline="always")
def gate2_of(budget2, rx, ry, sx, sy):
    """The squared displacement [d²] from the list reference ``(rx, ry)`` [d] below which a
    disk cannot have used up its budget ``budget2`` [d²] from its skip reference ``(sx, sy)``
    [d] (see :func:`granarch.engine.skip.recheck_supports`; the time loop's drift keeps the gates).

    From ``|x - s| <= |x - r| + |r - s|`` and ``(a + e)**2 <= 2 a**2 + 2 e**2``: while
    ``|x - r|**2 < budget2 / 2 - |r - s|**2``, ``|x - s|**2 < budget2``. The drift computes
    ``|x - r|**2`` anyway (the rebuild trigger), so a disk under its gate skips the budget
    test (three loads and its arithmetic) exactly, without a square root here. Every
    rounding in both tests is relative (below 1e-15 of the numbers): the gate is lowered by
    ``SLACK`` times them, so the test in floating point never fires for a disk under its
    gate. ``GATE_ALWAYS`` when there is no room.
    """
    if budget2 == np.inf:  # nothing to use up
        return np.inf
    ex = rx - sx
    ey = ry - sy
    e2 = ex * ex + ey * ey
    gate = 0.5 * budget2 - e2 - SLACK * (budget2 + e2)
    return gate if gate > 0.0 else GATE_ALWAYS


@jit(inline="always")
def _point_factor(xi, yi, ri, xj, yj, rj, cap):
    """A bound ``a`` on how far the contact point of ``i`` with ``j`` moves, ``< a eps``,
    when both centres move less than ``eps <= cap`` [d]; ``inf`` when not bounded.

    ``p = (1 - f) x_i + f x_j``, ``f = 1/2 + (r_i^2 - r_j^2) / (2 D^2)``: ``|dp| <=
    (|1 - f| + |f| + 2 |df|) eps + D |df|`` and ``|df| <= |r_i^2 - r_j^2| 2 eps / D_min^3``,
    ``D_min = D - 2 cap``.
    """
    if ri == rj:
        return 1.0
    dx = xj - xi
    dy = yj - yi
    dd = math.sqrt(dx * dx + dy * dy)
    dmin = dd - 2.0 * cap
    if dmin <= 0.5 * dd:
        return np.inf
    f = 0.5 + (ri * ri - rj * rj) / (2.0 * dd * dd)
    c = 2.0 * abs(ri * ri - rj * rj) / (dmin * dmin * dmin)  # |df| / eps
    return abs(1.0 - f) + abs(f) + 2.0 * c * cap + c * dd


@jit(inline="always")
def _chord_slack(xi, yi, pxl, pyl, pxr, pyr, al, ar, cap, want):
    """Distance [d] every disk may move (below ``cap``) while
    :func:`~granarch.supports.geometry.above_chord` keeps the outcome ``want``; 0 when it may
    not.

    With ``u = p_r - p_l``, ``w = c - p_l`` the test is ``u_x > 0`` and ``u x w > 0``; the
    contact points move less than ``al eps``, ``ar eps`` and the centre less than ``eps``, so
    ``|du| < (al + ar) eps``, ``|dw| < (1 + al) eps`` and ``|d(u x w)| < eps K`` with
    ``K = (al + ar) |w| + (1 + al) |u| + (al + ar) (1 + al) cap``.
    """
    ux = pxr - pxl
    uy = pyr - pyl
    wx = xi - pxl
    wy = yi - pyl
    cross = wy * ux - uy * wx
    s = al + ar
    kk = s * math.sqrt(wx * wx + wy * wy) + (1.0 + al) * math.sqrt(ux * ux + uy * uy) \
        + s * (1.0 + al) * cap
    m_den = ux / s
    m_cross = cross / kk
    if want:
        return max(0.0, min(m_den, m_cross))
    return max(0.0, -m_den, -m_cross)


@jit(inline="always")
def _disks_chord_slack(xi, yi, ri, xl, yl, rl, xr, yr, rr, cap, want):
    """:func:`_chord_slack` of :func:`~granarch.supports.geometry.stable_on_disks`."""
    pxl, pyl = contact_point(xi, yi, ri, xl, yl, rl)
    pxr, pyr = contact_point(xi, yi, ri, xr, yr, rr)
    al = _point_factor(xi, yi, ri, xl, yl, rl, cap)
    ar = _point_factor(xi, yi, ri, xr, yr, rr, cap)
    if not (al < np.inf and ar < np.inf):
        return 0.0
    return _chord_slack(xi, yi, pxl, pyl, pxr, pyr, al, ar, cap, want)


@jit(inline="always")
def _wall_chord_slack(xi, yi, ri, xj, yj, rj, qx, qy, aq, q_is_left, cap, want):
    """:func:`_chord_slack` of :func:`~granarch.supports.geometry.stable_on_point_and_disk`: a
    wall support's point ``(qx, qy)`` that moves less than ``aq eps`` (``aq = 1``: a side wall's
    point, at the centre's height; ``aq = 0``: an outlet's corner, fixed)."""
    px, py = contact_point(xi, yi, ri, xj, yj, rj)
    a = _point_factor(xi, yi, ri, xj, yj, rj, cap)
    if not (a < np.inf):
        return 0.0
    if q_is_left:
        return _chord_slack(xi, yi, qx, qy, px, py, aq, a, cap, want)
    return _chord_slack(xi, yi, px, py, qx, qy, a, aq, cap, want)
