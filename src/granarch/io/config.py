"""Run configuration: one TOML file whose defaults are the paper's (Sec. IV).

A :class:`RunConfig` is a frozen dataclass of frozen sections. It is validated when it is
built; every error is a :class:`ConfigError` that names the offending key in dotted form
(``protocol.dgamma must be > 0, got -1``, ``unknown key 'bed.nn'``).

Sections and keys (units are the reduced units of the package: lengths [d], masses [m],
time [sqrt(d/g)], accelerations [g]) are documented on each dataclass and in
``docs/experiments.md``. The config is written back as TOML with ``tomli-w`` (printing the
defaults, storing the config inside the run archive); ``tomllib`` reads it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import tomli_w

from ..engine.params import ContactParams

__all__ = [
    "BedConfig",
    "ConfigError",
    "ContactConfig",
    "IntegrationConfig",
    "ProtocolConfig",
    "RunConfig",
    "default_config_text",
    "load_config",
]


class ConfigError(ValueError):
    """A config value or key that is not allowed; the message names the key."""


def _num(key: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
         integer: bool = False) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{key} must be {kind}, got {value!r}")
    if integer:
        if isinstance(value, float):
            if not value.is_integer():
                raise ConfigError(f"{key} must be an integer, got {value!r}")
            value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{key} must be finite, got {value!r}")
    if lo is not None:
        if lo_open and not value > lo:
            raise ConfigError(f"{key} must be > {lo:g}, got {value!r}")
        if not lo_open and not value >= lo:
            raise ConfigError(f"{key} must be >= {lo:g}, got {value!r}")
    return value


@dataclass(frozen=True)
class BedConfig:
    """The bed and its initial state.

    Parameters
    ----------
    n : int
        Number of disks. Paper: 512.
    width : float
        Box width [d]. Paper: 13.91.
    height : float
        Top of the region where disks are placed at random before deposition [d]. Paper: 100.
    radius : float
        Disk radius [d] (monodisperse). Paper: 0.5 (diameter 1).
    velocity_std : float
        Standard deviation of each initial velocity component [sqrt(g d)]; the paper gives no
        value, 1 is our choice.
    """

    n: int = 512
    width: float = 13.91
    height: float = 100.0
    radius: float = 0.5
    velocity_std: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", _num("bed.n", self.n, lo=1, integer=True))
        for k in ("width", "height", "radius"):
            object.__setattr__(self, k, _num(f"bed.{k}", getattr(self, k), lo=0, lo_open=True))
        object.__setattr__(self, "velocity_std", _num("bed.velocity_std", self.velocity_std,
                                                      lo=0))
        if 2 * self.radius > self.width:
            raise ConfigError(f"bed.width must be >= the disk diameter {2 * self.radius:g}, "
                              f"got {self.width!r}")


@dataclass(frozen=True)
class ContactConfig:
    """Contact law, Eqs. (2)-(6) (see :class:`granarch.ContactParams`).

    Parameters
    ----------
    kn : float
        Normal stiffness [mg/d]. Paper: 1e5.
    gamma_n : float
        Normal damping [m sqrt(g/d)]. Paper: 300.
    ks : float, optional
        Tangential stiffness [mg/d]. Paper: 2/3 kn (the default when left out).
    gamma_s : float
        Tangential damping [m sqrt(g/d)]. Paper: 200.
    mu : float
        Coulomb friction coefficient [1]. Paper: 0.5.
    """

    # the defaults are ContactParams' own (one place for the paper's values)
    kn: float = ContactParams.kn
    gamma_n: float = ContactParams.gamma_n
    ks: float | None = None
    gamma_s: float = ContactParams.gamma_s
    mu: float = ContactParams.mu

    def __post_init__(self) -> None:
        object.__setattr__(self, "kn", _num("contact.kn", self.kn, lo=0, lo_open=True))
        if self.ks is None:  # ContactParams' rule: k_s = 2/3 k_n
            object.__setattr__(self, "ks", ContactParams(kn=self.kn).ks)
        for k in ("gamma_n", "ks", "gamma_s", "mu"):
            object.__setattr__(self, k, _num(f"contact.{k}", getattr(self, k), lo=0))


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
        faster on settled beds). true.
    settle_window : int
        Steps with unchanged supports that define rest [steps]. Paper: 10^4.
    max_settle_time : float
        A tap (or the deposition) that has not come to rest after this much simulated time
        [sqrt(d/g)] stops the run with an error. 200.
    air_speed : float
        A disk with no support moving faster than this [sqrt(g d)] keeps the rest clock at
        zero. 0.1.
    """

    dt: float = 1.0e-4
    skin: float = 0.3
    adaptive_skin: bool = True
    settle_window: int = 10_000
    max_settle_time: float = 200.0
    air_speed: float = 0.1

    def __post_init__(self) -> None:
        for k in ("dt", "skin", "max_settle_time"):
            object.__setattr__(self, k, _num(f"integration.{k}", getattr(self, k), lo=0,
                                             lo_open=True))
        if not isinstance(self.adaptive_skin, bool):
            raise ConfigError(f"integration.adaptive_skin must be true or false, got "
                              f"{self.adaptive_skin!r}")
        object.__setattr__(self, "settle_window", _num(
            "integration.settle_window", self.settle_window, lo=1, integer=True))
        object.__setattr__(self, "air_speed", _num("integration.air_speed", self.air_speed,
                                                   lo=0))


PROTOCOL_KINDS = ("anneal", "fixed")


@dataclass(frozen=True)
class ProtocolConfig:
    """The tapping protocol (Sec. IV).

    Parameters
    ----------
    kind : {"anneal", "fixed"}
        ``"anneal"``: ramps of Γ up and down; ``"fixed"``: ``taps`` taps at ``gamma``.
    gamma_max : float
        Top of the annealing ramp [g]. Paper: 6.41.
    dgamma : float
        Step of the annealing ramp [g]. Paper: 0.0134.
    cycles : int
        Number of up-and-down cycles of the ramp. 2 (the first increasing ramp is the
        irreversible branch, every later ramp the reversible one).
    gamma : float
        Peak acceleration of the fixed-Γ run [g]. Paper: 0.71 (and 4.99).
    taps : int
        Number of taps of the fixed-Γ run. Paper: 1000.
    start : str
        ``"deposit"`` (a new deposition from the random initial state) or the path of a
        run archive whose last finished tap is the starting state (fixed-Γ runs only).
    """

    kind: str = "anneal"
    gamma_max: float = 6.41
    dgamma: float = 0.0134
    cycles: int = 2
    gamma: float = 0.71
    taps: int = 1000
    start: str = "deposit"

    def __post_init__(self) -> None:
        if self.kind not in PROTOCOL_KINDS:
            raise ConfigError(f"protocol.kind must be one of {PROTOCOL_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "gamma_max", _num("protocol.gamma_max", self.gamma_max, lo=0))
        object.__setattr__(self, "dgamma", _num("protocol.dgamma", self.dgamma, lo=0,
                                                lo_open=True))
        object.__setattr__(self, "cycles", _num("protocol.cycles", self.cycles, lo=1,
                                                integer=True))
        object.__setattr__(self, "gamma", _num("protocol.gamma", self.gamma, lo=0))
        object.__setattr__(self, "taps", _num("protocol.taps", self.taps, lo=1, integer=True))
        if not isinstance(self.start, str) or not self.start:
            raise ConfigError(f"protocol.start must be 'deposit' or an archive path, "
                              f"got {self.start!r}")
        if self.kind == "anneal" and self.start != "deposit":
            raise ConfigError("protocol.start must be 'deposit' for an anneal run "
                              f"(got {self.start!r}); a given start state is for fixed runs")


_SECTIONS = {"bed": BedConfig, "contact": ContactConfig, "integration": IntegrationConfig,
             "protocol": ProtocolConfig}


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines one run; the defaults are the paper's.

    Parameters
    ----------
    bed, contact, integration, protocol
        The sections (see their classes).
    seed : int
        Seed of the random initial state (>= 0, < 2**63). The taps draw no random numbers.
    """

    bed: BedConfig = field(default_factory=BedConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    seed: int = 1

    def __post_init__(self) -> None:
        for name, cls in _SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name} must be a {cls.__name__}, "
                                  f"got {type(getattr(self, name)).__name__}")
        seed = _num("seed", self.seed, lo=0, integer=True)
        if seed >= 2**63:
            raise ConfigError(f"seed must be < 2**63, got {seed!r}")
        object.__setattr__(self, "seed", seed)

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
            sec = _SECTIONS[key]
            names = {f.name for f in fields(sec)}
            for k in value:
                if k not in names:
                    known = ", ".join(sorted(names))
                    raise ConfigError(f"unknown key '{key}.{k}' (known: {known})")
            try:
                kwargs[key] = sec(**value)
            except TypeError as exc:  # pragma: no cover - guarded by the name check above
                raise ConfigError(f"{key}: {exc}") from exc
        return cls(**kwargs)

    def to_dict(self) -> dict:
        """Nested plain dict (every key, resolved defaults included); ``from_dict`` inverts it."""
        out: dict[str, Any] = {}
        for name in _SECTIONS:
            out[name] = dataclasses.asdict(getattr(self, name))
        out["seed"] = self.seed
        return out

    def to_toml(self) -> str:
        """The config as TOML text (``seed`` first, then the sections)."""
        d = self.to_dict()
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

        Examples
        --------
        >>> cfg = RunConfig().replace(**{"protocol.gamma": 4.99, "seed": 3})
        """
        d = self.to_dict()
        touched_kn = False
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
            touched_kn |= key == "contact.kn"
        follows = self.contact.ks == 2.0 / 3.0 * self.contact.kn
        if touched_kn and "contact.ks" not in dotted and follows:
            d["contact"]["ks"] = None  # ks follows kn as in the paper unless set explicitly
        return RunConfig.from_dict(d)

    # ------------------------------------------------------------------ engine objects
    def box(self):
        """The :class:`granarch.Box` of this run."""
        from ..engine.params import Box

        return Box(width=self.bed.width)

    def contact_params(self):
        """The :class:`granarch.ContactParams` of this run."""
        c = self.contact
        return ContactParams(kn=c.kn, gamma_n=c.gamma_n, ks=c.ks, gamma_s=c.gamma_s, mu=c.mu)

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
        The file is missing, not TOML, or holds unknown keys or bad values; the message
        names the file and the key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config: {exc.strerror or exc}") from exc
    try:
        return RunConfig.from_toml(text)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def default_config_text() -> str:
    """The paper's defaults as TOML text."""
    return RunConfig().to_toml()
