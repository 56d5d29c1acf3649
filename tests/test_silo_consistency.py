"""One avalanche, one clogging-arch statistic: every consumer of a silo archive (the summary
that ``granarch analyze`` prints and writes, the ensemble's member summary, the figure data,
the avalanche study and its fits) gives the same numbers, on a table worked out by hand
with records that did not clog, a first flow that ran out of ``max_flow_time`` and an
archive that ends in the middle of a flow. Reduced units: lengths [d], time [sqrt(d/g)],
angles [deg]."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import granarch as ga
from granarch.analysis.silo_stats import (
    avalanche_distribution_fit,
    avalanches,
    counted_clogs,
    silo_summary,
)
from granarch.analysis.stats import mean_err
from granarch.cli.main import main
from granarch.experiments.silo import SILO
from granarch.experiments.silo_figdata import silo_figure_data
from granarch.experiments.silo_study import avalanche_summary
from granarch.io import silo_archive as S
from granarch.io.config import RunConfig
from scenes import outlet_arch

NAN = math.nan

# (size, clogged, arch_size, aspect_ratio, vertex angles, broken, break_time) per record
#
# D = 2.5 d, clogs broken by vibration. Records 0 (ran out of time) and 1 are the flow from
# the filled silo: left out, and so is the clog that ends it. Then the avalanches 10 (record
# 2), 30 + 5 (records 3-4), 0 (record 5, a clog right after the restart), 8 (record 6);
# record 7 is flowing when the archive ends: censored, at least 40. The clogs counted are
# those of records 2, 4, 5, 6 (the arch of record 4 did not break within the vibration).
A = [(50, False, 0, NAN, [], False, NAN),
     (20, True, 4, 0.5, [150.0, 200.0], True, 3.0),
     (10, True, 3, 0.7, [140.0], True, 5.0),
     (30, False, 0, NAN, [], False, NAN),
     (5, True, 5, 0.9, [160.0, 170.0, 190.0], False, 60.0),
     (0, True, 0, NAN, [], True, 2.0),
     (8, True, 3, 0.6, [175.0], True, 8.0),
     (40, False, 0, NAN, [], False, NAN)]
# D = 3 d, clogs broken by removal. Record 0 clogged (the first flow, left out); then 12
# (record 1), 25 + 3 (records 2-3), 7 (record 4, no arch over the outlet).
B = [(60, True, 3, 0.4, [130.0], True, NAN),
     (12, True, 4, 0.8, [150.0, 185.0], True, NAN),
     (25, False, 0, NAN, [], False, NAN),
     (3, True, 3, 0.5, [165.0], True, NAN),
     (7, True, 0, NAN, [], True, NAN)]
SIZES = {2.5: [10, 35, 0, 8], 3.0: [12, 28, 7]}
CENSORED = {2.5: [40], 3.0: []}
CLOG_RECORDS = {2.5: [2, 4, 5, 6], 3.0: [1, 3, 4]}


def _row(k, rec, width, restart):
    size, clogged, arch, aspect, ang, broken, bt = rec
    return {"clog": k, "size": size, "start": 100.0 * k, "last_exit": 100.0 * k + 50,
            "end": 100.0 * k + 55, "duration": 50.0, "clogged": clogged, "n_disks": 4,
            "exits_total": 0, "arch_size": arch, "arch_span": 2.0 if arch else NAN,
            "arch_height": 0.3 if arch else NAN, "aspect_ratio": aspect,
            "max_angle": max(ang) if ang else NAN,
            "n_defects": sum(a > 180.0 for a in ang), "rules_arch_size": 0,
            "arch_unsupported": 0, "restart": restart if clogged else "none",
            "broken": broken, "break_time": bt, "break_gamma": NAN, "removed_disk": -1,
            "step_count": 1000 * (k + 1), "sim_time": 100.0 * k + 55}


def _table(records, width, restart, archive) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The records as ``read_clogs`` and ``read_angles`` give them, with ``archive``."""
    rows = [_row(k, r, width, restart) for k, r in enumerate(records)]
    clogs = pd.DataFrame(rows).assign(outlet_width=width, archive=archive)
    angles = pd.DataFrame([{"clog": k, "angle": a} for k, r in enumerate(records)
                           for a in r[4]], columns=["clog", "angle"]).assign(archive=archive)
    return clogs, angles


def _both() -> tuple[pd.DataFrame, pd.DataFrame]:
    a, b = _table(A, 2.5, "vibrate", "a.h5"), _table(B, 3.0, "remove", "b.h5")
    return (pd.concat([a[0], b[0]], ignore_index=True),
            pd.concat([a[1], b[1]], ignore_index=True))


def _write(path, records, width, restart):
    """A silo archive of these records on the three-disk arch, written by hand (no time
    step is run)."""
    sc = outlet_arch()
    cfg = RunConfig().replace(**{"protocol.kind": "silo", "bed.n": 4, "bed.width": 10.0,
                                 "silo.outlet_width": width, "silo.clogs": len(records),
                                 "silo.restart": restart})
    sim = ga.Simulation.from_arrays(sc.pos, box=ga.Box(width=10.0, outlet_width=width))
    state = ga.Silo(sim).state()
    S.create_silo_archive(path, cfg, sc.radii, {"positions": sc.pos, "left": sc.left,
                                                "right": sc.right}, state, version="test")
    t = 0.0
    for k, rec in enumerate(records):
        times = t + np.arange(1, rec[0] + 1, dtype=float)
        t += rec[0] + 5.0
        arrays = {"arch": np.array([sc.L, sc.M, sc.R]) if rec[2] else np.zeros(0, np.int64),
                  "angles": np.asarray(rec[4], float), "exit_times": times,
                  "positions": sc.pos, "radii": sc.radii, "left": sc.left, "right": sc.right}
        S.append_clog(path, cfg, _row(k, rec, width, restart), arrays, state)
    return path


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    d = tmp_path_factory.mktemp("silos")
    return (_write(d / "a.h5", A, 2.5, "vibrate"), _write(d / "b.h5", B, 3.0, "remove"))


# ---------------------------------------------------------------- the definitions
def test_avalanches_by_hand():
    clogs, _ = _both()
    av = avalanches(clogs.sample(frac=1.0, random_state=2))  # any row order
    for w in (2.5, 3.0):
        g = av[av["outlet_width"] == w]
        assert g["size"].tolist() == SIZES[w]
        assert g["last"].tolist() == CLOG_RECORDS[w]
        assert not g["censored"].any()
    a = av[av["archive"] == "a.h5"]
    assert a["first"].tolist() == [2, 3, 5, 6] and a["records"].tolist() == [1, 2, 1, 1]
    cen = avalanches(clogs, censored=True)
    for w in (2.5, 3.0):
        g = cen[(cen["outlet_width"] == w) & cen["censored"]]
        assert g["size"].tolist() == CENSORED[w]
    assert cen.loc[cen["censored"], "first"].tolist() == [7]
    # without the archive column the table is one archive
    one = avalanches(clogs[clogs["archive"] == "b.h5"].drop(columns="archive"))
    assert one["size"].tolist() == SIZES[3.0]
    assert len(avalanches(clogs.iloc[:0])) == 0
    with pytest.raises(ValueError, match="lacks"):
        avalanches(clogs.drop(columns="clogged"))


def test_the_first_flow_is_left_out_even_when_it_ran_out_of_time():
    """An archive whose only clog ends the first flow has no avalanche yet."""
    clogs, _ = _table(A[:2], 2.5, "vibrate", "a.h5")
    assert len(avalanches(clogs, censored=True)) == 0
    s = silo_summary(clogs)
    assert s["clogs"].tolist() == [0] and math.isnan(s["mean_avalanche"].iloc[0])


def test_summary_by_hand():
    clogs, angles = _both()
    s = silo_summary(clogs, angles).set_index("outlet_width")
    for w, sizes in SIZES.items():
        m, e = mean_err(sizes)
        assert s.loc[w, "mean_avalanche"] == pytest.approx(m)
        assert s.loc[w, "mean_avalanche_err"] == pytest.approx(e)
        assert s.loc[w, "clogs"] == len(sizes)
        assert s.loc[w, "censored"] == len(CENSORED[w])
    assert s.loc[2.5, "records"] == 8 and s.loc[3.0, "records"] == 5
    # D = 2.5: the counted clogs 2, 4, 5, 6 have arches of 3, 5, 0, 3 disks
    assert s.loc[2.5, "arch_found"] == pytest.approx(0.75)
    assert s.loc[2.5, "arch_found_err"] == pytest.approx(mean_err([1, 1, 0, 1])[1])
    assert s.loc[2.5, "mean_arch_size"] == pytest.approx(11 / 3)
    assert s.loc[2.5, "mean_arch_size_err"] == pytest.approx(mean_err([3, 5, 3])[1])
    assert s.loc[2.5, "mean_aspect_ratio"] == pytest.approx(2.2 / 3)
    assert s.loc[2.5, "mean_max_angle"] == pytest.approx((140 + 190 + 175) / 3)
    assert s.loc[2.5, "with_defect"] == pytest.approx(1 / 3)
    assert s.loc[2.5, "with_defect_err"] == pytest.approx(mean_err([0, 1, 0])[1])
    # angles of the arches counted: (140), (160, 170, 190), (175): 4 of 5 below 180
    assert s.loc[2.5, "angles"] == 5 and s.loc[2.5, "below_180"] == pytest.approx(0.8)
    # vibrated clogs 2, 4, 5, 6: 3 broke, after 5, 2, 8
    assert s.loc[2.5, "broken"] == pytest.approx(0.75)
    assert s.loc[2.5, "mean_break_time"] == pytest.approx(5.0)
    assert s.loc[2.5, "mean_break_time_err"] == pytest.approx(mean_err([5, 2, 8])[1])
    assert math.isnan(s.loc[3.0, "broken"])  # removed, not vibrated
    # without the angles: no fraction of angles
    assert math.isnan(silo_summary(clogs)["below_180"].iloc[0])
    assert counted_clogs(clogs)["clog"].tolist() == CLOG_RECORDS[2.5] + CLOG_RECORDS[3.0]


# ---------------------------------------------------------------- every consumer
def test_every_consumer_gives_the_same_numbers(archives, tmp_path):
    a, b = archives
    clogs = pd.concat([S.read_clogs(p).assign(archive=str(p)) for p in archives],
                      ignore_index=True)
    angles = pd.concat([S.read_angles(p).assign(archive=str(p)) for p in archives],
                       ignore_index=True)
    ref = silo_summary(clogs, angles).set_index("outlet_width")
    for w, sizes in SIZES.items():
        assert ref.loc[w, "mean_avalanche"] == pytest.approx(np.mean(sizes))
    # granarch analyze: the table it writes
    assert main(["analyze", str(a), str(b), "-q", "-o", str(tmp_path / "t")]) == 0
    cli = pd.read_csv(tmp_path / "t" / "summary.csv").set_index("outlet_width")
    pd.testing.assert_frame_equal(cli, ref, check_dtype=False)
    # the ensemble's member summary, archive by archive
    for path, w in ((a, 2.5), (b, 3.0)):
        m = SILO.summary(path, 0, 1)
        assert m["mean_avalanche"] == pytest.approx(ref.loc[w, "mean_avalanche"])
        assert m["mean_avalanche_err"] == pytest.approx(ref.loc[w, "mean_avalanche_err"])
        assert m["n_avalanches"] == ref.loc[w, "clogs"]
        assert m["mean_arch_size"] == pytest.approx(ref.loc[w, "mean_arch_size"])
    # the figures: the sizes drawn, the mean against D, the arches and breaking shown
    data = silo_figure_data([a, b])
    assert {w: v.tolist() for w, v in data["sizes"].items()} == SIZES
    pd.testing.assert_frame_equal(data["summary"].set_index("outlet_width"), ref)
    counted = counted_clogs(clogs)
    assert (data["arches"][["archive", "clog"]].values.tolist()
            == counted[counted["arch_size"] > 0][["archive", "clog"]].values.tolist())
    assert data["breaking"]["clog"].tolist() == [2, 4, 6]  # vibrated, with a largest angle
    # the avalanche study and its fits
    st = avalanche_summary([a, b], n_boot=9)["widths"].set_index("outlet_width")
    for w, sizes in SIZES.items():
        f = avalanche_distribution_fit(sizes, n_boot=9, seed=1)
        assert st.loc[w, "mean_avalanche"] == pytest.approx(ref.loc[w, "mean_avalanche"])
        assert st.loc[w, "mean_avalanche_err"] == pytest.approx(
            ref.loc[w, "mean_avalanche_err"])
        assert (f.mean, f.mean_err) == pytest.approx(
            (ref.loc[w, "mean_avalanche"], ref.loc[w, "mean_avalanche_err"]))
        assert st.loc[w, "p"] == pytest.approx(f.p) and st.loc[w, "ks"] == pytest.approx(f.ks)
        for k in ("clogs", "censored", "mean_arch_size", "mean_arch_size_err", "with_defect",
                  "with_defect_err", "below_180", "below_180_err", "arch_found"):
            assert st.loc[w, k] == pytest.approx(ref.loc[w, k], nan_ok=True), k
    # the breaking correlation: the vibrated arches counted with a largest angle
    assert st.loc[2.5, "breaks"] == 2 and st.loc[2.5, "censored_breaks"] == 1
