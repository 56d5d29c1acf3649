"""The CLI's layout: ``granarch.cli.main`` only dispatches, each command is a module of its
own, and what a command computes or writes is a library function that Python can call
(:mod:`granarch.experiments.cli_support`, :func:`granarch.io.tables.write_tables`)."""

from __future__ import annotations

import importlib
import inspect
import json

import numpy as np
import pandas as pd
import pytest

import granarch.cli.main as cli
from granarch.experiments import cli_support as CS
from granarch.io.tables import write_tables

SMALL = ["--n", "64", "--width", "5"]


def test_every_command_lives_in_its_own_module():
    for name, (add, run, help_) in cli.COMMANDS.items():
        assert add.__module__ == run.__module__ != "granarch.cli.main", name
        assert add.__module__.startswith("granarch.cli."), name
        assert help_ and help_ == help_.strip()
    own = {n for n, f in inspect.getmembers(cli, inspect.isfunction)
           if f.__module__ == "granarch.cli.main"}
    assert own == {"build_parser", "main", "entry", "_input_errors", "_run_command",
                   "_interrupted", "_interrupted_note"}


def test_the_names_granarch_cli_main_had_still_resolve():
    from granarch.cli import analyze, common

    assert cli.UsageError is common.UsageError
    assert cli._check_silo_sizes is analyze._check_silo_sizes
    for name in ("TAP_COLUMNS", "SILO_COLUMNS", "PAPER_FIGURES", "QUICK_NOTE",
                 "format_tap_statistics", "format_silo_summary", "reproduce_estimate"):
        assert getattr(cli, name) is getattr(CS, name), name
    for name in CS.__all__:
        assert getattr(CS, name) is not None, name


@pytest.mark.parametrize("module", ["demo", "deposit", "tap", "resume", "silo", "ensemble",
                                    "analyze", "static", "image", "export", "figures",
                                    "reproduce"])
def test_a_command_module_has_add_and_run(module):
    mod = importlib.import_module(f"granarch.cli.{module}")
    assert callable(mod.add) and callable(mod.run)
    assert (mod.add, mod.run) == cli.COMMANDS[module][:2]


def test_write_tables_writes_csv_and_json_in_order(tmp_path):
    t = pd.DataFrame({"a": [1.5, np.nan], "b": ["x", "y"]})
    paths = write_tables(tmp_path / "new", {"t.csv": t, "t.json": t, "s.json": [{"k": 1}]})
    assert [p.name for p in paths] == ["t.csv", "t.json", "s.json"]
    assert pd.read_csv(paths[0])["a"].iloc[0] == 1.5
    assert json.loads(paths[1].read_text()) == {"a": [1.5, None], "b": ["x", "y"]}
    assert json.loads(paths[2].read_text()) == [{"k": 1}]


def test_the_files_a_command_writes_are_named_by_the_library(tmp_path):
    from granarch.io.config import RunConfig

    assert [p.name for p in CS.export_targets(tmp_path, -1, 3, silo=False)] == [
        "tap-00002.dump", "tap-00002.bonds", "tap-00002.vtu"]
    assert CS.export_targets(tmp_path, 0, 1, silo=True)[0].name == "clog-00000.dump"
    assert [p.name for p in CS.figure_files(tmp_path, ["f"])] == ["f.png", "f.pdf"]
    assert [p.name for p in CS.analyze_outputs(tmp_path, silo=False)] == list(
        CS.ANALYZE_RUN_TABLES)
    assert [p.name for p in CS.analyze_outputs(tmp_path, silo=True)] == list(
        CS.ANALYZE_SILO_TABLES)
    silo = RunConfig().replace(**{"protocol.kind": "silo"})
    assert [p.name for p in CS.ensemble_outputs(tmp_path, RunConfig())] == [
        "aggregate.csv", "summaries.json"]
    assert [p.name for p in CS.ensemble_outputs(tmp_path, silo)] == [
        "clogs.csv", "summaries.json"]


def test_format_silo_run_is_what_silo_prints():
    records = pd.DataFrame({"clogged": [True, True, False], "size": [10, 20, 5]})
    summary = pd.DataFrame({"clogs": [1], "mean_avalanche": [20.0],
                            "mean_avalanche_err": [float("nan")], "mean_arch_size": [4.5]})
    text = CS.format_silo_run(records, summary)
    assert text.splitlines()[0] == "3 records, 2 clogs, 35 disks out"
    assert "after the first avalanche: 1 clogs, mean avalanche 20.0" in text
    assert "4.50 disks on average" in text


def test_deposit_tap_and_analyze_from_python_match_the_command(tmp_path, capsys):
    from granarch.experiments.runner import start_state
    from granarch.io.archive import read_state, read_taps

    # deposit: the same state from the library as from the command
    assert cli.main(["deposit", *SMALL, "-q", "-o", str(tmp_path / "cli.npz")]) == 0
    cfg = CS.deposit_config(64, 5.0, 1)
    sim = start_state(cfg, progress=False)
    assert CS.write_deposit(tmp_path / "py.npz", sim, cfg) == tmp_path / "py.npz"
    a, b = read_state(tmp_path / "cli.npz"), read_state(tmp_path / "py.npz")
    assert np.array_equal(a["positions"], b["positions"])
    with pytest.raises(ValueError, match=".h5, .npz or .csv"):
        CS.write_deposit(tmp_path / "bed.txt", sim, cfg)
    # one tap, then analyze: the command prints and writes what the library returns
    dep, run = tmp_path / "dep.h5", tmp_path / "tap.h5"
    CS.write_deposit(dep, sim, cfg)
    assert cli.main(["tap", str(dep), "--gamma", "1.5", "-o", str(run)]) == 0
    out = capsys.readouterr().out
    assert CS.format_taps(read_taps(run)) in out
    assert cli.main(["analyze", str(run), "-o", str(tmp_path / "an")]) == 0
    out = capsys.readouterr().out
    tables = CS.tap_analysis([run])
    assert CS.format_tap_statistics(tables["aggregate.csv"]) in out
    written = write_tables(tmp_path / "py", tables)
    for p in written:
        assert p.read_text() == (tmp_path / "an" / p.name).read_text(), p.name
