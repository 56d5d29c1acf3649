"""Run configuration: one TOML file whose defaults are the paper's (Sec. IV).

A :class:`RunConfig` is a frozen dataclass of frozen sections. It is validated when it is
built; every error is a :class:`ConfigError` that names the offending key in dotted form
(``protocol.dgamma must be > 0, got -1.0``, ``unknown key 'bed.nn'``).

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


PROTOCOL_KINDS = ("anneal", "fixed", "silo")


@dataclass(frozen=True)
class ProtocolConfig:
    """The tapping protocol (Sec. IV).

    Parameters
    ----------
    kind : {"anneal", "fixed", "silo"}
        ``"anneal"``: ramps of Γ up and down; ``"fixed"``: ``taps`` taps at ``gamma``;
        ``"silo"``: a silo discharged clog after clog (the ``[silo]`` section; the other
        keys of this section are not used).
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

    kind: str = param("anneal", "1", kind="choice", choices=PROTOCOL_KINDS)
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

# the sections in TOML order; "contact" is the engine's contact law itself
_SECTIONS = {"bed": BedConfig, "contact": ContactParams, "integration": IntegrationConfig,
             "protocol": ProtocolConfig, "silo": SiloConfig}


def _keys(section: type) -> list[str]:
    """The keys a section takes (its init fields)."""
    return [f.name for f in fields(section) if f.init]


def _section(name: str, value: dict):
    """Build section ``name`` from a table; errors name ``name.key``."""
    cls = _SECTIONS[name]
    known = _keys(cls)
    for k in value:
        if k not in known:
            raise ConfigError(f"unknown key '{name}.{k}' (known: {', '.join(sorted(known))})")
    with _keys_of(name):  # the contact section is validated by the contact law itself
        return cls(**value)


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
    protocol : ProtocolConfig
        The tapping protocol.
    silo : SiloConfig
        The silo (``protocol.kind = "silo"``); written to TOML for a silo run or when it is
        not the default.
    seed : int
        Seed of the random initial state [1] (>= 0, < 2**63). The taps draw no random
        numbers.
    """

    bed: BedConfig = field(default_factory=BedConfig)
    contact: ContactParams = field(default_factory=ContactParams)
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    silo: SiloConfig = field(default_factory=SiloConfig)
    seed: int = param(1, "1", kind="integer", lo=0, hi=2**63, hi_open=True)

    def __post_init__(self) -> None:
        for name, cls in _SECTIONS.items():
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
        from ..engine.runparams import TAP_OMEGA

        p, si = self.protocol, self.silo
        lifts = ([("protocol.gamma", p.gamma)] if p.kind == "fixed" else
                 [("protocol.gamma_max", p.gamma_max)] if p.kind == "anneal" else [])
        for name, g in lifts:
            bad = wall_speed_problem(name, g, 1.0 / TAP_OMEGA, dt, "integration.dt")
            if bad:
                raise ConfigError(bad)
        if p.kind == "silo" and si.restart != "remove":
            top = si.gamma_max if si.restart == "ramp" else si.gamma
            bad = wall_speed_problem("silo.gamma_max" if si.restart == "ramp" else
                                     "silo.gamma", top, 1.0 / (2 * math.pi * si.frequency), dt,
                                     "integration.dt")
            if bad:
                raise ConfigError(bad)
        if self.silo.frequency * dt * VIBRATION_STEPS >= 1.0:
            raise ConfigError(
                f"silo.frequency = {self.silo.frequency:g} is too high for integration.dt = "
                f"{dt:g}: a period of the vibration must last more than {VIBRATION_STEPS:g} "
                f"steps, silo.frequency < 1 / ({VIBRATION_STEPS:g} dt) = "
                f"{1.0 / (VIBRATION_STEPS * dt):.4g}")

    # ------------------------------------------------------------------ conversions
    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        """Build from a nested dict (as read from TOML); missing keys take the defaults.

        Raises
        ------
        ConfigError
            Unknown keys (``unknown key 'bed.nn'``), a section that is not a table, or a
            value out of range, naming the key.
        """
        if not isinstance(d, dict):
            raise ConfigError(f"a config must be a table, got {type(d).__name__}")
        kwargs: dict[str, Any] = {}
        for key, value in d.items():
            if key == "seed":
                kwargs["seed"] = value
                continue
            if key not in _SECTIONS:
                raise ConfigError(f"unknown key {key!r} (sections: {', '.join(_SECTIONS)}; "
                                  "and seed)")
            if not isinstance(value, dict):
                raise ConfigError(f"{key} must be a table, got {value!r}")
            kwargs[key] = _section(key, value)
        return cls(**kwargs)

    def to_dict(self) -> dict:
        """Nested plain dict (every key, resolved defaults included: ``contact.ks`` is a
        number); ``from_dict`` inverts it."""
        out: dict[str, Any] = {}
        for name in _SECTIONS:
            sec = getattr(self, name)
            out[name] = {k: v for k, v in asdict(sec).items() if k in _keys(type(sec))}
        out["seed"] = self.seed
        return out

    def to_toml(self) -> str:
        """The config as TOML text (``seed`` first, then the sections). The keys added
        after the archive layout was fixed (:data:`!_WRITTEN_IF_SET`) are written only when
        they differ from their default, so that a run which does not use them stores the
        same bytes as before they existed; the ``[silo]`` section only for a silo run or
        when it is not the default."""
        d = self.to_dict()
        if self.protocol.kind != "silo" and self.silo == SiloConfig():
            del d["silo"]
        for dotted, default in _WRITTEN_IF_SET.items():
            sec, key = dotted.split(".")
            if d[sec][key] == default:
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

        ``contact.ks`` follows ``contact.kn`` (stays 2/3 kn) when it was left out of this
        config and is not among the changes; a ``ks`` that was given, or read back from an
        archive (which stores every value), stays as it is.

        Examples
        --------
        >>> cfg = RunConfig().replace(**{"protocol.gamma": 4.99, "seed": 3})
        """
        d = self.to_dict()
        for key, value in dotted.items():
            parts = key.split(".")
            if len(parts) == 1:
                if key != "seed":
                    raise ConfigError(f"unknown key {key!r}")
                d["seed"] = value
                continue
            if len(parts) != 2 or parts[0] not in _SECTIONS:
                raise ConfigError(f"unknown key {key!r}")
            sec, k = parts
            if k not in d[sec]:
                raise ConfigError(f"unknown key {key!r}")
            d[sec][k] = value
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
    """Dotted keys where two configs differ, as ``key: a != b``."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for sec, va in da.items():
        if isinstance(va, dict):
            out += [f"{sec}.{k}: {va[k]!r} != {db[sec][k]!r}" for k in va if va[k] != db[sec][k]]
        elif va != db[sec]:
            out.append(f"{sec}: {va!r} != {db[sec]!r}")
    return out
