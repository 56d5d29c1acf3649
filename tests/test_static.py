"""Static criteria (paper Sec. V) on configurations whose supports are worked out by hand."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granarch as ga
from granarch import Box
from granarch.analysis.arches import arch_labels, arch_table, mutual_pairs, size_distribution
from granarch.analysis.compare import compare_supports
from granarch.analysis.static import stabilizing_pairs, static_supports
from granarch.analysis.structure import BulkSlabWarning, structure
from granarch.experiments.static_file import analyze_positions_file
from scenes import SC, column, leaning_pair, random_supports, triangular_stack


def lattice_pairs_by_hand(keys, index, n):
    """Stabilizing pairs of each lattice disk, from the geometry (not from the code).

    Elevations: a disk is stable on a left neighbour at elevation e_l and a right one at e_r
    exactly when e_l + e_r < 0 (equal disks, contacts at the midpoints: the chord passes
    below the centre by sin(e_l + e_r)-sign). Lattice neighbours sit at elevations 0 and
    +-60 degrees, so the pairs are (LL, LR) [-120], (LL, R) and (L, LR) [-60]; pairs with
    sum 0 are degenerate and fail (see ``triangular_stack``); pairs with an upper neighbour
    and sum > 0 fail. A wall's contact point is at the disk's height (elevation 0), so the
    wall pairs with the lower neighbour on the other side only. Bottom row: the base alone
    (its neighbours are all at elevation >= 0).
    """
    out = []
    for k, u in keys:
        if k == 0:
            out.append({(-1, -1)})
            continue
        LL, LR = index.get((k - 1, u - 1)), index.get((k - 1, u + 1))
        L, R = index.get((k, u - 2)), index.get((k, u + 2))
        if u == 1:
            out.append({(-1, LR)})
        elif u == 2 * n - 1:
            out.append({(LL, -1)})
        else:
            s = {(LL, LR)}
            if R is not None:
                s.add((LL, R))
            if L is not None:
                s.add((L, LR))
            out.append(s)
    return out


def _pairs_of(sp, i):
    a, b = sp.offsets[i], sp.offsets[i + 1]
    return set(zip(sp.left[a:b].tolist(), sp.right[a:b].tolist(), strict=True))


def test_triangular_stack_stabilizing_pairs_match_geometry():
    pos, box, keys, index = triangular_stack()
    sp = stabilizing_pairs(pos, 0.5, box)
    expect = lattice_pairs_by_hand(keys, index, 10)
    for i in range(len(keys)):
        assert _pairs_of(sp, i) == expect[i], (i, keys[i])


def test_triangular_stack_has_no_arches_with_lowest_pair():
    """Lowest criterion: the pair (LL, LR) has c.m. y_i - sqrt(3)/2 SC, lower than the
    (LL, R)/(L, LR) pairs (y_i - sqrt(3)/4 SC), so every inner disk rests on its two lower
    neighbours, wall disks on the wall and their lower neighbour, the bottom row on the base.
    Every support is lower than the disk it supports, so no pair of disks support each
    other: no arches, n(1) = N."""
    pos, box, keys, index = triangular_stack()
    left, right = static_supports(pos, 0.5, box, criterion="lowest")
    for i, (k, u) in enumerate(keys):
        LL, LR = index.get((k - 1, u - 1), -1), index.get((k - 1, u + 1), -1)
        assert (left[i], right[i]) == ((-1, -1) if k == 0 else (LL, LR)), keys[i]
    labels = arch_labels(left, right)
    assert mutual_pairs(left, right).shape == (0, 2)
    assert size_distribution(labels).tolist() == [len(keys)]


def test_triangular_stack_random_pair_makes_only_same_row_two_disk_arches():
    """Random criterion: the brief expected no arches; the geometry says otherwise.

    No disk can be supported by a disk above it (every pair containing an upper neighbour
    has elevation sum >= 0), so no arch crosses rows and a support is never above. But two
    neighbours i, j = R(i) in one row are mutually stable when i draws (LL_i, j) and j draws
    (i, LR_j): i then leans on j and its lower-left neighbour, j on i and its lower-right
    one, both chords pass below the centres (by sqrt(3)/12 SC). A chain of three would need
    its middle disk on (L, R), whose chord is horizontal through the centre: it fails. So
    arches exist, all of size 2, horizontal, span SC. Their mean number per draw is
    sum over row neighbours of P(i draws (LL_i, j)) P(j draws (i, LR_j)) = 1/(n_i n_j).
    """
    pos, box, keys, index = triangular_stack()
    cand = lattice_pairs_by_hand(keys, index, 10)
    p = []
    for i, (k, u) in enumerate(keys):
        j = index.get((k, u + 2))
        if j is None or k == 0:
            continue
        LL, LR = index.get((k - 1, u - 1)), index.get((k - 1, u + 1 + 2))
        pi = ((LL, j) in cand[i]) / len(cand[i])
        pj = ((i, LR) in cand[j]) / len(cand[j])
        p.append(pi * pj)
    p = np.array(p)
    seeds = range(30)
    total = 0
    for seed in seeds:
        left, right = static_supports(pos, 0.5, box, criterion="random", seed=seed)
        for i in range(len(keys)):
            assert (left[i], right[i]) in cand[i]
            for s in (left[i], right[i]):
                assert s < 0 or pos[s, 1] <= pos[i, 1]  # never supported from above
        labels = arch_labels(left, right)
        t = arch_table(labels, pos, left, right)
        assert np.all(t["size"] == 2)
        for d in t["disks"]:
            assert pos[d[0], 1] == pos[d[1], 1]
        assert np.allclose(t["span"], SC)
        total += t["size"].size
    mean = len(seeds) * p.sum()
    sd = math.sqrt(len(seeds) * np.sum(p * (1 - p)))  # upper bound: events are exclusive
    assert total > 0
    assert abs(total - mean) < 4 * sd + 1, (total, mean, sd)


@pytest.mark.parametrize("criterion", ["random", "lowest"])
def test_two_disks_leaning_on_each_other_form_one_arch(criterion):
    pos, box = leaning_pair()
    left, right = static_supports(pos, 0.5, box, criterion=criterion, seed=3)
    assert left.tolist() == [-1, 0, 1, -1]
    assert right.tolist() == [-1, 2, 3, -1]
    labels = arch_labels(left, right)
    t = arch_table(labels, pos, left, right)
    assert t["size"].tolist() == [2]
    assert (t["left_end"][0], t["right_end"][0]) == (1, 2)
    assert (t["left_base"][0], t["right_base"][0]) == (0, 3)
    assert t["span"][0] == pytest.approx(0.999)
    assert size_distribution(labels).tolist() == [2, 1]


def test_disk_against_a_side_wall_rests_on_wall_and_disk():
    """Disk 0 sits on the base at x = 1.2. Disk 1 touches the left wall (x = 0.4995) and
    disk 0 (distance 0.999, dy = sqrt(0.999^2 - 0.7005^2) = 0.7123): the contact with 0 is
    below its centre, the wall contact at its height, so it is stable on (wall, 0):
    (-1, 0). The mirror image against the right wall gives (0, -1)."""
    dy = math.sqrt(SC**2 - 0.7005**2)
    pos = np.array([[1.2, 0.4995], [0.4995, 0.4995 + dy]])
    box = Box(width=5.0)
    for criterion in ("random", "lowest"):
        left, right = static_supports(pos, 0.5, box, criterion=criterion)
        assert left.tolist() == [-1, -1] and right.tolist() == [-1, 0]
        mirrored = np.column_stack([5.0 - pos[:, 0], pos[:, 1]])
        left, right = static_supports(mirrored, 0.5, box, criterion=criterion)
        assert left.tolist() == [-1, 0] and right.tolist() == [-1, -1]


def test_disk_without_stabilizing_pair_gets_minus_two():
    """Disk 1 touches only disk 0 (straight below it, neither side): no pair at all."""
    pos, box = column(2)
    left, right = static_supports(pos, 0.5, box, criterion="lowest")
    assert left.tolist() == [-1, -2] and right.tolist() == [-1, -2]


def test_lowest_pair_prefers_the_lower_centre_of_mass():
    """Disk 4 touches lower-left 0 and lower-right 1 (c.m. = their mean height 0.4995) and
    also left 2 (0.1 below its centre) and right 3 (0.15 above): with elevations about
    -60, -60, -5.7 and +8.6 degrees, the pairs (0, 1), (0, 3), (2, 1) have negative
    elevation sums and pass the chord test, (2, 3) does not. C.m.: 0.4995 for (0, 1), about
    0.93 and 1.07 for the others: the lowest criterion takes (0, 1)."""
    yc = 0.4995 + math.sqrt(SC**2 - 0.4995**2)
    pos = np.array([[2.0, 0.4995], [2.999, 0.4995], [1.5, yc - 0.1], [3.5, yc + 0.15],
                    [2.4995, yc]])
    pos[2, 0] = 2.4995 - math.sqrt(SC**2 - 0.1**2)
    pos[3, 0] = 2.4995 + math.sqrt(SC**2 - 0.15**2)
    box = Box(width=6.0)
    left, right = static_supports(pos, 0.5, box, criterion="lowest")
    assert (left[4], right[4]) == (0, 1)
    sp = stabilizing_pairs(pos, 0.5, box)
    a, b = sp.offsets[4], sp.offsets[5]
    got = set(zip(sp.left[a:b].tolist(), sp.right[a:b].tolist(), strict=True))
    assert got == {(0, 1), (0, 3), (2, 1)}


def test_unknown_criterion_names_the_allowed_ones():
    pos, box = leaning_pair()
    with pytest.raises(ValueError, match="random.*lowest"):
        static_supports(pos, 0.5, box, criterion="highest")


def test_random_criterion_is_deterministic_in_the_seed():
    pos, box, _, _ = triangular_stack()
    a = static_supports(pos, 0.5, box, "random", seed=7)
    b = static_supports(pos, 0.5, box, "random", seed=7)
    c = static_supports(pos, 0.5, box, "random", seed=8)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not (np.array_equal(a[0], c[0]) and np.array_equal(a[1], c[1]))


def test_compare_supports_against_itself_and_lowest():
    pos, box, keys, _ = triangular_stack()
    tl, tr = static_supports(pos, 0.5, box, "random", seed=1)
    same = compare_supports(tl, tr, tl, tr)
    assert same["fraction_exact"] == 1.0 and same["precision"] == 1.0
    assert same["recall"] == 1.0 and same["fraction_arches_found"] == 1.0
    gl, gr = static_supports(pos, 0.5, box, "lowest")
    c = compare_supports(tl, tr, gl, gr)
    assert c["n_mutual_guess"] == 0 and c["n_mutual_common"] == 0
    assert math.isnan(c["precision"]) and c["recall"] == 0.0
    assert c["n_s_true"].size == c["n_s_guess"].size == c["s"].size
    assert c["n_s_guess"][0] == len(keys) and c["n_s_guess"][1:].sum() == 0
    exact = np.mean([(a, b) == (x, y) for a, b, x, y in zip(tl, tr, gl, gr, strict=True)])
    assert c["fraction_exact"] == pytest.approx(exact)


def test_structure_on_lattice_eq1_matches_direct_count():
    """Every lattice disk has two supports and every support is a contact: the direct
    support count equals Eq. (1) for both criteria; with the lowest criterion there are no
    arches, so z_support = 2 (1 + N/N) = 4."""
    pos, box, _, _ = triangular_stack()
    for criterion in ("lowest", "random"):
        left, right = static_supports(pos, 0.5, box, criterion, seed=2)
        s = structure(positions=pos, radii=0.5, left=left, right=right, box=box)
        assert s["n_without_two_supports"] == 0
        assert s["support_contacts"]["supports_not_in_contacts"] == 0
        assert s["z_support_direct"] == pytest.approx(s["z_support_eq1"])
        assert s["z_support_direct"] <= s["z_mean"]
        if criterion == "lowest":
            assert s["z_support_eq1"] == pytest.approx(4.0)


def test_analyze_positions_file_writes_tables(tmp_path):
    pos, box = leaning_pair()
    f = tmp_path / "bed.csv"
    with open(f, "w") as fh:
        fh.write("x,y\n")
        for x, y in pos:
            # file frame: left wall at x = 10, base at y = 2
            fh.write(f"{float(x) + 10.0!r},{float(y) + 2.0!r}\n")
    out = tmp_path / "out"
    with pytest.warns(BulkSlabWarning):  # four disks: no bulk slab to measure φ in
        summ = analyze_positions_file(f, width=4.0, outdir=out, criterion="lowest",
                                      contact_tol=0.0, left_x=10.0, base_y=2.0)
    assert summ["n_disks"] == 4 and summ["n_arches"] == 1 and summ["n_s"] == [2, 1]
    with open(out / "arches.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1 and rows[0]["disks"] == "1 2" and rows[0]["size"] == "2"
    assert float(rows[0]["span"]) == pytest.approx(0.999)
    with open(out / "disks.csv") as fh:
        drows = list(csv.DictReader(fh))
    assert [int(r["arch"]) for r in drows] == [0, 1, 1, 0]
    assert [int(r["left"]) for r in drows] == [-1, 0, 1, -1]
    assert float(drows[0]["x"]) == pytest.approx(1.0)
    js = json.loads((out / "structure.json").read_text())
    assert js["structure"]["n_arches"] == 1
    assert js["structure"]["z_support_eq1"] == pytest.approx(2 * (1 + 3 / 4))
    assert js["inputs"]["criterion"] == "lowest"


def test_static_supports_of_1e5_disks_leave_few_without_a_pair():
    """A triangular stack of 102 400 disks, jiggled by 0.003 d, with contact_tol 0.02:
    nearly every disk finds a stabilizing pair (the speed is measured in the benchmarks)."""
    pos, box, _, _ = triangular_stack(n=320, rows=320, eps=0.0)
    pos = pos + np.random.default_rng(0).normal(0.0, 0.003, pos.shape)
    left, right = static_supports(pos, 0.5, box, "random", contact_tol=0.02)
    assert pos.shape[0] > 1e5
    assert np.count_nonzero(left == -2) < 0.01 * pos.shape[0]
    assert np.array_equal(left == -2, right == -2)


# ---------------------------------------------------------------- static vs dynamic sides


def test_column_static_and_dynamic_side_conventions_differ_as_documented():
    """docs/supports.md: a disk exactly below (x_k = x_i) is on the left for the dynamic
    rules and on neither side for the static criteria. A unit disk dropped onto one standing
    exactly below it: the dynamic rules make the lower disk its left support (e2); the
    static criteria find no stabilizing pair with it."""
    pos, box = column(2)
    pos[1, 1] += 0.2  # a little above, dropped straight down
    sim = ga.Simulation.from_arrays(pos, box=box)
    sim.run(20_000)
    assert abs(sim.positions[1, 0] - sim.positions[0, 0]) == 0.0  # still exactly above
    assert (sim.left[1], sim.right[1]) == (0, -2)
    left, right = static_supports(sim.positions, 0.5, box, "lowest")
    assert (left[1], right[1]) == (-2, -2)
    sp = stabilizing_pairs(sim.positions, 0.5, box)
    assert sp.offsets[2] == sp.offsets[1]  # no pair at all for the upper disk


# ---------------------------------------------------------------- compare_supports


def _arches_found_by_loop(lab_t, lab_g):
    """The reference: every true arch, one by one, against all disks."""
    found = 0
    for k in range(1, int(lab_t.max()) + 1 if lab_t.size else 1):
        members = np.flatnonzero(lab_t == k)
        g = lab_g[members]
        if g[0] > 0 and np.all(g == g[0]) and np.count_nonzero(lab_g == g[0]) == members.size:
            found += 1
    return found


@settings(max_examples=150)
@given(st.integers(0, 2**32 - 1), st.integers(1, 80), st.integers(1, 6),
       st.floats(0.0, 0.5), st.booleans())
def test_arches_found_equals_the_loop_over_arches(seed, N, max_chain, p_break, independent):
    """The vectorised count equals the loop over arches, for guesses that break arches
    (disks set to -2), split them, or are drawn independently of the truth."""
    rng = np.random.default_rng(seed)
    tl, tr, _ = random_supports(rng, N, max_chain, 0.1)
    if independent:
        gl, gr, _ = random_supports(rng, N, max_chain, 0.1)
    else:
        gl, gr = tl.copy(), tr.copy()
        broken = rng.random(N) < p_break
        gl[broken] = gr[broken] = -2
    c = compare_supports(tl, tr, gl, gr)
    lab_t, lab_g = arch_labels(tl, tr), arch_labels(gl, gr)
    n_true = int(lab_t.max())
    expect = _arches_found_by_loop(lab_t, lab_g)
    if n_true:
        assert c["fraction_arches_found"] * n_true == pytest.approx(expect, abs=1e-9)
    else:
        assert math.isnan(c["fraction_arches_found"]) and expect == 0
    same = compare_supports(tl, tr, tl, tr)
    assert n_true == 0 or same["fraction_arches_found"] == 1.0


def test_compare_supports_at_1e5_disks():
    """10^5 disks in chains: one pass, no loop over the ~3e4 arches."""
    rng = np.random.default_rng(5)
    tl, tr, _ = random_supports(rng, 100_000, 5, 0.0)
    gl, gr = tl.copy(), tr.copy()
    gl[::7] = gr[::7] = -2  # break the arches through every 7th disk
    c = compare_supports(tl, tr, gl, gr)
    lab_t = arch_labels(tl, tr)
    n_true = int(lab_t.max())
    # an arch survives exactly when none of its disks was broken
    hit = np.zeros(n_true + 1, dtype=bool)
    hit[lab_t[::7]] = True
    assert c["fraction_arches_found"] * n_true == pytest.approx(n_true - hit[1:].sum())
    assert c["fraction_exact"] == pytest.approx(1.0 - np.count_nonzero(
        (gl != tl) | (gr != tr)) / tl.size)


def test_fraction_exact_tells_the_walls_apart():
    """(-1, j) is the left wall and disk j on the right; (j, -1) is disk j and the right
    wall: not the same support."""
    tl, tr = np.array([-1, -1, -1]), np.array([-1, 0, 0])
    gl, gr = np.array([-1, 0, -1]), np.array([-1, -1, 0])
    c = compare_supports(tl, tr, gl, gr)
    assert c["fraction_exact"] == pytest.approx(2 / 3)
    assert compare_supports(tl, tr, tl, tr)["fraction_exact"] == 1.0


def test_tie_tolerance_keeps_the_lattice_pairs():
    """Lattice neighbours are 0.5 d off vertical and every stable lattice pair clears its
    chord by sin(60 deg) SC / 2 = 0.43 d or more: a tie tolerance of 0.02 d changes none."""
    pos, box, keys, index = triangular_stack()
    plain = stabilizing_pairs(pos, 0.5, box)
    tied = stabilizing_pairs(pos, 0.5, box, tie_tol=0.02)
    expect = lattice_pairs_by_hand(keys, index, 10)
    for i in range(len(keys)):
        assert _pairs_of(tied, i) == _pairs_of(plain, i) == expect[i], (i, keys[i])


@pytest.mark.parametrize("dx", [1e-4, 0.0, -1e-4])
def test_tie_tolerance_stack_on_a_wall(dx):
    """Three disks stacked against the left wall, 0 on the base, 2 on top; the middle one
    sits ``dx`` off the others' x = 0.5. The plain criterion pairs disk 1 with the wall and
    disk 0 only when ``x_0 > x_1`` (dx < 0), and with nothing otherwise. With a tie tolerance
    of 0.02 d disk 0 counts on either side: (wall, 0) passes the wall chord test by
    x_1 * 0.4995 / sqrt(0.5^2 + 0.4995^2) = 0.35 d for every dx; (0, 2) and (2, 0), a chord
    through the contacts below and above, clear the centre by |dx| / 2 at most and fail;
    (wall, 2) has its contact above the centre and fails."""
    y0 = 0.4995
    pos = np.array([[0.5, y0], [0.5 + dx, y0 + SC], [0.5, y0 + 2 * SC]])
    box = Box(width=5.0)
    plain = stabilizing_pairs(pos, 0.5, box, contact_tol=0.02)
    assert _pairs_of(plain, 1) == ({(-1, 0)} if dx < 0 else set())
    tied = stabilizing_pairs(pos, 0.5, box, contact_tol=0.02, tie_tol=0.02)
    assert _pairs_of(tied, 1) == {(-1, 0)}
    assert _pairs_of(tied, 0) == {(-1, -1)}  # the base
    for criterion in ("random", "lowest"):
        left, right = static_supports(pos, 0.5, box, criterion, contact_tol=0.02,
                                      tie_tol=0.02)
        assert (left[1], right[1]) == (-1, 0)


@pytest.mark.parametrize("h", [1e-4, -1e-4, 0.3])
def test_tie_tolerance_level_neighbours(h):
    """Disk 1 at (2, 1.4995) touches disk 0 on its left and disk 2 on its right, both
    ``h`` lower (centre distance SC). Equal disks: the contact points are the midpoints, at
    h / 2 below the centre on a level chord, which the centre clears by h / 2. Plain
    criterion: stable exactly when h > 0; with tie tolerance 0.02 d only when h / 2 > 0.02
    (h = 0.3: 0.15 d)."""
    dx = math.sqrt(SC**2 - h * h)
    y = 1.4995
    pos = np.array([[2.0 - dx, y - h], [2.0, y], [2.0 + dx, y - h]])
    box = Box(width=5.0)
    plain = stabilizing_pairs(pos, 0.5, box)
    assert _pairs_of(plain, 1) == ({(0, 2)} if h > 0 else set())
    tied = stabilizing_pairs(pos, 0.5, box, tie_tol=0.02)
    assert _pairs_of(tied, 1) == ({(0, 2)} if h / 2 > 0.02 else set())


def test_tie_tolerance_refused_unless_a_number_at_least_zero():
    pos, box = column(2)
    for bad in (-0.01, float("nan"), "0.02", True):
        with pytest.raises(ValueError, match="tie_tol"):
            static_supports(pos, 0.5, box, tie_tol=bad)
