"""The silo's figures: each plot function on synthetic tables with the column
names of :mod:`granarch.io.silo_archive`, checked for what it draws; and
``make_silo_figures`` and ``granarch figures`` on small archives written by hand (no
simulation: only building the checkpoint's Simulation compiles its first kernels).
Reduced units: lengths [d], time [sqrt(d/g)], angles [deg]."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import EllipseCollection, LineCollection

import granarch as ga
from granarch.analysis.clog import vertex_angles
from granarch.analysis.silo_stats import silo_summary
from granarch.cli.main import main
from granarch.experiments.silo_figdata import (
    SILO_FIGURES,
    clog_window,
    make_silo_figures,
    silo_figure_data,
)
from granarch.io import silo_archive as S
from granarch.io.config import RunConfig
from granarch.plots import silo as P
from scenes import outlet_arch

NAN = math.nan


# ---------------------------------------------------------------- synthetic tables
def _row(k, size, *, width=2.5, clogged=True, arch_size=3, restart="vibrate", broken=True,
         break_time=1.0, break_gamma=NAN, max_angle=150.0, span=2.0, aspect=0.5):
    """One record with every column of ``read_clogs`` (``CLOG_COLUMNS`` and
    ``outlet_width``)."""
    has = arch_size > 0
    return {"clog": k, "size": size, "start": 10.0 * k, "last_exit": 10.0 * k + 4,
            "end": 10.0 * k + 9, "duration": 4.0, "clogged": clogged, "n_disks": 4,
            "exits_total": 3 * (k + 1), "arch_size": arch_size,
            "arch_span": span if has else NAN, "arch_height": 0.3 if has else NAN,
            "aspect_ratio": aspect if has else NAN,
            "max_angle": max_angle if arch_size >= 3 else NAN,
            "n_defects": int(max_angle > 180.0), "rules_arch_size": arch_size,
            "arch_unsupported": 0, "restart": restart, "broken": broken,
            "break_time": break_time, "break_gamma": break_gamma, "removed_disk": -1,
            "step_count": 1000 * (k + 1), "sim_time": 10.0 * k + 9, "outlet_width": width}


def _clogs(rows) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    assert list(df.columns) == [*S.CLOG_COLUMNS, "outlet_width"]  # read_clogs' columns
    return df


def _clog_dict(arch=True) -> dict:
    """``load_clog``'s dict for the three-disk arch over the outlet [3.75, 6.25]."""
    sc = outlet_arch()
    return {"clog": 3, "positions": sc.pos, "radii": sc.radii, "left": sc.left,
            "right": sc.right, "arch": np.array([sc.L, sc.M, sc.R] if arch else [], np.int64),
            "angles": np.zeros(1), "time": 12.0, "clogged": True,
            "box": ga.Box(width=10.0, outlet_width=2.5)}


def _legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


# ---------------------------------------------------------------- plot_clog
def test_clog_snapshot_draws_the_base_with_its_gap_and_the_arch_on_top():
    clog = _clog_dict()
    ax = P.plot_clog(clog, window=3.0)
    disks = [c for c in ax.collections if isinstance(c, EllipseCollection)]
    assert [len(c.get_offsets()) for c in disks] == [4, 3]  # all disks, then the arch's
    assert np.allclose(disks[1].get_offsets(), clog["positions"][clog["arch"]])
    (line,) = [ln for ln in ax.lines if ln.get_label() == "clogging arch"]
    assert np.allclose(line.get_xydata(), clog["positions"][[1, 2, 3]])  # chain order
    assert line.get_linewidth() >= 2 and line.get_zorder() > disks[0].get_zorder()
    # the walls and the base: two pieces, with nothing at y = 0 between the corners
    silo = [ln.get_xydata() for ln in ax.lines if ln.get_label() == "_silo"]
    assert len(silo) == 2
    on_base = np.concatenate([xy[np.isclose(xy[:, 1], 0.0), 0] for xy in silo])
    assert np.isclose(on_base.max(where=on_base < 5.0, initial=-1), 3.75)
    assert np.isclose(on_base.min(where=on_base > 5.0, initial=99), 6.25)
    assert not np.any((on_base > 3.75 + 1e-9) & (on_base < 6.25 - 1e-9))
    assert {float(x) for xy in silo for x in xy[:, 0]} >= {0.0, 10.0}  # side walls
    # every arch of the supports (two mutually stable pairs of the one arch)
    (pairs,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(pairs.get_segments()) == 2
    assert ax.get_xlim() == pytest.approx((2.0, 8.0))  # the window around x = 5
    lo, hi = ax.get_ylim()
    assert lo < 0.0 < hi and hi - lo == pytest.approx(4.5)
    assert ax.get_aspect() == 1.0
    assert "[$d$]" in ax.get_xlabel() and "[$d$]" in ax.get_ylabel()


def test_clog_snapshot_of_the_whole_silo_and_without_an_arch():
    ax = P.plot_clog({**_clog_dict(arch=False), "title": "no arch"}, colorbar=False)
    assert ax.get_xlim() == pytest.approx((-0.5, 10.5))
    assert not [ln for ln in ax.lines if ln.get_label() == "clogging arch"]
    assert len([c for c in ax.collections if isinstance(c, EllipseCollection)]) == 1
    assert ax.get_title() == "no arch"
    with pytest.raises(ValueError, match="outlet"):
        P.plot_clog({**_clog_dict(), "box": ga.Box(width=10.0)})
    with pytest.raises(ValueError, match="window"):
        P.plot_clog(_clog_dict(), window=-1.0)


def test_clog_window_holds_the_arch():
    clog = _clog_dict()
    # the arch reaches x = 6.25 - 0.3 + 0.5 = 6.45, 1.45 from the centre; 2 d to spare
    assert clog_window(clog) == pytest.approx(3.45)
    assert clog_window(_clog_dict(arch=False)) == pytest.approx(2.5)  # the outlet width


# ---------------------------------------------------------------- avalanches
def test_avalanche_distribution_is_the_ccdf_on_a_log_axis():
    ax = P.plot_avalanche_distribution({4.0: [5, 9], 2.5: [1, 2, 2, 4], 3.0: []})
    assert ax.get_yscale() == "log"
    assert len(ax.lines) == 2  # the empty width is left out
    first = ax.lines[0]  # widths in ascending order
    assert first.get_xdata().tolist() == [1, 2, 4]
    assert np.allclose(first.get_ydata(), [1.0, 0.75, 0.25])  # P(S >= s)
    assert np.allclose(ax.lines[1].get_ydata(), [1.0, 0.5])
    texts = _legend_texts(ax)
    assert any("2.5" in t and "4 avalanches" in t for t in texts) and len(texts) == 2
    assert "disks" in ax.get_xlabel() and "P(S" in ax.get_ylabel()


def test_exponential_sizes_give_a_straight_line():
    """Sizes 1..K with frequencies falling by a factor q each: log P(S >= s) is linear."""
    q, K = 0.5, 10
    counts = np.round(1024 * q ** np.arange(K)).astype(int)
    sizes = np.repeat(np.arange(1, K + 1), counts)
    ax = P.plot_avalanche_distribution({3.0: sizes})
    y = ax.lines[0].get_ydata()
    assert np.allclose(y, counts[::-1].cumsum()[::-1] / counts.sum())
    # the slope of log P is log q, up to the truncation at K (felt in the last sizes)
    assert np.allclose(np.diff(np.log(y))[:4], np.log(q), atol=0.01)


def test_mean_avalanche_against_the_outlet_width():
    rows = [_row(k, s, width=w) for w, sizes in ((3.0, [99, 4, 6, 8]), (2.5, [99, 2, 2]),
                                                   (4.0, [99]))
            for k, s in enumerate(sizes)]
    rows.append(_row(1, 50, width=4.0, clogged=False))  # D = 4: no clog after the first
    summary = silo_summary(_clogs(rows))
    assert summary["mean_avalanche"].isna().tolist() == [False, False, True]
    ax = P.plot_mean_avalanche(summary)
    assert ax.get_yscale() == "log"
    (bar,) = ax.containers
    curve, _, (bars,) = bar.lines
    assert curve.get_xdata().tolist() == [2.5, 3.0]
    assert np.allclose(curve.get_ydata(), [2.0, 6.0])  # record 0 (99) left out
    (seg_25, seg_3) = bars.get_segments()
    assert np.allclose(seg_3[:, 1], [6 - 2 / math.sqrt(3), 6 + 2 / math.sqrt(3)])
    assert np.allclose(seg_25[:, 1], [2.0, 2.0])  # zero spread: a bar of zero length
    assert "[$d$]" in ax.get_xlabel() and "[disks]" in ax.get_ylabel()


# ---------------------------------------------------------------- arch shapes
def test_arch_shapes_four_density_panels_and_the_180_degree_line():
    rows = [_row(0, 5, arch_size=3, span=2.0, aspect=0.4),
            _row(1, 5, arch_size=4, span=3.0, aspect=0.6),
            _row(2, 5, arch_size=0),  # no arch: left out
            _row(3, 5, width=3.5, arch_size=3, span=2.5, aspect=0.5)]
    clogs = _clogs(rows)
    angles = pd.DataFrame({"clog": [0, 1, 1, 3], "position": [1, 1, 2, 1],
                           "angle": [150.0, 170.0, 190.0, 160.0],
                           "outlet_width": [2.5, 2.5, 2.5, 3.5]})
    axes = P.plot_arch_shapes(clogs, angles)
    assert len(axes) == 4
    size, span, aspect, angle = axes
    for ax in axes:
        steps = [p for p in ax.patches if p.get_label().startswith("$D")]
        assert len(steps) == 2  # one curve per outlet width
    size_texts = _legend_texts(size)
    assert any("2.5" in t and "(2)" in t for t in size_texts)  # the arch-less record is out
    assert any(ln.get_xdata()[0] == 180.0 for ln in angle.lines)
    assert any("180" in t for t in _legend_texts(angle))
    assert "[$d$]" in span.get_xlabel() and "[deg]" in angle.get_xlabel()
    assert "[disks]" in size.get_xlabel() and "aspect ratio" in aspect.get_xlabel()
    lo, hi = angle.get_xlim()
    assert lo < 180.0 < hi


def test_arch_shape_histograms_are_densities():
    rows = [_row(k, 5, arch_size=s, span=sp) for k, (s, sp)
            in enumerate([(3, 1.0), (3, 2.0), (4, 2.0), (6, 4.0)])]
    angles = pd.DataFrame({"clog": [0, 1, 2], "position": [1, 1, 1],
                           "angle": [120.0, 150.0, 200.0]})
    axes = P.plot_arch_shapes(_clogs(rows).drop(columns="outlet_width"), angles)
    for ax in axes:
        (st,) = [p for p in ax.patches]
        v = st.get_path().vertices
        # a stairs outline: consecutive vertices at the same height are one bin's top
        tops = [(v[i, 0], v[i + 1, 0], v[i, 1]) for i in range(len(v) - 1)
                if v[i, 1] == v[i + 1, 1] and v[i + 1, 0] > v[i, 0]]
        assert sum((b - a) * h for a, b, h in tops) == pytest.approx(1.0)
    size = axes[0]
    texts = _legend_texts(size)
    assert texts == ["4 arches"]
    # the size panel has unit bins centred on the integers: the fraction of arches
    v = size.patches[0].get_path().vertices
    assert {1.5, 2.5, 3.5, 6.5} <= set(np.round(v[:, 0], 6))
    lo, hi = axes[3].get_xlim()
    assert lo < 180.0 < hi and hi > 180.0 + 1.0  # the defect line inside the panel


# ---------------------------------------------------------------- breaking
def test_breaking_time_against_the_largest_angle():
    rows = [_row(0, 5, max_angle=150.0, break_time=2.0),
            _row(1, 5, max_angle=170.0, break_time=30.0),
            _row(2, 5, max_angle=200.0, broken=False, break_time=200.0),
            _row(3, 5, arch_size=2, max_angle=NAN),  # no inner disk: no angle, left out
            _row(4, 5, restart="remove", max_angle=160.0, break_time=0.0)]
    ax = P.plot_breaking(_clogs(rows))
    assert ax.get_yscale() == "log"
    marks = {ln.get_label(): ln for ln in ax.lines if ln.get_label().startswith("$D")}
    nb_label = r"$D = 2.5\,d$, not broken (lower bound)"
    assert set(marks) == {r"$D = 2.5\,d$, broken", nb_label}
    b, nb = marks[r"$D = 2.5\,d$, broken"], marks[nb_label]
    assert b.get_xdata().tolist() == [150.0, 170.0] and b.get_ydata().tolist() == [2.0, 30.0]
    assert nb.get_xdata().tolist() == [200.0] and nb.get_markerfacecolor() == "white"
    assert b.get_markerfacecolor() != "white"
    assert any(ln.get_xdata()[0] == 180.0 for ln in ax.lines if ln.get_label() == "_180")
    assert "deg" in ax.get_xlabel() and r"\sqrt{d/g}" in ax.get_ylabel()


def test_breaking_gamma_of_a_ramp_and_the_choice_of_restart():
    rows = [_row(0, 5, restart="ramp", max_angle=150.0, break_gamma=1.5),
            _row(1, 5, restart="ramp", max_angle=175.0, break_gamma=2.5, width=3.0)]
    ax = P.plot_breaking(_clogs(rows))
    assert ax.get_yscale() == "linear" and r"\Gamma" in ax.get_ylabel()
    ys = sorted(float(y) for ln in ax.lines if ln.get_label().startswith("$D")
                for y in ln.get_ydata())
    assert ys == [1.5, 2.5]
    both = _clogs(rows + [_row(2, 5, restart="vibrate")])
    with pytest.raises(ValueError, match="restart="):
        P.plot_breaking(both)
    assert len(P.plot_breaking(both, restart="vibrate").lines) == 2  # its marks + 180°
    with pytest.raises(ValueError, match="no record"):
        P.plot_breaking(_clogs([_row(0, 5, restart="remove")]), restart="vibrate")


# ---------------------------------------------------------------- discharge
def test_discharge_curve_counts_the_exits():
    ex = pd.DataFrame({"clog": [0, 0, 0, 1, 1], "time": [1.0, 1.0, 2.0, 9.0, 10.0]})
    ax = P.plot_discharge(ex)
    (ln,) = ax.lines
    assert ln.get_drawstyle() == "steps-post"
    assert ln.get_xdata().tolist() == [1.0, 1.0, 1.0, 2.0, 9.0, 10.0]
    assert ln.get_ydata().tolist() == [0, 1, 2, 3, 4, 5]
    assert r"\sqrt{d/g}" in ax.get_xlabel() and "left" in ax.get_ylabel()
    two = P.plot_discharge(pd.concat([ex.assign(archive="a.h5"), ex.assign(archive="b.h5")]))
    assert len(two.lines) == 2 and set(_legend_texts(two)) == {"a.h5", "b.h5"}


# ---------------------------------------------------------------- from archives
def _silo_config(width: float, restart: str) -> RunConfig:
    return RunConfig().replace(**{"protocol.kind": "silo", "bed.n": 4, "bed.width": 10.0,
                                  "silo.outlet_width": width, "silo.clogs": 5,
                                  "silo.restart": restart})


def _write_archive(path, width: float, restart: str, sizes, *, last_without_arch=False):
    """A silo archive of ``len(sizes)`` records on the three-disk arch, written by hand."""
    sc = outlet_arch()
    cfg = _silo_config(width, restart)
    box = ga.Box(width=10.0, outlet_width=width)
    sim = ga.Simulation.from_arrays(sc.pos, box=box)  # no time step is run
    state = ga.Silo(sim).state()
    initial = {"positions": sc.pos, "left": sc.left, "right": sc.right}
    S.create_silo_archive(path, cfg, sc.radii, initial, state, version="test")
    chain = np.array([sc.L, sc.M, sc.R])
    t = 0.0
    for k, size in enumerate(sizes):
        has = not (last_without_arch and k == len(sizes) - 1)
        ang = vertex_angles(sc.pos[chain]) if has else np.zeros(0)
        row = _row(k, size, width=width, arch_size=3 if has else 0, restart=restart,
                   max_angle=float(ang.max()) if has else NAN, break_time=1.0 + k)
        row.pop("outlet_width")
        times = t + np.arange(1, size + 1, dtype=float)
        t = float(times[-1]) + 5.0 if size else t + 5.0
        arrays = {"arch": chain if has else np.zeros(0, np.int64), "angles": ang,
                  "exit_times": times, "positions": sc.pos, "radii": sc.radii,
                  "left": sc.left, "right": sc.right}
        S.append_clog(path, cfg, row, arrays, state)
    return path


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    d = tmp_path_factory.mktemp("silos")
    a = _write_archive(d / "d25.h5", 2.5, "vibrate", [99, 3, 5, 4], last_without_arch=True)
    b = _write_archive(d / "d35.h5", 3.5, "remove", [99, 8, 12])
    return a, b


def test_figure_data_choose_the_records(archives):
    a, b = archives
    data = silo_figure_data([a, b])
    assert data["skipped"] == {}
    # record 0 of each archive is left out of the statistics
    assert {w: v.tolist() for w, v in data["sizes"].items()} == {2.5: [3, 5, 4], 3.5: [8, 12]}
    assert data["summary"]["mean_avalanche"].tolist() == pytest.approx([4.0, 10.0])
    # the snapshot: the last record with an arch, of the last archive that has one
    assert data["clog"]["clog"] == 2 and data["clog"]["archive"] == str(b)
    assert data["clog"]["arch"].tolist() == [1, 2, 3]
    assert "record 2" in data["clog"]["title"] and "3.5" in data["clog"]["title"]
    assert data["clog"]["box"].outlet_width == 3.5
    assert len(data["arches"]) == 2 + 2  # records 1, 2 of a (3 has no arch), 1, 2 of b
    assert set(data["angles"]["outlet_width"]) == {2.5, 3.5}
    assert (data["angles"]["clog"] > 0).all()
    assert data["breaking_kinds"] == ["vibrate"] and len(data["breaking"]) == 2
    assert set(data["exits"]["archive"]) == {"d25.h5", "d35.h5"}
    assert len(data["exits"]) == sum([99, 3, 5, 4]) + sum([99, 8, 12])  # every exit


@pytest.mark.slow
def test_make_silo_figures_writes_every_figure(archives, tmp_path):
    written, skipped = make_silo_figures(list(archives), tmp_path / "figs")
    assert skipped == {}
    assert sorted(p.name for p in written) == sorted(f"{n}.{e}" for n in SILO_FIGURES
                                                     for e in ("png", "pdf"))
    assert all(p.stat().st_size > 0 for p in written)


def test_one_width_without_vibration_skips_two_figures_and_says_why(archives, tmp_path):
    written, skipped = make_silo_figures([archives[1]], tmp_path)
    assert set(skipped) == {"silo_mean_avalanche", "silo_breaking"}
    assert "two widths" in skipped["silo_mean_avalanche"]
    assert "vibrat" in skipped["silo_breaking"]
    assert {p.stem for p in written} == set(SILO_FIGURES) - set(skipped)


@pytest.mark.slow
def test_cli_figures_of_silo_archives(archives, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["figures", *map(str, archives), "-q", "-o", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"silo_clog.png", "silo_breaking.pdf"}
    capsys.readouterr()
    assert main(["figures", str(archives[1]), "-o", str(tmp_path / "one")]) == 0
    assert "skipped silo_mean_avalanche" in capsys.readouterr().out
    other = tmp_path / "run.h5"
    other.write_bytes(b"not a silo archive")
    assert main(["figures", str(archives[0]), str(other), "-o", str(tmp_path / "x")]) == 2
    assert "not both" in capsys.readouterr().err
