"""The demo explains what it prints: words for headers, every arch size (and no arch of one
disk), the steady-state caveat with commands that exist; and the first-run compile notice."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from granarch.cli.main import build_parser
from granarch.experiments.demo import (
    STEADY_COMMANDS,
    format_arches,
    format_report,
    format_table,
    run_demo,
)


def _rows(n_s_list, gammas=(0.71, 4.99)):
    rows = []
    for g in gammas:
        for t, n_s in enumerate(n_s_list):
            rows.append({"gamma": g, "tap": t, "z_mean": 3.9, "z_support_direct": 3.5,
                         "z_support_eq1": 3.49, "phi_bulk": 0.81 + 0.001 * t,
                         "arches_per_disk": float(np.sum(n_s[1:])) / 512,
                         "n_s": np.asarray(n_s)})
    return rows


# N = 512: 400 + 2*20 + 3*9 + 4*4 + 5*1 + 6*1 + 8*1 = 502, plus 10 disks: one arch of 10
BIG = [400, 20, 9, 4, 1, 1, 0, 1, 0, 1]


def test_table_headers_are_words():
    text = format_table(_rows([BIG]))
    assert "zs(" not in text and "Eq1" not in text
    head = " ".join(text.splitlines()[:2])
    for word in ("support", "counted", "Eq. 1", "bulk", "per disk", "tap"):
        assert word in head


def test_every_arch_size_is_listed_and_s1_is_not_an_arch_size():
    rows = _rows([BIG, [510, 1]])
    text = format_arches(rows)
    head, _, *body = text.splitlines()
    sizes = [int(v) for v in head.split("s =")[1].split()]
    assert sizes == list(range(2, 11))  # from 2 (1 is not an arch) to the largest, 10
    first = body[0].split("|")
    assert int(first[0].split()[-1]) == 400  # disks in no arch, apart from the arches
    counts = [int(v) for v in first[1].split()]
    assert counts[0] == 37  # arches in all
    assert counts[1:] == BIG[1:]  # the 8- and the 10-disk arch are there
    # a row with fewer sizes is padded with zeros, not cut
    assert [int(v) for v in body[1].split("|")[1].split()][1:] == [1] + [0] * 8


def test_report_says_it_is_not_a_steady_state_and_points_to_the_runs_that_are():
    text = format_report(_rows([BIG] * 3), gammas=(0.71, 4.99), taps=3, seconds_per_tap=5.0)
    assert "Not a steady state" in text and "3 taps" in text
    for cmd, _ in STEADY_COMMANDS:
        assert cmd in text
    # 1000 taps at Γ = 0.71 of the paper's bed: the rate of taps at 0.71, not that of the
    # measured taps at 4.99 (about three times as long), on the bed of the rows (512 disks)
    from granarch.experiments.estimate import format_duration
    from granarch.experiments.reproduce.runs import tap_seconds

    at_071 = 1000 * tap_seconds(0.71) * 5.0 / tap_seconds(4.99)
    assert f"about {format_duration(at_071)} on one core" in text
    assert f"about {format_duration(1000 * 5.0)} on one core" not in text
    assert "the rate of taps at Γ = 0.71" in text
    # φ printed with its error, never as "-0"
    assert re.search(r"φ bulk = 0\.81\d* ± 0\.000\d+", text)
    assert "-0 " not in text


def test_steady_state_commands_are_real_commands():
    parser = build_parser()
    for cmd, _ in STEADY_COMMANDS:
        argv = cmd.split()[1:]
        args = parser.parse_args(argv)
        assert args.command == argv[0]
    config = STEADY_COMMANDS[0][0].split()[2]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    assert os.path.isfile(os.path.join(root, config))


@pytest.mark.slow
def test_demo_small_bed_prints_what_the_archives_hold(tmp_path):
    from granarch.io.archive import read_taps

    r = run_demo(tmp_path, n=64, width=5.0, seed=2, taps=2, progress=False)
    text = r["table"]
    assert len(r["rows"]) == 4 and r["seconds_per_tap"] > 0
    table = text.splitlines()[3:3 + len(r["rows"])]  # after the two header lines and rule
    phis = []
    for path in r["archives"]:
        phis += list(np.asarray(read_taps(path)["phi_bulk"], float))
    assert [float(line.split()[5]) for line in table] == pytest.approx(phis, abs=5e-5)
    for row in r["rows"]:
        assert int(np.sum(np.arange(1, row["n_s"].size + 1) * row["n_s"])) == 64
    assert "Not a steady state" in text and "2 taps" in text
    assert r["snapshot"].stat().st_size > 5000


# ------------------------------------------------------------------ compile notice


def test_compile_notice_follows_the_cache(tmp_path, monkeypatch):
    import numba

    from granarch import jit

    monkeypatch.setitem(jit.JIT_FLAGS, "cache", True)
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    assert jit.compile_notice() == "compiling the kernels (once, about a minute)"
    src = jit._PKG / "engine" / "kernel.py"
    index = tmp_path / "engine_x" / "kernel.run_steps-1.py311.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")
    os.utime(index, (src.stat().st_mtime + 10,) * 2)
    assert jit.compile_notice() is None
    # an index older than its source is dropped by numba: compiling again
    os.utime(index, (src.stat().st_mtime - 10,) * 2)
    assert jit.compile_notice() is not None
    monkeypatch.setitem(jit.JIT_FLAGS, "cache", False)
    assert "compiling the kernels" in jit.compile_notice()


def test_every_estimate_uses_the_rate_of_its_own_taps(monkeypatch):
    from granarch.experiments import estimate as E
    from granarch.experiments.demo import steady_estimates
    from granarch.experiments.reproduce import PRESETS, estimate_core_hours
    from granarch.experiments.reproduce.runs import tap_seconds

    assert tap_seconds(4.99) > 2 * tap_seconds(0.71)  # why the Γ matters
    monkeypatch.setattr(E, "free_cores", lambda: (2, 2.0))
    fixed, standard = steady_estimates(speed=2.0)  # a machine half as fast
    assert f"about {E.format_duration(2000 * tap_seconds(0.71))}" in fixed
    plan = PRESETS["standard"]
    wall = estimate_core_hours(plan) * 3600 * 2.0 / 2  # its beds on the two free cores
    assert f"about {E.format_duration(wall)} here (2.0 of 2 cores free" in standard
    # 100 core-seconds on two workers: 50 s on two free cores; on two busy cores the
    # workers share them with the load, half a core each: 100 s
    assert E.run_seconds(100.0, 2)[0] == pytest.approx(50.0)
    monkeypatch.setattr(E, "free_cores", lambda: (2, 0.0))
    assert E.run_seconds(100.0, 2)[0] == pytest.approx(100.0)
    # the demo's own load (it just ran on one core) is not counted against the run
    monkeypatch.setattr(E, "free_cores", lambda: (2, 1.0))
    assert E.run_seconds(100.0, 2, own_load=1.0)[1:] == (2, 2.0)
    assert E.run_seconds(100.0, 2, own_load=1.0)[0] == pytest.approx(50.0)
    assert E.machine_speed(2 * tap_seconds(4.99, 64), 4.99, 64) == pytest.approx(2.0)


def test_panels_side_by_side_share_one_colour_scale():
    """The demo's snapshot and the notebook's three panels: one scale of arch sizes (the
    largest arch of all the panels), its bar drawn once, also beside a panel without arches."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from granarch.plots.figures import largest_arch, plot_bed
    from scenes import three_disk_arch

    pos, left, right = three_disk_arch()  # one arch of 3 disks
    none = np.full(5, -1)  # every disk on the base: no arch
    smax = largest_arch((left, right), (none, none))
    assert smax == 3 and largest_arch((none, none)) == 2
    fig, axes = plt.subplots(1, 2)
    plot_bed(pos, 0.5, left, right, width=4.1, ax=axes[0], colorbar=False, size_max=smax)
    plot_bed(pos, 0.5, none, none, width=4.1, ax=axes[1], colorbar=True, size_max=smax)
    norms = [c.norm for ax in axes for c in ax.collections if isinstance(c, LineCollection)]
    assert len(norms) == 2 and all(np.array_equal(n.boundaries, norms[0].boundaries)
                                   for n in norms)
    assert [len(ax.child_axes) for ax in axes] == [0, 1]  # one colour bar, the last
    plt.close(fig)


@pytest.mark.parametrize("gammas", [[0.5, 0.5], [0.71, 0.7100001]])
def test_gammas_that_would_share_a_file_are_refused_before_any_work(tmp_path, gammas):
    from granarch.cli.main import main

    out = tmp_path / "d"
    assert main(["-q", "demo", "-o", str(out), "--n", "20", "--gammas",
                 *map(str, gammas)]) == 2
    assert not out.exists()
    with pytest.raises(ValueError, match=r"would write one file \(demo-gamma-0\.\d+\.h5\)"):
        run_demo(out, n=20, gammas=gammas)
