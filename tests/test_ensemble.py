"""Ensembles: child seeds, serial and Dask runs that agree exactly, and the aggregation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granarch.experiments.ensemble import aggregate, child_seeds, run_ensemble
from granarch.experiments.pooling import aggregate_tables
from granarch.io import archive as A
from scenes import assert_same_archives, tiny_config

# 32 disks in a 4 d box, Γ = 0, 1, 0: three taps per run
ENS = {"bed.n": 32, "bed.width": 4.0, "bed.height": 20.0, "protocol.gamma_max": 1.0,
       "protocol.dgamma": 1.0, "seed": 11}


def test_child_seeds_come_from_seedsequence_spawn():
    seeds = child_seeds(11, 4)
    assert seeds == child_seeds(11, 4)  # deterministic
    assert len(set(seeds)) == 4 and all(0 <= s < 2**63 for s in seeds)
    kids = np.random.SeedSequence(11).spawn(4)
    assert seeds == [int(k.generate_state(1, np.uint64)[0] >> np.uint64(1)) for k in kids]
    # the first members do not depend on how many are spawned
    assert child_seeds(11, 2) == seeds[:2]
    with pytest.raises(ValueError, match="runs must be >= 1"):
        child_seeds(11, 0)


@pytest.mark.slow
def test_serial_and_local_cluster_give_identical_runs(tmp_path):
    cfg = tiny_config(**ENS)
    serial = run_ensemble(cfg, tmp_path / "serial", 2, serial=True, progress=False)
    dask = run_ensemble(cfg, tmp_path / "dask", 2, n_workers=2, progress=False)
    assert [s["run"] for s in serial] == [0, 1] and [s["run"] for s in dask] == [0, 1]
    for a, b in zip(serial, dask, strict=True):
        assert a.pop("path").endswith(f"run-{a['run']:03d}.h5")
        b.pop("path")
        assert a == b
        assert a["n_taps"] == 3
    for i in range(2):
        assert_same_archives(tmp_path / "serial" / f"run-{i:03d}.h5",
                             tmp_path / "dask" / f"run-{i:03d}.h5")
    # the members differ (own seeds) and store them
    s0, s1 = (A.read_config(tmp_path / "serial" / f"run-{i:03d}.h5").seed for i in range(2))
    assert [s0, s1] == child_seeds(11, 2)
    assert not np.array_equal(A.load_tap(tmp_path / "serial" / "run-000.h5", 0)["positions"],
                              A.load_tap(tmp_path / "serial" / "run-001.h5", 0)["positions"])
    # calling again keeps the finished archives and returns the same summaries
    again = run_ensemble(cfg, tmp_path / "serial", 2, serial=True, progress=False)
    assert [{k: v for k, v in s.items() if k != "path"} for s in again] == serial
    # aggregation over the two runs: Γ = 0 irreversible, 1 irreversible, 0 reversible
    agg = aggregate(sorted((tmp_path / "serial").glob("run-*.h5")))
    assert list(zip(agg["branch"], agg["gamma"], strict=True)) == [
        ("irreversible", 0.0), ("irreversible", 1.0), ("reversible", 0.0)]
    assert agg["n_taps"].tolist() == [2, 2, 2] and agg["n_runs"].tolist() == [2, 2, 2]
    t0, t1 = (A.read_taps(tmp_path / "serial" / f"run-{i:03d}.h5") for i in range(2))
    z = np.array([t0["z_mean"][1], t1["z_mean"][1]])
    assert agg["z_mean_mean"][1] == pytest.approx(z.mean())
    assert agg["z_mean_err"][1] == pytest.approx(abs(z[0] - z[1]) / 2)  # sem of two values


@pytest.mark.slow
def test_dask_ensemble_counts_the_taps_of_its_archives(tmp_path, capsys, monkeypatch):
    """On Dask, a second bar counts the finished taps read from the archives, up to the
    planned total; the archives of a missing or unfinished run count what they hold. The
    outer bar of runs is drawn on a terminal only (two bars on a log leave cursor escapes);
    here stderr is made to look like one."""
    from granarch.experiments import progress as P
    from granarch.experiments.ensemble import _taps_done, apply, run_one, tap_watch

    monkeypatch.setattr(P, "draws_nested_bars", lambda stream=None: True)
    cfg = tiny_config(**ENS)
    tasks = [(cfg.replace(seed=s), tmp_path / f"run-{i:03d}.h5", i)
             for i, s in enumerate(child_seeds(cfg.seed, 2))]
    watch = tap_watch(tasks)
    assert watch == [(tmp_path / "run-000.h5", 3), (tmp_path / "run-001.h5", 3)]
    assert _taps_done(watch) == 0  # nothing written yet
    apply(run_one, tasks, n_workers=2, progress=True, desc="ensemble", watch=watch, poll=0.2)
    err = capsys.readouterr().err
    assert "taps" in err and "6/6" in err and "2/2" in err
    assert _taps_done(watch) == 6
    with pytest.raises(ValueError, match="poll"):
        apply(run_one, tasks, serial=True, progress=False, watch=watch, poll=0)


def test_aggregate_of_synthetic_tables():
    """Three runs with one tap each at Γ = 0.1 (as ramps): the error is the standard error
    over runs."""
    a = {"gamma": np.array([0.1, 0.2]), "branch": np.array(["reversible"] * 2),
         "z_mean": np.array([3.0, 4.0]), "phi_bulk": np.array([0.8, 0.82])}
    b = {"gamma": np.array([0.1, 0.30000000000000004]),
         "branch": np.array(["reversible", "irreversible"]),
         "z_mean": np.array([7.0, 1.0]), "phi_bulk": np.array([0.86, 0.9])}
    c = {"gamma": np.array([0.1]), "branch": np.array(["reversible"]),
         "z_mean": np.array([5.0]), "phi_bulk": np.array([0.84])}
    agg = aggregate_tables([a, b, c])
    assert agg["branch"].tolist() == ["irreversible", "reversible", "reversible"]
    assert agg["gamma"].tolist() == [0.3, 0.1, 0.2]
    assert agg["n_taps"].tolist() == [1, 3, 1] and agg["n_runs"].tolist() == [1, 3, 1]
    # Γ = 0.1: values 3, 7, 5 -> mean 5, std (ddof 1) 2, standard error 2 / sqrt(3)
    assert agg["z_mean_mean"][1] == 5.0
    assert agg["z_mean_err"][1] == pytest.approx(2.0 / math.sqrt(3))
    assert agg["phi_bulk_mean"][1] == pytest.approx((0.8 + 0.84 + 0.86) / 3)
    assert math.isnan(agg["z_mean_err"][0])  # one value: no error bar
    assert "settle_time_mean" not in agg  # only the statistics the tables have
    with pytest.raises(ValueError, match="at least one"):
        aggregate_tables([])
