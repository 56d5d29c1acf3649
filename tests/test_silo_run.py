"""Silo runs: the vibration law, breaking a clog, checkpoints, the [silo] config, the silo
archive (crash safety, constant cost per record), run_silo/resume_silo bit for bit, and the
CLI. Reduced units: lengths [d], time [sqrt(d/g)], accelerations [g]."""

from __future__ import annotations

import math
import tomllib

import h5py
import numpy as np
import pandas as pd
import pytest
import tomli_w

import granarch as ga
from granarch.cli.main import main
from granarch.experiments import silo as ES
from granarch.experiments.driver import run_or_continue
from granarch.io import silo_archive as S
from granarch.io import store
from granarch.io.archive import ArchiveError
from granarch.io.config import ConfigError, RunConfig
from granarch.protocol.silo import Silo, open_outlet
from scenes import tiny_silo_config


# ---------------------------------------------------------------- the vibration law
def _disk_on_base(**kw):
    return ga.Simulation.from_arrays([[2.0, 0.5 - 1e-5]], box=ga.Box(width=4.0), **kw)


def test_vibration_below_one_g_carries_a_disk_on_the_base():
    """Γ = 0.5 < 1: the base never pulls away faster than gravity, so a disk resting on it
    follows y_base(t) = A (1 - cos(w t)) within its overlap, m (g + a) / kn <= 1.5e-5 d, and
    the base passes through the whole amplitude 2 A."""
    sim = _disk_on_base()
    f, gamma = 0.5, 0.5
    w = 2 * math.pi * f
    amp = gamma / w**2
    t0, y0 = sim.step_count, sim.positions[0, 1]
    gaps = []
    for _ in range(200):  # two periods in chunks of 100 steps
        sim.vibrate(gamma, 100, frequency=f, since=t0)
        t = (sim.step_count - t0) * sim.dt
        gaps.append(sim.positions[0, 1] - y0 - amp * (1 - math.cos(w * t)))
    assert np.max(np.abs(gaps)) < 3e-5
    assert 2 * amp > 0.02  # the test is not trivial: the base moved 1000 overlaps


def test_vibration_above_one_g_throws_a_disk():
    """Γ = 3: the base decelerates faster than g after its top speed: the disk flies,
    more than 0.01 d above the base at some moment of the first period."""
    sim = _disk_on_base()
    f, gamma = 0.5, 3.0
    w = 2 * math.pi * f
    amp = gamma / w**2
    t0, y0 = sim.step_count, sim.positions[0, 1]
    flight = 0.0
    for _ in range(100):
        sim.vibrate(gamma, 200, frequency=f, since=t0)
        t = (sim.step_count - t0) * sim.dt
        flight = max(flight, sim.positions[0, 1] - y0 - amp * (1 - math.cos(w * t)))
    assert flight > 0.01


@pytest.mark.parametrize("kwargs, name", [
    ({"gamma": -1.0, "steps": 10, "frequency": 1.0}, "gamma"),
    ({"gamma": 1.0, "steps": -1, "frequency": 1.0}, "steps"),
    ({"gamma": 1.0, "steps": 10, "frequency": 0.0}, "frequency"),
    ({"gamma": 1.0, "steps": 10, "frequency": 1.0, "since": 10**9}, "since"),
])
def test_bad_vibration_arguments_are_named(kwargs, name):
    gamma, steps = kwargs.pop("gamma"), kwargs.pop("steps")
    with pytest.raises((TypeError, ValueError), match=name):
        _disk_on_base().vibrate(gamma, steps, **kwargs)


# ---------------------------------------------------------------- breaking a clog
@pytest.fixture(scope="module")
def clogged():
    """The tiny silo, filled, opened and discharged to its first clog."""
    silo = ES.fill(tiny_silo_config())
    av = silo.run(max_time=100.0)
    assert av.clogged
    return silo


def _copy(silo, **kw):
    return Silo.from_state(silo.state(), **{**ES.silo_settings(tiny_silo_config()), **kw})


def test_remove_puts_the_disk_back_on_top_or_drops_it(clogged):
    silo = _copy(clogged)
    low = int(np.argmin(silo.sim.positions[:, 1]))
    top = silo.sim.positions[:, 1].max()
    br = silo.remove(low)
    assert (br.method, br.broken, br.disk) == ("remove", True, low)
    assert silo.sim.n == 60 and silo.sim.positions[low, 1] > top
    assert silo.exits == clogged.exits  # taking a disk out is not an exit
    dropped = _copy(clogged, reinsert=False)
    dropped.remove(low)
    assert dropped.sim.n == 59
    with pytest.raises(ValueError, match="disk"):
        dropped.remove(59)


def test_a_strong_vibration_breaks_the_clog_and_a_weak_one_does_not(clogged):
    """Γ = 4 at f = 0.5 breaks the clog within a few periods (a disk falls 1 d below the
    base); Γ = 0.01 for 4 time units does not, and the vibration lasted whole periods."""
    strong = _copy(clogged).vibrate(4.0, frequency=0.5, max_time=40.0)
    assert strong.broken and strong.method == "vibrate" and 0 < strong.time < 40.0
    assert strong.gamma == 4.0
    weak_silo = _copy(clogged)
    weak = weak_silo.vibrate(0.01, frequency=0.5, max_time=4.0)
    assert not weak.broken and math.isclose(weak.time, 4.0)
    assert not np.any(weak_silo.sim.positions[:, 1] < weak_silo.sim.box.base_y - 1.0)


def test_a_ramp_breaks_at_a_recorded_level(clogged):
    br = _copy(clogged).vibrate(0.2, frequency=0.5, dgamma=0.4, ramp_periods=1,
                                gamma_max=8.0, max_time=100.0)
    assert br.method == "ramp" and br.broken
    levels = 0.2 + 0.4 * np.arange(20)
    assert np.isclose(levels, br.gamma).any() and br.gamma > 0.2
    # a ramp that may not go above its start does nothing beyond the first level
    with pytest.raises(ValueError, match="gamma_max"):
        _copy(clogged).vibrate(2.0, dgamma=0.1, gamma_max=1.0)


def test_a_silo_from_its_state_discharges_bit_for_bit(clogged):
    a, b = _copy(clogged), _copy(clogged)
    a.remove(int(np.argmin(a.sim.positions[:, 1])))
    b = Silo.from_state(a.state(), **ES.silo_settings(tiny_silo_config()))
    ra, rb = a.run(max_time=50.0), b.run(max_time=50.0)
    assert ra == rb and ra.exit_times.tolist() == rb.exit_times.tolist()
    assert a.sim.positions.tobytes() == b.sim.positions.tobytes()
    assert a._rng.bit_generator.state == b._rng.bit_generator.state


# ---------------------------------------------------------------- config
def test_silo_config_round_trip_and_errors():
    cfg = tiny_silo_config()
    text = cfg.to_toml()
    assert "[silo]" in text and RunConfig.from_toml(text) == cfg
    assert "[silo]" not in RunConfig().to_toml()  # tapping runs keep their bytes
    assert tomllib.loads(text)["protocol"] == {"kind": "silo"}  # and a silo has no tapping key
    with pytest.raises(ConfigError, match=r"^silo\.outlet_width must be > 0"):
        cfg.replace(**{"silo.outlet_width": 0.0})
    with pytest.raises(ConfigError, match=r"^silo\.restart must be one of"):
        cfg.replace(**{"silo.restart": "blow"})
    with pytest.raises(ConfigError, match=r"^silo\.gamma must be <= silo\.gamma_max"):
        cfg.replace(**{"silo.restart": "ramp", "silo.gamma": 11.0})
    with pytest.raises(ConfigError, match=r"^unknown key 'silo\.nope'"):
        RunConfig.from_dict({"protocol": {"kind": "silo"}, "silo": {"nope": 1}})
    with pytest.raises(ConfigError, match=r"^silo\.restart is a key of silo runs"):
        RunConfig().replace(**{"silo.restart": "ramp"})
    with pytest.raises(ValueError, match="protocol.kind"):
        ES.run_silo(RunConfig(), "x.h5")


# ---------------------------------------------------------------- runs and the archive
@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    path = tmp_path_factory.mktemp("silo") / "silo.h5"
    ES.run_silo(tiny_silo_config(), path, progress=False)
    return path


def _contents(path):
    out = {"clogs": S.read_clogs(path), "angles": S.read_angles(path),
           "exits": S.read_exit_times(path)}
    state, nxt = S.load_silo_checkpoint(path)
    out["next"], out["rng"], out["exits_n"] = nxt, state["rng"], state["exits"]
    out["positions"] = state["sim"]["positions"].tobytes()
    out["clog_positions"] = [S.load_clog(path, k)["positions"].tobytes()
                             for k in range(S.n_clogs(path))]
    return out


def test_the_archive_holds_every_record(archive):
    t = S.read_clogs(archive)
    assert t["clog"].tolist() == [0, 1, 2] and t["clogged"].all()
    assert (t["restart"] == "remove").all() and (t["removed_disk"] >= 0).all()
    ex = S.read_exit_times(archive)
    assert ex.groupby("clog").size().reindex(range(3), fill_value=0).tolist() == \
        t["size"].tolist()
    assert t["exits_total"].tolist() == t["size"].cumsum().tolist()
    c = S.load_clog(archive, -1)
    assert c["positions"].shape == (60, 2) and c["box"].has_outlet
    s = int(t["arch_size"].iloc[-1])
    assert s >= 2 and (t["arch_size"] >= 1).all()  # every clog has a chain over the outlet
    assert c["arch"].shape == (s,) and c["angles"].shape == (max(s - 2, 0),)
    # its end disks touch the base left and right of the outlet, no inner disk does
    a, b = c["box"].outlet_edges
    pos, rad = c["positions"][c["arch"]], c["radii"][c["arch"]]
    gap_l = np.hypot(pos[:, 0] - np.minimum(pos[:, 0], a), pos[:, 1]) - rad
    gap_r = np.hypot(pos[:, 0] - np.maximum(pos[:, 0], b), pos[:, 1]) - rad
    assert gap_l[0] < 0 and gap_r[-1] < 0
    assert np.all(gap_l[1:-1] >= 0) and np.all(gap_r[1:-1] >= 0)
    # consecutive disks of the chain touch
    d = np.hypot(*np.diff(pos, axis=0).T)
    assert np.all(d < rad[1:] + rad[:-1])
    assert S.read_silo_config(archive) == tiny_silo_config()


def _stop_at_the_second_append(monkeypatch):
    """Ctrl-C at the second record's append (the first is kept); returns the real append."""
    real = S.append_clog
    calls = {"n": 0}

    def append_then_stop(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        real(*args, **kw)

    monkeypatch.setattr(S, "append_clog", append_then_stop)
    return real


def _assert_same_silo_archives(a_path, b_path):
    a, b = _contents(a_path), _contents(b_path)
    for k in ("clogs", "angles", "exits"):
        pd.testing.assert_frame_equal(a.pop(k), b.pop(k), check_exact=True)
    assert a == b


def test_resume_after_an_interrupt_is_bit_identical(archive, tmp_path, monkeypatch):
    path = tmp_path / "cut.h5"
    real = _stop_at_the_second_append(monkeypatch)
    with pytest.raises(KeyboardInterrupt) as exc:
        ES.run_silo(tiny_silo_config(), path, progress=False)
    assert "1 of 3" in str(exc.value)
    monkeypatch.setattr(S, "append_clog", real)
    assert S.n_clogs(path) == 1
    ES.resume_silo(path, progress=False)
    _assert_same_silo_archives(archive, path)
    ES.resume_silo(path, progress=False)  # complete: a no-op
    assert S.n_clogs(path) == 3


def _old_silo_toml(text: str) -> str:
    """The TOML that silo archives stored (for a silo config's TOML ``text``) when every
    config carried the tapping section: its keys at their defaults, in their order,
    ``tap_law`` (at its default) left out."""
    d = tomllib.loads(text)
    d["protocol"] = {"kind": "silo", "gamma_max": 6.41, "dgamma": 0.0134, "cycles": 2,
                     "gamma": 0.71, "taps": 1000, "start": "deposit"}
    return tomli_w.dumps({"seed": d.pop("seed"), **d})


def test_an_old_silo_archive_with_tapping_keys_resumes(archive, tmp_path, monkeypatch):
    """An archive whose head holds a silo config with the whole tapping section (as silo
    archives were written) reads as the same config and is appended to bit for bit."""
    path = tmp_path / "old.h5"
    real_toml = RunConfig.to_toml
    monkeypatch.setattr(RunConfig, "to_toml", lambda self: _old_silo_toml(real_toml(self))
                        if self.protocol.kind == "silo" else real_toml(self))
    real_append = _stop_at_the_second_append(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        ES.run_silo(tiny_silo_config(), path, progress=False)
    monkeypatch.setattr(RunConfig, "to_toml", real_toml)
    monkeypatch.setattr(S, "append_clog", real_append)
    with h5py.File(path, "r") as f:
        stored = store.text(f.attrs["config"])
    assert 'kind = "silo"\ngamma_max = 6.41\n' in stored and "taps = 1000" in stored
    assert S.read_silo_config(path) == tiny_silo_config() and S.n_clogs(path) == 1
    with pytest.raises(ArchiveError, match=r"another config \(silo\.clogs: 3 != 4\)"):
        run_or_continue(tiny_silo_config(**{"silo.clogs": 4}), path)
    # the same config: the stored one, compared, is appended to
    run_or_continue(tiny_silo_config(), path)
    _assert_same_silo_archives(archive, path)


def test_a_torn_tail_is_ignored_and_the_head_does_not_grow(archive, tmp_path):
    """Bytes past the head's extents (a kill during an append) are not read and are cut at
    the next append; the head file's size does not grow with the records stored."""
    path = tmp_path / "s.h5"
    cfg = tiny_silo_config(**{"silo.clogs": 5})
    silo = _copy_state_silo(archive)
    S.create_silo_archive(path, cfg, silo.sim.radii, {"positions": silo.sim.positions,
                                                       "left": silo.sim.left,
                                                       "right": silo.sim.right},
                          silo.state(), version="test")
    sizes = []
    for k in range(4):
        row, arrays = _fake_record(k, silo.sim)
        S.append_clog(path, cfg, row, arrays, silo.state())
        sizes.append(path.stat().st_size)
    assert max(sizes) - min(sizes) < 64
    raw = path.with_name(path.name + ".clogs") / "table.raw"
    before = S.read_clogs(path)
    with open(raw, "ab") as fh:
        fh.write(b"\x00torn" * 40)
    pd.testing.assert_frame_equal(S.read_clogs(path), before)
    row, arrays = _fake_record(4, silo.sim)
    S.append_clog(path, cfg, row, arrays, silo.state())
    assert S.read_clogs(path)["clog"].tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(ArchiveError, match="cannot append record 2"):
        S.append_clog(path, cfg, _fake_record(2, silo.sim)[0], arrays, silo.state())
    with pytest.raises(ArchiveError, match="different config"):
        S.append_clog(path, tiny_silo_config(), _fake_record(5, silo.sim)[0], arrays, silo.state())


def _copy_state_silo(archive):
    state, _ = S.load_silo_checkpoint(archive)
    return Silo.from_state(state, **ES.silo_settings(tiny_silo_config()))


def _fake_record(k, sim):
    row = {c: 0 for c in S.CLOG_COLUMNS}
    row.update(clog=k, size=k, restart="remove", clogged=True)
    arrays = {"arch": np.array([1, 2, 3]), "angles": np.array([150.0]),
              "exit_times": np.full(k, 1.5), "positions": sim.positions,
              "radii": sim.radii, "left": sim.left, "right": sim.right}
    return row, arrays


def test_not_a_silo_archive(tmp_path, archive):
    p = tmp_path / "x.h5"
    p.write_bytes(b"not hdf5")
    assert not S.is_silo_archive(p) and S.is_silo_archive(archive)
    with pytest.raises(ArchiveError, match="not an HDF5"):
        S.read_clogs(p)
    with pytest.raises(IndexError, match="clog 7"):
        S.load_clog(archive, 7)


# ---------------------------------------------------------------- the CLI
def test_cli_silo_analyze_export_resume(tmp_path, capsys):
    cfg = tmp_path / "silo.toml"
    text = tiny_silo_config(**{"silo.clogs": 2}).to_toml()
    cfg.write_text(text)
    out = tmp_path / "s.h5"
    assert main(["-q", "silo", str(cfg), "-o", str(out)]) == 0
    assert S.n_clogs(out) == 2
    assert main(["silo", str(cfg), "-o", str(out)]) == 2  # exists
    err = capsys.readouterr().err
    assert "already exists (a silo archive with 2 of 2 records" in err and "resume" in err
    assert main(["-q", "resume", str(out)]) == 0
    assert main(["-q", "analyze", str(out), "-o", str(tmp_path / "tab")]) == 0
    t = pd.read_csv(tmp_path / "tab" / "clogs.csv")
    assert len(t) == 2 and {"size", "arch_size", "aspect_ratio"} <= set(t.columns)
    summary = pd.read_csv(tmp_path / "tab" / "summary.csv")
    assert summary["outlet_width"].tolist() == [2.0]
    assert main(["-q", "export", str(out), "--clog", "1", "-o", str(tmp_path / "ex")]) == 0
    dump = (tmp_path / "ex" / "clog-00001.dump").read_text().splitlines()
    head = dump[8].split()
    assert head[-1] == "clogging_arch"
    marked = sum(int(line.split()[-1]) for line in dump[9:])
    assert marked == int(S.read_clogs(out)["arch_size"].iloc[1])
    assert main(["silo", str(cfg), "-o", str(tmp_path / "b.h5"), "--outlet-width", "-1"]) == 2
    assert "--outlet-width" in capsys.readouterr().err
    assert main(["export", str(out), "--clog", "9"]) == 2


def test_ensemble_of_silos(tmp_path):
    from granarch.experiments.ensemble import run_ensemble

    res = run_ensemble(tiny_silo_config(**{"silo.clogs": 1}), tmp_path, 2, serial=True,
                       progress=False)
    assert [r["n_records"] for r in res] == [1, 1]
    assert res[0]["seed"] != res[1]["seed"]
    again = run_ensemble(tiny_silo_config(**{"silo.clogs": 1}), tmp_path, 2, serial=True,
                         progress=False)
    assert again[0]["final_step_count"] == res[0]["final_step_count"]  # kept as they were
    assert [r["path"] for r in again] == [r["path"] for r in res]


def test_open_outlet_is_reexported():
    assert ga.Silo is Silo and open_outlet is ga.open_outlet


def test_a_silo_without_reinsertion_that_empties_says_so_and_keeps_its_records(tmp_path):
    from granarch.protocol.silo import SiloEmptied

    cfg = RunConfig().replace(**{
        "protocol.kind": "silo", "bed.n": 20, "bed.width": 6.0, "bed.height": 20.0,
        "silo.outlet_width": 3.5, "silo.clogs": 5, "silo.reinsert": False,
        "silo.max_flow_time": 30.0, "seed": 2})
    path = tmp_path / "e.h5"
    with pytest.raises(SiloEmptied, match=r"e\.h5: the silo emptied: every disk has left .* "
                       r"keeps its (\d+) finished records"):
        ES.run_silo(cfg, path, progress=False)
    kept = S.n_clogs(path)
    with pytest.raises(SiloEmptied, match="resuming it ends the same way"):
        ES.resume_silo(path, progress=False)
    assert S.n_clogs(path) == kept
