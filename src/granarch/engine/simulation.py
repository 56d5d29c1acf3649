"""The :class:`Simulation`: validated state around the compiled time loop.

The Python layer validates and documents; :mod:`granarch.engine.kernel` does the work in
chunks of many steps.
"""

from __future__ import annotations

import functools
import math
import numbers
import time as _time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numba
import numpy as np

from . import kernel
from .geometry import coincident_centres, overlapping_pairs, wall_contacts, wall_overlaps
from .interrupt import deferred_sigint
from .neighbours import VerletList
from .params import (
    RUN_OVERLAP_BOUND,
    VIBRATION_STEPS,
    Box,
    ContactParams,
    ParameterError,
    time_step_problem,
    wall_speed_problem,
)
from .runparams import (
    ISTATE_SIZE,
    S_CHANGED,
    S_ERROR,
    S_ERROR_DISK,
    S_ERROR_STEP,
    S_REBUILDS,
    S_STEP,
    S_STILL,
    TAP_LAWS,
    TAP_W,
    RunParams,
    run_params,
)
from .state import SETTINGS, State, as_state
from .state import real_number as _real


class SimulationError(RuntimeError):
    """A run that cannot go on: non-finite values, a disk that left the box, ..."""


class NotSettledError(SimulationError):
    """``settle`` reached ``max_time`` with supports still changing."""


def _count(name: str, value, *, lo: int = 0) -> int:
    """An integer argument >= ``lo`` (Python or NumPy integer; 3.0 but not 1.5 or True)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if not isinstance(value, numbers.Integral):
        if not (math.isfinite(value) and float(value).is_integer()):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < lo:
        raise ValueError(f"{name} must be >= {lo}, got {value!r}")
    return v


def _copy_state(v):
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, tuple) and v and all(isinstance(a, np.ndarray) for a in v):
        return type(v)(*(a.copy() for a in v)) if hasattr(v, "_fields") else tuple(
            a.copy() for a in v)
    return v


def _all_or_nothing(method):
    """A stepping call either completes or leaves the Simulation as it was before it.

    On any exception (a :class:`SimulationError`, Ctrl-C, ...) the state saved at the start
    of the outermost such call is put back; a :class:`SimulationError`'s message says so.
    """
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if getattr(self, "_in_call", False):
            return method(self, *args, **kwargs)
        saved = {k: _copy_state(v) for k, v in vars(self).items() if k.startswith("_")}
        self._in_call = True
        try:
            return method(self, *args, **kwargs)
        except BaseException as exc:
            vars(self).update(saved)
            if isinstance(exc, SimulationError) and exc.args:
                exc.args = (f"{exc.args[0]}; the Simulation is back at its state before "
                            f"this call (step {self.step_count}) and can be used again",
                            *exc.args[1:])
            raise
        finally:
            self._in_call = False
    return wrapper


@dataclass(frozen=True)
class SettleReport:
    """What a call to :meth:`Simulation.settle` did.

    Attributes
    ----------
    steps : int
        Steps run.
    sim_time : float
        Simulated time [sqrt(d/g)].
    wall_seconds : float
        Wall-clock time [s].
    unsupported : numpy.ndarray
        Disks that do not have two supports at the end.
    """

    steps: int
    sim_time: float
    wall_seconds: float
    unsupported: np.ndarray

    def __repr__(self) -> str:
        u = np.asarray(self.unsupported)
        few = ", ".join(str(int(i)) for i in u[:5]) + (", ..." if u.size > 5 else "")
        return (f"SettleReport(steps={self.steps}, sim_time={self.sim_time:.4g} sqrt(d/g), "
                f"wall_seconds={self.wall_seconds:.3g}, unsupported={u.size} disks"
                + (f" [{few}]" if u.size else "") + ")")


@dataclass(frozen=True)
class TapReport:
    """One tap: the lift (half a sine period) and the settling after it."""

    gamma: float
    amplitude: float
    lift_steps: int
    settle: SettleReport

    @property
    def steps(self) -> int:
        return self.lift_steps + self.settle.steps

    def __repr__(self) -> str:
        return (f"TapReport(gamma={self.gamma:g} g, amplitude={self.amplitude:.4g} d, "
                f"lift_steps={self.lift_steps}, settle={self.settle!r})")


def _as_array(name: str, a, shape: tuple, dtype=np.float64) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1))[0])
        raise ValueError(f"{name} has a non-finite value at disk {bad}")
    return np.ascontiguousarray(arr)


class Simulation:
    """A 2D bed of frictional soft disks in a box with a flat base and side walls.

    Build one with :meth:`from_arrays` (or :func:`granarch.random_initial`,
    :func:`granarch.deposit`). Units: lengths [d], masses [m], time [sqrt(d/g)].

    The stepping calls (:meth:`run`, :meth:`settle`, :meth:`lift`, :meth:`tap`) either
    complete or leave the Simulation exactly as it was before the call: after a
    :class:`SimulationError` (a disk that left the box, a blow-up, no rest within
    ``max_time``) or a Ctrl-C it can be used again. Ctrl-C is answered between two chunks of
    the compiled loop.

    A Simulation holds three kinds of things:

    - its **state** (a :class:`State`: :meth:`state`, :meth:`from_state`): the disks, their
      contact history, supports and counters, the box, the contact law and the settings
      below from ``dt`` to ``air_speed``. It is what checkpoints and state files store.
    - **run settings** that are not state: ``threads``.
    - the **last report** attached to it: ``last_settle``.

    Besides, it keeps a Verlet list with its reference positions (rebuilt on restore, kept
    by :meth:`copy`) and scratch arrays (inverse masses, force buffers).

    Attributes
    ----------
    positions, velocities : (N, 2) float arrays
        Centres [d] and velocities [sqrt(g d)] (views of the live state, as are the arrays
        below).
    omega : (N,) float array
        Spins [sqrt(g/d)], counter-clockwise positive.
    radii, masses : (N,) float arrays
        Radii [d] and masses [m].
    forces : (N, 2) float array
        Contact forces [m g] at the current state (gravity excluded); ``torques`` (N,)
        [m g d].
    left, right : (N,) int64 arrays
        Supporting contacts (the paper's nL, nR): disk index, -1 wall or base, -2 undefined.
    step_count, stable_steps, rebuilds : int
        Steps run, consecutive steps with unchanged supports, Verlet rebuilds (read-only);
        ``time`` = ``step_count * dt`` [sqrt(d/g)].
    box : Box
        The container.
    params : ContactParams
        The contact law.
    dt, gravity, skin, adaptive_skin, track_supports, settle_window, air_speed
        The settings of :meth:`from_arrays`: time step [sqrt(d/g)], gravity [g], largest
        Verlet skin [d], skin from the fastest disk, support tracking, steps that define
        rest, speed [sqrt(g d)] of a disk in flight.
    threads : int
        Threads of the force loop (default 1). Worth it from about 10^4 disks. A run is
        deterministic for a given thread count; different counts differ in the last bits
        (the order of floating-point sums). Not state: :meth:`from_state` sets 1,
        :meth:`copy` and :meth:`renumbered` keep it.
    last_settle : SettleReport or None
        The settling that made this bed, attached by :func:`granarch.deposit` (None
        otherwise; :meth:`settle` returns its report and does not set it). Kept by
        :meth:`copy` and :meth:`renumbered`, None after :meth:`from_state`.
    """

    def __init__(self) -> None:  # use from_arrays / from_state
        raise TypeError("use Simulation.from_arrays(...) or Simulation.from_state(...)")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        positions,
        velocities=None,
        radii=None,
        omega=None,
        *,
        box: Box | None = None,
        params: ContactParams | None = None,
        dt: float = 1.0e-4,
        gravity: float = 1.0,
        masses=None,
        skin: float = 0.3,
        adaptive_skin: bool = True,
        track_supports: bool = True,
        settle_window: int = 10_000,
        air_speed: float = 0.1,
        overlap_tol: float = 1.0e-2,
    ) -> Simulation:
        """Build a simulation from arrays, validating everything.

        Parameters
        ----------
        positions : (N, 2) array_like
            Disk centres [d].
        velocities : (N, 2) array_like, optional
            [sqrt(g d)]; zero by default.
        radii : (N,) array_like or float, optional
            [d]; 0.5 (monodisperse, diameter 1) by default.
        omega : (N,) array_like, optional
            Spins [sqrt(g/d)]; zero by default.
        box : Box, optional
            Container; the paper's by default.
        params : ContactParams, optional
            Contact law; the paper's by default.
        dt : float
            Time step [sqrt(d/g)]. Paper: 1e-4. Checked against ``params`` and the masses
            by :func:`!granarch.engine.params.time_step_problem`: at most 1/20 of the normal
            contact time of the smallest mass, both springs' explicit step well inside its
            stability limit, and ``m g / k_n`` at most 0.05 d (docs/engine.md,
            "Stability").
        gravity : float
            Gravitational acceleration [g] (1 in reduced units; 0 switches it off).
        masses : (N,) array_like, optional
            [m]; by default proportional to the disk area, ``(2 r)^2`` (1 for d = 1).
            Moments of inertia are those of disks, ``m r^2 / 2``.
        skin : float
            Verlet-list skin [d] (the largest, with ``adaptive_skin``).
        adaptive_skin : bool
            At each rebuild choose the skin from the fastest disk's speed ``v`` [sqrt(g d)]:
            ``0.07 sqrt(v)`` between 0.01 and ``skin``. A settled bed then lists few pairs
            that do not touch (the gain: ``docs/performance.md``), a bed in motion rebuilds
            rarely.
            Exact either way: the list is rebuilt before a disk moves half its skin.
        track_supports : bool
            Run the support protocol of Sec. III after every step (needed by ``settle``).
        settle_window : int
            Steps with unchanged supports that define rest. Paper: 10^4.
        air_speed : float
            [sqrt(g d)] A disk with no support at all that moves faster than this keeps the
            settling clock at zero (a bed in flight is not at rest).
        overlap_tol : float
            Largest overlap [d] of two initial disks (or a disk and a wall) accepted.
        """
        box = Box() if box is None else box
        params = ContactParams() if params is None else params
        if not isinstance(box, Box):
            raise TypeError(f"box must be a granarch.Box, got {type(box).__name__}")
        if not isinstance(params, ContactParams):
            raise TypeError(f"params must be a granarch.ContactParams, got {type(params).__name__}")
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] < 1:
            raise ValueError(f"positions must have shape (N, 2) with N >= 1, got {pos.shape}")
        n = pos.shape[0]
        pos = _as_array("positions", pos, (n, 2))
        vel = (np.zeros((n, 2)) if velocities is None
               else _as_array("velocities", velocities, (n, 2)))
        if radii is None:
            rad = np.full(n, 0.5)
        elif np.ndim(radii) == 0:
            rad = _as_array("radii", np.full(n, float(radii)), (n,))
        else:
            rad = _as_array("radii", radii, (n,))
        if np.any(rad <= 0):
            raise ValueError(f"radii must be > 0 (disk {int(np.flatnonzero(rad <= 0)[0])})")
        om = np.zeros(n) if omega is None else _as_array("omega", omega, (n,))
        mass = 4.0 * rad**2 if masses is None else _as_array("masses", masses, (n,))
        if np.any(mass <= 0):
            raise ValueError(f"masses must be > 0 (disk {int(np.flatnonzero(mass <= 0)[0])})")
        gravity, air_speed, overlap_tol = (_real(k, v) for k, v in (
            ("gravity", gravity), ("air_speed", air_speed), ("overlap_tol", overlap_tol)))
        dt, skin = _real("dt", dt, positive=True), _real("skin", skin, positive=True)
        settle_window = _count("settle_window", settle_window, lo=1)
        bad = time_step_problem(params, dt, mass_min=float(mass.min()),
                                mass_max=float(mass.max()), gravity=gravity)
        if bad is not None:
            raise ParameterError("", bad[0], bad[1].removeprefix(bad[0]).lstrip())
        _check_overlaps(pos, rad, overlap_tol)
        _check_inside(pos, rad, box, overlap_tol)

        self = object.__new__(cls)
        self.box = box
        self.params = params
        self.dt = float(dt)
        self.gravity = float(gravity)
        self.skin = float(skin)
        self.adaptive_skin = bool(adaptive_skin)
        self.track_supports = bool(track_supports)
        self.settle_window = int(settle_window)
        self.air_speed = float(air_speed)
        self.threads = 1
        self.last_settle = None
        self._in_call = False
        self._pos, self._vel, self._omega, self._radius, self._mass = pos, vel, om, rad, mass
        self._alloc()
        self._first_forces()
        return self

    def _alloc(self) -> None:
        n = len(self._radius)
        self._inv_mass = 1.0 / self._mass
        self._inv_inertia = 1.0 / (0.5 * self._mass * self._radius**2)
        self._force = np.zeros((n, 2))
        self._torque = np.zeros(n)
        self._ref = self._pos.copy()
        self._wall_zeta = np.zeros((n, self.box.wall_slots))
        self._wall_since = np.full((n, self.box.wall_slots), -1, np.int64)
        self._left = np.full(n, -2, np.int64)
        self._right = np.full(n, -2, np.int64)
        self._istate = np.zeros(ISTATE_SIZE, np.int64)
        i0, i32 = np.zeros(0, np.int64), np.zeros(0, np.int32)
        self._nb = VerletList(np.zeros(n + 1, np.int64), i0, np.zeros(0), i0,
                              np.zeros(n + 1, np.int32), i32, i32)  # no pairs yet
        self._fstate = np.array([self.skin])
        self._rebuild()

    def _rebuild(self) -> None:
        """A new Verlet list at the current positions (the pair history carried over)."""
        with deferred_sigint():
            self._nb = kernel.rebuild_list(self._pos, self._vel, self._radius, self._ref,
                                      VerletList(*self._nb), self._istate, self._fstate,
                                      self.skin, self.adaptive_skin)

    def _run_params(self, track: bool, stop: bool, amp: float = 0.0, tap0: int = -1,
                    tap1: int = -2, rebuild: bool = False, law: str = "sine",
                    wall_w: float = TAP_W) -> RunParams:
        p, b = self.params, self.box
        return run_params(dt=self.dt, g=self.gravity, kn=p.kn, gn=p.gamma_n, ks=p.ks,
                          gs=p.gamma_s, mu=p.mu, width=b.width, base_y=b.base_y,
                          ceiling=b.ceiling, skin=self.skin, amp=amp, wall_w=wall_w,
                          air_speed=self.air_speed, has_base=b.has_base, has_left=b.has_left,
                          has_right=b.has_right, track=track, stop=stop, rebuild=rebuild,
                          adapt=self.adaptive_skin, window=self.settle_window, tap0=tap0,
                          tap1=tap1, threads=self.threads, law=law,
                          has_outlet=b.has_outlet, out_a=b.outlet_edges[0],
                          out_b=b.outlet_edges[1])

    def _first_forces(self) -> None:
        # dt_hist = 0: evaluating forces of a new state must not integrate shear history
        with deferred_sigint():
            self._first_forces_kernel()

    def _first_forces_kernel(self) -> None:
        kernel.compute_forces(self._pos, self._vel, self._omega, self._force, self._torque,
                         self._radius, *self._nb[:4], self._wall_zeta, self._wall_since,
                         self._istate[S_STEP], 0.0, self._run_params(self.track_supports, False),
                         self.box.base_y, 0.0)

    # ------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        """Number of disks."""
        return len(self._radius)

    @property
    def positions(self) -> np.ndarray:
        return self._pos

    @property
    def velocities(self) -> np.ndarray:
        return self._vel

    @property
    def omega(self) -> np.ndarray:
        return self._omega

    @property
    def radii(self) -> np.ndarray:
        return self._radius

    @property
    def masses(self) -> np.ndarray:
        return self._mass

    @property
    def left(self) -> np.ndarray:
        return self._left

    @property
    def right(self) -> np.ndarray:
        return self._right

    @property
    def forces(self) -> np.ndarray:
        """Contact forces [mg] on each disk at the current state (gravity excluded)."""
        return self._force

    @property
    def torques(self) -> np.ndarray:
        return self._torque

    @property
    def step_count(self) -> int:
        return int(self._istate[S_STEP])

    @property
    def time(self) -> float:
        """Simulated time [sqrt(d/g)]."""
        return self._istate[S_STEP] * self.dt

    @property
    def stable_steps(self) -> int:
        """Consecutive steps (so far) with unchanged supports."""
        return int(self._istate[S_STILL])

    @property
    def list_skin(self) -> float:
        """Skin [d] of the Verlet list in use (``skin``, or less with ``adaptive_skin``)."""
        return float(self._fstate[0])

    @property
    def rebuilds(self) -> int:
        return int(self._istate[S_REBUILDS])

    def unsupported(self) -> np.ndarray:
        """Disks that do not have two supports."""
        return np.flatnonzero((self._left == -2) | (self._right == -2))

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy [m g d]."""
        inertia = 0.5 * self._mass * self._radius**2
        return float(0.5 * (self._mass * (self._vel**2).sum(1)).sum()
                     + 0.5 * (inertia * self._omega**2).sum())

    def contacts(self) -> dict:
        """Current contacts.

        Returns
        -------
        dict
            ``i, j`` (M,) disk pairs with ``i < j`` in contact, ``overlap`` (M,) [d],
            ``zeta`` (M,) shear displacement [d], ``since`` (M,) step at which each contact
            began; ``wall_disk`` (K,) and ``wall`` (K,) disks touching a wall (0 base, 1 left,
            2 right; with an outlet 0 is the base's left segment and 3 its right one) with
            ``wall_overlap`` [d].
        """
        start, nbr, zeta, t0 = self._nb[:4]
        rows = np.repeat(np.arange(self.n), np.diff(start))
        d = np.linalg.norm(self._pos[rows] - self._pos[nbr], axis=1)
        ov = self._radius[rows] + self._radius[nbr] - d
        m = ov > 0
        wd, wk = np.nonzero(self._wall_since >= 0)
        wov = wall_overlaps(self._pos[wd], self._radius[wd], self.box)[np.arange(len(wd)), wk]
        return {"i": rows[m], "j": nbr[m], "overlap": ov[m], "zeta": zeta[m], "since": t0[m],
                "wall_disk": wd, "wall": wk, "wall_overlap": wov}

    # ------------------------------------------------------------------ running
    def _kernel(self, nsteps: int, *, track: bool, stop: bool, amp: float = 0.0,
                tap0: int = -1, tap1: int = -2, rebuild: bool = False,
                law: str = "sine", wall_w: float = TAP_W) -> int:
        t = self.threads
        if not isinstance(t, numbers.Integral) or isinstance(t, bool) or t < 1:
            raise ValueError(f"threads must be an integer >= 1, got {t!r}")
        if t > 1:
            numba.set_num_threads(min(int(t), numba.config.NUMBA_NUM_THREADS))
        p = self._run_params(track, stop, amp, tap0, tap1, rebuild, law, wall_w)
        # Ctrl-C waits for the chunk to end: raised inside the compiled call it would come
        # out as a SystemError with the arrays half updated
        with deferred_sigint():
            self._nb, done = kernel.run_steps(
                self._pos, self._vel, self._omega, self._force, self._torque, self._radius,
                self._inv_mass, self._inv_inertia, self._ref, VerletList(*self._nb),
                self._wall_zeta, self._wall_since, self._left, self._right, self._istate,
                self._fstate, p, int(nsteps))
        self._raise_on_error(p)
        # with the walls moving (a tap, a vibration) the base may sit below its rest height:
        # only the disk pairs can be judged from positions alone
        self._watch_overlaps(walls=amp == 0.0)
        return int(done)

    def _watch_overlaps(self, walls: bool = True) -> None:
        """Stop with a :class:`SimulationError` when two disks, or a disk and a wall at rest,
        overlap by more than :data:`~granarch.engine.params.RUN_OVERLAP_BOUND` at the end of a
        chunk: a contact law too soft for the load (``kn``) or a step too large (``dt``).

        From positions, between two calls of the compiled loop: every touching pair is in
        the Verlet list, so its rows are the candidates; the walls at rest through
        :func:`~granarch.engine.geometry.wall_contacts`, only when ``walls`` (False while
        the walls move: a vibrated base goes below its rest height).
        """
        bound = RUN_OVERLAP_BOUND
        start, nbr = self._nb[0], self._nb[1]
        worst = None
        if len(nbr):
            rows = np.repeat(np.arange(self.n), np.diff(start))
            d = self._pos[rows] - self._pos[nbr]
            ov = self._radius[rows] + self._radius[nbr] - np.hypot(d[:, 0], d[:, 1])
            k = int(np.argmax(ov))
            if ov[k] > bound:
                worst = (float(ov[k]), f"disks {int(rows[k])} and {int(nbr[k])}")
        if worst is None and walls:
            cols = ((0, 3), (1,), (2,))  # wall_overlaps' columns of each (3: outlet)
            for what, mask, col in zip(("the base", "the left wall", "the right wall"),
                                       wall_contacts(self._pos, self._radius, self.box, bound),
                                       cols, strict=True):
                if mask.any():
                    k = int(np.flatnonzero(mask)[0])
                    ov = wall_overlaps(self._pos[k:k + 1], self._radius[k:k + 1], self.box)[0]
                    worst = (float(max(ov[c] for c in col if c < len(ov))),
                             f"disk {k} and {what}")
                    break
        if worst is None:
            return
        ov, who = worst
        p, m = self.params, float(self._mass.max())
        step = self.step_count
        raise SimulationError(
            f"{who} overlap by {ov:.3g} d at step {step} (t = {step * self.dt:.6g}), more "
            f"than {bound:g} d: the contact law is too soft for the load or the step too "
            f"large (kn = {p.kn:g}, one disk's static overlap m g / kn = "
            f"{m * abs(self.gravity) / p.kn:.3g} d, dt = {self.dt:g}): raise kn or lower dt")

    def _raise_on_error(self, p: RunParams) -> None:
        code, disk, step = (int(self._istate[k]) for k in (S_ERROR, S_ERROR_DISK, S_ERROR_STEP))
        if code == kernel.ERR_NONE:
            return
        self._istate[S_ERROR] = kernel.ERR_NONE
        x, y = self._pos[disk]
        r = self._radius[disk]
        where = (f"at step {step} (t = {step * self.dt:.6g}), disk {disk} at "
                 f"({x:.6g}, {y:.6g}) with radius {r:.4g}")
        if code == kernel.ERR_NONFINITE:
            raise SimulationError(
                f"the simulation blew up {where}: non-finite position or spin "
                "(time step too large for the contact law, or bad input)")
        b = self.box
        # where base and walls were at that step (they move together during a lift)
        lift = kernel.wall_motion(step, p)[0]
        base = b.base_y + lift
        side = []
        if b.has_left:
            side.append("left wall x = 0")
        if b.has_right:
            side.append(f"right wall x = {b.width:g}")
        if b.has_base and y < base - r:
            what = "below the base"
        elif b.has_left and x < -r:
            what = "beyond the left wall"
        elif b.has_right and x > b.width + r:
            what = "beyond the right wall"
        else:
            what = "above the ceiling"
        walls = ", ".join([*([f"base y = {base:.6g}"] if b.has_base else []), *side,
                           f"ceiling y = {b.ceiling:g}"])
        raise SimulationError(f"a disk left the box {where}: {what} ({walls} at that step"
                              f"{f', the lift raising the base by {lift:.4g}' if lift else ''})")

    @_all_or_nothing
    def run(self, steps: int, *, chunk: int = 50_000,
            progress: Callable[[int], None] | None = None) -> None:
        """Advance ``steps`` time steps with the base and walls at rest.

        Parameters
        ----------
        steps : int
            Number of time steps (>= 0).
        chunk : int
            Steps per call of the compiled loop (>= 1); Ctrl-C is answered between chunks.
        progress : callable, optional
            Called with the steps done after each chunk.

        Raises
        ------
        SimulationError
            On a non-finite value or a disk leaving the box, naming the step and the disk;
            the Simulation is then back at its state before the call (as after Ctrl-C).
        """
        steps = _count("steps", steps)
        chunk = _count("chunk", chunk, lo=1)
        done = 0
        while done < steps:
            k = self._kernel(min(chunk, steps - done), track=self.track_supports, stop=False)
            done += k
            if progress is not None:
                progress(k)

    @_all_or_nothing
    def settle(self, max_time: float = 200.0, *, chunk: int = 20_000,
               progress: Callable[[int], None] | None = None) -> SettleReport:
        """Run until the supports have not changed for ``settle_window`` steps (the paper's
        rest criterion), with the base and walls at rest.

        Parameters
        ----------
        max_time : float
            Give up after this much simulated time [sqrt(d/g)] (> 0).
        chunk : int
            Steps per call of the compiled loop (>= 1).

        Raises
        ------
        NotSettledError
            ``max_time`` passed first; the message says how many disks still change
            supports and how many lack two supports. As after any error, the Simulation is
            back at its state before the call.
        """
        max_time = _real("max_time", max_time, positive=True)
        chunk = _count("chunk", chunk, lo=1)
        if not self.track_supports:
            raise SimulationError("settle needs support tracking (track_supports=True)")
        t_wall = _time.perf_counter()
        max_steps = int(round(max_time / self.dt))
        done = 0
        while self._istate[S_STILL] < self.settle_window and done < max_steps:
            k = self._kernel(min(chunk, max_steps - done), track=True, stop=True)
            done += k
            if progress is not None:
                progress(k)
        if self._istate[S_STILL] < self.settle_window:
            raise NotSettledError(
                f"not settled after t = {max_time:g}: {int(self._istate[S_CHANGED])} disks changed "
                f"supports in the last step, supports unchanged for only "
                f"{int(self._istate[S_STILL])} of {self.settle_window} steps, "
                f"{len(self.unsupported())} disks without two supports")
        return SettleReport(done, done * self.dt, _time.perf_counter() - t_wall,
                            self.unsupported())

    @_all_or_nothing
    def lift(self, gamma: float, *, law: str = "sine",
             progress: Callable[[int], None] | None = None) -> int:
        """Move base and walls up and back down with peak acceleration ``gamma`` [g].

        Parameters
        ----------
        gamma : float
            Γ = A w² [g], ``w = 2 sqrt(g/d)``.
        law : {"sine", "cosine"}
            ``"sine"`` (the paper's): half a sine period, ``y = A sin(w t)`` for
            ``0 <= t <= pi/w`` (the base starts with velocity ``A w``); ``"cosine"``:
            ``y = A (1 - cos(w t))`` for ``0 <= t <= 2 pi/w`` (starts and ends at rest).
        progress : callable, optional
            Called with the steps done.

        Returns
        -------
        int
            Steps run.
        """
        gamma = _real("gamma", gamma)
        if law not in TAP_LAWS:
            raise ValueError(f"law: unknown tap law {law!r}; allowed: {', '.join(TAP_LAWS)}")
        if (bad := wall_speed_problem("gamma", abs(gamma), 1.0 / TAP_W, self.dt)):
            raise ValueError(bad)
        amp = gamma / TAP_W**2
        period = math.pi if law == "sine" else 2.0 * math.pi
        nsteps = int(round(period / TAP_W / self.dt))
        tap0 = int(self._istate[S_STEP])
        # a rebuild at every tap makes a resumed run repeat the uninterrupted one bit for bit
        k = self._kernel(nsteps, track=self.track_supports, stop=False, amp=amp, tap0=tap0,
                         tap1=tap0 + nsteps, rebuild=True, law=law)
        if progress is not None:
            progress(k)
        return k

    @_all_or_nothing
    def tap(self, gamma: float, *, settle: bool = True, max_time: float = 200.0,
            law: str = "sine", progress: Callable[[int], None] | None = None) -> TapReport:
        """One tap of the paper's protocol: the lift at peak acceleration ``gamma`` [g]
        (:meth:`lift`; ``law="sine"`` is the paper's half sine), then (``settle=True``)
        settling to rest (:meth:`settle`, at most ``max_time`` [sqrt(d/g)]).

        Returns
        -------
        TapReport

        Raises
        ------
        SimulationError
            The tap failed (a disk left the box, the bed blew up, or it did not settle
            within ``max_time``); the Simulation is back at its state before the tap.
        """
        gamma = _real("gamma", gamma)
        max_time = _real("max_time", max_time, positive=True)
        t_wall = _time.perf_counter()
        lift_steps = self.lift(gamma, law=law, progress=progress)
        if settle and self.track_supports:
            self._istate[S_STILL] = 0  # the rest clock starts when the base is back at rest
            rep = self.settle(max_time, progress=progress)
        else:
            rep = SettleReport(0, 0.0, _time.perf_counter() - t_wall, self.unsupported())
        return TapReport(float(gamma), gamma / TAP_W**2, lift_steps, rep)

    @_all_or_nothing
    def vibrate(self, gamma: float, steps: int, *, frequency: float, since: int | None = None,
                chunk: int = 50_000) -> int:
        """Shake base and walls vertically for ``steps`` steps: ``y = A (1 - cos(w (t - t0)))``
        with ``w = 2 pi frequency`` and peak acceleration ``Γ = A w²``. The law starts and
        ends each period at rest (no velocity jump), so a vibration can be continued by
        later calls with the same ``since``, or its amplitude changed at a whole period.

        Parameters
        ----------
        gamma : float
            Γ [g] (>= 0).
        steps : int
            Steps to run (>= 0).
        frequency : float
            f [sqrt(g/d)] (> 0): cycles per unit of time; at most ``1 / (20 dt)``, a period
            of 20 steps or more.
        since : int, optional
            The step ``t0 / dt`` at which the vibration started (<= the current step); now
            by default.
        chunk : int
            Steps per call of the compiled loop (>= 1).

        Returns
        -------
        int
            Steps run.
        """
        gamma = _real("gamma", gamma)
        steps = _count("steps", steps)
        frequency = _real("frequency", frequency, positive=True)
        if (bad := wall_speed_problem("gamma", abs(gamma), 1.0 / (2.0 * math.pi * frequency),
                                      self.dt)):
            raise ValueError(bad)
        if frequency * self.dt > (1.0 + 1e-9) / VIBRATION_STEPS:
            raise ValueError(
                f"frequency = {frequency:g} is too high for dt = {self.dt:g}: a period must "
                f"last at least {VIBRATION_STEPS:g} steps, frequency <= 1 / ({VIBRATION_STEPS:g}"
                f" dt) = {1.0 / (VIBRATION_STEPS * self.dt):.4g}")
        chunk = _count("chunk", chunk, lo=1)
        now = int(self._istate[S_STEP])
        tap0 = now if since is None else _count("since", since)
        if tap0 > now:
            raise ValueError(f"since must be <= the current step {now}, got {since!r}")
        w = 2.0 * math.pi * frequency
        # the window [tap0 + 1, end]: the walls move on every step of this call
        end = now + steps
        done = 0
        while done < steps:
            done += self._kernel(min(chunk, steps - done), track=self.track_supports,
                                 stop=False, amp=gamma / w**2, tap0=tap0, tap1=end,
                                 law="cosine", wall_w=w)
        return done

    def rebuild_neighbours(self) -> None:
        """Build the Verlet list again at the current positions (contact history kept).

        :meth:`from_state` builds its list this way, so a run that calls this at a
        checkpoint and a run continued from that checkpoint's :meth:`state` are the same
        bit for bit.
        """
        self._rebuild()

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> State:
        """The full state, arrays copied: enough to continue bit-identically (settings and
        reports that are not state, ``threads`` and ``last_settle``, are not in it)."""
        c = self.contacts()
        return State(
            positions=self._pos.copy(), velocities=self._vel.copy(), omega=self._omega.copy(),
            radii=self._radius.copy(), masses=self._mass.copy(), force=self._force.copy(),
            torque=self._torque.copy(), pair_i=c["i"], pair_j=c["j"], pair_zeta=c["zeta"],
            pair_since=c["since"], wall_zeta=self._wall_zeta.copy(),
            wall_since=self._wall_since.copy(), left=self._left.copy(), right=self._right.copy(),
            istate=self._istate.copy(), box=self.box, params=self.params,
            **{k: getattr(self, k) for k in SETTINGS})

    def state_dict(self) -> dict:
        """:meth:`state` as plain arrays and numbers (:meth:`State.to_dict`), as the archive,
        the ``.npz`` state files and pickles hold it."""
        return self.state().to_dict()

    @classmethod
    def from_state(cls, state: State | Mapping) -> Simulation:
        """Rebuild a simulation from a :class:`State` or its dict form (:meth:`state_dict`,
        also of older granarch versions). No overlap checks: a settled bed overlaps a
        little. ``threads`` is 1 and ``last_settle`` None (neither is state).

        Raises
        ------
        ValueError
            A field of the state is missing or wrong; the message names it.
        """
        st = as_state(state)
        self = object.__new__(cls)
        self.box = st.box
        self.params = st.params
        for k in SETTINGS:
            setattr(self, k, getattr(st, k))
        self.threads = 1
        self.last_settle = None
        self._in_call = False
        self._pos, self._vel = st.positions.copy(), st.velocities.copy()
        self._omega, self._radius = st.omega.copy(), st.radii.copy()
        self._mass = st.masses.copy()
        self._alloc()
        # inject the saved pair history into a list holding exactly the saved contacts
        order = np.lexsort((st.pair_j, st.pair_i))
        start = np.zeros(st.n + 1, np.int64)
        np.add.at(start, st.pair_i + 1, 1)
        none = np.zeros(0, np.int32)
        self._nb = VerletList(np.cumsum(start), st.pair_j[order], st.pair_zeta[order],
                              st.pair_since[order], np.zeros(st.n + 1, np.int32), none, none)
        self._rebuild()
        self._wall_zeta[:] = st.wall_zeta
        self._wall_since[:] = st.wall_since
        self._left[:] = st.left
        self._right[:] = st.right
        self._istate[:] = st.istate
        self._force[:] = st.force
        self._torque[:] = st.torque
        return self

    def copy(self) -> Simulation:
        """An independent copy that runs bit for bit as this one: the same state, settings
        (``threads`` too), ``last_settle`` and Verlet list in hand."""
        sim = Simulation.from_state(self.state())
        # the list in hand and its reference positions decide the next rebuilds, whose
        # skins decide the pairs listed: a list rebuilt now would run slightly differently
        sim._nb = VerletList(*(a.copy() for a in self._nb))
        sim._ref[:] = self._ref
        sim._fstate = self._fstate.copy()
        sim.threads = self.threads
        sim.last_settle = self.last_settle
        return sim

    def renumbered(self, order=None) -> Simulation:
        """The same bed with its disks renumbered: disk ``k`` of the result is disk
        ``order[k]`` of this one (supports, contact history, the disks of ``last_settle``
        and all; ``threads`` kept).

        Parameters
        ----------
        order : (N,) int array, optional
            A permutation; by default :func:`!spatial_order` of the positions. Neighbours
            with nearby numbers keep the force loop in cache: a wide bed in random order (as
            deposited from random positions) runs slower (by how much:
            ``docs/performance.md``).
        """
        order = spatial_order(self._pos) if order is None else order
        sim = Simulation.from_state(self.state().renumbered(order))
        sim.threads = self.threads
        if self.last_settle is not None:  # new disk k is unsupported if old disk order[k] was
            sim.last_settle = replace(self.last_settle, unsupported=np.flatnonzero(
                np.isin(order, self.last_settle.unsupported)))
        return sim

    def _disk_indices(self, disks) -> np.ndarray:
        idx = np.asarray(disks)
        if idx.ndim != 1 or (idx.size and not np.issubdtype(idx.dtype, np.integer)):
            raise ValueError(f"disks must be a 1-D array of disk indices, got {disks!r}")
        idx = idx.astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n):
            raise ValueError(f"disks must be indices in [0, {self.n}), got {idx.tolist()[:10]}")
        if np.unique(idx).size != idx.size:
            raise ValueError("disks must not repeat a disk")
        return idx

    def place(self, disks, positions) -> None:
        """Put disks at new positions as new disks: at rest (zero velocity and spin), with no
        supports and no contact history; the Verlet list is rebuilt and the rest clock
        restarts (supports changed). Used to re-insert disks that left a silo.

        Parameters
        ----------
        disks : (K,) array_like of int
            The disks to move (no repeats).
        positions : (K, 2) array_like
            Their new centres [d]. The caller chooses free positions: nothing is checked but
            shape and finiteness.
        """
        idx = self._disk_indices(disks)
        pos = _as_array("positions", np.asarray(positions, float).reshape(-1, 2),
                        (idx.size, 2))
        if idx.size == 0:
            return
        self._pos[idx] = pos
        for a in (self._vel, self._omega, self._force, self._torque, self._wall_zeta):
            a[idx] = 0.0
        self._wall_since[idx] = -1
        self._left[idx] = -2
        self._right[idx] = -2
        # their pair history goes (a new disk), then the list is rebuilt around them
        start, nbr, zeta, t0 = self._nb[:4]
        rows = np.repeat(np.arange(self.n), np.diff(start))
        moved = np.zeros(self.n, bool)
        moved[idx] = True
        gone = moved[rows] | moved[nbr]
        zeta[gone] = 0.0
        t0[gone] = -1
        self._istate[S_STILL] = 0
        self._rebuild()

    def without(self, disks) -> Simulation:
        """A new Simulation without ``disks``: the others keep their order, state, supports
        and contact history; a support on a removed disk becomes undefined (-2) and the rest
        clock restarts.

        Parameters
        ----------
        disks : (K,) array_like of int
            The disks to remove (no repeats; at least one disk must remain).
        """
        idx = self._disk_indices(disks)
        keep = np.ones(self.n, bool)
        keep[idx] = False
        if not keep.any():
            raise ValueError("disks: cannot remove every disk")
        new = np.cumsum(keep) - 1
        st = self.state_dict()
        for key in ("positions", "velocities", "omega", "radii", "masses", "force", "torque",
                    "wall_zeta", "wall_since", "left", "right"):
            st[key] = st[key][keep]
        for key in ("left", "right"):
            v = st[key]
            gone = (v >= 0) & ~keep[np.maximum(v, 0)]
            st[key] = np.where(gone, -2, np.where(v >= 0, new[np.maximum(v, 0)], v))
        pk = keep[st["pair_i"]] & keep[st["pair_j"]]
        for key in ("pair_zeta", "pair_since"):
            st[key] = st[key][pk]
        st["pair_i"], st["pair_j"] = new[st["pair_i"][pk]], new[st["pair_j"][pk]]
        st["istate"][1] = 0  # a changed bed: the rest clock starts again
        sim = Simulation.from_state(st)
        sim.threads = self.threads
        return sim

    def __repr__(self) -> str:
        return (f"Simulation(n={self.n}, t={self.time:.4g}, width={self.box.width:g}, "
                f"unsupported={len(self.unsupported())})")

    # ------------------------------------------------------------------ drawing
    # The one upward import of the engine: granarch.plots, lazily, only when drawing.
    def plot(self, ax=None, arches: bool = True, **kwargs):
        """Draw the bed, Fig. 2 style: disks to scale, walls and base, and (``arches``) a
        segment between every two mutually stable disks coloured by the size of their arch.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; a new figure by default.
        arches : bool
            Draw the arches found from ``left``/``right``.
        **kwargs
            ``title``, ``colorbar`` of :func:`!granarch.plots.figures.plot_bed`.

        Returns
        -------
        matplotlib.axes.Axes
        """
        from ..plots.figures import plot_bed

        return plot_bed(self._pos, self._radius, self._left, self._right,
                        width=self.box.width if self.box.has_right else None,
                        arches=arches and self.track_supports, ax=ax, **kwargs)

    def _repr_png_(self) -> bytes:
        """The bed with its arches as a PNG, for Jupyter."""
        import io

        import matplotlib
        from matplotlib.figure import Figure

        from ..plots.style import RC

        with matplotlib.rc_context(RC):
            top = float(np.max(self._pos[:, 1])) if self.n else 1.0
            span = max(float(self.box.width), 1.0)
            fig = Figure(figsize=(3.2, min(8.0, max(2.0, 3.2 * top / span + 0.6))),
                         layout="constrained")
            self.plot(ax=fig.add_subplot(),
                      title=f"N = {self.n}, t = {self.time:.4g} " r"$\sqrt{d/g}$")
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=100)
        return buf.getvalue()


def spatial_order(positions: np.ndarray, block: float = 16.0, row: float = 1.0) -> np.ndarray:
    """A numbering of disks that keeps neighbours close: vertical blocks ``block`` [d] wide,
    within a block rows ``row`` [d] high from the bottom, within a row by x. (Its speed
    against a random numbering: the table of ``docs/performance.md``.)"""
    pos = np.asarray(positions, float)
    x0 = pos[:, 0].min()
    y0 = pos[:, 1].min()
    return np.lexsort((pos[:, 0], np.floor((pos[:, 1] - y0) / row),
                       np.floor((pos[:, 0] - x0) / block))).astype(np.int64)


def _check_overlaps(pos: np.ndarray, rad: np.ndarray, tol: float) -> None:
    """Refuse two disks with the same centre, or that overlap by more than ``tol`` [d] (see
    :mod:`.geometry`)."""
    coincident_centres(pos, "initial disks")
    pairs, ov = overlapping_pairs(pos, rad, tol)
    if len(pairs):
        k = int(np.argmax(ov))
        raise ValueError(
            f"initial disks {int(pairs[k, 0])} and {int(pairs[k, 1])} overlap by {ov[k]:.4g} d "
            f"(more than overlap_tol = {tol:g}); {len(pairs)} overlapping pairs in all")


def _check_inside(pos: np.ndarray, rad: np.ndarray, box: Box, tol: float) -> None:
    """Refuse a disk that crosses a wall or the base by more than ``tol`` [d] (see
    :mod:`.geometry`), or whose centre is above the ceiling."""
    base, left, right = wall_contacts(pos, rad, box, tol)
    checks = [("below the base", base), ("beyond the left wall (x = 0)", left),
              (f"beyond the right wall (x = {box.width:g})", right),
              (f"above the ceiling (y = {box.ceiling:g})", pos[:, 1] > box.ceiling)]
    for what, mask in checks:
        if mask.any():
            k = int(np.flatnonzero(mask)[0])
            raise ValueError(f"disk {k} at ({pos[k, 0]:.6g}, {pos[k, 1]:.6g}) with radius "
                             f"{rad[k]:.4g} is {what}; {int(mask.sum())} disks outside the box")
