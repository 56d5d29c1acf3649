"""Deposition to rest: the invariants of the support arrays after settling.

Measured (seed 3, 100 disks, 6 d box): 10 of 100 disks end without two supports; for every
one of them no pair of its current contacts passes the chord test, so it is physics (disks
held by friction or "supported from above", paper Fig. 2), not a protocol fault. The
paper's bed (seed 1): 42 of 512 (8.2 %); 36 have no stabilizing pair, 6 sit in case (c)
with a single support that is in none of their stabilizing pairs (see the test below).
(Earlier builds, whose sums ran in another order, gave 7 and 48 of which 13 in (c): the
deposition is chaotic, the counts are statistics.)
"""

from __future__ import annotations

import numpy as np
import pytest

import granarch as ga
from conftest import (
    SMALL_HEIGHT,
    SMALL_N,
    SMALL_SEED,
    SMALL_WIDTH,
    centre_above_chord,
    contact_point,
)


def _check_settled_bed(sim: ga.Simulation, max_unsupported_fraction: float) -> dict:
    pos, r, box = sim.positions, sim.radii, sim.box
    c = sim.contacts()
    pairs = {(int(a), int(b)) for a, b in zip(c["i"], c["j"], strict=True)}
    pairs |= {(b, a) for a, b in pairs}
    walls = {(int(d), int(w)) for d, w in zip(c["wall_disk"], c["wall"], strict=True)}
    for i in range(sim.n):
        lft, rgt = int(sim.left[i]), int(sim.right[i])
        if lft == rgt == -1:
            assert (i, 0) in walls, f"disk {i}: base support without base contact"
            continue
        for side, k in (("left", lft), ("right", rgt)):
            if k >= 0:
                assert (i, k) in pairs, f"disk {i}: {side} support {k} is not a contact"
        if lft == -1:
            assert (i, 1) in walls, f"disk {i}: left wall support without contact"
        if rgt == -1:
            assert (i, 2) in walls, f"disk {i}: right wall support without contact"
        if lft >= 0 and rgt >= 0:
            assert pos[lft, 0] <= pos[i, 0] < pos[rgt, 0]
            pl = contact_point(pos[i], r[i], pos[lft], r[lft])
            pr = contact_point(pos[i], r[i], pos[rgt], r[rgt])
            assert centre_above_chord(pos[i], pl, pr), f"disk {i} below its chord"
        elif lft == -1 and rgt >= 0:
            pr = contact_point(pos[i], r[i], pos[rgt], r[rgt])
            assert pr[1] < pos[i, 1], f"disk {i}: wall pair fails the chord test"
        elif rgt == -1 and lft >= 0:
            pl = contact_point(pos[i], r[i], pos[lft], r[lft])
            assert pl[1] < pos[i, 1], f"disk {i}: wall pair fails the chord test"
    # disks without two supports: either no pair of its current contacts passes the chord
    # test (physics: held by friction, "supported from above"), or the disk is in case (c)
    # with one touching support k that belongs to none of its stabilizing pairs: rule (c1)
    # only looks for partners of k, so the protocol keeps it (spec-conform history effect)
    unsupported = sim.unsupported()
    sp = ga.stabilizing_pairs(pos, r, box)
    n_pairs = np.diff(sp.offsets)
    stuck = []
    for i in unsupported[n_pairs[unsupported] > 0]:
        lft, rgt = int(sim.left[i]), int(sim.right[i])
        assert (lft >= 0) != (rgt >= 0), f"disk {i}: has a stabilizing pair, state {lft, rgt}"
        k = lft if lft >= 0 else rgt
        a, b = sp.offsets[i], sp.offsets[i + 1]
        assert k not in set(sp.left[a:b]) | set(sp.right[a:b]), f"disk {i}: (c1) missed"
        assert (i, k) in pairs
        stuck.append(int(i))
    assert len(unsupported) <= max_unsupported_fraction * sim.n
    assert sim.stable_steps >= sim.settle_window
    return {"unsupported": len(unsupported), "n": sim.n, "stuck_in_c": len(stuck)}


def test_small_deposit_supports_are_contacts_above_chords(small_bed):
    out = _check_settled_bed(small_bed, max_unsupported_fraction=0.15)
    # the count the checks ran on is the one the settle report gives
    assert out["unsupported"] == len(small_bed.last_settle.unsupported)


def test_deposit_report(small_bed):
    rep = small_bed.last_settle
    assert rep.steps > small_bed.settle_window
    assert rep.sim_time == pytest.approx(rep.steps * small_bed.dt)
    np.testing.assert_array_equal(rep.unsupported, small_bed.unsupported())


@pytest.mark.parametrize("bed", [
    pytest.param((SMALL_N, SMALL_WIDTH, SMALL_HEIGHT, SMALL_SEED), id="small"),
    pytest.param((512, 13.91, 100.0, 1), id="paper", marks=pytest.mark.slow),
])
def test_supports_unchanged_over_the_final_window(bed):
    """The arrays are unchanged over the final 10^4 steps of a deposition, seen from outside
    the kernel's counter: snapshots every 1000 steps.

    Not tested: that they stay unchanged *after* settling. The paper's criterion is a window,
    and slow creep can still move a support later (measured: in the 100-disk bed, disks
    still rattling at ~5e-3 sqrt(gd) made one disk lose a support 9000 steps after rest).
    """
    n, width, height, seed = bed
    sim = ga.random_initial(n=n, width=width, height=height, seed=seed)
    snaps = []

    def snap(_k: int) -> None:
        snaps.append((sim.step_count, sim.left.copy(), sim.right.copy()))

    sim.settle(max_time=300.0, chunk=1000, progress=snap)
    end = sim.step_count
    final = [(s, lft, rgt) for s, lft, rgt in snaps if s >= end - sim.settle_window]
    # the snapshots cover the window (the run stops mid-chunk, at the window's end)
    assert final[0][0] < end - sim.settle_window + 1000
    assert len(final) >= sim.settle_window // 1000
    for _s, lft, rgt in final:
        np.testing.assert_array_equal(lft, sim.left)
        np.testing.assert_array_equal(rgt, sim.right)
    # and earlier the arrays did change (the check can fail)
    assert any(not np.array_equal(lft, sim.left) for _s, lft, _r in snaps[:-len(final)])


def test_settle_gives_up_with_a_message():
    sim = ga.random_initial(20, width=4.0, height=20.0, seed=1)
    with pytest.raises(ga.NotSettledError, match="disks without two supports"):
        sim.settle(max_time=0.5)


@pytest.mark.slow
def test_paper_bed_deposit(paper_bed):
    out = _check_settled_bed(paper_bed, max_unsupported_fraction=0.15)
    print(f"paper bed: {out['unsupported']} of {out['n']} disks without two supports, "
          f"{out['stuck_in_c']} of them in (c) beside a stabilizing pair")


@pytest.mark.parametrize("window", [2000, 10_000])
def test_a_disk_in_flight_is_not_taken_as_settled(window):
    """Thrown up at 3 sqrt(gd), a disk flies for 2 v0 / g = 6 time units with supports
    unchanged (-2, -2), and near the top it is slower than the air speed for 2 * 0.1 / g =
    0.2 time units (2000 steps). The rest clock must wait for the landing all the same."""
    box = ga.Box(width=3.0)
    sim = ga.Simulation.from_arrays([[1.5, 0.5005]], [[0.0, 3.0]], box=box,
                                    settle_window=window)
    rep = sim.settle(max_time=20.0)
    assert rep.sim_time > 6.0
    assert (sim.left[0], sim.right[0]) == (-1, -1)
    assert sim.positions[0, 1] < 0.5


def test_a_flying_pair_is_not_taken_as_settled():
    """Two touching disks thrown up together: no support, in contact with each other, fast
    except near the top. The speed rule keeps the clock at zero until they land."""
    box = ga.Box(width=3.0)
    sim = ga.Simulation.from_arrays([[1.0, 0.5005], [1.999, 0.5005]], [[0.0, 3.0]] * 2,
                                    box=box)
    rep = sim.settle(max_time=30.0)
    assert rep.sim_time > 6.0
    assert np.all(sim.left == -1) and np.all(sim.right == -1)


@pytest.mark.parametrize("kwargs, err, match", [
    ({"n": 10, "width": 0.5}, ValueError, "width = 0.5 d is narrower than the largest disk"),
    ({"n": 2.5}, ValueError, "n must be an integer"),
    ({"n": 0}, ValueError, "n must be >= 1"),
    ({"seed": -1}, ValueError, "seed must be >= 0"),
    ({"seed": 1.5}, ValueError, "seed must be an integer"),
    ({"width": float("nan")}, ValueError, "width must be finite"),
    ({"height": -3.0}, ValueError, "height must be finite and > 0"),
    ({"max_time": 0.0}, ValueError, "max_time must be finite and > 0"),
    ({"radii": -0.5}, ValueError, "radii must be finite and > 0"),
    ({"velocity_std": float("inf")}, ValueError, "velocity_std must be finite"),
])
def test_deposit_arguments_are_checked_and_named(kwargs, err, match):
    with pytest.raises(err, match=match):
        ga.deposit(**{"n": 10, "width": 5.0, **kwargs})
