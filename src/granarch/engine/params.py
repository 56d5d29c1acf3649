"""Physical parameters: the contact law and the container, and the one way parameters are
declared and validated.

Reduced units throughout: lengths in the disk diameter d, masses in the disk mass m, time in
sqrt(d/g). Every default is the value of Arevalo, Maza & Pugnaloni (2006), Sec. IV.

Every parameter is declared once, as a dataclass field made by :func:`param`: its default,
its unit and its allowed values (a :class:`Spec`). :func:`validate` checks an instance
against those declarations; the run config (:mod:`granarch.io.config`) declares its own
sections the same way and uses :class:`ContactParams` itself as its ``contact`` section.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["DAMPING_BOUND", "DT_PER_CONTACT", "RUN_OVERLAP_BOUND", "STATIC_OVERLAP_BOUND",
           "WALL_STEP_BOUND", "wall_speed_problem",
           "VIBRATION_STEPS", "Box",
           "ContactParams", "ParameterError", "ParameterTypeError", "Spec", "param", "specs",
           "time_step_problem", "validate"]


class ParameterError(ValueError):
    """A parameter given a value it may not take.

    Attributes
    ----------
    owner : str
        Where the parameter lives (``"ContactParams"``, a config section such as ``"bed"``).
    name : str
        The parameter.
    problem : str
        What is wrong, e.g. ``"must be > 0, got -1.0"``.
    """

    def __init__(self, owner: str, name: str, problem: str):
        self.owner, self.name, self.problem = owner, name, problem
        super().__init__(f"{owner}.{name} {problem}" if owner else f"{name} {problem}")


class ParameterTypeError(ParameterError, TypeError):
    """A parameter of the wrong type (a string where a number is needed)."""


@dataclass(frozen=True)
class Spec:
    """The unit and the allowed values of one parameter.

    Parameters
    ----------
    unit : str
        Reduced unit, e.g. ``"mg/d"``; ``"1"`` for a pure number.
    kind : {"real", "integer", "bool", "choice", "text"}
        A finite real number (converted to ``float``), an integer (an integral float is
        converted to ``int``), ``True``/``False``, one of ``choices``, or a non-empty string.
    lo, hi : float, optional
        Bounds of a number.
    lo_open, hi_open : bool
        Strict bounds (``> lo``, ``< hi``).
    choices : tuple of str
        The allowed values of a ``"choice"``.
    optional : bool
        ``None`` is allowed (it stands for a default derived from other parameters).
    """

    unit: str = "1"
    kind: str = "real"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    optional: bool = False

    def _fmt(self, bound: float) -> str:
        return str(int(bound)) if self.kind == "integer" else f"{bound:g}"

    def describe(self) -> str:
        """The allowed values in words, e.g. ``"real > 0"``, ``"integer >= 1"``."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "text":
            return "a non-empty string"
        parts = [self.kind]
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self._fmt(self.lo)}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self._fmt(self.hi)}")
        return " ".join(parts)

    def check(self, value: Any) -> tuple[Any, type[ParameterError] | None, str]:
        """Convert ``value`` and say what is wrong with it.

        Returns
        -------
        value
            The value converted (``float`` for a real, ``int`` for an integer).
        error : type or None
            :class:`ParameterTypeError` (wrong type), :class:`ParameterError` (out of
            range), or None when the value is allowed.
        problem : str
            The problem in words ("must be > 0, got -1.0"); empty when allowed.
        """
        if value is None and self.optional:
            return value, None, ""
        if self.kind == "bool":
            if not isinstance(value, bool):
                return value, ParameterTypeError, f"must be true or false, got {value!r}"
            return value, None, ""
        if self.kind == "choice":
            if value not in self.choices:
                return value, ParameterError, f"must be one of {self.choices}, got {value!r}"
            return value, None, ""
        if self.kind == "text":
            if not isinstance(value, str) or not value:
                return value, ParameterTypeError, f"must be a non-empty string, got {value!r}"
            return value, None, ""
        integer = self.kind == "integer"
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            kind = "an integer" if integer else "a number"
            return value, ParameterTypeError, f"must be {kind}, got {value!r}"
        if integer:
            if not isinstance(value, numbers.Integral):
                if not float(value).is_integer():
                    return value, ParameterError, f"must be an integer, got {value!r}"
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                return value, ParameterError, f"must be finite, got {value!r}"
        for bound, is_open, below in ((self.lo, self.lo_open, True),
                                      (self.hi, self.hi_open, False)):
            if bound is None:
                continue
            ok = ((value > bound if is_open else value >= bound) if below
                  else (value < bound if is_open else value <= bound))
            if not ok:
                op = (">" if is_open else ">=") if below else ("<" if is_open else "<=")
                return value, ParameterError, f"must be {op} {self._fmt(bound)}, got {value!r}"
        return value, None, ""


def param(default: Any, unit: str = "1", **spec: Any) -> Any:
    """Declare a dataclass field with its default, unit and allowed values (see :class:`Spec`).

    Examples
    --------
    >>> kn: float = param(1.0e5, "mg/d", lo=0, lo_open=True)
    """
    return field(default=default, metadata={"spec": Spec(unit, **spec)})


def specs(cls_or_obj) -> dict[str, Spec]:
    """The declared :class:`Spec` of every field of a dataclass, by name, in field order."""
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls_or_obj)
            if "spec" in f.metadata}


def validate(obj, owner: str) -> None:
    """Check and convert every declared field of the frozen dataclass ``obj`` in place.

    Parameters
    ----------
    obj : dataclass instance
        Fields made by :func:`param`; converted values are written back.
    owner : str
        Named in the error before the field (``"ContactParams"`` -> ``ContactParams.kn``).

    Raises
    ------
    ParameterTypeError
        A value of the wrong type (a ``TypeError`` and a ``ValueError``).
    ParameterError
        A value out of its allowed range; the message names ``owner.name``.
    """
    for name, spec in specs(obj).items():
        value, error, problem = spec.check(getattr(obj, name))
        if error is not None:
            raise error(owner, name, problem)
        object.__setattr__(obj, name, value)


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

    kn: float = param(1.0e5, "mg/d", lo=0, lo_open=True)
    gamma_n: float = param(300.0, "m sqrt(g/d)", lo=0)
    ks: float | None = param(None, "mg/d", lo=0, optional=True)
    gamma_s: float = param(200.0, "m sqrt(g/d)", lo=0)
    mu: float = param(0.5, "1", lo=0)
    # ks was left out (None) and is 2/3 kn; not part of the law's identity (compare=False)
    _ks_from_kn: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        validate(self, "ContactParams")
        if self.ks is None:  # the paper's k_s = 2/3 k_n
            object.__setattr__(self, "_ks_from_kn", True)
            object.__setattr__(self, "ks", 2.0 / 3.0 * self.kn)

    @property
    def ks_follows_kn(self) -> bool:
        """``ks`` was left out and is the paper's ``2/3 kn``: a changed ``kn`` (in
        :meth:`granarch.io.config.RunConfig.replace`) changes it too."""
        return self._ks_from_kn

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
        """The five parameters, ``ks`` resolved; ``ContactParams(**d)`` rebuilds the law."""
        d = asdict(self)
        d.pop("_ks_from_kn")
        return d


#: steps per contact: ``dt`` is at most ``t_c / DT_PER_CONTACT`` for the normal spring [1]
DT_PER_CONTACT = 20.0
#: largest stability number ``(k dt^2 + 2 gamma dt) / M`` of either spring [1]; the explicit
#: step of one spring-dashpot is unstable from 4 (docs/engine.md, "Stability")
DAMPING_BOUND = 1.0
#: largest static overlap of one disk resting on the base, ``m g / k_n`` [d]
STATIC_OVERLAP_BOUND = 0.05
#: largest overlap [d] of a disk pair or a disk and a wall at a chunk boundary of a run
RUN_OVERLAP_BOUND = 0.1
#: the most the base and walls may move in one time step [d]: a faster wall (a huge Γ) runs
#: through the disks between two steps
WALL_STEP_BOUND = 0.01
#: fewest steps in one period of a vibration: a frequency f needs f dt <= 1/VIBRATION_STEPS
VIBRATION_STEPS = 20.0


def time_step_problem(params: ContactParams, dt: float, *, mass_min: float = 1.0,
                      mass_max: float | None = None, gravity: float = 1.0, prefix: str = "",
                      dt_name: str = "dt") -> tuple[str, str] | None:
    """What makes ``dt`` unstable or inaccurate for the contact law, or None when it is fine.

    Four checks, each against a documented bound (docs/engine.md, "Stability"):

    1. the normal contact time ``t_c = pi / sqrt(k_n/M - (gamma_n / 2M)^2)`` (the undamped
       ``pi sqrt(M/k_n)`` when over-damped) of the lightest pair and of the lightest disk on a
       wall: ``dt <= t_c /`` :data:`DT_PER_CONTACT`;
    2. the explicit step of the normal spring-dashpot, ``(k_n dt^2 + 2 gamma_n dt) / M <=``
       :data:`DAMPING_BOUND` with ``M = m/2`` (pair) or ``m`` (wall);
    3. the same for the tangential one, ``(k_s dt^2 + 2 gamma_s dt) / M_t <=``
       :data:`DAMPING_BOUND`, with the tangential mass of a pair ``M_t = m/6`` or of a disk on
       a wall ``m/3`` (translation and rotation of disks, ``I = m r^2 / 2``);
    4. the static overlap of the heaviest disk on the base, ``m g / k_n <=``
       :data:`STATIC_OVERLAP_BOUND`.

    Parameters
    ----------
    params : ContactParams
        The contact law.
    dt : float
        Time step [sqrt(d/g)].
    mass_min, mass_max : float
        Smallest and largest disk mass [m]; ``mass_max`` defaults to ``mass_min``.
    gravity : float
        Gravitational acceleration [g] (0: no static overlap to check).
    prefix : str
        Put before the contact parameters' names in the message (``"contact."``).
    dt_name : str
        The name of the time step in the message (``"integration.dt"``).

    Returns
    -------
    (name, message) or None
        The parameter most likely to blame (``"dt"``, ``"gamma_s"``, ``"kn"``, ...) and the
        whole message, which names it, its value and the bound.
    """
    mass_max = mass_min if mass_max is None else mass_max
    if not mass_min > 0.0:
        return "mass", (f"the smallest disk mass must be > 0 (from its radius, (2 r)^2), "
                        f"got {mass_min!r}")
    kn, gn, ks, gs = params.kn, params.gamma_n, params.ks, params.gamma_s
    tc = min(params.contact_time(mass_min), params.contact_time(mass_min, wall=True))
    if dt > tc / DT_PER_CONTACT:
        return dt_name, (
            f"{dt_name} = {dt:g} is larger than 1/{DT_PER_CONTACT:g} of the contact time "
            f"{tc:.4g} implied by {prefix}kn = {kn:g}, {prefix}gamma_n = {gn:g} and the "
            f"smallest mass {mass_min:g}: use {dt_name} <= {tc / DT_PER_CONTACT:.3g}")
    for spring, k, gamma, meff, who in (
            ("normal", kn, gn, mass_min / 2.0, "a pair"),
            ("tangential", ks, gs, mass_min / 6.0, "a pair, rotation included")):
        number = (k * dt * dt + 2.0 * gamma * dt) / meff
        if number <= DAMPING_BOUND:
            continue
        kname, gname = ("kn", "gamma_n") if spring == "normal" else ("ks", "gamma_s")
        damped = 2.0 * gamma * dt >= k * dt * dt
        name = gname if damped else kname
        # the largest gamma (at this dt) and the largest dt (at these k, gamma) allowed
        g_ok = max(0.0, (DAMPING_BOUND * meff - k * dt * dt) / (2.0 * dt))
        dt_ok = ((math.sqrt(gamma * gamma + k * DAMPING_BOUND * meff) - gamma) / k if k > 0
                 else DAMPING_BOUND * meff / (2.0 * gamma))
        return name, (
            f"{prefix}{name} = {params.to_dict()[name]:g} is too large for {dt_name} = "
            f"{dt:g}: the explicit step of the {spring} spring-dashpot ({prefix}{kname} = "
            f"{k:g}, {prefix}{gname} = {gamma:g}) on the smallest effective mass M = "
            f"{meff:.4g} ({who}) has (k dt^2 + 2 gamma dt) / M = {number:.3g}, above "
            f"{DAMPING_BOUND:g} (unstable above 4): use "
            f"{prefix}{gname} <= {g_ok:.3g} or {dt_name} <= {dt_ok:.3g}")
    static = mass_max * abs(gravity) / kn
    if static > STATIC_OVERLAP_BOUND:
        return "kn", (
            f"{prefix}kn = {kn:g} is too soft: a disk of mass {mass_max:g} resting on the base "
            f"overlaps it by m g / kn = {static:.3g} d, more than {STATIC_OVERLAP_BOUND:g} d "
            f"(a bed sinks into itself): use {prefix}kn >= "
            f"{mass_max * abs(gravity) / STATIC_OVERLAP_BOUND:.3g}")
    return None


@dataclass(frozen=True)
class Box:
    """The container: a flat base and two flat side walls that move together vertically,
    optionally with an outlet (a gap) in the base: a two-dimensional flat-bottomed silo.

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
    outlet_width : float
        Width D of the outlet in the base [d]; 0 (the default) is the closed base. With an
        outlet the base is two segments, ``[0, a]`` and ``[b, width]`` at ``base_y`` with
        ``a = outlet_x - D/2`` and ``b = outlet_x + D/2``; their inner ends are the outlet's
        corners. Needs the base; both segments must keep a positive length.
    outlet_x : float or None
        Centre of the outlet [d]; ``None``: the middle of the base, ``width / 2``.

    Notes
    -----
    A disk touches each base segment at its closest point (the foot of the perpendicular,
    or the corner), with the paper's contact law, as a wall of infinite mass; each segment
    keeps its own tangential history (:attr:`wall_slots`).
    """

    width: float = param(13.91, "d", lo=0, lo_open=True)
    walls: bool = True
    base: bool = True
    base_y: float = param(0.0, "d")
    ceiling: float = param(1.0e4, "d")
    left_wall: bool | None = None
    right_wall: bool | None = None
    outlet_width: float = param(0.0, "d", lo=0)
    outlet_x: float | None = param(None, "d", optional=True)
    _flags: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        validate(self, "Box")
        for name in ("walls", "base", "left_wall", "right_wall"):
            v = getattr(self, name)
            if v is None and name in ("left_wall", "right_wall"):
                continue
            if type(v).__name__ not in ("bool", "bool_"):  # Python's or NumPy's (1.x: bool_)
                raise ParameterTypeError("Box", name, f"must be true or false, got {v!r}")
            object.__setattr__(self, name, bool(v))
        if self.ceiling <= self.base_y:
            raise ParameterError("Box", "ceiling",
                                 f"must be above base_y = {self.base_y:g}, got {self.ceiling!r}")
        left = self.walls if self.left_wall is None else self.left_wall
        right = self.walls if self.right_wall is None else self.right_wall
        object.__setattr__(self, "_flags", (bool(self.base), bool(left), bool(right)))
        if self.outlet_x is not None and not 0.0 <= self.outlet_x <= self.width:
            raise ParameterError("Box", "outlet_x", f"must be within the base, 0 <= outlet_x "
                                 f"<= width = {self.width:g}, got {self.outlet_x!r}")
        if self.outlet_width > 0.0:
            if not self.base:
                raise ParameterError("Box", "outlet_width",
                                     f"needs the base (base=True), got {self.outlet_width!r}")
            a, b = self.outlet_edges
            if not (a > 0.0 and b < self.width):
                raise ParameterError(
                    "Box", "outlet_width",
                    f"must leave base on both sides of the outlet (edges {a:g} and {b:g} "
                    f"strictly inside 0 and width = {self.width:g}), got {self.outlet_width!r}")

    @property
    def has_base(self) -> bool:
        return self._flags[0]

    @property
    def has_left(self) -> bool:
        return self._flags[1]

    @property
    def has_right(self) -> bool:
        return self._flags[2]

    @property
    def has_outlet(self) -> bool:
        """The base has an outlet (``outlet_width > 0``)."""
        return self.outlet_width > 0.0

    @property
    def outlet_edges(self) -> tuple[float, float]:
        """``(a, b)`` [d]: the x of the outlet's corners (``a = b = outlet_x`` when closed)."""
        x0 = 0.5 * self.width if self.outlet_x is None else self.outlet_x
        h = 0.5 * self.outlet_width
        return x0 - h, x0 + h

    @property
    def wall_slots(self) -> int:
        """Columns of the wall contact history: base, left wall, right wall, and with an
        outlet a fourth for the right base segment (column 0 is then the left one). A closed
        box keeps three, so its state and archives are those of a box without the field."""
        return 4 if self.has_outlet else 3

    def to_dict(self) -> dict:
        """The fields; the outlet's only when it is open or placed (a closed box's dict is
        that of a box without outlet fields, as in archives written before them)."""
        d = asdict(self)
        d.pop("_flags")
        if self.outlet_width == 0.0 and self.outlet_x is None:
            d.pop("outlet_width")
            d.pop("outlet_x")
        return d


def wall_speed_problem(name: str, gamma: float, speed_per_gamma: float, dt: float,
                       dt_name: str = "dt") -> str | None:
    """Why a motion of the walls of peak acceleration ``gamma`` [g] is too fast for the
    step ``dt``, or None.

    The walls' peak speed is ``gamma * speed_per_gamma`` [sqrt(g d)] (a half-sine lift of
    angular frequency w: ``1 / w``; a vibration of frequency f: ``1 / (2 pi f)``);
    in one step they may move at most :data:`WALL_STEP_BOUND`.
    """
    step = float(gamma) * float(speed_per_gamma) * float(dt)
    if step <= WALL_STEP_BOUND:
        return None
    most = WALL_STEP_BOUND / (float(speed_per_gamma) * float(dt))
    return (f"{name} = {gamma:g} moves the base {step:.3g} d in one step of {dt_name} = "
            f"{dt:g}, more than {WALL_STEP_BOUND:g} d: the walls would run through the disks; "
            f"{name} must be at most {most:.4g} (or lower {dt_name})")
