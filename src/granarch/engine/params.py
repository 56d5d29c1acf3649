"""Physical parameters: the contact law and the container.

Reduced units throughout: lengths in the disk diameter d, masses in the disk mass m, time in
sqrt(d/g). Every default is the value of Arevalo, Maza & Pugnaloni (2006), Sec. IV.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field


def _check_finite_nonneg(owner: str, name: str, value: float, positive: bool = False) -> None:
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise TypeError(f"{owner}.{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    if value < 0 or (positive and value == 0):
        need = "> 0" if positive else ">= 0"
        raise ValueError(f"{owner}.{name} must be {need}, got {value!r}")


@dataclass(frozen=True)
class ContactParams:
    """Contact law of the paper, Eqs. (2)-(6), used for disk-disk and disk-wall contacts.

    Walls and base are bodies of infinite mass and diameter with the same law.

    Parameters
    ----------
    kn : float
        Normal stiffness k_n [mg/d]. Paper: 1e5.
    gamma_n : float
        Normal damping gamma_n [m sqrt(g/d)], on the relative normal velocity, not scaled by
        a mass. Paper: 300 (e_n = 0.058 disk-disk).
    ks : float or None
        Tangential (static-friction spring) stiffness k_s [mg/d]. ``None``: 2/3 k_n as in the
        paper.
    gamma_s : float
        Tangential damping gamma_s [m sqrt(g/d)]. Paper: 200.
    mu : float
        Coulomb friction coefficient [1]. Paper: 0.5.
    """

    kn: float = 1.0e5
    gamma_n: float = 300.0
    ks: float | None = None
    gamma_s: float = 200.0
    mu: float = 0.5

    def __post_init__(self) -> None:
        if self.ks is None:
            object.__setattr__(self, "ks", 2.0 / 3.0 * self.kn)
        _check_finite_nonneg("ContactParams", "kn", self.kn, positive=True)
        for name in ("gamma_n", "ks", "gamma_s", "mu"):
            _check_finite_nonneg("ContactParams", name, getattr(self, name))

    def contact_time(self, mass: float = 1.0, wall: bool = False) -> float:
        """Duration of a head-on collision [sqrt(d/g)] of two disks of ``mass`` (or one disk
        and a wall), for the unclipped linear spring-dashpot: ``pi / omega`` with
        ``omega^2 = k_n/m_eff - (gamma_n / 2 m_eff)^2``.

        For an overdamped contact (``omega^2 <= 0``) the undamped half period
        ``pi sqrt(m_eff/k_n)`` is returned: the stiffness still sets the fastest time scale.
        """
        meff = mass if wall else mass / 2.0
        w0sq = self.kn / meff
        beta = self.gamma_n / (2.0 * meff)
        wsq = w0sq - beta * beta
        return math.pi / math.sqrt(wsq if wsq > 0 else w0sq)

    def restitution(self, mass: float = 1.0, wall: bool = False) -> float:
        """Analytic normal restitution coefficient of the unclipped model,
        ``e_n = exp(-beta pi / omega)``; 0 when overdamped. Paper values: 0.058 (disk-disk),
        0.184 (disk-wall) at unit mass."""
        meff = mass if wall else mass / 2.0
        beta = self.gamma_n / (2.0 * meff)
        wsq = self.kn / meff - beta * beta
        if wsq <= 0:
            return 0.0
        return math.exp(-beta * math.pi / math.sqrt(wsq))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Box:
    """The container: a flat base and two flat side walls that move together vertically.

    Parameters
    ----------
    width : float
        Distance between the side walls [d]; the left wall is at x = 0, the right one at
        x = width. Paper: 13.91.
    walls : bool
        Side walls present (both). Use ``left_wall``/``right_wall`` to switch one alone.
    base : bool
        Flat base present, at y = ``base_y`` at rest.
    base_y : float
        Height of the base at rest [d].
    ceiling : float
        A disk whose centre rises above this height [d] has escaped: the run stops with an
        error naming it.
    left_wall, right_wall : bool or None
        Per-wall override of ``walls``.
    """

    width: float = 13.91
    walls: bool = True
    base: bool = True
    base_y: float = 0.0
    ceiling: float = 1.0e4
    left_wall: bool | None = None
    right_wall: bool | None = None
    _flags: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_finite_nonneg("Box", "width", self.width, positive=True)
        if not math.isfinite(self.base_y):
            raise ValueError(f"Box.base_y must be finite, got {self.base_y!r}")
        if not math.isfinite(self.ceiling) or self.ceiling <= self.base_y:
            raise ValueError(f"Box.ceiling must be finite and above base_y, got {self.ceiling!r}")
        left = self.walls if self.left_wall is None else self.left_wall
        right = self.walls if self.right_wall is None else self.right_wall
        object.__setattr__(self, "_flags", (bool(self.base), bool(left), bool(right)))

    @property
    def has_base(self) -> bool:
        return self._flags[0]

    @property
    def has_left(self) -> bool:
        return self._flags[1]

    @property
    def has_right(self) -> bool:
        return self._flags[2]

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("_flags")
        return d
