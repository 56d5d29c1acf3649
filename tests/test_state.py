"""The one :class:`granarch.State`: its dict form, the Simulation round trip, copies,
renumbering and the errors of a bad field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import granarch as ga
from granarch.engine.simulation import Simulation
from granarch.engine.state import ARRAYS
from granarch.io import archive as A
from granarch.io.config import RunConfig

# the keys of Simulation.state_dict() before State existed, in order (the archive's
# checkpoint datasets and attributes, the .npz files and the pickles hold them)
LEGACY_KEYS = ["positions", "velocities", "omega", "radii", "masses", "force", "torque",
               "pair_i", "pair_j", "pair_zeta", "pair_since", "wall_zeta", "wall_since",
               "left", "right", "istate", "settings", "box", "params"]
LEGACY_SETTINGS = ["dt", "gravity", "skin", "adaptive_skin", "track_supports",
                   "settle_window", "air_speed"]


def _contacts(st: ga.State) -> dict:
    return {(int(i), int(j)): (z, int(t)) for i, j, z, t in zip(
        st.pair_i, st.pair_j, st.pair_zeta, st.pair_since, strict=True)}


def _same_state(a: ga.State, b: ga.State, *, pair_order: bool = True) -> None:
    """Every field bit for bit (``pair_order=False``: the contacts as a set)."""
    if not pair_order:
        assert _contacts(a) == _contacts(b)
    for f in dataclasses.fields(ga.State):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if not pair_order and f.name.startswith("pair_"):
            continue
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        else:
            assert x == y and type(x) is type(y), f.name


def _same_bed(a: Simulation, b: Simulation) -> None:
    for k in ("positions", "velocities", "omega", "forces", "torques", "left", "right"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.step_count == b.step_count


def test_round_trip_state_dict_simulation_is_bit_identical(small_bed):
    st = small_bed.state()
    d = st.to_dict()
    assert list(d) == LEGACY_KEYS and list(d["settings"]) == LEGACY_SETTINGS
    assert len(st.pair_i) > small_bed.n  # a packed bed: the contact history is in it
    # dict -> State -> dict
    back = ga.State.from_dict(d)
    _same_state(back, st)
    assert list(back.to_dict()) == LEGACY_KEYS and back.to_dict()["settings"] == d["settings"]
    # State and its dict form -> Simulation -> State
    for src in (st, d, small_bed.state_dict()):
        _same_state(Simulation.from_state(src).state(), st)


def test_state_is_a_copy_and_copy_is_deep(small_bed):
    st = small_bed.state()
    assert not np.shares_memory(st.positions, small_bed.positions)
    c = st.copy()
    for k in ARRAYS:
        assert not np.shares_memory(getattr(c, k), getattr(st, k)), k
    _same_state(c, st)


def test_an_old_state_dict_without_adaptive_skin_loads():
    sim = ga.random_initial(12, 4.0, 6.0, seed=1)
    d = sim.state_dict()
    del d["settings"]["adaptive_skin"]
    d["settings"]["skin"] = 0.2
    back = Simulation.from_state(d)
    assert back.adaptive_skin is True and back.skin == 0.2


def test_a_copy_runs_the_same_steps_bit_for_bit(small_bed):
    a = small_bed.copy()
    a.lift(2.0)  # a bed in flight whose Verlet list is older than the copy
    b = a.copy()
    for _ in range(5):
        a.run(4000)
        b.run(4000)
        _same_bed(a, b)
    assert a.rebuilds > small_bed.rebuilds + 5  # lists were rebuilt along the way
    a.tap(0.71)
    b.tap(0.71)
    _same_bed(a, b)


def test_copy_keeps_threads_and_last_settle(small_bed):
    a = small_bed.copy()
    assert isinstance(small_bed.last_settle, ga.SettleReport)  # attached by deposit
    assert a.last_settle is small_bed.last_settle
    a.threads = 2
    b = a.copy()
    assert b.threads == 2 and b.last_settle is small_bed.last_settle
    # not state: a State does not carry them
    c = Simulation.from_state(a.state())
    assert c.threads == 1 and c.last_settle is None


def _bad(d: dict, key: str, value) -> dict:
    d = dict(d, settings=dict(d["settings"]))
    if value is KeyError:
        del d[key]
    elif key in d["settings"]:
        d["settings"][key] = value
    else:
        d[key] = value(d[key]) if callable(value) else value
    return d


@pytest.mark.parametrize("key, value, match", [
    ("positions", lambda v: v[:-1], r"State\.positions must have shape \(N, 2\) = \(100, 2\), "
                                    r"got \(99, 2\)"),
    ("wall_zeta", lambda v: v[:, :2], r"State\.wall_zeta must have shape \(N, W\) = \(\d+, 3\)"),
    ("istate", lambda v: v[:6], r"State\.istate must have shape \(7,\), got \(6,\)"),
    ("pair_zeta", lambda v: v[:-1], r"State\.pair_zeta must have shape \(M,\) = "),
    ("pair_since", lambda v: v.astype(float), r"State\.pair_since must be an array of int64"),
    ("omega", lambda v: v.astype(complex), r"State\.omega must be an array of float64"),
    ("left", lambda v: np.where(np.arange(len(v)) == 3, 100, v),
     r"State\.left\[3\] = 100 is neither a disk \(0\.\.99\) nor -1 or -2"),
    ("pair_j", lambda v: np.where(np.arange(len(v)) == 0, 0, v),
     r"State\.pair_i, pair_j: contact 0 is \(0, 0\)"),
    ("dt", 0.0, r"State\.dt must be finite and > 0"),
    ("settle_window", 2.5, r"State\.settle_window must be an integer >= 1"),
    ("track_supports", "yes", r"State\.track_supports must be a bool"),
    ("wall_since", KeyError, r"state lacks the fields \['wall_since'\]"),
])
def test_a_bad_field_is_named(small_bed, key, value, match):
    d = _bad(small_bed.state_dict(), key, value)
    with pytest.raises(ValueError, match=match):
        Simulation.from_state(d)


def test_a_bad_state_file_names_the_file_and_the_field(small_bed, tmp_path):
    # the writers store what they are given; the readers check it as a State
    p = A.write_state(tmp_path / "bad.npz",
                      _bad(small_bed.state_dict(), "velocities", lambda v: v[:, :1]))
    with pytest.raises(A.ArchiveError, match=r"bad\.npz: not a valid granarch state: "
                                             r"State\.velocities must have shape"):
        A.read_state(p)
    st = _bad(small_bed.state_dict(), "pair_since", KeyError)
    A.create_archive(tmp_path / "bad.h5", RunConfig(), [], small_bed.radii, {}, st,
                     version="test")
    with pytest.raises(A.ArchiveError, match=r"bad\.h5: checkpoint: not a valid granarch "
                                             r"state: state lacks the fields \['pair_since'\]"):
        A.load_checkpoint(tmp_path / "bad.h5")


def test_renumbered_keeps_the_physics(small_bed):
    a = small_bed.copy()
    order = np.random.default_rng(2).permutation(a.n)
    inv = np.argsort(order)
    r = a.renumbered(order)
    assert r.threads == a.threads
    # disk k of r is disk order[k] of a, with its supports and contacts renumbered
    assert np.array_equal(r.positions, a.positions[order])
    for x, y in ((a.left, r.left), (a.right, r.right)):
        assert np.array_equal(y, np.where(x[order] >= 0, inv[np.maximum(x[order], 0)],
                                          x[order]))
    assert np.array_equal(r.unsupported(), np.sort(inv[a.unsupported()]))
    assert np.array_equal(r.last_settle.unsupported, np.sort(inv[a.last_settle.unsupported]))
    assert r.last_settle.steps == a.last_settle.steps
    # numbered back: the same state bit for bit, contact history included
    _same_state(r.state().renumbered(inv), a.state(), pair_order=False)
    _same_state(a.state().renumbered(order), r.state(), pair_order=False)
    # the same motion up to the order of the floating-point sums (the bed without its
    # static-friction springs moves 1e-3 d in these 2000 steps, 0.04 d in the lift)
    a.run(2000)
    r.run(2000)
    assert np.abs(r.positions - a.positions[order]).max() < 1e-12
    assert np.abs(r.velocities - a.velocities[order]).max() < 1e-12
    a.lift(1.0)
    r.lift(1.0)
    assert np.abs(r.positions - a.positions[order]).max() < 1e-6
    assert np.array_equal(r.left, np.where(a.left[order] >= 0,
                                           inv[np.maximum(a.left[order], 0)], a.left[order]))


def test_a_box_with_an_outlet_has_four_wall_history_columns():
    """The base's right segment keeps its own history: W = 4 with an outlet, and a state
    of such a box with three columns is refused, naming the field."""
    box = ga.Box(width=6.0, outlet_width=2.0)
    sim = ga.Simulation.from_arrays([[1.0, 0.5], [5.0, 0.5]], box=box)
    st = sim.state()
    assert st.wall_zeta.shape == (2, 4) and st.wall_since.shape == (2, 4)
    assert ga.Simulation.from_state(st).state().to_dict().keys() == st.to_dict().keys()
    with pytest.raises(ValueError, match=r"State\.wall_zeta must have shape \(N, W\) = \(2, 4\)"):
        dataclasses.replace(st, wall_zeta=st.wall_zeta[:, :3])
