"""The exact skip of the support rules changes nothing: the same supports after every chunk,
the same settle steps and the same positions, bit for bit, as the full rules applied to every
disk every step (the debug switch :func:`granarch.engine.kernel.exact_every_step`).

The skip restarts from a full check at every call of the time loop, so the runs below use
both short calls (compared every 100 steps) and the long calls of ``settle`` and ``tap``
(whose settle steps depend on every step's outcome over the whole rest window).
"""

from __future__ import annotations

import numpy as np
import pytest

import granarch as ga
from granarch.engine import kernel as K
from granarch.supports.margins import GATE_UNKNOWN


def _same(a: ga.Simulation, b: ga.Simulation, what: str) -> None:
    assert np.array_equal(a.left, b.left), f"left differs {what}"
    assert np.array_equal(a.right, b.right), f"right differs {what}"
    assert np.array_equal(a.positions, b.positions), f"positions differ {what}"
    assert np.array_equal(a.velocities, b.velocities), f"velocities differ {what}"
    # step, rest clock, rebuilds, error, disks changed in the last step
    assert np.array_equal(a._istate, b._istate), f"step counters differ {what}"


def _exact(method, *args, **kwargs):
    with K.exact_every_step():
        return method(*args, **kwargs)


@pytest.mark.slow
def test_switch_runs_the_full_rules():
    """The switch replaces the time loop inside its block only, and a short fall onto the
    base gives the same supports either way."""
    compiled = K.run_steps
    sim0 = ga.random_initial(10, 4.0, 6.0, seed=2)
    sim, ref = sim0.copy(), sim0.copy()
    with K.exact_every_step():
        assert K.run_steps is not compiled
        ref.run(40_000)
    assert K.run_steps is compiled
    sim.run(40_000)
    _same(sim, ref, "after 40 000 steps")
    assert (sim.left != -2).any()  # some disk landed: the rules had work to do


def test_air_list_follows_the_modes():
    """The flight test's list of the disks in mode 2, kept from the rechecked disks only,
    holds exactly the disks in mode 2 after any sequence of rechecks (entering, leaving,
    staying, rechecked twice)."""
    from granarch.engine.tracking import _update_air, skip_state

    rng = np.random.default_rng(3)
    n = 50
    sk = skip_state(n)
    for _ in range(300):
        m = int(rng.integers(0, 12))
        rset = rng.integers(0, n, m).astype(np.int64)  # repeats allowed
        sk.mode[rset] = rng.integers(0, 4, m).astype(np.int8)
        _update_air(sk, rset, m)
        na = int(sk.air[n])
        listed = sk.air[:na]
        assert sorted(listed.tolist()) == np.flatnonzero(sk.mode == 2).tolist()
        assert np.array_equal(sk.air_at[listed], np.arange(na))  # positions kept
        assert (sk.air_at[sk.mode != 2] == -1).all()


def test_skip_feedback_worked_out_by_hand():
    """When the skip gives way to the full rules: at a spike, and when the rechecks per step,
    averaged with weight 1/16, exceed n/24 (here 480/24 = 20); a restart counts in neither.
    With 30 rechecks a step from zero, the average is 30 (1 - (15/16)**k): 19.99 after 17
    steps, 20.61 after 18."""
    from granarch.engine import tracking as T

    assert (T.SKIP_BUSY, T.SKIP_LOAD_RATE, T.SKIP_COOL, T.SKIP_COOL_MAX) == (24, 1 / 16, 256,
                                                                            1024)
    fb = T.skip_feedback
    n = 480
    # a spike: the full rules for cool_len steps, the next period twice as long, up to the cap
    assert fb(-1, n, False, 0, 256, 5.0) == (True, 256, 512, 5.0)
    assert fb(-1, n, False, 0, 1024, 5.0) == (True, 1024, 1024, 5.0)
    # a restart (every disk rechecked) leaves the average and the period alone
    assert fb(n, n, True, 0, 512, 7.5) == (False, 0, 512, 7.5)
    load, cool_len = 0.0, 512
    for k in range(1, 18):
        dirty, cool, cool_len, load = fb(30, n, False, 0, cool_len, load)
        assert not dirty and cool == 0 and cool_len == 256, k  # skipped: period back to 256
        assert load == pytest.approx(30 * (1 - (15 / 16) ** k), rel=1e-12)
    assert load < 20 < 30 * (1 - (15 / 16) ** 18)
    dirty, cool, cool_len, load = fb(30, n, False, 0, cool_len, load)
    assert (dirty, cool, cool_len) == (True, 256, 512)
    # after the restart, still busy: again, twice as long; then calm: back to 256
    busy = fb(30, n, False, 0, cool_len, load)
    assert busy[:3] == (True, 512, 1024)
    calm = fb(5, n, False, 0, cool_len, load)
    assert calm[:3] == (False, 0, 256) and calm[3] == pytest.approx(load + (5 - load) / 16)
    # a steady 19 rechecks a step never gives way
    load = 0.0
    for _ in range(2000):
        dirty, _c, _l, load = fb(19, n, False, 0, 256, load)
        assert not dirty
    assert load == pytest.approx(19.0)


@pytest.mark.slow
def test_deposition_and_taps_are_bit_identical():
    """A 100-disk bed falls, lands and settles (compared every 100 steps), then is deposited
    with ``settle`` and tapped at three accelerations including the paper's largest."""
    a0 = ga.random_initial(100, 6.0, 40.0, seed=5)
    a, b = a0.copy(), a0.copy()  # copies: the same Verlet list
    landed = False
    for _ in range(1200):  # 120 000 steps: fall, landing, most of the settling
        a.run(100)
        _exact(b.run, 100)
        _same(a, b, f"after {a.step_count} steps")
        landed = landed or (a.left >= 0).sum() > 50
    assert landed, "the bed never formed: nothing was compared on a packed bed"
    ra = a.settle()
    rb = _exact(b.settle)
    assert ra.steps == rb.steps
    _same(a, b, "after settle")
    assert (a.left != -2).sum() > 80  # a supported bed
    for gamma in (0.71, 2.5, 4.99):
        ta = a.tap(gamma)
        tb = _exact(b.tap, gamma)
        assert ta.lift_steps == tb.lift_steps
        assert ta.settle.steps == tb.settle.steps, f"settle steps differ at Gamma {gamma}"
        _same(a, b, f"after the tap at Gamma {gamma}")
        # short calls on the tapped bed as it rests
        for _ in range(20):
            a.run(100)
            _exact(b.run, 100)
            _same(a, b, f"after {a.step_count} steps (Gamma {gamma})")


@pytest.mark.slow
def test_polydisperse_bed_and_two_threads_are_bit_identical():
    """Unequal disks (the contact points move with the radii) and the two-thread path, which
    rechecks after the parallel force pass."""
    rng = np.random.default_rng(7)
    radii = rng.uniform(0.4, 0.6, 80)
    a0 = ga.random_initial(80, 6.0, 40.0, seed=7, radii=radii)
    a, b = a0.copy(), a0.copy()
    a.threads = b.threads = 2
    for _ in range(10):
        a.run(12_000)
        _exact(b.run, 12_000)
        _same(a, b, f"after {a.step_count} steps")
    ra = a.settle()
    rb = _exact(b.settle)
    assert ra.steps == rb.steps
    _same(a, b, "after settle")
    assert (a.left != -2).sum() > 60


def test_margins_worked_out_by_hand():
    """The margins of three hand-built cases (radius 0.5 d, box 10 d wide, every disk at its
    reference position): a disk in flight that touches nothing and a disk on the base have no
    geometric test, so no margin (an infinite budget: the drift never flags them, a contact
    that starts or ends does); a disk in the air that touches a disk 0.99 d above it keeps
    its state while that disk stays above it: the height difference may shrink by less than
    2 eps, eps = 0.99 / 2, and both disks get the budget (0.999 eps - 1e-9)²."""
    from granarch.engine.skip import recheck_supports

    pos = np.array([[2.0, 5.0], [5.0, 0.49], [8.0, 3.0], [8.0, 3.99]])
    vel = np.array([[0.0, -1.0], [0.0, 0.0], [0.0, -1.0], [0.0, -1.0]])
    radius = np.full(4, 0.5)
    # symmetric list: 2 and 3 list each other (half-list pair 0, touching since step 0)
    full_start = np.array([0, 0, 0, 1, 2])
    full_j = np.array([3, 2])
    full_p = np.array([0, 0])
    pair_since = np.array([0])
    wall_since = np.full((4, 3), -1)
    wall_since[1, 0] = 0  # disk 1 touches the base
    ncon = np.array([0, 0, 1, 1], np.int32)
    left = np.array([-2, -1, -2, -2])
    right = np.array([-2, -1, -2, -2])
    idx = np.array([0, 1, 2])
    budget2 = np.full(4, np.inf)
    mode = np.zeros(4, np.int8)
    touch_any = np.zeros(4, np.bool_)
    gate2 = np.full(4, 7.0)
    changed, flying = recheck_supports(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                       wall_since, ncon, left, right, 10.0, idx, 3, 0.01,
                                       pos.copy(), budget2, mode, touch_any, gate2)
    assert changed == 0  # every state is already its rule's outcome
    assert flying  # disk 0 touches nothing
    assert list(left) == [-2, -1, -2, -2] and list(right) == [-2, -1, -2, -2]
    assert list(mode[:3]) == [2, 0, 2]  # flight test only; skip; flight test only
    assert budget2[0] == np.inf and budget2[1] == np.inf
    assert not touch_any[0] and touch_any[2]
    t = 0.999 * 0.5 * 0.99 - 1e-9
    assert budget2[2] == pytest.approx(t * t, rel=1e-12)
    assert budget2[3] == budget2[2]  # pushed into the partner the test reads
    # the drift's gates of the disks rechecked and pushed into must be computed again
    assert list(gate2) == [GATE_UNKNOWN] * 4


def test_rechecks_on_threads_match_one_thread():
    """The rechecks of a step split over two threads, each listing its pushes into other
    disks' budgets for after (:func:`granarch.engine.tracking.recheck_parallel`), leave the
    supports, modes, flight flags, budgets and gates of one thread's recheck bit for bit: on
    a bed that has just landed, every other disk rechecked, with lists that hold all the
    pushes, with lists too short for either part (both rechecked on one thread after) and
    with a list that holds one part's pushes only."""
    from granarch.engine.skip import recheck_supports
    from granarch.engine.tracking import recheck_parallel

    sim = ga.random_initial(300, 10.0, 80.0, seed=11)
    sim.run(100_000)  # half landed, half still falling
    nb = sim._nb
    n = sim.n
    rng = np.random.default_rng(4)
    pos = sim.positions + rng.normal(0.0, 2e-3, (n, 2))  # moved: some supports change
    vel = rng.normal(0.0, 0.05, (n, 2))
    ref = pos + rng.normal(0.0, 1e-4, (n, 2))
    touching = nb.since[nb.full_p] >= 0
    rows = np.repeat(np.arange(n), np.diff(nb.full_start))
    ncon = np.bincount(rows, weights=touching, minlength=n).astype(np.int32)
    rset = np.sort(rng.choice(n, n // 2, replace=False)).astype(np.int64)
    m = rset.size
    start = {"left": sim.left.copy(), "right": sim.right.copy(),
             "budget2": np.where(rng.random(n) < 0.5, np.inf, rng.uniform(0, 1e-2, n)),
             "mode": np.zeros(n, np.int8), "touch_any": np.zeros(n, np.bool_),
             "gate2": rng.uniform(0, 1e-2, n)}

    def state():
        return {k: v.copy() for k, v in start.items()}

    def args(s):
        return (pos, vel, sim._radius, nb.full_start, nb.full_j, nb.full_p, nb.since,
                sim._wall_since, ncon, s["left"], s["right"], sim.box.width)

    def own(s):
        return (ref, s["budget2"], s["mode"], s["touch_any"], s["gate2"])

    one = state()
    c1, f1 = recheck_supports(*args(one), rset, m, 0.01, *own(one))
    assert c1 > 0  # the rules had work to do
    outside = np.setdiff1d(np.arange(n), rset)
    assert (one["budget2"][outside] != start["budget2"][outside]).any()  # pushes left the set
    deg = np.maximum(2, np.diff(nb.full_start)[rset])
    rooms = [int(deg[: m // 2].sum()), int(deg[m // 2:].sum())]
    small = min(rooms)
    assert small < max(rooms)
    for cap, fits in [(max(rooms), [True, True]), (1, [False, False]),
                      (small, [r <= small for r in rooms])]:
        two = state()
        pout = np.zeros((2, 3), np.int64)
        c2, f2 = recheck_parallel(*args(two), rset, m, 0.01, *own(two),
                                  np.empty((2, cap), np.int64), np.empty((2, cap)), pout)
        assert [p >= 0 for p in pout[:, 2]] == fits, cap
        assert (c2, f2) == (c1, f1), cap
        for k in start:
            assert np.array_equal(two[k], one[k]), (k, cap)
    assert sum(fits) == 1  # the last case ran one part on threads, one after


def test_gate_never_hides_a_used_up_budget():
    """A disk under its gate (:func:`granarch.supports.margins.gate2_of`) has not used up its
    budget: at points where the drift's budget test fires, the squared distance from the
    list reference is at least the gate, down to the case where the bound is tight
    (``x - r = r - s``, ``|r - s| = b / 2``: gate ``B / 4`` and distance ``B / 4``), with
    budgets from 1e-14 to 1 d² and coordinates up to 1e4 d."""
    from granarch.supports.margins import GATE_ALWAYS, gate2_of

    rng = np.random.default_rng(5)
    fired = 0
    for k in range(20_000):
        b2 = 10.0 ** rng.uniform(-14, 0)
        b = np.sqrt(b2)
        s = rng.uniform(0, 1e4 if k % 2 else 30.0, 2)
        phi = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(phi), np.sin(phi)])
        if k % 4 == 0:  # the tight case, just past the budget
            r = s + 0.5 * b * u
            x = s + b * (1 + rng.uniform(0, 4e-16)) * u
        else:
            r = s + rng.uniform(0, 1.2) * b * np.array([np.cos(phi + 2), np.sin(phi + 2)])
            x = s + b * rng.uniform(0.999, 1.001) * u
        sx, sy = x - s
        if not sx * sx + sy * sy >= b2:
            continue
        fired += 1
        gate = gate2_of(b2, r[0], r[1], s[0], s[1])
        dx, dy = x - r
        assert dx * dx + dy * dy >= gate, (b2, r, s, x, gate)
        if k % 4 == 0:
            assert gate > 0.24 * b2  # tight: the gate is not just always-on
    assert fired > 10_000
    assert gate2_of(np.inf, 1.0, 2.0, 1.5, 2.5) == np.inf
    assert gate2_of(1e-6, 1.0, 2.0, 1.0, 2.0 + 1e-3) == GATE_ALWAYS  # no room: |r - s| = b


@pytest.mark.slow
def test_switch_survives_a_warm_cache(tmp_path):
    """The debug switch in a process whose kernels come from the disk cache: the time loop
    compiled and cached by a first process, the switch used by a second and then by a third,
    each a fresh interpreter. A cached copy of the switch's variant, compiled by a process
    that had the loop's callees from the cache, once crashed the third process."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys, granarch as ga\n"
            "from granarch.engine import kernel as K\n"
            "sim = ga.random_initial(10, 4.0, 6.0, seed=2)\n"
            "if sys.argv[1] == 'exact':\n"
            "    with K.exact_every_step():\n"
            "        sim.run(2000)\n"
            "else:\n"
            "    sim.run(2000)\n"
            "print(sim.left.tolist(), sim.right.tolist())\n")
    src = str(Path(ga.__file__).resolve().parents[1])
    env = dict(os.environ, GRANARCH_CACHE_DIR=str(tmp_path),
               PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))
    out = []
    for mode in ("plain", "exact", "exact"):
        r = subprocess.run([sys.executable, "-c", code, mode], env=env, capture_output=True,
                           text=True, timeout=900)
        assert r.returncode == 0, f"{mode} run failed ({r.returncode}): {r.stderr[-2000:]}"
        out.append(r.stdout.strip())
    assert out[0] == out[1] == out[2]  # the same supports with the skip and without


# ---------------------------------------------------------------- a silo: the outlet's corners
def test_margins_at_an_outlet_worked_out_by_hand():
    """The margins of the outlet's tests (box 10 d wide, base at y = 0, outlet [3.75, 6.25],
    radius 0.5 d, every disk at its reference position, cap 0.05 r = 0.025 d):

    - A = (3.55, 0.49) on the flat part of the left segment, case (a): on the base while it
      stays above the base (0.49) and left of the corner (0.2): eps = 0.2 (with a closed
      base: no margin at all);
    - L = (3.76, 0.4988998) touches the corner a = 3.75 (distance 0.499) and M, 0.999 to its
      right at the same height, case (d) with the corner on the left: the chord from the
      corner to the contact point (4.2595, 0.4989) passes 0.4989 * 0.01 / 0.5095 = 0.0098
      above the corner at x = 3.76, far below L's centre (its slack 0.201, see _chord_slack);
      the side test of M 0.4995; the corner stays on L's left while L stays right of it:
      eps = 0.01 (below the cap), pushed into M, the support the test reads;
    - C = (1, -0.49), fallen through the outlet, touches the underside of the left segment:
      in the air, touching nothing that counts (the base is the segment seen from above,
      the corner a support only below the centre): flying, mode 2 (the flight test), and it
      stays so while it stays below the base: eps = 0.49.

    Each budget is (0.999 eps - 1e-9)²."""
    from granarch.engine.skip import recheck_supports

    a, b = 3.75, 6.25
    yl = np.sqrt(0.499**2 - 0.01**2)
    pos = np.array([[a - 0.2, 0.49], [a + 0.01, yl], [a + 0.01 + 0.999, yl], [1.0, -0.49]])
    vel = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, -0.01]])
    radius = np.full(4, 0.5)
    # symmetric list: L and M list each other (half-list pair 0, touching since step 0)
    full_start = np.array([0, 0, 1, 2, 2])
    full_j = np.array([2, 1])
    full_p = np.array([0, 0])
    pair_since = np.array([0])
    wall_since = np.full((4, 4), -1)  # base's left segment, left wall, right wall, right segment
    wall_since[[0, 1, 3], 0] = 0  # A, L and C touch the left segment
    ncon = np.array([0, 1, 1, 0], np.int32)
    left = np.array([-1, -1, 1, -2])
    right = np.array([-1, 2, -2, -2])
    idx = np.array([0, 1, 3])

    def recheck(outlet):
        s = {"budget2": np.full(4, np.inf), "mode": np.zeros(4, np.int8),
             "touch_any": np.ones(4, np.bool_), "left": left.copy(), "right": right.copy()}
        c, f = recheck_supports(pos, vel, radius, full_start, full_j, full_p, pair_since,
                                wall_since, ncon, s["left"], s["right"], 10.0, idx, 3, 0.01,
                                pos.copy(), s["budget2"], s["mode"], s["touch_any"], np.zeros(4),
                                outlet)
        return c, f, s

    changed, flying, s = recheck((0.0, a, b))
    assert changed == 0  # every state is already its rule's outcome
    assert flying  # C touches nothing that counts
    assert list(s["left"]) == list(left) and list(s["right"]) == list(right)
    assert list(s["mode"][idx]) == [0, 0, 2]
    assert not s["touch_any"][3]

    def budget(eps):
        t = 0.999 * eps - 1e-9
        return pytest.approx(t * t, rel=1e-9)

    assert s["budget2"][0] == budget(0.2)
    assert s["budget2"][1] == budget(0.01)
    assert s["budget2"][2] == s["budget2"][1]  # pushed into M
    assert s["budget2"][3] == budget(0.49)
    # A on a closed base has no margin at all
    _, _, closed = recheck(None)
    assert closed["budget2"][0] == np.inf


@pytest.mark.slow
def test_a_disk_rolling_over_a_corner_is_bit_identical():
    """A disk rolls along the left segment of the base (box 10 d wide, outlet [3.75, 6.25],
    0.4 d/sqrt(d/g) once rolling: slow enough to pivot on the corner, v² < g r) and over
    its corner, touching it for about 8000 steps: it leaves the base (case (a) becomes (e))
    with no contact starting or ending, only by crossing x = 3.75; the skip must see that
    through the corner's margin. Compared at the end of every call of 500 steps (each call
    starts from a full check), until it has fallen through the outlet."""
    box = ga.Box(width=10.0, outlet_width=2.5)
    assert box.outlet_edges == (3.75, 6.25)
    a0 = ga.Simulation.from_arrays([[2.5, 0.5 - 1e-4], [8.0, 0.5 - 1e-4]], box=box,
                                   velocities=[[0.6, 0.0], [0.0, 0.0]])
    a, b = a0.copy(), a0.copy()
    states = set()
    for _ in range(100):
        a.run(500)
        _exact(b.run, 500)
        _same(a, b, f"after {a.step_count} steps")
        states.add((int(a.left[0]), int(a.right[0]), bool(a.positions[0, 0] > 3.75),
                    int(a._wall_since[0, 0])))
    on_base = {s[3] for s in states if s[:3] == (-1, -1, False)}
    on_corner = {s[3] for s in states if s[:3] == (-2, -2, True) and s[3] >= 0}
    assert len(on_base) == 1 and on_base == on_corner  # one contact, the base's, throughout
    assert a.positions[0, 1] < -0.5  # and fell through


def _silo_pair(state):
    return ga.Silo.from_state(state, seed=0), ga.Silo.from_state(state, seed=0)


def _discharge_both(a: ga.Silo, b: ga.Silo, max_time: float = 100.0) -> list[float]:
    """:meth:`granarch.Silo.run`'s loop on ``a`` and, with the full rules every step, on
    ``b``, compared after every chunk and every re-insertion; returns the exit times."""
    for s in (a, b):
        s.sim.rebuild_neighbours()
    start = last = a.sim.time
    times: list[float] = []
    while a.sim.time - start < max_time:
        a.sim.run(a.chunk, chunk=a.chunk)
        _exact(b.sim.run, b.chunk, chunk=b.chunk)
        _same(a.sim, b.sim, f"at t = {a.sim.time:g}")
        k = a._handle_exits()
        assert b._handle_exits() == k
        _same(a.sim, b.sim, f"after the re-insertion at t = {a.sim.time:g}")
        if k:
            last = a.sim.time
            times.extend([last] * k)
        elif a.clogged(last):
            assert b.clogged(last)
            return times
        else:
            assert not b.clogged(last)
    pytest.fail(f"no clog in {max_time:g} sqrt(d/g)")


@pytest.fixture(scope="module")
def small_silo():
    """A 150-disk silo, 10 d wide, outlet 3 d, just opened (its first avalanche: about 17
    disks); the state, to start the compared runs from."""
    return ga.Silo.fill(150, 10.0, 3.0, seed=0, height=40.0).state()


@pytest.mark.slow
def test_silo_discharge_is_bit_identical(small_silo):
    """A discharge through the outlet until it clogs (disks over the corners, on the
    segments, fallen below the base and re-inserted at the top between calls), compared
    every chunk of 1000 steps; the clog's arch; then, after the arch's lowest disk is
    taken out, a second avalanche by :meth:`granarch.Silo.run` itself."""
    from granarch.analysis.clog import blocking_arch
    from granarch.experiments.silo import lowest_over_outlet

    a, b = _silo_pair(small_silo)
    times = _discharge_both(a, b)
    assert len(times) >= 5  # disks left through the outlet: the corners had work to do
    box = a.sim.box
    arch = blocking_arch(a.sim.positions, a.sim.radii, box)
    assert arch.size >= 2
    assert np.array_equal(arch, blocking_arch(b.sim.positions, b.sim.radii, b.sim.box))
    disk = lowest_over_outlet(a, arch)
    a.remove(disk)
    b.remove(disk)
    _same(a.sim, b.sim, "after the removal")
    av = a.run(max_time=100.0)
    bv = _exact(b.run, max_time=100.0)
    assert (av.size, av.start, av.last_exit, av.end, av.clogged) == \
        (bv.size, bv.start, bv.last_exit, bv.end, bv.clogged)
    assert np.array_equal(av.exit_times, bv.exit_times)
    _same(a.sim, b.sim, "after the second avalanche")


@pytest.mark.slow
def test_silo_vibration_restart_is_bit_identical(small_silo):
    """A clog broken by vibration (restart "vibrate": the base and the walls move, the skip
    is off and starts again from a full check when they stop) and the avalanche after it,
    compared every chunk; on two threads (the parallel force pass flags the contact events
    of the outlet's segments too)."""
    a, b = _silo_pair(small_silo)
    a.sim.threads = b.sim.threads = 2
    _discharge_both(a, b)
    ba = a.vibrate(2.0, max_time=20.0)
    bb = _exact(b.vibrate, 2.0, max_time=20.0)
    assert ba == bb
    assert ba.broken  # the flow restarted
    _same(a.sim, b.sim, "after the vibration")
    times = _discharge_both(a, b)
    assert times  # disks left after the vibration


@pytest.mark.slow
def test_silo_archive_is_identical_with_the_full_rules(tmp_path):
    """``granarch silo`` on a tiny config (60 disks, 3 clogs, restart "remove"), once as it
    runs and once with the full rules every step: the same records, exit times, arches and
    checkpoint, bit for bit."""
    import pandas as pd

    from granarch.cli.main import main
    from granarch.io import silo_archive as S
    from scenes import tiny_silo_config

    cfg = tiny_silo_config()
    toml = tmp_path / "silo.toml"
    toml.write_text(cfg.to_toml())
    paths = [tmp_path / "skip.h5", tmp_path / "full.h5"]
    assert main(["-q", "silo", str(toml), "-o", str(paths[0])]) == 0
    assert _exact(main, ["-q", "silo", str(toml), "-o", str(paths[1])]) == 0

    def contents(path):
        state, nxt = S.load_silo_checkpoint(path)
        return {"clogs": S.read_clogs(path), "angles": S.read_angles(path),
                "exits": S.read_exit_times(path), "next": nxt, "rng": state["rng"],
                "positions": state["sim"]["positions"].tobytes(),
                "clog": [{k: v.tobytes() for k, v in S.load_clog(path, k).items()
                          if isinstance(v, np.ndarray)} for k in range(S.n_clogs(path))]}

    ca, cb = contents(paths[0]), contents(paths[1])
    assert len(ca["clogs"]) == 3
    for k in ("clogs", "angles", "exits"):
        pd.testing.assert_frame_equal(ca.pop(k), cb.pop(k), check_exact=True)
    assert ca == cb
