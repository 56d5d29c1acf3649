"""The contact law, Eqs. (2)-(6) of the paper, written once.

Every contact, disk-disk and disk-wall, goes through :func:`contact_force`. It works on
plain floats (no arrays: array arguments to small helpers keep reference counting in the hot
loop) and knows nothing of geometry: the caller supplies the overlap, the normal and
tangential relative velocities at the contact and the stored shear displacement.

Conventions (reduced units: mass m, diameter d, time sqrt(d/g)):

- ``xi`` [d] overlap, positive in contact.
- ``vn`` [d sqrt(g/d)] normal relative velocity, positive when the two bodies separate.
- ``vt`` [same] tangential relative velocity of the contact points, Eq. (6), including
  both spins.
- ``zeta`` [d] shear displacement, Eq. (5), integrated from the start of the contact.

Normal force, Eq. (2): ``F_n = k_n xi - gamma_n vn``. It is **not** clipped at zero: the
paper's e_n = 0.058 is the unclipped model's value, and clipping would give 0.217.

Tangential force, Eqs. (3)-(4): the static-friction spring-dashpot
``F_s = -k_s zeta - gamma_s vt`` capped by Coulomb, ``|F_t| <= mu |F_n|``. When the cap is
hit the contact slides and zeta is rescaled so that the spring-dashpot force equals the capped
force exactly, ``-k_s zeta - gamma_s vt = F_t`` (the choice of LAMMPS' ``gran/hooke/history``,
so the two engines can be compared side by side). The sign of the sliding force is the sign
of ``F_s`` (it opposes the elastic-plus-viscous trial force), which is Eq. (3) read with
``sgn(F_s)``.
"""

from __future__ import annotations

from ..jit import jit


@jit(inline="always")
def contact_force(xi, vn, vt, zeta, dt, kn, gn, ks, gs, mu):
    """Normal and tangential force of one contact and its updated shear displacement.

    Parameters
    ----------
    xi : float
        Overlap [d]; the caller only calls this for ``xi > 0``.
    vn, vt : float
        Normal (separating positive) and tangential relative velocity [sqrt(g d)].
    zeta : float
        Shear displacement before this step [d] (0 for a new contact).
    dt : float
        Time step [sqrt(d/g)].
    kn, gn, ks, gs, mu : float
        Contact parameters, see :class:`granarch.ContactParams`.

    Returns
    -------
    fn, ft, zeta : float
        Normal force (along the normal, repulsive positive) [mg], tangential force (along the
        tangent used for ``vt``) [mg], and the new shear displacement [d].
    """
    fn = kn * xi - gn * vn
    zeta = zeta + vt * dt
    ft = -ks * zeta - gs * vt
    cap = mu * abs(fn)
    if abs(ft) > cap:
        ft = cap if ft > 0.0 else -cap
        if ks > 0.0:
            zeta = -(ft + gs * vt) / ks
        else:
            zeta = 0.0
    return fn, ft, zeta
