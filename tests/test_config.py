"""Run configs: the paper's defaults, TOML round trips, and errors that name the key."""

from __future__ import annotations

from pathlib import Path

import pytest

import granarch as ga
from granarch.io.config import ConfigError, RunConfig, default_config_text, load_config

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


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
    ({"bed": {"width": 0.5, "radius": 0.5}}, r"bed\.width must be >= the disk diameter"),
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
