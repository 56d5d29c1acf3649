"""The ``granarch`` command line: each subcommand runs, and bad input exits 2 with a one-line
message naming the problem (1 for a failure while running)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from granarch import __version__
from granarch.analysis.structure import BulkSlabWarning
from granarch.cli.main import main
from granarch.io.archive import (
    load_tap,
    n_taps,
    read_config,
    read_state,
    read_taps,
)

SMALL = ["--n", "64", "--width", "5"]


def _rows(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "expected a message on stderr"
    return err[-1]


def _config(tmp_path, **over) -> str:
    from granarch.io.config import RunConfig

    cfg = RunConfig().replace(**{"bed.n": 64, "bed.width": 5.0, "protocol.gamma_max": 2.0,
                                 "protocol.dgamma": 1.0, "protocol.cycles": 1,
                                 "protocol.taps": 2, **over})
    p = tmp_path / "run.toml"
    p.write_text(cfg.to_toml())
    return str(p)


def test_version(capsys):
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_and_unknown_command_exit_2(capsys):
    assert main([]) == 2
    assert main(["frobnicate"]) == 2
    assert _err_line(capsys).startswith("granarch: error:")


def test_bad_option_exits_2(capsys):
    assert main(["deposit", "--n", "many", "-o", "x.h5"]) == 2
    assert "invalid int value" in _err_line(capsys)
    assert main(["reproduce", "-o", "x"]) == 2  # needs --quick or --full
    assert "--quick" in _err_line(capsys)


def test_missing_files_exit_2(tmp_path, capsys):
    for argv in (["static", str(tmp_path / "nope.csv"), "--width", "5"],
                 ["resume", str(tmp_path / "nope.h5")],
                 ["analyze", str(tmp_path / "nope.h5")],
                 ["figures", str(tmp_path / "nope.h5")],
                 ["anneal", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "r.h5")]):
        assert main(argv) == 2, argv
        line = _err_line(capsys)
        assert line.startswith("granarch: error:") and "nope" in line


def test_static_good_file(tmp_path, capsys):
    h = np.sqrt(3) / 2
    src = tmp_path / "pos.csv"
    y = float(0.5 + h)
    src.write_text(f"x,y\n0.5,0.5\n2.5,0.5\n1.0,{y!r}\n2.0,{y!r}\n")
    out = tmp_path / "out"
    # four disks have no bulk slab away from the base and the free surface
    with pytest.warns(BulkSlabWarning):
        assert main(["static", str(src), "--width", "3", "--contact-tol", "0.01", "-o",
                     str(out)]) == 0
    said = capsys.readouterr().out
    assert "1 arches" in said
    # n(s) starts at s = 1 (the disks in no arch), and φ bulk is said in words when NaN
    assert "n(s) for s = 1, 2 (s = 1: disks in no arch" in said and ": [2, 1]" in said
    assert "φ bulk not measured" in said and "nan" not in said
    rows = _rows(out / "arches.csv")
    assert len(rows) == 1 and rows[0]["size"] == "2"
    assert json.loads((out / "structure.json").read_text())["structure"]["n_arches"] == 1


def test_static_malformed_file_names_the_line(tmp_path, capsys):
    src = tmp_path / "bad.csv"
    src.write_text("x,y\n0.5,0.5\n1.5,oops\n")
    assert main(["static", str(src), "--width", "3", "-o", str(tmp_path / "o")]) == 2
    line = _err_line(capsys)
    assert "bad.csv:3" in line and "oops" in line
    assert "Traceback" not in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # checked before the folder is made


def test_static_prints_phi_bulk_rounded(tmp_path, capsys, monkeypatch):
    from granarch.experiments import static_file

    real = static_file.analyze_positions_file

    def measured(*a, **k):
        return {**real(*a, **k), "phi_bulk": 0.823456789}

    src = tmp_path / "pos.csv"
    src.write_text("x,y\n0.5,0.5\n2.5,0.5\n")
    monkeypatch.setattr(static_file, "analyze_positions_file", measured)
    with pytest.warns(BulkSlabWarning):
        assert main(["static", str(src), "--width", "3", "-o", str(tmp_path / "o")]) == 0
    assert "φ bulk 0.8235\n" in capsys.readouterr().out


def test_traceback_flag_shows_traceback(tmp_path, capsys):
    src = tmp_path / "bad.csv"
    src.write_text("x\n1\n")
    assert main(["static", str(src), "--width", "3", "--traceback"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_config_error_names_the_key(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[protocol]\ndgamma = -1.0\n")
    assert main(["anneal", str(p), "-o", str(tmp_path / "r.h5")]) == 2
    assert "protocol.dgamma" in _err_line(capsys)
    p.write_text("[bed]\nnumber = 5\n")
    assert main(["anneal", str(p), "-o", str(tmp_path / "r.h5")]) == 2
    assert "number" in _err_line(capsys)


def test_failure_while_running_exits_1(tmp_path, capsys):
    cfg = _config(tmp_path, **{"integration.max_settle_time": 0.5})  # cannot come to rest
    assert main(["anneal", cfg, "-q", "-o", str(tmp_path / "r.h5")]) == 1
    line = _err_line(capsys)
    assert line.startswith("granarch: error:") and "Error" in line


def test_deposit_outputs_and_bad_suffix(tmp_path, capsys):
    assert main(["deposit", *SMALL, "-o", str(tmp_path / "d.txt")]) == 2
    assert ".h5, .npz or .csv" in _err_line(capsys)
    assert main(["deposit", *SMALL, "-q", "-o", str(tmp_path / "d.csv")]) == 0
    rows = _rows(tmp_path / "d.csv")
    assert len(rows) == 64 and set(rows[0]) == {"x", "y", "radius"}
    # the deposited positions are a valid input of the static analysis
    assert main(["static", str(tmp_path / "d.csv"), "--width", "5", "-q", "-o",
                 str(tmp_path / "st")]) == 0
    assert main(["deposit", *SMALL, "-q", "-o", str(tmp_path / "d.csv")]) == 2  # exists
    assert "--overwrite" in _err_line(capsys)
    assert main(["deposit", *SMALL, "-q", "-o", str(tmp_path / "d.npz")]) == 0
    z = read_state(tmp_path / "d.npz")
    assert z["positions"].shape == (64, 2)
    # the same deposit as the CSV (same seed, positions round-trip), with support arrays in
    # the documented range
    csv_xy = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    assert np.array_equal(z["positions"], csv_xy)
    for name in ("left", "right"):
        assert np.all((z[name] >= -2) & (z[name] < 64))
    assert np.mean((z["left"] >= -1) & (z["right"] >= -1)) > 0.75  # most have two supports
    # a full state: it restarts, and taps as the deposit's own archive does
    from granarch.engine.simulation import Simulation

    sim = Simulation.from_state(z)
    assert main(["deposit", *SMALL, "-q", "-o", str(tmp_path / "d.h5")]) == 0
    assert main(["tap", str(tmp_path / "d.h5"), "--gamma", "1", "-q", "-o",
                 str(tmp_path / "t.h5")]) == 0
    sim.tap(1.0)
    assert np.array_equal(sim.positions, load_tap(tmp_path / "t.h5", 0)["positions"])


def test_deposit_tap_analyze_export_resume(tmp_path, capsys):
    dep, run = tmp_path / "dep.h5", tmp_path / "tap.h5"
    assert main(["deposit", *SMALL, "-q", "-o", str(dep)]) == 0
    assert main(["tap", str(dep), "--gamma", "1.5", "--taps", "2", "-q", "-o", str(run)]) == 0
    t = read_taps(run)
    assert len(t["tap"]) == 2 and np.allclose(t["gamma"], 1.5)
    capsys.readouterr()
    assert main(["analyze", str(run), "-o", str(tmp_path / "an")]) == 0
    assert "fixed" in capsys.readouterr().out
    taps = _rows(tmp_path / "an" / "taps.csv")
    assert len(taps) == 2
    agg = json.loads((tmp_path / "an" / "aggregate.json").read_text())
    assert agg["n_taps"] == [2]
    assert np.isclose(agg["phi_bulk_mean"][0], np.mean(t["phi_bulk"]))
    assert main(["export", str(run), "--tap", "1", "-q", "-o", str(tmp_path / "ex")]) == 0
    assert sorted(p.suffix for p in (tmp_path / "ex").iterdir()) == [".bonds", ".dump", ".vtu"]
    assert main(["resume", str(run), "-q"]) == 0  # finished: nothing to do
    assert n_taps(run) == 2
    # a deposit archive plans no taps: resume says so and succeeds
    assert main(["resume", str(dep)]) == 0
    assert "nothing to resume" in capsys.readouterr().out
    assert main(["export", str(run), "--tap", "7", "-q", "-o", str(tmp_path / "ex2")]) == 2


@pytest.mark.slow
def test_anneal_fixed_with_start_and_figures(tmp_path, capsys):
    cfg = _config(tmp_path)
    ramp = tmp_path / "ramp.h5"
    assert main(["anneal", cfg, "-q", "-o", str(ramp)]) == 0
    t = read_taps(ramp)
    assert list(t["branch"]) == ["irreversible"] * 3 + ["reversible"] * 2
    fixed = tmp_path / "fixed.h5"
    assert main(["fixed", cfg, "--gamma", "4.99", "--taps", "1", "--start", str(ramp), "-q",
                 "--force-kind", "-o", str(fixed)]) == 0
    assert read_taps(fixed)["branch"].tolist() == ["fixed"]
    assert main(["anneal", cfg, "-q", "-o", str(ramp)]) == 2  # exists
    out = tmp_path / "figs"
    assert main(["figures", str(ramp), str(fixed), "-q", "-o", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"fig3_structure.png", "fig4_arches_per_disk.pdf", "fig7_static_criteria.png"} <= names
    # a fixed-Γ archive alone: the ramp figures are skipped, and the command says why
    capsys.readouterr()
    assert main(["figures", str(fixed), "-o", str(tmp_path / "figs-fixed")]) == 0
    said = capsys.readouterr().out
    assert "skipped fig3_structure" in said and "granarch anneal" in said
    assert "fig3_structure.png" not in {p.name for p in (tmp_path / "figs-fixed").iterdir()}


def test_ensemble_serial(tmp_path):
    cfg = _config(tmp_path, **{"protocol.kind": "fixed", "protocol.taps": 1,
                               "protocol.gamma": 1.0})
    out = tmp_path / "ens"
    assert main(["ensemble", cfg, "--runs", "2", "--serial", "-q", "-o", str(out)]) == 0
    rows = _rows(out / "aggregate.csv")
    assert len(rows) == 1 and rows[0]["n_taps"] == "2" and rows[0]["n_runs"] == "2"
    assert len(json.loads((out / "summaries.json").read_text())) == 2
    assert main(["ensemble", cfg, "--runs", "0", "-o", str(out)]) == 2


@pytest.mark.slow
def test_demo_small(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", *SMALL, "--taps", "1", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "snapshots.png" in text and "0.71" in text and "4.99" in text
    assert (out / "snapshots.png").stat().st_size > 5000
    assert len(list(out.glob("*.h5"))) == 2
    assert len(list(out.glob("ovito-*/*.dump"))) == 2


@pytest.mark.parametrize("argv", [["-q", "demo", "--help"], ["demo", "--n", "1"]])
def test_demo_usage(argv):
    assert main(argv) in (0, 2)


# ---------------------------------------------------------------------- surprises
def test_a_config_of_the_other_kind_is_refused_unless_forced(tmp_path, capsys):
    cfg = _config(tmp_path)  # an anneal config
    out = tmp_path / "f.h5"
    assert main(["fixed", cfg, "-q", "-o", str(out)]) == 2
    line = _err_line(capsys)
    assert "protocol.kind is 'anneal'" in line and "--force-kind" in line
    assert not out.exists()
    assert main(["fixed", cfg, "-q", "--force-kind", "--taps", "1", "-o", str(out)]) == 0
    assert "running it as fixed: 1 taps at Γ = 0.71" in _err_line(capsys)
    fixed_cfg = _config(tmp_path, **{"protocol.kind": "fixed"})
    assert main(["anneal", fixed_cfg, "-q", "-o", str(tmp_path / "a.h5")]) == 2
    assert "protocol.kind is 'fixed'" in _err_line(capsys)


def test_output_in_a_missing_folder_and_existing_output(tmp_path, capsys):
    cfg = _config(tmp_path)
    for argv in (["anneal", cfg, "-o", "/no/such/dir/x.h5"],
                 ["deposit", *SMALL, "-o", "/no/such/dir/x.h5"]):
        assert main(argv) == 2
        line = _err_line(capsys)
        assert "/no/such/dir does not exist" in line and ".tmp" not in line
    run = tmp_path / "r.h5"
    run.write_text("not an archive")
    assert main(["anneal", cfg, "-o", str(run)]) == 2
    line = _err_line(capsys)
    assert "--overwrite" in line and "overwrite=True" not in line


def test_static_does_not_overwrite_its_output_and_checks_options(tmp_path, capsys):
    src = tmp_path / "pos.csv"
    src.write_text("x,y\n0.5,0.5\n2.5,0.5\n")
    out = tmp_path / "st"
    with pytest.warns(BulkSlabWarning):  # two disks: no bulk slab
        assert main(["static", str(src), "--width", "3", "-q", "-o", str(out)]) == 0
    before = (out / "disks.csv").read_text()
    assert main(["static", str(src), "--width", "3", "--seed", "4", "-q", "-o", str(out)]) == 2
    assert "--overwrite" in _err_line(capsys)
    assert (out / "disks.csv").read_text() == before
    with pytest.warns(BulkSlabWarning):
        assert main(["static", str(src), "--width", "3", "-q", "--overwrite", "-o",
                     str(out)]) == 0
    for bad in ("-1", "nan", "inf"):
        assert main(["static", str(src), "--width", "3", "--contact-tol", bad, "-q",
                     "--overwrite", "-o", str(out)]) == 2
        assert "--contact-tol must be finite and >= 0" in _err_line(capsys)
    assert main(["static", str(src), "--width", "-3", "-q", "--overwrite", "-o",
                 str(out)]) == 2
    assert "--width" in _err_line(capsys)


def test_set_overrides_any_config_key(tmp_path, capsys):
    cfg = _config(tmp_path)
    out = tmp_path / "s.h5"
    assert main(["anneal", cfg, "-q", "--set", "protocol.gamma_max=1.0", "--set",
                 "bed.n=40", "--set", "contact.mu=0.3", "-o", str(out)]) == 0
    stored = read_config(out)
    assert (stored.protocol.gamma_max, stored.bed.n, stored.contact.mu) == (1.0, 40, 0.3)
    assert n_taps(out) == 3  # Γ = 0, 1, 0
    for bad, what in (("bed.nn=3", "bed.nn"), ("bed.n=0", "bed.n"), ("nokey", "KEY=VALUE"),
                      ("protocol.kind=walk", "protocol.kind")):
        assert main(["anneal", cfg, "-q", "--set", bad, "--overwrite", "-o", str(out)]) == 2
        line = _err_line(capsys)
        assert what in line, line
    assert main(["fixed", _config(tmp_path, **{"protocol.kind": "fixed"}), "-q", "--set",
                 "protocol.taps=1", "--set", "protocol.gamma=4.99", "-o",
                 str(tmp_path / "f.h5")]) == 0
    assert read_taps(tmp_path / "f.h5")["gamma"].tolist() == [4.99]


def test_set_takes_the_keys_of_the_commands_kind(tmp_path, capsys):
    """A silo config has no tapping keys and a tapping config no [silo] section: --set of
    the other kind's key exits 2 naming the key and its kind (before anything runs)."""
    from granarch.io.config import RunConfig

    silo = tmp_path / "silo.toml"
    silo.write_text(RunConfig().replace(**{"protocol.kind": "silo", "bed.n": 40}).to_toml())
    out = tmp_path / "x.h5"
    assert main(["silo", str(silo), "-q", "--set", "protocol.gamma=2.0", "-o", str(out)]) == 2
    assert ("protocol.gamma is a key of tapping runs (anneal, fixed), not of silo runs; "
            "a silo's vibration is silo.gamma") in _err_line(capsys)
    assert main(["anneal", _config(tmp_path), "-q", "--set", "silo.clogs=3", "-o",
                 str(out)]) == 2
    assert "silo.clogs is a key of silo runs" in _err_line(capsys)
    assert main(["fixed", str(silo), "-q", "--set", "protocol.taps=1", "-o", str(out)]) == 2
    assert "is a silo config (protocol.kind is 'silo')" in _err_line(capsys)
    assert main(["anneal", _config(tmp_path), "-q", "--set", "protocol.kind=silo", "-o",
                 str(out)]) == 2
    assert "is a silo config" in _err_line(capsys)
    assert not out.exists()
    # forced: the --set keys are the command's kind's (what `fixed --force-kind` runs)
    from argparse import Namespace

    from granarch.cli.common import force_kind
    from granarch.io.config import TappingProtocol, load_config

    args = Namespace(config=str(silo), force_kind=True, set_values=["protocol.taps=1"])
    cfg = force_kind(load_config(silo), "fixed", args, **{"protocol.gamma": 2.0})
    assert cfg.protocol == TappingProtocol(kind="fixed", taps=1, gamma=2.0)
    assert cfg.silo is None and cfg.bed.n == 40
    assert "running it as fixed: 1 taps at Γ = 2" in _err_line(capsys)


def test_deposit_options_are_checked(tmp_path, capsys):
    for argv, name in ((["--n", "0"], "--n"), (["--width", "0"], "--width"),
                       (["--seed", "-1"], "--seed")):
        assert main(["deposit", *argv, "-o", str(tmp_path / "d.h5")]) == 2
        assert name in _err_line(capsys)


def test_analyze_writes_every_tap_with_its_archive(tmp_path, capsys):
    cfg = _config(tmp_path, **{"protocol.kind": "fixed", "protocol.taps": 2,
                               "protocol.gamma": 1.0})
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    assert main(["fixed", cfg, "-q", "-o", str(a)]) == 0
    assert main(["fixed", cfg, "-q", "--set", "seed=5", "-o", str(b)]) == 0
    assert main(["analyze", str(a), str(b), "-q", "-o", str(tmp_path / "an")]) == 0
    rows = _rows(tmp_path / "an" / "taps.csv")
    assert [r["archive"] for r in rows] == [str(a)] * 2 + [str(b)] * 2
    ta = read_taps(a)
    # floats round-trip through the CSV
    assert [float(r["z_mean"]) for r in rows[:2]] == ta["z_mean"].tolist()
