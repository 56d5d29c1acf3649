"""The contact-chord test of Sec. III, written once for the dynamic protocol and the static
criteria.

A disk ``i`` is stable on two contacts, one on each side, when its centre lies strictly above
the *contact chord*, the segment joining the two contact points, evaluated at ``x = x_i``.

Contact points:

- disk-disk: the point on the line of centres where the radical line of the two circles
  crosses it, at distance ``(D^2 + r_i^2 - r_j^2) / (2 D)`` from ``i`` (``D`` the distance of
  centres). For overlapping disks this is the middle of the overlap lens; for disks that
  just touch it is the touching point; for a small gap (measured positions) it stays between
  the centres.
- side wall: the point of the wall at the height of ``i``'s centre, ``(0, y_i)`` or
  ``(W, y_i)``. So "wall + disk j" is stable exactly when ``j``'s contact point is below the
  centre of ``i``.
- base: a disk touching the base is stable by itself (no chord needed).
- an outlet's corner (``granarch.Box(outlet_width=...)``): the corner point itself; a corner
  below the centre is a side support like a wall (:func:`stable_on_point_and_disk`).
"""

from __future__ import annotations

from ..jit import jit


@jit(inline="always")
def contact_point(xi, yi, ri, xj, yj, rj):
    """Contact point of disk ``i`` with disk ``j`` [d], on the line of centres.

    ``a / D = (D^2 + r_i^2 - r_j^2) / (2 D^2)``: no square root needed.
    """
    dx = xj - xi
    dy = yj - yi
    dsq = dx * dx + dy * dy
    if dsq <= 0.0:
        return xi, yi
    if ri == rj:  # equal disks: the middle of the centres, no division
        return xi + 0.5 * dx, yi + 0.5 * dy
    f = (dsq + ri * ri - rj * rj) / (2.0 * dsq)
    return xi + f * dx, yi + f * dy


@jit(inline="always")
def above_chord(xi, yi, pxl, pyl, pxr, pyr):
    """True when the centre ``(xi, yi)`` is strictly above the segment from the left contact
    point ``(pxl, pyl)`` to the right one ``(pxr, pyr)`` at ``x = xi``.

    A degenerate chord (right point not to the right of the left one) never stabilises.
    Written without division: ``(y_i - y_l) (x_r - x_l) > (y_r - y_l) (x_i - x_l)``.
    """
    den = pxr - pxl
    if den <= 0.0:
        return False
    return (yi - pyl) * den > (pyr - pyl) * (xi - pxl)


@jit(inline="always")
def stable_on_disks(xi, yi, ri, xl, yl, rl, xr, yr, rr):
    """Chord test for disk ``i`` on a left disk ``l`` and a right disk ``r``."""
    pxl, pyl = contact_point(xi, yi, ri, xl, yl, rl)
    pxr, pyr = contact_point(xi, yi, ri, xr, yr, rr)
    return above_chord(xi, yi, pxl, pyl, pxr, pyr)


@jit(inline="always")
def stable_on_wall_and_disk(xi, yi, ri, xj, yj, rj, wall_x, wall_is_left):
    """Chord test for disk ``i`` on a side wall at ``x = wall_x`` and disk ``j`` on the other
    side (the wall's contact point sits at the height of ``i``'s centre)."""
    px, py = contact_point(xi, yi, ri, xj, yj, rj)
    if wall_is_left:
        return above_chord(xi, yi, wall_x, yi, px, py)
    return above_chord(xi, yi, px, py, wall_x, yi)


@jit(inline="always")
def stable_on_point_and_disk(xi, yi, ri, xj, yj, rj, qx, qy, q_is_left):
    """Chord test for disk ``i`` on a wall support whose contact point is ``(qx, qy)`` (a
    side wall's ``(wall_x, y_i)``, or an outlet's corner) and disk ``j`` on the other side;
    the same arithmetic as :func:`stable_on_wall_and_disk` for ``qy = y_i``."""
    px, py = contact_point(xi, yi, ri, xj, yj, rj)
    if q_is_left:
        return above_chord(xi, yi, qx, qy, px, py)
    return above_chord(xi, yi, px, py, qx, qy)
