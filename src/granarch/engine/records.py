"""The arrays the kernels pass around, as named records (compiled kernels take them as
Numba named tuples: one argument for many arrays, each field read at no cost).

The time loop (:mod:`granarch.engine.kernel`) builds them from the arrays a
:class:`~granarch.engine.simulation.Simulation` holds; every field is a view of those
arrays, so a kernel that writes a field writes the simulation's state.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Disks", "WallContacts"]


class Disks(NamedTuple):
    """The disks: their motion, the forces on them, and their constant properties."""

    pos: np.ndarray  #: (N, 2) float: centres [d]
    vel: np.ndarray  #: (N, 2) float: velocities [sqrt(g d)]
    omega: np.ndarray  #: (N,) float: spins [sqrt(g/d)]
    force: np.ndarray  #: (N, 2) float: contact forces [mg] (gravity excluded)
    torque: np.ndarray  #: (N,) float: contact torques [mg d]
    radius: np.ndarray  #: (N,) float: radii [d]
    inv_mass: np.ndarray  #: (N,) float: inverse masses [1/m]
    inv_inertia: np.ndarray  #: (N,) float: inverse moments of inertia [1/(m d²)]


class WallContacts(NamedTuple):
    """The history of each disk's contacts with the base and the walls, one column each:
    base, left wall, right wall (and, with an outlet, the base's right segment)."""

    zeta: np.ndarray  #: (N, 3 or 4) float: shear displacement of each contact [d]
    since: np.ndarray  #: (N, 3 or 4) int64: step at which the contact began (-1: none)
