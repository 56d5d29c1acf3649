"""Run configuration: one TOML file whose defaults are the paper's (Sec. IV).

A :class:`RunConfig` is a frozen dataclass of frozen sections. It is validated when it is
built; every error is a :class:`ConfigError` that names the offending key in dotted form
(``protocol.dgamma must be > 0, got -1.0``, ``unknown key 'bed.nn'``).

The protocol is a union tagged by ``protocol.kind``: a tapping run (``"anneal"``,
``"fixed"``) has the ``[protocol]`` keys of :class:`TappingProtocol` and no ``[silo]``
section; a silo run (``"silo"``) has ``[protocol] kind = "silo"`` (:class:`SiloProtocol`)
and the ``[silo]`` section (:class:`SiloConfig`), and no tapping keys. A key of the other
kind is an error naming the kind that takes it, unless it is at its default: then it is
dropped, and a config that spells out both kinds' keys (the other kind's at their defaults,
as archives may hold) reads as the config of its kind.

Each key is declared once, with its default, unit and allowed values, by
:func:`granarch.engine.params.param`, and checked by the one validator,
:func:`granarch.engine.params.validate`. The ``contact`` section *is*
:class:`granarch.ContactParams` (declared in :mod:`granarch.engine.params`); the other
sections are declared here. Units are the reduced units of the package: lengths [d], masses
[m], time [sqrt(d/g)], accelerations [g]; keys are also listed in ``docs/experiments.md``.
The config is written back as TOML with ``tomli-w`` (printing the defaults, storing the
config inside the run archive); ``tomllib`` reads it.
"""

from __future__ import annotations

import math
import tomllib
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import tomli_w

from ..engine.params import (
    VIBRATION_STEPS,
    Box,
    ContactParams,
    ParameterError,
    Spec,
    param,
    specs,
    time_step_problem,
    validate,
    wall_speed_problem,
)
from ..engine.runparams import TAP_LAWS
from ..protocol.deposit import random_radii
from ..protocol.silo import RESTARTS

__all__ = [
    "BedConfig",
    "ConfigError",
    "IntegrationConfig",
    "ProtocolConfig",
    "RunConfig",
    "SiloConfig",
    "SiloProtocol",
    "TappingProtocol",
    "config_diff",
    "default_config_text",
    "load_config",
]


class ConfigError(ValueError):
    """A config value or key that is not allowed; the message names the key."""


@contextmanager
def _keys_of(section: str):
    """Turn a :class:`ParameterError` of the validator into a :class:`ConfigError` that
    names ``section.key``."""
    try:
        yield
    except ParameterError as exc:
        raise ConfigError(f"{section}.{exc.name} {exc.problem}") from None


def _validated(obj, section: str) -> None:
    """:func:`validate` for a config section."""
    with _keys_of(section):
        validate(obj, section)


@dataclass(frozen=True)
class BedConfig:
    """The bed and its initial state.

    Parameters
    ----------
    n : int
        Number of disks [1]. Paper: 512.
    width : float
        Box width [d]. Paper: 13.91.
    height : float
        Top of the region where disks are placed at random before deposition [d]. Paper: 100.
    radius : float
        Disk radius [d], the mean radius with ``polydispersity``. Paper: 0.5 (diameter 1).
    polydispersity : float
        Radii uniform in ``radius * [1 - p, 1 + p]`` [1] (``0 <= p < 1``, drawn from the
        seed by :func:`granarch.protocol.deposit.random_radii`). Paper: 0, monodisperse;
        a silo of equal disks crystallises on its flat base, 0.1 is usual there.
    velocity_std : float
        Standard deviation of each initial velocity component [sqrt(g d)]; the paper gives no
        value, 1 is our choice.
    """

    n: int = param(512, "1", kind="integer", lo=1)
    # wider, the cell grid of the neighbour search would not fit in memory
    width: float = param(13.91, "d", lo=0, lo_open=True, hi=1.0e5)
    height: float = param(100.0, "d", lo=0, lo_open=True)
    radius: float = param(0.5, "d", lo=0, lo_open=True)
    polydispersity: float = param(0.0, "1", lo=0, hi=1, hi_open=True)
    velocity_std: float = param(1.0, "sqrt(g d)", lo=0)

    def __post_init__(self) -> None:
        _validated(self, "bed")
        if 2 * self.radius * (1 + self.polydispersity) > self.width:
            raise ConfigError(f"bed.width must be >= the largest disk diameter "
                              f"{2 * self.radius * (1 + self.polydispersity):g}, "
                              f"got {self.width!r}")

    def radii(self, seed: int):
        """The disks' radii [d] for a run of ``seed``: ``radius`` itself (a number) for a
        monodisperse bed, else :func:`~granarch.protocol.deposit.random_radii`."""
        if self.polydispersity == 0.0:
            return self.radius
        return random_radii(self.n, self.radius, self.polydispersity, seed)


@dataclass(frozen=True)
class IntegrationConfig:
    """Time integration and the rest criterion.

    Parameters
    ----------
    dt : float
        Time step [sqrt(d/g)]. Paper: 1e-4. Checked against the contact time when the
        simulation is built.
    skin : float
        Verlet-list skin [d] (the largest, with ``adaptive_skin``). 0.3.
    adaptive_skin : bool
        Choose the skin at each rebuild from the fastest disk's speed (exact either way;
        faster on settled beds) [1]. true.
    settle_window : int
        Steps with unchanged supports that define rest [steps]. Paper: 10^4.
    max_settle_time : float
        A tap (or the deposition) that has not come to rest after this much simulated time
        [sqrt(d/g)] stops the run with an error. 200.
    air_speed : float
        A disk with no support moving faster than this [sqrt(g d)] keeps the rest clock at
        zero. 0.1.
    """

    dt: float = param(1.0e-4, "sqrt(d/g)", lo=0, lo_open=True)
    skin: float = param(0.3, "d", lo=0, lo_open=True)
    adaptive_skin: bool = param(True, "1", kind="bool")
    settle_window: int = param(10_000, "steps", kind="integer", lo=1)
    max_settle_time: float = param(200.0, "sqrt(d/g)", lo=0, lo_open=True)
    air_speed: float = param(0.1, "sqrt(g d)", lo=0)

    def __post_init__(self) -> None:
        _validated(self, "integration")


TAPPING_KINDS = ("anneal", "fixed")
PROTOCOL_KINDS = (*TAPPING_KINDS, "silo")


@dataclass(frozen=True)
class TappingProtocol:
    """The tapping protocol (Sec. IV): the ``[protocol]`` section of an anneal or fixed run.

    Parameters
    ----------
    kind : {"anneal", "fixed"}
        ``"anneal"``: ramps of Γ up and down; ``"fixed"``: ``taps`` taps at ``gamma``.
    gamma_max : float
        Top of the annealing ramp [g]. Paper: 6.41.
    dgamma : float
        Step of the annealing ramp [g]. Paper: 0.0134.
    cycles : int
        Number of up-and-down cycles of the ramp [1]. 2 (the first increasing ramp is the
        irreversible branch, every later ramp the reversible one).
    gamma : float
        Peak acceleration of the fixed-Γ run [g]. Paper: 0.71 (and 4.99).
    taps : int
        Number of taps of the fixed-Γ run [1]. Paper: 1000.
    start : str
        ``"deposit"`` (a new deposition from the random initial state) or the path of a
        run archive whose last finished tap is the starting state (fixed-Γ runs only).
    tap_law : {"sine", "cosine"}
        The lift of each tap (:meth:`granarch.Simulation.lift`). Paper: ``"sine"``, half a
        period of ``A sin(w t)``; ``"cosine"``: one period of ``A (1 - cos(w t))``, which
        starts without the velocity jump.
    """

    kind: str = param("anneal", "1", kind="choice", choices=TAPPING_KINDS)
    gamma_max: float = param(6.41, "g", lo=0)
    dgamma: float = param(0.0134, "g", lo=0, lo_open=True)
    cycles: int = param(2, "1", kind="integer", lo=1)
    gamma: float = param(0.71, "g", lo=0)
    taps: int = param(1000, "1", kind="integer", lo=1)
    start: str = param("deposit", "1", kind="text")
    tap_law: str = param("sine", "1", kind="choice", choices=TAP_LAWS)

    def __post_init__(self) -> None:
        _validated(self, "protocol")
        if self.kind == "anneal" and self.start != "deposit":
            raise ConfigError("protocol.start must be 'deposit' for an anneal run "
                              f"(got {self.start!r}); a given start state is for fixed runs")


# the tapping protocol under its name in __all__ (the section class of anneal and fixed runs)
ProtocolConfig = TappingProtocol


@dataclass(frozen=True)
class SiloProtocol:
    """The ``[protocol]`` section of a silo run: its kind only; the silo's keys are the
    ``[silo]`` section (:class:`SiloConfig`, ``RunConfig.silo``).

    Parameters
    ----------
    kind : {"silo"}
        ``"silo"``: a silo discharged clog after clog.
    """

    kind: str = param("silo", "1", kind="choice", choices=("silo",))

    def __post_init__(self) -> None:
        _validated(self, "protocol")

    def __getattr__(self, name: str):
        # only reached for a missing attribute: say where a tapping key of a silo run is
        if name in _TAPPING_KEYS:
            raise AttributeError(_foreign_key("protocol", name, "silo"))
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


@dataclass(frozen=True)
class SiloConfig:
    """A flat-bottomed silo discharged clog after clog (``protocol.kind = "silo"``).

    The bed section gives the disks and the silo's width; they are deposited with the
    outlet closed, then the outlet is opened (``docs/silo.md``). Beyond the paper: no
    default here is the paper's; each is our choice, stated.

    Parameters
    ----------
    outlet_width : float
        D [d], the outlet's width (> 0). 4.
    outlet_offset : float
        Centre of the outlet minus half the width [d]. 0: centred.
    clogs : int
        Avalanches to record [1] (>= 1), each ended by a clog or by ``max_flow_time``. 100.
    reinsert : bool
        Put the disks that left back at the top (constant load) or remove them [1]. true.
    exit_depth : float
        Below the base by this much, a disk has left [d]. 3.
    clog_time : float
        T_c [sqrt(d/g)]: no exit for this long and supports unchanged for the rest window
        is a clog. 5.
    chunk : int
        Steps between checks of exits and of the clog rule [steps]. 1000.
    insert_band : float
        Height of the band above the bed where disks are re-inserted [d]. 2.
    max_flow_time : float
        An avalanche that has not clogged after this long [sqrt(d/g)] is recorded as a
        stretch of flow (``clogged = false``, no arch) and the flow goes on in the next
        record: a wide outlet's discharge is a sequence of such records. 2000.
    restart : {"remove", "vibrate", "ramp"}
        How a clog is broken: take out the clogging arch's lowest disk, vibrate at
        ``gamma``, or vibrate with Γ raised from ``gamma`` by ``dgamma`` every
        ``ramp_periods`` periods [1]. "remove".
    frequency : float
        Vibration frequency f [sqrt(g/d)]. 0.5.
    gamma : float
        Vibration Γ (the ramp's first level) [g]. 1.
    dgamma : float
        Ramp step [g] (``restart = "ramp"``, > 0). 0.1.
    ramp_periods : int
        Periods per ramp level [1]. 5.
    gamma_max : float
        Top of the ramp [g]. 10.
    max_break_time : float
        Longest vibration [sqrt(d/g)]; an arch that has not broken by then is taken apart
        by removing its lowest disk (recorded as not broken). 200.
    """

    outlet_width: float = param(4.0, "d", lo=0, lo_open=True)
    outlet_offset: float = param(0.0, "d")
    clogs: int = param(100, "1", kind="integer", lo=1)
    reinsert: bool = param(True, "1", kind="bool")
    exit_depth: float = param(3.0, "d", lo=0, lo_open=True)
    clog_time: float = param(5.0, "sqrt(d/g)", lo=0, lo_open=True)
    chunk: int = param(1000, "steps", kind="integer", lo=1)
    insert_band: float = param(2.0, "d", lo=0, lo_open=True)
    max_flow_time: float = param(2000.0, "sqrt(d/g)", lo=0, lo_open=True)
    restart: str = param("remove", "1", kind="choice", choices=RESTARTS)
    frequency: float = param(0.5, "sqrt(g/d)", lo=0, lo_open=True)
    gamma: float = param(1.0, "g", lo=0, lo_open=True)
    dgamma: float = param(0.1, "g", lo=0, lo_open=True)
    ramp_periods: int = param(5, "1", kind="integer", lo=1)
    gamma_max: float = param(10.0, "g", lo=0, lo_open=True)
    max_break_time: float = param(200.0, "sqrt(d/g)", lo=0, lo_open=True)

    def __post_init__(self) -> None:
        _validated(self, "silo")
        if self.restart == "ramp" and self.gamma > self.gamma_max:
            raise ConfigError(f"silo.gamma must be <= silo.gamma_max = {self.gamma_max:g} "
                              f"for a ramp, got {self.gamma!r}")


# keys newer than the archive layout, written only when not at their default (to_toml)
_WRITTEN_IF_SET = {"protocol.tap_law": "sine", "bed.polydispersity": 0.0}

# the sections of every run, in TOML order; "contact" is the engine's contact law itself
_COMMON = {"bed": BedConfig, "contact": ContactParams, "integration": IntegrationConfig}
_TAPPING_SECTIONS = {**_COMMON, "protocol": TappingProtocol}
_SILO_SECTIONS = {**_COMMON, "protocol": SiloProtocol, "silo": SiloConfig}
_SECTION_NAMES = (*_COMMON, "protocol", "silo")
_KIND = Spec("1", kind="choice", choices=PROTOCOL_KINDS)


def _keys(section: type) -> list[str]:
    """The keys a section takes (its init fields)."""
    return [f.name for f in fields(section) if f.init]


_TAPPING_KEYS = frozenset(_keys(TappingProtocol)) - {"kind"}
_SILO_KEYS = frozenset(_keys(SiloConfig))
# the keys both kinds have, by meaning in each
_TAP_MEANING = {"gamma": "a fixed run's Γ", "dgamma": "the annealing ramp's step",
                "gamma_max": "the annealing ramp's top"}
_SILO_MEANING = {"gamma": "a silo's vibration", "dgamma": "a silo's ramp step",
                 "gamma_max": "a silo's ramp top"}


def sections(kind: str) -> dict[str, type]:
    """The sections of a run of ``kind`` (a ``protocol.kind``), by name, in TOML order."""
    return _SILO_SECTIONS if kind == "silo" else _TAPPING_SECTIONS


def _other_kind(name: str, kind: str) -> type | None:
    """The section class whose keys section ``name`` holds in runs of the other kind than
    ``kind``: the tapping keys of ``[protocol]`` in a silo run, ``[silo]`` in a tapping
    run; None when there is none."""
    if name == "protocol" and kind == "silo":
        return TappingProtocol
    if name == "silo" and kind != "silo":
        return SiloConfig
    return None


def _foreign_key(name: str, key: str, kind: str) -> str:
    """The error for key ``name.key`` in a run of ``kind``, which does not take it."""
    if name == "protocol":
        out = f"protocol.{key} is a key of tapping runs (anneal, fixed), not of silo runs"
        return out + (f"; {_SILO_MEANING[key]} is silo.{key}" if key in _SILO_MEANING else "")
    out = (f"silo.{key} is a key of silo runs (protocol.kind = 'silo'), not of tapping runs "
           f"(protocol.kind = {kind!r})")
    return out + (f"; {_TAP_MEANING[key]} is protocol.{key}" if key in _TAP_MEANING else "")


def _at_default(cls: type, key: str, value: Any) -> bool:
    """Whether ``value`` is the default of key ``key`` of section ``cls``."""
    f = next(f for f in fields(cls) if f.name == key)
    value, error, _ = f.metadata["spec"].check(value)
    return error is None and value == f.default


def _section(name: str, table: dict, kind: str):
    """Build section ``name`` of a run of ``kind`` from a table; errors name ``name.key``.

    Keys of the other kind at their defaults are dropped (archived configs may spell them
    out); any other of its keys is an error that names the kind taking it.
    Returns None for a section that the kind has not (``[silo]`` of a tapping run).
    """
    cls = sections(kind).get(name)
    other = _other_kind(name, kind)
    known = _keys(cls) if cls is not None else []
    kept = {}
    for k, v in table.items():
        if k in known:
            kept[k] = v
        elif other is not None and k in _keys(other):
            if not _at_default(other, k, v):
                raise ConfigError(_foreign_key(name, k, kind))
        else:
            raise ConfigError(f"unknown key '{name}.{k}' (known: "
                              f"{', '.join(sorted(known or _keys(other)))})")
    if cls is None:
        return None
    with _keys_of(name):  # the contact section is validated by the contact law itself
        return cls(**kept)


def _kind_of(d: dict) -> str:
    """The ``protocol.kind`` of a config table, checked (``"anneal"`` when left out)."""
    prot = d.get("protocol", {})
    value, error, problem = _KIND.check(prot.get("kind", "anneal"))
    if error is not None:
        raise ConfigError(f"protocol.kind {problem}")
    return value


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines one run; the defaults are the paper's.

    Parameters
    ----------
    bed : BedConfig
        The bed and its initial state.
    contact : granarch.ContactParams
        The contact law (Eqs. 2-6); ``ks`` left out is 2/3 ``kn``.
    integration : IntegrationConfig
        Time integration and the rest criterion.
    protocol : TappingProtocol or SiloProtocol
        The protocol, by its ``kind``: the tapping protocol (``"anneal"``, ``"fixed"``) or a
        silo's (``"silo"``, whose keys are ``silo``).
    silo : SiloConfig or None
        The silo of a silo run (left out: the defaults); None for a tapping run, which has
        no ``[silo]`` section.
    seed : int
        Seed of the random initial state [1] (>= 0, < 2**63). The taps draw no random
        numbers.
    """

    bed: BedConfig = field(default_factory=BedConfig)
    contact: ContactParams = field(default_factory=ContactParams)
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    protocol: TappingProtocol | SiloProtocol = field(default_factory=TappingProtocol)
    silo: SiloConfig | None = None
    seed: int = param(1, "1", kind="integer", lo=0, hi=2**63, hi_open=True)

    def __post_init__(self) -> None:
        p = self.protocol
        if not isinstance(p, TappingProtocol | SiloProtocol):
            raise ConfigError(f"protocol must be a TappingProtocol or a SiloProtocol, got "
                              f"{type(p).__name__}")
        if p.kind == "silo" and self.silo is None:
            object.__setattr__(self, "silo", SiloConfig())
        if p.kind != "silo" and self.silo is not None:
            raise ConfigError(f"silo: a tapping run (protocol.kind = {p.kind!r}) has no silo "
                              "section; it is the section of protocol.kind = 'silo'")
        for name, cls in sections(p.kind).items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name} must be a {cls.__name__}, "
                                  f"got {type(getattr(self, name)).__name__}")
        value, error, problem = specs(RunConfig)["seed"].check(self.seed)
        if error is not None:
            raise ConfigError(f"seed {problem}")
        object.__setattr__(self, "seed", value)
        b, dt = self.bed, self.integration.dt
        bad = time_step_problem(self.contact, dt, prefix="contact.", dt_name="integration.dt",
                                mass_min=(2.0 * b.radius * (1.0 - b.polydispersity)) ** 2,
                                mass_max=(2.0 * b.radius * (1.0 + b.polydispersity)) ** 2)
        if bad is not None:
            raise ConfigError(f"bed.radius = {b.radius!r} {bad[1]}" if bad[0] == "mass"
                              else bad[1])
        if p.kind == "silo":
            self._check_vibration(dt)
            return
        from ..engine.runparams import TAP_W

        name, g = (("protocol.gamma", p.gamma) if p.kind == "fixed" else
                   ("protocol.gamma_max", p.gamma_max))
        bad = wall_speed_problem(name, g, 1.0 / TAP_W, dt, "integration.dt")
        if bad:
            raise ConfigError(bad)

    def _check_vibration(self, dt: float) -> None:
        """A silo's vibration against the time step: the base's step and the period."""
        si = self.silo
        if si.restart != "remove":
            top = si.gamma_max if si.restart == "ramp" else si.gamma
            bad = wall_speed_problem("silo.gamma_max" if si.restart == "ramp" else
                                     "silo.gamma", top, 1.0 / (2 * math.pi * si.frequency), dt,
                                     "integration.dt")
            if bad:
                raise ConfigError(bad)
        if si.frequency * dt * VIBRATION_STEPS >= 1.0:
            raise ConfigError(
                f"silo.frequency = {si.frequency:g} is too high for integration.dt = "
                f"{dt:g}: a period of the vibration must last more than {VIBRATION_STEPS:g} "
                f"steps, silo.frequency < 1 / ({VIBRATION_STEPS:g} dt) = "
                f"{1.0 / (VIBRATION_STEPS * dt):.4g}")

    # ------------------------------------------------------------------ conversions
    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        """Build from a nested dict (as read from TOML); missing keys take the defaults.

        The sections are those of ``protocol.kind``; keys of the other kind at their
        defaults are dropped (as archived configs hold them), any other is an error.

        Raises
        ------
        ConfigError
            Unknown keys (``unknown key 'bed.nn'``), a key of the other kind that is not
            at its default (``protocol.gamma is a key of tapping runs ...``), a section
            that is not a table, or a value out of range, naming the key.
        """
        if not isinstance(d, dict):
            raise ConfigError(f"a config must be a table, got {type(d).__name__}")
        for key, value in d.items():
            if key == "seed":
                continue
            if key not in _SECTION_NAMES:
                raise ConfigError(f"unknown key {key!r} (sections: "
                                  f"{', '.join(_SECTION_NAMES)}; and seed)")
            if not isinstance(value, dict):
                raise ConfigError(f"{key} must be a table, got {value!r}")
        kind = _kind_of(d)
        kwargs: dict[str, Any] = {"seed": d["seed"]} if "seed" in d else {}
        for key, value in d.items():
            if key != "seed" and (sec := _section(key, value, kind)) is not None:
                kwargs[key] = sec
        if kind == "silo" and "protocol" not in kwargs:
            kwargs["protocol"] = SiloProtocol()
        return cls(**kwargs)

    def to_dict(self) -> dict:
        """Nested plain dict of this kind's sections (every key, resolved defaults included:
        ``contact.ks`` is a number); ``from_dict`` inverts it."""
        out: dict[str, Any] = {}
        for name in sections(self.protocol.kind):
            sec = getattr(self, name)
            out[name] = {k: v for k, v in asdict(sec).items() if k in _keys(type(sec))}
        out["seed"] = self.seed
        return out

    def to_toml(self) -> str:
        """The config as TOML text (``seed`` first, then the sections of its kind). The
        keys added after the archive layout was fixed (:data:`!_WRITTEN_IF_SET`) are written
        only when they differ from their default, so that a run which does not use them
        stores the same bytes as before they existed."""
        d = self.to_dict()
        for dotted, default in _WRITTEN_IF_SET.items():
            sec, key = dotted.split(".")
            if key in d[sec] and d[sec][key] == default:
                del d[sec][key]
        ordered = {"seed": d.pop("seed"), **d}
        return tomli_w.dumps(ordered)

    @classmethod
    def from_toml(cls, text: str) -> RunConfig:
        """Parse TOML text (errors name the problem)."""
        try:
            d = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"not valid TOML: {exc}") from exc
        return cls.from_dict(d)

    def replace(self, **dotted: Any) -> RunConfig:
        """A copy with some values changed, by dotted key.

        ``protocol.kind`` changed between a tapping kind and ``"silo"`` gives a config of
        the new kind: the old kind's keys go and the new kind's take their defaults unless
        given. A key of the kind the result is not is an error that names the kind taking
        it.

        ``contact.ks`` follows ``contact.kn`` (stays 2/3 kn) when it was left out of this
        config and is not among the changes; a ``ks`` that was given, or read back from an
        archive (which stores every value), stays as it is.

        Examples
        --------
        >>> cfg = RunConfig().replace(**{"protocol.gamma": 4.99, "seed": 3})
        >>> silo = RunConfig().replace(**{"protocol.kind": "silo", "silo.clogs": 20})
        """
        d = self.to_dict()
        kind = _kind_of({"protocol": {"kind": dotted.get("protocol.kind",
                                                         self.protocol.kind)}})
        if (kind == "silo") != (self.protocol.kind == "silo"):
            d["protocol"] = {}
            d.pop("silo", None)
        own = sections(kind)
        for key, value in dotted.items():
            parts = key.split(".")
            if len(parts) == 1:
                if key != "seed":
                    raise ConfigError(f"unknown key {key!r}")
                d["seed"] = value
                continue
            if len(parts) != 2 or parts[0] not in _SECTION_NAMES:
                raise ConfigError(f"unknown key {key!r}")
            sec, k = parts
            if sec in own and k in _keys(own[sec]):
                d.setdefault(sec, {})[k] = value
            elif (other := _other_kind(sec, kind)) is not None and k in _keys(other):
                raise ConfigError(_foreign_key(sec, k, kind))
            else:
                raise ConfigError(f"unknown key {key!r}")
        if self.contact.ks_follows_kn and "contact.ks" not in dotted:
            d["contact"]["ks"] = None  # still 2/3 kn, whatever kn now is
        return RunConfig.from_dict(d)

    # ------------------------------------------------------------------ engine objects
    def box(self) -> Box:
        """The :class:`granarch.Box` of this run (a silo's with the outlet closed: it is
        filled that way)."""
        return Box(width=self.bed.width)

    def outlet_x(self) -> float:
        """The centre of a silo's outlet [d]; checked against the box by
        :class:`granarch.Box`."""
        if self.silo is None:
            raise ValueError(f"outlet_x: a {self.protocol.kind} run has no outlet (it is a "
                             "key of protocol.kind = 'silo')")
        return 0.5 * self.bed.width + self.silo.outlet_offset

    def contact_params(self) -> ContactParams:
        """The :class:`granarch.ContactParams` of this run (the ``contact`` section)."""
        return self.contact

    def sim_kwargs(self) -> dict:
        """Keyword arguments for :meth:`granarch.Simulation.from_arrays`."""
        i = self.integration
        return {"params": self.contact_params(), "dt": i.dt, "skin": i.skin,
                "adaptive_skin": i.adaptive_skin,
                "settle_window": i.settle_window, "air_speed": i.air_speed}


def load_config(path: str | Path) -> RunConfig:
    """Read a TOML config file.

    Raises
    ------
    ConfigError
        The file is missing, not UTF-8, not TOML, or holds unknown keys or bad values; the
        message names the file and the key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        line = exc.object[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}:{line}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x}); "
                          "TOML files are UTF-8") from None
    text = text.removeprefix("\ufeff")  # the byte-order mark some editors write
    if not any(line.split("#", 1)[0].strip() for line in text.splitlines()):
        raise ConfigError(f"{path}: the config is empty (no key set); start from "
                          "examples/paper-anneal.toml, or write `granarch.io.config."
                          "default_config_text()` for the paper's defaults")
    try:
        return RunConfig.from_toml(text)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def default_config_text() -> str:
    """The paper's defaults as TOML text."""
    return RunConfig().to_toml()


def config_diff(a: RunConfig, b: RunConfig) -> list[str]:
    """Dotted keys where two configs differ, as ``key: a != b``. Configs of different kinds
    differ in ``protocol.kind`` and in the keys they share; the keys of one kind only are
    not listed."""
    def flat(cfg: RunConfig) -> dict:
        return {f"{sec}.{k}" if isinstance(t, dict) else sec: v
                for sec, t in cfg.to_dict().items()
                for k, v in (t.items() if isinstance(t, dict) else [(None, t)])}

    fa, fb = flat(a), flat(b)
    return [f"{k}: {v!r} != {fb[k]!r}" for k, v in fa.items() if k in fb and v != fb[k]]
