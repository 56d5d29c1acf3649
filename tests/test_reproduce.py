"""``granarch reproduce`` end to end at toy size, the presets and their cost estimate.

The verdict functions are tested in ``test_verdicts.py`` and the claims on synthetic run data
in ``test_claims.py``; here the whole chain runs on real (tiny) archives.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from granarch.cli.main import main
from granarch.experiments.reproduce import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    NOT_MEASURED,
    PRESETS,
    TAP_COLUMNS,
    WEAKER,
    ReproducePlan,
    estimate_core_hours,
    reproduce,
    tap_seconds,
)

VERDICTS = (AGREES, WEAKER, DISAGREES, INCONCLUSIVE, NOT_MEASURED)


def test_presets_and_their_cost():
    std = PRESETS["standard"]
    assert std.dgamma == 0.0134 and std.cycles == 1 and std.runs >= 4
    # every bed has its fixed-Γ runs: the bed is the unit of replication
    assert std.fixed_runs == std.runs and std.fixed_taps >= 100
    assert set(std.fixed_gammas) == {0.71, 4.99}
    full = PRESETS["full"]
    assert full.runs >= 16 and full.cycles == 2 and full.fixed_runs == full.runs
    # one cycle of 957 taps per bed dominates: about an hour of one core per bed (2 beds:
    # 2 x 168.6 M ramp steps and 61.4 M fixed-Γ steps at 51 000 steps/s, 2.2 core-hours)
    h_std, h_full = estimate_core_hours(std), estimate_core_hours(full)
    assert 1.9 * std.runs / 2 < h_std < 2.4 * std.runs / 2 and h_full > 5 * h_std
    assert tap_seconds(4.99) > tap_seconds(0.71) > 0


def test_plan_checks_its_fields():
    with pytest.raises(ValueError, match="fixed_runs"):
        ReproducePlan("x", runs=2, fixed_runs=3)
    with pytest.raises(ValueError, match="dgamma"):
        ReproducePlan("x", dgamma=0.0)
    with pytest.raises(ValueError, match="burn"):
        ReproducePlan("x", fixed_taps=5, burn=5)
    with pytest.raises(ValueError, match="preset"):
        reproduce("unused", "nope")
    with pytest.raises(ValueError, match="unknown plan field"):
        reproduce("unused", "toy", bogus=1)


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    rc = main(["reproduce", "--toy", "--serial", "-q", "-o", str(out)])
    return rc, out


@pytest.mark.slow
def test_reproduce_toy_writes_report_claims_and_taps(toy_run):
    rc, out = toy_run
    assert rc == 0
    text = (out / "report.md").read_text()
    assert "smoke test" in text  # the toy and quick presets say they cannot decide
    table = [ln for ln in text.splitlines() if ln.startswith("| ") and "**" in ln]
    assert len(table) >= 15
    assert all(any(v in ln for v in VERDICTS) for ln in table)
    assert "## Consistency checks" in text and "deltas.py" in text
    doc = json.loads((out / "claims.json").read_text())
    ids = {c["id"] for c in doc["claims"]}
    assert {"phi_minimum", "z_support_low", "ns_concave_0.71", "random_over_0.71"} <= ids
    for c in doc["claims"]:
        assert c["verdict"] in VERDICTS and c["family_verdict"] in VERDICTS
        assert "false_positive" in c and "power" in c
    taps = pd.read_csv(out / "taps.csv")
    for col in ("run", "tap", "gamma", "branch", "cycle", "z_mean", "z_support_direct",
                "z_support_eq1", "phi_bulk", "arches_per_disk", "n_arches"):
        assert col in taps.columns
    assert set(TAP_COLUMNS) >= {"run", "tap", "gamma"}
    # every tap of every archive: 2 ramps of 4 + 3 Γ values, 2 fixed runs of 3 taps from
    # each of the 2 beds; every row names its bed
    assert len(taps) == 2 * 7 + 2 * 2 * 3
    assert set(taps["bed"]) == {0, 1}
    for name in ("confs_ns.csv", "confs_spans.csv", "spans_model.csv", "ramp_noise.csv"):
        assert (out / name).is_file(), name
    ns = pd.read_csv(out / "confs_ns.csv")
    assert set(ns["bed"]) == {0, 1} and set(ns["criterion"]) == {"dynamic", "random", "lowest"}
    assert set(taps["branch"]) == {"irreversible", "reversible", "fixed"}
    assert np.all((taps["z_mean"] > 2) & (taps["z_mean"] < 6))
    for name in ("fig3_structure", "fig5_size_distribution", "fig7_static_criteria"):
        assert (out / f"{name}.png").stat().st_size > 5000
        assert f"({name}.png)" in text
    assert (out / "fig7_sizes.csv").is_file()


@pytest.mark.slow
def test_reproduce_analyse_only_reuses_the_archives(toy_run):
    rc, out = toy_run
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.h5")}
    r = reproduce(out, "toy", serial=True, progress=False, analyse_only=True)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.h5")} == before  # nothing rerun
    assert len(r["claims"]) >= 15 and r["report"].is_file()
    with pytest.raises(FileNotFoundError, match="no archives"):
        reproduce(out / "empty", "toy", analyse_only=True)


def test_beds_option_is_checked_and_sets_every_bed(monkeypatch, capsys):
    """``--beds B`` gives B ramps, each with its fixed-Γ runs; fewer than 2 beds cannot
    measure a spread between beds and are refused by name."""
    assert main(["reproduce", "--toy", "--beds", "1", "-o", "unused"]) == 2
    assert "--beds" in capsys.readouterr().err
    seen = {}

    def fake(outdir, preset, **kw):
        seen.update(kw)
        raise KeyboardInterrupt

    monkeypatch.setattr("granarch.experiments.reproduce.reproduce", fake)
    main(["reproduce", "--toy", "--beds", "3", "-o", "unused"])
    assert seen["runs"] == 3 and seen["fixed_runs"] == 3
