"""Run configs: the paper's defaults, TOML round trips, the configs stored in existing
archives, and errors that name the key (by hand and over random configs)."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import fields

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granarch as ga
from granarch.engine.params import ParameterError, specs
from granarch.io.config import (
    _KIND,
    PROTOCOL_KINDS,
    ConfigError,
    RunConfig,
    SiloConfig,
    SiloProtocol,
    TappingProtocol,
    config_diff,
    default_config_text,
    load_config,
    sections,
)
from scenes import EXAMPLES


def test_defaults_are_the_papers():
    cfg = RunConfig()
    assert (cfg.bed.n, cfg.bed.width, cfg.bed.height, cfg.bed.radius) == (512, 13.91, 100.0, 0.5)
    assert cfg.integration.dt == 1e-4 and cfg.integration.settle_window == 10_000
    p = cfg.protocol
    assert (p.kind, p.gamma_max, p.dgamma, p.gamma, p.taps) == ("anneal", 6.41, 0.0134, 0.71,
                                                               1000)
    # the contact law of the config is the engine's default, i.e. the paper's
    assert cfg.contact_params() == ga.ContactParams()
    assert cfg.contact.ks == pytest.approx(2.0 / 3.0 * 1e5)
    assert cfg.box() == ga.Box()


def test_toml_round_trip(tmp_path):
    cfg = RunConfig().replace(**{"protocol.kind": "fixed", "protocol.gamma": 4.99, "seed": 3,
                                 "contact.mu": 0.3})
    p = tmp_path / "c.toml"
    p.write_text(cfg.to_toml())
    assert load_config(p) == cfg
    assert RunConfig.from_dict(cfg.to_dict()) == cfg
    assert RunConfig.from_toml(default_config_text()) == RunConfig()


def test_missing_keys_take_the_defaults():
    cfg = RunConfig.from_dict({"protocol": {"kind": "fixed"}})
    assert cfg.protocol.kind == "fixed" and cfg.protocol.taps == 1000 and cfg.bed.n == 512


def test_replace_by_dotted_key():
    cfg = RunConfig().replace(**{"protocol.gamma": 4.99, "seed": 3})
    assert cfg.protocol.gamma == 4.99 and cfg.seed == 3
    assert RunConfig().protocol.gamma == 0.71  # frozen: the original is unchanged
    # ks follows kn (2/3 kn) unless it was set
    assert RunConfig().replace(**{"contact.kn": 3e4}).contact.ks == pytest.approx(2e4)
    assert RunConfig().replace(**{"contact.kn": 3e4, "contact.ks": 1e3}).contact.ks == 1e3
    with pytest.raises(ConfigError, match="unknown key 'protocol.gama'"):
        RunConfig().replace(**{"protocol.gama": 1.0})


@pytest.mark.parametrize(("d", "message"), [
    ({"bed": {"nn": 3}}, "unknown key 'bed.nn'"),
    ({"beds": {}}, "unknown key 'beds'"),
    ({"bed": 3}, "bed must be a table"),
    ({"protocol": {"dgamma": -1}}, r"protocol\.dgamma must be > 0, got -1"),
    ({"protocol": {"dgamma": 0}}, r"protocol\.dgamma must be > 0"),
    ({"protocol": {"kind": "ramp"}}, r"protocol\.kind must be one of"),
    ({"protocol": {"taps": 2.5}}, r"protocol\.taps must be an integer, got 2\.5"),
    ({"protocol": {"cycles": 0}}, r"protocol\.cycles must be >= 1"),
    ({"protocol": {"start": "x.h5"}}, r"protocol\.start must be 'deposit' for an anneal"),
    ({"bed": {"n": 0}}, r"bed\.n must be >= 1"),
    ({"bed": {"width": 0.5, "radius": 0.5}}, r"bed\.width must be >= the largest disk diameter"),
    ({"bed": {"width": "wide"}}, r"bed\.width must be a number, got 'wide'"),
    ({"contact": {"mu": -0.1}}, r"contact\.mu must be >= 0"),
    ({"contact": {"kn": float("inf")}}, r"contact\.kn must be finite"),
    ({"integration": {"dt": 0.0}}, r"integration\.dt must be > 0"),
    ({"integration": {"settle_window": True}}, r"integration\.settle_window must be an integer"),
    ({"integration": {"adaptive_skin": 1}}, r"integration\.adaptive_skin must be true or false"),
    ({"seed": -1}, r"seed must be >= 0"),
])
def test_bad_values_name_the_key(d, message):
    with pytest.raises(ConfigError, match=message):
        RunConfig.from_dict(d)


def test_load_config_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[bed]\nnn = 3\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: unknown key 'bed\.nn'"):
        load_config(p)
    p.write_text("[bed\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_config(p)
    with pytest.raises(ConfigError, match=r"missing\.toml: cannot read"):
        load_config(tmp_path / "missing.toml")


def test_adaptive_skin_reaches_the_simulation():
    kw = RunConfig.from_dict({"integration": {"adaptive_skin": False}}).sim_kwargs()
    assert kw["adaptive_skin"] is False
    assert RunConfig().sim_kwargs()["adaptive_skin"] is True


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


@pytest.mark.parametrize("name", ["paper-anneal.toml", "paper-fixed.toml", "tiny.toml"])
def test_examples_load(name):
    cfg = load_config(EXAMPLES / name)
    assert isinstance(cfg, RunConfig)
    if name == "paper-anneal.toml":
        assert cfg == RunConfig()  # it spells out every default
    if name.startswith("paper"):
        # the paper's bed and contact law
        assert cfg.bed == RunConfig().bed and cfg.contact == RunConfig().contact


# ---------------------------------------------------------------- the contact section


def test_contact_section_is_the_engines_contact_law():
    cfg = RunConfig.from_dict({"contact": {"mu": 0.3}})
    assert isinstance(cfg.contact, ga.ContactParams)
    assert cfg.contact_params() is cfg.contact
    assert cfg.contact == ga.ContactParams(mu=0.3)


def test_ks_follows_kn_only_when_left_out():
    # left out: 2/3 kn, through any number of changes
    cfg = RunConfig().replace(seed=3).replace(**{"contact.mu": 0.2})
    assert cfg.replace(**{"contact.kn": 3e4}).contact.ks == 2.0 / 3.0 * 3e4
    # given, even equal to 2/3 kn: it stays (no comparison of floats decides)
    given_ks = RunConfig.from_dict({"contact": {"ks": 2.0 / 3.0 * 1e5}})
    assert given_ks == RunConfig()  # the same contact law
    assert given_ks.replace(**{"contact.kn": 3e4}).contact.ks == 2.0 / 3.0 * 1e5
    # setting ks and kn together
    both = RunConfig().replace(**{"contact.kn": 3e4, "contact.ks": 1e3})
    assert both.contact.ks == 1e3 and not both.contact.ks_follows_kn


# ---------------------------------------------------------------- archives written earlier

# The config text a run archive holds (attribute ``config``), exactly as the code that wrote
# the archives of the reproduction run writes it: a reproduction ramp (paper preset, an
# ensemble child seed) and a fixed-Γ run started from a ramp.
STORED_RAMP = """seed = 1234567890123

[bed]
n = 512
width = 13.91
height = 100.0
radius = 0.5
velocity_std = 1.0

[contact]
kn = 100000.0
gamma_n = 300.0
ks = 66666.66666666666
gamma_s = 200.0
mu = 0.5

[integration]
dt = 0.0001
skin = 0.3
adaptive_skin = true
settle_window = 10000
max_settle_time = 200.0
air_speed = 0.1

[protocol]
kind = "anneal"
gamma_max = 6.41
dgamma = 0.0134
cycles = 2
gamma = 0.71
taps = 1000
start = "deposit"
"""
RAMP_SETTINGS = {"bed.n": 512, "bed.width": 13.91, "seed": 1234567890123,
                 "protocol.kind": "anneal", "protocol.gamma_max": 6.41,
                 "protocol.dgamma": 0.0134, "protocol.cycles": 2}
STORED_FIXED = (STORED_RAMP.replace('kind = "anneal"', 'kind = "fixed"')
                .replace("gamma = 0.71", "gamma = 4.99").replace("taps = 1000", "taps = 250")
                .replace('start = "deposit"', 'start = "/runs/ramps/run-000.h5"'))
FIXED_SETTINGS = {**RAMP_SETTINGS, "protocol.kind": "fixed", "protocol.gamma": 4.99,
                  "protocol.taps": 250, "protocol.start": "/runs/ramps/run-000.h5"}


@pytest.mark.parametrize(("text", "settings_"), [(STORED_RAMP, RAMP_SETTINGS),
                                                 (STORED_FIXED, FIXED_SETTINGS)])
def test_configs_stored_in_existing_archives_still_load(text, settings_):
    stored = RunConfig.from_toml(text)  # what io.archive.read_config does
    built = RunConfig().replace(**settings_)
    assert stored == built
    assert RunConfig.from_dict(tomllib.loads(text)) == built
    # and the archive of a new run stores the same text, byte for byte
    assert built.to_toml() == text
    assert stored.to_toml() == text


# A silo config as archives stored it when every config carried both kinds' keys: the
# whole tapping section at its defaults (written by the code of the silo archives before the
# protocol was a union of the two kinds).
STORED_SILO = STORED_RAMP.replace("seed = 1234567890123", "seed = 7").replace(
    "n = 512\nwidth = 13.91\nheight = 100.0\nradius = 0.5\n",
    "n = 400\nwidth = 20.0\nheight = 60.0\nradius = 0.5\npolydispersity = 0.1\n").replace(
    'kind = "anneal"', 'kind = "silo"') + """
[silo]
outlet_width = 3.0
outlet_offset = 0.0
clogs = 20
reinsert = true
exit_depth = 3.0
clog_time = 5.0
chunk = 1000
insert_band = 2.0
max_flow_time = 2000.0
restart = "remove"
frequency = 0.5
gamma = 1.0
dgamma = 0.1
ramp_periods = 5
gamma_max = 10.0
max_break_time = 200.0
"""
SILO_SETTINGS = {"seed": 7, "bed.n": 400, "bed.width": 20.0, "bed.height": 60.0,
                 "bed.polydispersity": 0.1, "protocol.kind": "silo",
                 "silo.outlet_width": 3.0, "silo.clogs": 20}
# the [silo] section at its defaults, as tapping configs once carried it (written out: the
# text old archives hold, not today's defaults)
DEFAULT_SILO_SECTION = """
[silo]
outlet_width = 4.0
outlet_offset = 0.0
clogs = 100
reinsert = true
exit_depth = 3.0
clog_time = 5.0
chunk = 1000
insert_band = 2.0
max_flow_time = 2000.0
restart = 'remove'
frequency = 0.5
gamma = 1.0
dgamma = 0.1
ramp_periods = 5
gamma_max = 10.0
max_break_time = 200.0
"""


def test_old_silo_configs_load_without_their_tapping_keys():
    stored = RunConfig.from_toml(STORED_SILO)
    built = RunConfig().replace(**SILO_SETTINGS)
    assert stored == built
    assert isinstance(stored.protocol, SiloProtocol) and stored.silo.outlet_width == 3.0
    # written back: the silo's keys, no tapping key
    text = stored.to_toml()
    assert '[protocol]\nkind = "silo"\n\n[silo]\n' in text
    assert tomllib.loads(text)["protocol"] == {"kind": "silo"}
    assert RunConfig.from_toml(text) == built
    assert STORED_SILO.replace("taps = 1000", "taps = 999") != STORED_SILO
    with pytest.raises(ConfigError, match=r"^protocol\.taps is a key of tapping runs"):
        RunConfig.from_toml(STORED_SILO.replace("taps = 1000", "taps = 999"))


@pytest.mark.parametrize(("text", "settings_"), [(STORED_RAMP, RAMP_SETTINGS),
                                                 (STORED_FIXED, FIXED_SETTINGS)])
def test_old_tapping_configs_with_a_default_silo_section_load(text, settings_):
    assert "outlet_width = 4.0\n" in DEFAULT_SILO_SECTION  # the defaults, spelt out
    stored = RunConfig.from_toml(text + DEFAULT_SILO_SECTION)
    assert stored == RunConfig().replace(**settings_) and stored.silo is None
    assert stored.to_toml() == text  # the tapping run's archive text, byte for byte
    with pytest.raises(ConfigError, match=r"^silo\.clogs is a key of silo runs"):
        RunConfig.from_toml(text + DEFAULT_SILO_SECTION.replace("clogs = 100", "clogs = 3"))


@pytest.mark.parametrize(("d", "message"), [
    ({"protocol": {"kind": "silo", "gamma": 4.99}},
     r"^protocol\.gamma is a key of tapping runs \(anneal, fixed\), not of silo runs; "
     r"a silo's vibration is silo\.gamma$"),
    ({"protocol": {"kind": "silo", "taps": 3}},
     r"^protocol\.taps is a key of tapping runs \(anneal, fixed\), not of silo runs$"),
    ({"protocol": {"kind": "silo", "start": "x.h5"}}, r"^protocol\.start is a key of tapping"),
    ({"protocol": {"kind": "fixed"}, "silo": {"gamma": 2.0}},
     r"^silo\.gamma is a key of silo runs \(protocol\.kind = 'silo'\), not of tapping runs "
     r"\(protocol\.kind = 'fixed'\); a fixed run's Γ is protocol\.gamma$"),
    ({"silo": {"outlet_width": 3.0}}, r"^silo\.outlet_width is a key of silo runs"),
    ({"silo": {"outlet": 3.0}}, r"^unknown key 'silo\.outlet'"),
    ({"protocol": {"kind": "silo", "gama": 1.0}}, r"^unknown key 'protocol\.gama'"),
    ({"protocol": {"kind": "silo", "gamma": "x"}}, r"^protocol\.gamma is a key of tapping"),
])
def test_a_key_of_the_other_kind_is_named_with_its_kind(d, message):
    with pytest.raises(ConfigError, match=message):
        RunConfig.from_dict(d)


def test_each_kind_has_its_own_sections():
    tap, silo = RunConfig(), RunConfig().replace(**{"protocol.kind": "silo"})
    assert tap.silo is None and isinstance(tap.protocol, TappingProtocol)
    assert silo.silo == SiloConfig() and silo.protocol == SiloProtocol()
    assert "[silo]" not in tap.to_toml()
    assert tomllib.loads(silo.to_toml())["protocol"] == {"kind": "silo"}  # no tapping key
    with pytest.raises(AttributeError, match=r"protocol\.gamma is a key of tapping runs"):
        silo.protocol.gamma  # noqa: B018
    # built by hand: a silo protocol takes the silo's defaults, a tapping run takes no silo
    assert RunConfig(protocol=SiloProtocol()) == silo
    with pytest.raises(ConfigError, match=r"^silo: a tapping run"):
        RunConfig(silo=SiloConfig())
    with pytest.raises(ConfigError, match=r"protocol\.kind must be one of"):
        TappingProtocol(kind="silo")
    with pytest.raises(ValueError, match="no outlet"):
        tap.outlet_x()


def test_replace_across_kinds():
    ramp = RunConfig().replace(**{"protocol.gamma_max": 2.0, "bed.n": 40})
    silo = ramp.replace(**{"protocol.kind": "silo", "silo.clogs": 3})
    # the tapping keys go with the kind; the common sections stay
    assert silo.silo.clogs == 3 and silo.bed.n == 40
    assert silo == RunConfig().replace(**{"bed.n": 40, "protocol.kind": "silo",
                                          "silo.clogs": 3})
    back = silo.replace(**{"protocol.kind": "fixed", "protocol.taps": 5})
    assert back.protocol == TappingProtocol(kind="fixed", taps=5) and back.silo is None
    # a key of the kind the result is not, even at its default
    with pytest.raises(ConfigError, match=r"^protocol\.gamma is a key of tapping runs"):
        silo.replace(**{"protocol.gamma": 0.71})
    with pytest.raises(ConfigError, match=r"^silo\.clogs is a key of silo runs"):
        ramp.replace(**{"silo.clogs": 3})
    with pytest.raises(ConfigError, match=r"^silo\.clogs is a key of silo runs"):
        silo.replace(**{"protocol.kind": "anneal", "silo.clogs": 3})
    with pytest.raises(ConfigError, match=r"^protocol\.kind must be one of"):
        ramp.replace(**{"protocol.kind": "ramp"})
    with pytest.raises(ConfigError, match=r"^unknown key 'silo\.outlet'"):
        silo.replace(**{"silo.outlet": 3})


def test_config_diff_across_kinds():
    tap = RunConfig()
    silo = tap.replace(**{"protocol.kind": "silo", "bed.n": 40})
    assert config_diff(tap, silo) == ["bed.n: 512 != 40", "protocol.kind: 'anneal' != 'silo'"]
    assert config_diff(silo, silo.replace(**{"silo.clogs": 3})) == ["silo.clogs: 100 != 3"]


# ---------------------------------------------------------------- one declaration per key

_UNIT = re.compile(r"\[([^\]]+)\]")


def _doc_entry(cls, name: str) -> str:
    """The text of parameter ``name`` in a numpydoc Parameters section."""
    doc = cls.__doc__
    m = re.search(rf"^ *{name}( ,|,| :)[^\n]*\n((?: {{8}}.*\n?)+)", doc, re.M)
    assert m, f"{cls.__name__} does not document {name}"
    return m.group(2)


ALL_SECTIONS = [*sections("anneal").values(), SiloProtocol, SiloConfig]


@pytest.mark.parametrize("cls", [*ALL_SECTIONS, RunConfig, ga.Box])
def test_docstrings_give_the_declared_units(cls):
    for name, spec in specs(cls).items():
        if spec.kind in ("real", "integer"):
            assert f"[{spec.unit}]" in _doc_entry(cls, name), (cls.__name__, name, spec.unit)


# ---------------------------------------------------------------- random configs

def _keyed_specs(kind: str):
    """(dotted key, section, key, spec) of every key of a run of ``kind``; ``protocol.kind``
    with the choices of every kind."""
    out = [(f"{sec}.{name}", sec, name, _KIND if f"{sec}.{name}" == "protocol.kind" else spec)
           for sec, cls in sections(kind).items() for name, spec in specs(cls).items()]
    return out + [("seed", None, "seed", specs(RunConfig)["seed"])]


KIND_KEYS = {kind: _keyed_specs(kind) for kind in PROTOCOL_KINDS}
# every key of either kind, once
KEYS = list({k[0]: k for kind in PROTOCOL_KINDS for k in KIND_KEYS[kind]}.values())


def _valid(spec):
    if spec.kind == "bool":
        return st.booleans()
    if spec.kind == "choice":
        return st.sampled_from(spec.choices)
    if spec.kind == "text":
        return st.just("deposit")
    lo = 0.0 if spec.lo is None else spec.lo
    if spec.kind == "integer":
        return st.integers(int(lo) + (1 if spec.lo_open else 0), int(lo) + 10_000)
    if spec.hi is not None:
        return st.floats(lo, spec.hi, exclude_min=spec.lo_open, exclude_max=spec.hi_open,
                         allow_nan=False)
    return st.floats(lo, lo + 1e6, exclude_min=spec.lo_open, allow_nan=False)


@st.composite
def valid_configs(draw):
    """Random valid config tables: a kind at random, then every key of that kind at
    random, inside its declared range."""
    kind = draw(st.sampled_from(PROTOCOL_KINDS))
    d: dict = {} if kind == "anneal" and draw(st.booleans()) else {"protocol": {"kind": kind}}
    for dotted, sec, name, spec in KIND_KEYS[kind]:
        if dotted == "protocol.kind" or draw(st.booleans()):
            continue  # left out: the default
        if sec is None:
            d[name] = draw(_valid(spec))
        else:
            d.setdefault(sec, {})[name] = draw(_valid(spec))
    _step_rule(d)
    bed = d.get("bed", {})
    largest = 2 * bed.get("radius", 0.5) * (1 + bed.get("polydispersity", 0.0))
    if largest > 1e5:  # a disk wider than the widest box
        bed["radius"] = 0.5
        largest = 1 + bed.get("polydispersity", 0.0)
        _step_rule(d)
    if largest > bed.get("width", 13.91):  # cross-key rule of the bed
        d["bed"]["width"] = largest
    silo = d.get("silo", {})
    if silo.get("restart") == "ramp" and silo.get("gamma", 1.0) > silo.get("gamma_max", 10.0):
        d["silo"]["gamma_max"] = silo.get("gamma", 1.0)  # cross-key rule of the ramp
    return d


def _step_rule(d: dict) -> None:
    """The cross-key rules of the time step (engine/params.py, ``time_step_problem``): a
    contact law stiff enough for the heaviest disk, then a step small enough for every
    spring and for the silo's vibration."""
    from granarch.engine.params import STATIC_OVERLAP_BOUND, time_step_problem

    bed = d.setdefault("bed", {})
    if bed.get("radius", 0.5) < 1e-3:
        bed["radius"] = 1e-3
    r, p = bed.get("radius", 0.5), bed.get("polydispersity", 0.0)
    lo, hi = (2 * r * (1 - p)) ** 2, (2 * r * (1 + p)) ** 2
    if lo < 1e-12:
        bed["polydispersity"] = 0.0
        lo = hi = (2 * r) ** 2
    contact = d.setdefault("contact", {})
    if hi / contact.get("kn", 1e5) > STATIC_OVERLAP_BOUND:
        contact["kn"] = 2 * hi / STATIC_OVERLAP_BOUND
    law = ga.ContactParams(**contact)
    integ = d.setdefault("integration", {})
    dt = integ.get("dt", 1e-4)
    while time_step_problem(law, dt, mass_min=lo, mass_max=hi) is not None:
        dt /= 4
    integ["dt"] = dt
    if _kind(d) == "silo":
        silo = d.setdefault("silo", {})
        if silo.get("frequency", SiloConfig().frequency) * dt * 20 >= 1:
            silo["frequency"] = 0.5 / (20 * dt)
    _wall_speed_rule(d, dt)


def _kind(d: dict) -> str:
    return d.get("protocol", {}).get("kind", "anneal")


def _wall_speed_rule(d: dict, dt: float) -> None:
    """The cross-key rule of the walls' speed (``wall_speed_problem``): the peak speed of a
    tap (Γ / w) and of a silo vibration (Γ / 2 pi f) moves the base at most
    ``WALL_STEP_BOUND`` in one step."""
    from granarch.engine.params import WALL_STEP_BOUND, wall_speed_problem
    from granarch.engine.runparams import TAP_W

    if _kind(d) != "silo":
        prot = d.setdefault("protocol", {})
        most = 0.5 * WALL_STEP_BOUND * TAP_W / dt
        for key in ("gamma", "gamma_max"):  # a default too is checked against the step
            if prot.get(key, getattr(TappingProtocol(), key)) > most:
                prot[key] = most
        return
    silo = d.setdefault("silo", {})
    given = {k: silo.get(k, getattr(SiloConfig(), k))  # a default too is checked
             for k in ("restart", "gamma", "gamma_max", "frequency")}
    if given["restart"] == "remove":
        return  # the library checks a silo's vibration only when it vibrates
    top = max(given["gamma"], given["gamma_max"])
    f = given["frequency"]
    if wall_speed_problem("g", top, 1 / (2 * math.pi * f), dt) is not None:
        need = top * dt / (0.5 * WALL_STEP_BOUND * 2 * math.pi)  # the frequency it needs
        silo["frequency"] = f = min(max(need, f), 0.5 / (20 * dt))
        most = 0.5 * WALL_STEP_BOUND * 2 * math.pi * f / dt
        for key in ("gamma", "gamma_max"):
            if given[key] > most:
                silo[key] = most


def _invalid(spec):
    """Values outside the declaration (each wrong in a way the validator must name)."""
    wrong_type = st.sampled_from(["x", [1.0], {"a": 1}, None])
    if spec.kind == "bool":
        return st.one_of(wrong_type, st.integers(), st.floats())
    if spec.kind == "choice":
        return st.one_of(wrong_type, st.text().filter(lambda t: t not in spec.choices))
    if spec.kind == "text":
        return st.sampled_from(["", 3, 1.5, None, True])
    if spec.optional:
        wrong_type = wrong_type.filter(lambda v: v is not None)
    bad = [wrong_type, st.just(True)]
    if spec.kind == "integer":
        if spec.lo is not None:
            bad.append(st.integers(max_value=int(spec.lo) - (0 if spec.lo_open else 1)))
        if spec.hi is not None:
            bad.append(st.integers(min_value=int(spec.hi) + (0 if spec.hi_open else 1)))
        bad.append(st.floats(allow_nan=False, allow_infinity=False)
                   .filter(lambda v: not v.is_integer()))
    else:
        if spec.lo is not None:
            bad.append(st.floats(max_value=spec.lo, exclude_max=not spec.lo_open,
                                 allow_nan=False, allow_infinity=False))
        bad.append(st.sampled_from([math.inf, -math.inf, math.nan]))
    return st.one_of(*bad)


@settings(max_examples=300)
@given(d=valid_configs(), which=st.sampled_from(KEYS), data=st.data())
def test_every_invalid_value_is_named_by_its_key(d, which, data):
    key, sec, name, spec = which
    value = data.draw(_invalid(spec), label=key)
    if sec is None:
        d[name] = value
    else:
        d.setdefault(sec, {})[name] = value
    with pytest.raises(ConfigError) as err:
        RunConfig.from_dict(d)
    assert str(err.value).startswith(f"{key} "), (str(err.value), key)
    assert not isinstance(err.value, ParameterError)  # one error type for config users


@settings(max_examples=200)
@given(d=valid_configs())
def test_valid_random_configs_round_trip(d):
    cfg = RunConfig.from_dict(d)
    assert RunConfig.from_toml(cfg.to_toml()) == cfg
    assert RunConfig.from_dict(cfg.to_dict()) == cfg
    for sec, table in d.items():
        if isinstance(table, dict):
            for k, v in table.items():
                assert getattr(getattr(cfg, sec), k) == v
    assert {f.name for f in fields(RunConfig)} == {*sections("silo"), "seed"}
    assert set(cfg.to_dict()) == {*sections(cfg.protocol.kind), "seed"}
    assert (cfg.silo is None) == (cfg.protocol.kind != "silo")


def _foreign(kind: str):
    """(dotted, section, key, class) of the keys of the kind other than ``kind``."""
    other = "anneal" if kind == "silo" else "silo"
    own = {k[0] for k in KIND_KEYS[kind]}
    return [(k[0], k[1], k[2], sections(other)[k[1]]) for k in KIND_KEYS[other]
            if k[0] not in own]


@settings(max_examples=100)
@given(d=valid_configs(), data=st.data())
def test_keys_of_the_other_kind_at_their_defaults_are_dropped(d, data):
    cfg = RunConfig.from_dict(d)
    foreign = _foreign(cfg.protocol.kind)
    chosen = data.draw(st.lists(st.sampled_from(foreign), min_size=1, unique=True))
    with_old = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
    for _, sec, name, cls in chosen:
        with_old.setdefault(sec, {})[name] = next(f.default for f in fields(cls)
                                                  if f.name == name)
    assert RunConfig.from_dict(with_old) == cfg
    # the same key at any other allowed value is refused, naming it and its kind
    dotted, sec, name, cls = chosen[0]
    spec, default = specs(cls)[name], next(f.default for f in fields(cls) if f.name == name)
    values = st.just("runs/ramp.h5") if spec.kind == "text" else _valid(spec)
    value = data.draw(values.filter(lambda v: v != default), label=dotted)
    with_old[sec][name] = value
    with pytest.raises(ConfigError) as err:
        RunConfig.from_dict(with_old)
    assert str(err.value).startswith(f"{dotted} is a key of "), str(err.value)
