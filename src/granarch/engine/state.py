"""The :class:`State`: everything a :class:`~granarch.engine.simulation.Simulation` needs to
continue bit for bit, as one typed object.

The checkpoints of the run archive, the ``.npz`` state files, :meth:`Simulation.copy
<granarch.engine.simulation.Simulation.copy>`, :meth:`Simulation.renumbered
<granarch.engine.simulation.Simulation.renumbered>` and the benchmarks all go through it;
:meth:`State.to_dict` / :meth:`State.from_dict` give the string-keyed form of files and
pickles (the keys of :meth:`Simulation.state_dict
<granarch.engine.simulation.Simulation.state_dict>`).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .params import Box, ContactParams

__all__ = ["DICT_FIELDS", "State", "as_state"]

#: keys of :meth:`State.to_dict` whose values are dicts (JSON text in files)
DICT_FIELDS = ("settings", "box", "params")
#: the scalar settings, grouped under ``"settings"`` by :meth:`State.to_dict`
SETTINGS = ("dt", "gravity", "skin", "adaptive_skin", "track_supports", "settle_window",
            "air_speed")
#: array fields: (shape, "f" float64 or "i" int64); N disks, M contacts
ARRAYS = {
    "positions": (("N", 2), "f"), "velocities": (("N", 2), "f"), "omega": (("N",), "f"),
    "radii": (("N",), "f"), "masses": (("N",), "f"), "force": (("N", 2), "f"),
    "torque": (("N",), "f"), "pair_i": (("M",), "i"), "pair_j": (("M",), "i"),
    "pair_zeta": (("M",), "f"), "pair_since": (("M",), "i"), "wall_zeta": (("N", "W"), "f"),
    "wall_since": (("N", "W"), "i"), "left": (("N",), "i"), "right": (("N",), "i"),
    "istate": ((7,), "i"),
}
#: array fields with one row per disk (permuted by :meth:`State.renumbered`)
PER_DISK = tuple(k for k, (shape, _) in ARRAYS.items() if shape[0] == "N")


@dataclass(frozen=True, eq=False)
class State:
    """The full state of a :class:`~granarch.engine.simulation.Simulation`: enough to
    continue bit-identically. Reduced units: lengths [d], masses [m], time [sqrt(d/g)].

    Construction validates and converts: every array field becomes a C-contiguous array of
    its dtype (no copy when it already is one; see :meth:`copy`), and a wrong shape, dtype,
    index or setting raises a :class:`ValueError` naming the field.

    Attributes
    ----------
    positions : (N, 2) float64
        Disk centres [d].
    velocities : (N, 2) float64
        Velocities [sqrt(g d)].
    omega : (N,) float64
        Spins [sqrt(g/d)], counter-clockwise positive.
    radii : (N,) float64
        Radii [d].
    masses : (N,) float64
        Masses [m].
    force : (N, 2) float64
        Contact forces on each disk at this state [m g] (gravity excluded).
    torque : (N,) float64
        Contact torques [m g d].
    pair_i, pair_j : (M,) int64
        The M disk-disk contacts, ``0 <= pair_i < pair_j < N``.
    pair_zeta : (M,) float64
        Shear displacement of each contact [d].
    pair_since : (M,) int64
        Step at which each contact began [steps].
    wall_zeta : (N, W) float64
        Shear displacement of each disk on the base, left and right wall [d] (0 without
        contact); W = 3, or 4 with an outlet (the base's right segment, ``Box.wall_slots``).
    wall_since : (N, W) int64
        Step at which each wall contact began [steps]; -1 without contact.
    left, right : (N,) int64
        Supporting contacts (the paper's nL, nR): disk index, -1 wall or base, -2 undefined.
    istate : (7,) int64
        Counters of the time loop: step count [steps], consecutive steps with unchanged
        supports [steps], Verlet rebuilds, then error code, error disk and error step (0 0 0
        outside a failed call) and the disks that changed supports in the last step.
    box : Box
        The container.
    params : ContactParams
        The contact law.
    dt : float
        Time step [sqrt(d/g)], > 0.
    gravity : float
        Gravitational acceleration [g], >= 0.
    skin : float
        Largest Verlet-list skin [d], > 0.
    adaptive_skin : bool
        Skin chosen from the fastest disk at each rebuild.
    track_supports : bool
        Support protocol run after every step.
    settle_window : int
        Steps with unchanged supports that define rest, >= 1.
    air_speed : float
        [sqrt(g d)] Speed above which a disk without supports keeps the rest clock at 0.
    """

    positions: np.ndarray
    velocities: np.ndarray
    omega: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    pair_zeta: np.ndarray
    pair_since: np.ndarray
    wall_zeta: np.ndarray
    wall_since: np.ndarray
    left: np.ndarray
    right: np.ndarray
    istate: np.ndarray
    box: Box
    params: ContactParams
    dt: float
    gravity: float
    skin: float
    adaptive_skin: bool
    track_supports: bool
    settle_window: int
    air_speed: float

    def __post_init__(self) -> None:
        def set_(k, v):  # frozen: the converted values replace the given ones
            object.__setattr__(self, k, v)

        arr = {k: _array(k, getattr(self, k), kind) for k, (_, kind) in ARRAYS.items()}
        n = len(arr["radii"]) if arr["radii"].ndim == 1 else -1
        if n < 1:
            raise ValueError(f"State.radii must have shape (N,) with N >= 1, got "
                             f"{arr['radii'].shape}")
        m = len(arr["pair_i"]) if arr["pair_i"].ndim == 1 else -1
        # W wall-history columns: base, left, right (and the base's right segment with an
        # outlet, Box.wall_slots)
        w = self.box.wall_slots if isinstance(self.box, Box) else 3
        for k, (shape, _) in ARRAYS.items():
            want = _dims(shape, n, m, w)
            if arr[k].shape != want:
                raise ValueError(f"State.{k} must have shape {_shape(shape, n, m, w)}, got "
                                 f"{arr[k].shape}")
        # indices the compiled loop follows without bounds checks
        i, j = arr["pair_i"], arr["pair_j"]
        if m and not (i.min() >= 0 and j.max() < n and np.all(i < j)):
            k = int(np.flatnonzero((i < 0) | (j >= n) | (i >= j))[0])
            raise ValueError(f"State.pair_i, pair_j: contact {k} is ({int(i[k])}, "
                             f"{int(j[k])}), need 0 <= pair_i < pair_j < {n}")
        for k in ("left", "right"):
            bad = np.flatnonzero((arr[k] < -2) | (arr[k] >= n))
            if bad.size:
                raise ValueError(f"State.{k}[{int(bad[0])}] = {int(arr[k][bad[0]])} is "
                                 f"neither a disk (0..{n - 1}) nor -1 or -2")
        for k, v in arr.items():
            set_(k, v)
        if not isinstance(self.box, Box):
            raise ValueError(f"State.box must be a Box, got {type(self.box).__name__}")
        if not isinstance(self.params, ContactParams):
            raise ValueError(f"State.params must be a ContactParams, got "
                             f"{type(self.params).__name__}")
        for k in ("dt", "gravity", "skin", "air_speed"):
            set_(k, real_number(f"State.{k}", getattr(self, k), positive=k in ("dt", "skin"),
                                not_a_number=ValueError))
        for k in ("adaptive_skin", "track_supports"):
            v = getattr(self, k)
            if not isinstance(v, bool | np.bool_):
                raise ValueError(f"State.{k} must be a bool, got {v!r}")
            set_(k, bool(v))
        w = self.settle_window
        if isinstance(w, bool | np.bool_) or not isinstance(w, int | np.integer) or w < 1:
            raise ValueError(f"State.settle_window must be an integer >= 1, got {w!r}")
        set_("settle_window", int(w))

    @property
    def n(self) -> int:
        """Number of disks."""
        return len(self.radii)

    # ------------------------------------------------------------------ dict form
    def to_dict(self) -> dict:
        """The string-keyed form of the archive checkpoints, ``.npz`` files and pickles:
        the array fields under their names, then ``settings`` (the scalar fields), ``box``
        and ``params`` as dicts. The arrays are those of this State (not copies)."""
        d: dict = {k: getattr(self, k) for k in ARRAYS}
        d["settings"] = {k: getattr(self, k) for k in SETTINGS}
        d["box"] = self.box.to_dict()
        d["params"] = self.params.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> State:
        """The State of a :meth:`to_dict` dict (or of an older one: ``adaptive_skin``,
        absent before it existed, is True).

        Raises
        ------
        ValueError
            A key is missing, or a field is wrong (the message names it).
        """
        missing = [k for k in (*ARRAYS, *DICT_FIELDS) if k not in d]
        if missing:
            raise ValueError(f"state lacks the fields {missing}")
        s = dict(d["settings"])
        s.setdefault("adaptive_skin", True)
        missing = [k for k in SETTINGS if k not in s]
        if missing:
            raise ValueError(f"state settings lack {missing}")
        try:
            box, params = Box(**d["box"]), ContactParams(**d["params"])
        except (TypeError, ValueError) as exc:
            raise ValueError(f"state box or params: {exc}") from exc
        return cls(**{k: d[k] for k in ARRAYS}, box=box, params=params,
                   **{k: s[k] for k in SETTINGS})

    # ------------------------------------------------------------------ derived states
    def copy(self) -> State:
        """A State with copies of every array (box and params are immutable)."""
        return dataclasses.replace(self, **{k: getattr(self, k).copy() for k in ARRAYS})

    def renumbered(self, order) -> State:
        """The same state with its disks renumbered: disk ``k`` of the result is disk
        ``order[k]`` of this one (supports and contacts follow their disks).

        Parameters
        ----------
        order : (N,) int array
            A permutation of ``0..N-1``.
        """
        n = self.n
        order = np.asarray(order, np.int64)
        if order.shape != (n,) or not np.array_equal(np.sort(order), np.arange(n)):
            raise ValueError(f"order must be a permutation of 0..{n - 1}")
        inv = np.empty_like(order)
        inv[order] = np.arange(n)
        new = {k: getattr(self, k)[order] for k in PER_DISK}
        for k in ("left", "right"):  # disk numbers renumbered, -1 and -2 kept
            new[k] = np.where(new[k] >= 0, inv[np.maximum(new[k], 0)], new[k])
        i, j = inv[self.pair_i], inv[self.pair_j]
        new["pair_i"], new["pair_j"] = np.minimum(i, j), np.maximum(i, j)
        return dataclasses.replace(self, **new)


def as_state(state: State | Mapping) -> State:
    """``state`` itself, or the State of its dict form (:meth:`State.from_dict`)."""
    return state if isinstance(state, State) else State.from_dict(state)


def _array(name: str, v, kind: str) -> np.ndarray:
    """``v`` as a C-contiguous float64 (``kind`` "f") or int64 ("i") array: a safe cast
    (integers to floats too), not floats to integers."""
    a = np.asarray(v)
    want = np.float64 if kind == "f" else np.int64
    ok = a.dtype.kind in ("fiu" if kind == "f" else "iu") and np.can_cast(a.dtype, want)
    if not ok:
        what = "float64" if kind == "f" else "int64"
        raise ValueError(f"State.{name} must be an array of {what} (or a type that casts "
                         f"to it without loss), got dtype {a.dtype}")
    return np.ascontiguousarray(a, dtype=want)


def _dims(shape: tuple, n: int, m: int, w: int) -> tuple:
    """A symbolic shape made concrete: N disks, M contacts, W wall-history columns."""
    return tuple({"N": n, "M": m, "W": w}.get(d, d) if isinstance(d, str) else d
                 for d in shape)


def _shape(shape: tuple, n: int, m: int, w: int = 3) -> str:
    """A shape with its symbols, e.g. ``(N, 2) = (48, 2)`` (``M`` unknown: ``m < 0``)."""
    sym = "(" + ", ".join(map(str, shape)) + ("," if len(shape) == 1 else "") + ")"
    val = _dims(shape, n, m, w)
    return sym if sym == str(val) or min(val) < 0 else f"{sym} = {val}"


def real_number(name: str, value, *, positive: bool = False,
                not_a_number: type[Exception] = TypeError) -> float:
    """A finite number >= 0 (> 0 with ``positive``); errors name ``name``
    (``not_a_number`` is raised for a value that is not a real number)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise not_a_number(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        raise ValueError(f"{name} must be finite and {'> 0' if positive else '>= 0'}, "
                         f"got {value!r}")
    return v
