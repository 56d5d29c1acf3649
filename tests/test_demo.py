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
    # 1000 taps at 5 s each
    assert f"about {1000 * 5.0 / 3600:.1f} h" in text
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
