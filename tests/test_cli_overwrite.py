"""What a new user meets first on the command line: outputs are never replaced without
``--overwrite``, a run never replaces its own start, ``analyze`` prints a table people can
read, and the messages and helps say complete things."""

from __future__ import annotations

import argparse

import pandas as pd
import pytest

from granarch.cli import main as M
from granarch.cli.main import UsageError, main
from granarch.io.archive import n_taps, read_taps
from granarch.io.config import RunConfig
from scenes import tiny_silo_config

SMALL = ["--n", "40", "--width", "5"]


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "expected a message on stderr"
    return err[-1]


def _config(tmp_path, name="run.toml", **over) -> str:
    cfg = RunConfig().replace(**{"bed.n": 40, "bed.width": 5.0, "protocol.gamma_max": 2.0,
                                 "protocol.dgamma": 2.0, "protocol.cycles": 1,
                                 "protocol.taps": 2, "protocol.gamma": 1.0,
                                 "integration.settle_window": 2000, **over})
    p = tmp_path / name
    p.write_text(cfg.to_toml())
    return str(p)


@pytest.fixture(scope="module")
def run_archive(tmp_path_factory):
    """A fixed-Γ archive of 2 taps of 40 disks at Γ = 0.71 (figures can be drawn from it)."""
    tmp = tmp_path_factory.mktemp("run")
    cfg = _config(tmp, **{"protocol.kind": "fixed", "protocol.gamma": 0.71})
    out = tmp / "f.h5"
    assert main(["-q", "fixed", cfg, "-o", str(out)]) == 0
    return out


# ------------------------------------------------------------------ --overwrite
def test_export_refuses_to_replace_its_files(run_archive, tmp_path, capsys):
    out = tmp_path / "ex"
    assert main(["-q", "export", str(run_archive), "-o", str(out)]) == 0
    dump = out / "tap-00001.dump"
    before = dump.stat().st_mtime_ns
    assert main(["-q", "export", str(run_archive), "--tap", "1", "-o", str(out)]) == 2
    line = _err_line(capsys)
    assert "tap-00001" in line and "--overwrite" in line
    assert dump.stat().st_mtime_ns == before
    # another tap writes other files: no refusal
    assert main(["-q", "export", str(run_archive), "--tap", "0", "-o", str(out)]) == 0
    assert main(["-q", "export", str(run_archive), "--overwrite", "-o", str(out)]) == 0


def test_figures_refuse_to_replace_figures(run_archive, tmp_path, capsys):
    out = tmp_path / "figs"
    out.mkdir()
    old = out / "fig3_structure.png"
    old.write_bytes(b"mine")
    assert main(["-q", "figures", str(run_archive), "-o", str(out)]) == 2
    assert "fig3_structure.png already exists" in _err_line(capsys)
    assert old.read_bytes() == b"mine"
    assert main(["-q", "figures", str(run_archive), "--overwrite", "-o", str(out)]) == 0
    assert (out / "fig2_snapshots.png").stat().st_size > 1000


def test_analyze_refuses_to_replace_its_tables(run_archive, tmp_path, capsys):
    out = tmp_path / "an"
    assert main(["-q", "analyze", str(run_archive), "-o", str(out)]) == 0
    (out / "aggregate.csv").write_text("mine")
    assert main(["-q", "analyze", str(run_archive), "-o", str(out)]) == 2
    assert "--overwrite" in _err_line(capsys)
    assert (out / "aggregate.csv").read_text() == "mine"
    assert main(["-q", "analyze", str(run_archive), "--overwrite", "-o", str(out)]) == 0
    assert len(pd.read_csv(out / "taps.csv")) == 2


def test_demo_refuses_before_running_anything(tmp_path, capsys):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "snapshots.png").write_bytes(b"mine")
    assert main(["demo", *SMALL, "--taps", "1", "-o", str(out)]) == 2
    assert "snapshots.png already exists" in _err_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["snapshots.png"]  # nothing ran


def test_ensemble_refuses_to_replace_its_tables(tmp_path, capsys):
    cfg = _config(tmp_path, **{"protocol.kind": "fixed", "protocol.taps": 1})
    out = tmp_path / "ens"
    assert main(["-q", "ensemble", cfg, "--runs", "1", "--serial", "-o", str(out)]) == 0
    agg = (out / "aggregate.csv").read_text()
    assert main(["-q", "ensemble", cfg, "--runs", "1", "--serial", "-o", str(out)]) == 2
    assert "aggregate.csv already exists" in _err_line(capsys)
    assert main(["-q", "ensemble", cfg, "--runs", "1", "--serial", "--overwrite", "-o",
                 str(out)]) == 0
    assert (out / "aggregate.csv").read_text() == agg  # the finished run was kept


def test_a_run_never_replaces_its_own_start(run_archive, tmp_path, capsys):
    from granarch.io.archive import copy_archive

    start = tmp_path / "a.h5"
    copy_archive(run_archive, start)
    cfg = _config(tmp_path, **{"protocol.kind": "fixed", "protocol.gamma": 0.71})
    before = start.read_bytes()
    for argv in (["fixed", cfg, "--start", str(start), "-o", str(start), "--overwrite"],
                 ["tap", str(start), "--gamma", "1", "-o", str(start), "--overwrite"]):
        assert main(["-q", *argv]) == 2
        line = _err_line(capsys)
        assert "start archive itself" in line and "a-taps.h5" in line
    assert start.read_bytes() == before and n_taps(start) == 2


# ------------------------------------------------------------------ messages, helps
def test_an_anneal_config_under_fixed_gets_a_complete_command(tmp_path, capsys):
    cfg = _config(tmp_path)  # an anneal config
    assert main(["-q", "fixed", cfg, "-o", str(tmp_path / "x.h5")]) == 2
    line = _err_line(capsys)
    assert "is an anneal config" in line
    assert f"`granarch anneal {cfg} -o {tmp_path / 'x.h5'}`" in line


def _help(capsys, *argv) -> str:
    assert main([*argv, "--help"]) == 0
    return " ".join(capsys.readouterr().out.split())


def test_each_set_help_names_the_commands_own_options(capsys):
    silo = _help(capsys, "silo")
    assert "--gamma" not in silo and "--start" not in silo
    assert "--clogs, --outlet-width, --restart are applied after it" in silo
    assert "--gamma, --taps, --start are applied after it" in _help(capsys, "fixed")
    anneal = _help(capsys, "anneal")
    assert "--set" in anneal and "applied after it" not in anneal


def test_reproduce_quick_help_and_estimate_have_one_source(capsys, monkeypatch):
    from granarch.experiments import estimate as E
    from granarch.experiments.reproduce import PRESETS, estimate_core_hours

    quick = _help(capsys, "reproduce")
    assert "smoke test" in quick and "10 min" not in quick
    monkeypatch.setattr(E, "free_cores", lambda: (2, 2.0))
    line = M.reproduce_estimate("quick", PRESETS["quick"])
    hours = estimate_core_hours(PRESETS["quick"])
    assert f"about {hours:.2g} core-hours" in line
    # two beds on two free cores: half the core-hours
    assert f"about {E.format_duration(hours * 3600 / 2)} here (2.0 of 2 cores free" in line
    assert "smoke test" in M.QUICK_NOTE and "decide little" in M.QUICK_NOTE


# ------------------------------------------------------------------ analyze's table
def test_analyze_prints_words_units_and_a_legend(run_archive, capsys):
    assert main(["analyze", str(run_archive)]) == 0
    out = capsys.readouterr().out
    assert "⟨z⟩_support (Eq. 1)" in out and "z_support_eq1" not in out
    assert "Γ [g]" in out and "φ bulk" in out and "arches per disk" in out
    assert "mean ± standard error" in out
    table, legend = out.split("\n\n", 1)
    row = table.splitlines()[2]
    phi = read_taps(run_archive)["phi_bulk"].mean()
    # two taps of one run: too few for the run's statistical inefficiency, so no error
    assert row.split()[0] == "fixed" and f"{phi:.4f} (no error)" in row
    assert '"(no error)": too few taps' in legend
    for _, head, _ in M.TAP_COLUMNS:  # every column explained under the table
        assert f"  {head}: " in legend


def test_silo_summary_names_its_columns_and_drops_the_first_flow():
    summary = pd.DataFrame({"outlet_width": [2.0], "records": [4], "clogs": [4],
                            "mean_avalanche": [12.5], "avalanche_err": [1.5],
                            "mean_max_angle": [151.0], "new_column": [0.5]})
    text = M.format_silo_summary(summary)
    assert "D [d]" in text and "max angle [°]" in text and "new_column" in text
    assert "12.5" in text and "151" in text  # the numbers as they are
    assert "first flow" in text and "left out" in text
    assert "angles in degrees" in text


def test_silos_of_different_sizes_are_not_pooled_without_pool(tmp_path, monkeypatch):
    from granarch.io import silo_archive as S

    sizes = {"a.h5": 60, "b.h5": 120}
    monkeypatch.setattr(S, "read_silo_config", lambda p: RunConfig().replace(
        **{"bed.n": sizes[str(p)]}))
    with pytest.raises(UsageError, match="different sizes.*--pool"):
        M._check_silo_sizes(["a.h5", "b.h5"], argparse.Namespace(pool=False))
    M._check_silo_sizes(["a.h5", "b.h5"], argparse.Namespace(pool=True))
    M._check_silo_sizes(["a.h5", "a.h5"], argparse.Namespace(pool=False))


# ------------------------------------------------------------------ first steps
def test_a_deposited_bed_is_a_positions_file_for_static(tmp_path, capsys):
    """README: `granarch deposit -o bed.csv`, then `granarch static bed.csv`."""
    bed = tmp_path / "bed.csv"
    assert main(["-q", "deposit", *SMALL, "-o", str(bed)]) == 0
    assert bed.read_text().splitlines()[0] == "x,y,radius"
    out = tmp_path / "arches"
    assert main(["static", str(bed), "--width", "5", "--criterion", "lowest", "-o",
                 str(out)]) == 0
    said = capsys.readouterr().out
    assert "40 disks" in said and "n(s) for s = 1" in said
    assert {p.name for p in out.iterdir()} == {"arches.csv", "disks.csv", "structure.json"}


def test_quiet_silo_still_prints_its_summary(tmp_path, capsys):
    cfg = tiny_silo_config(**{"silo.clogs": 2})
    path = tmp_path / "silo.toml"
    path.write_text(cfg.to_toml())
    assert main(["-q", "silo", str(path), "-o", str(tmp_path / "s.h5")]) == 0
    out = capsys.readouterr().out
    assert "2 records" in out and "after the first avalanche" in out
    assert "wrote" not in out  # the chatter stays quiet
