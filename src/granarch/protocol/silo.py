"""The two-dimensional silo: fill it with the outlet closed, open the outlet, and discharge
until the flow clogs.

The API is a class, :class:`Silo`, not a function: a discharge is a sequence of avalanches
and clogs that shares state from one to the next (the simulation, the re-insertion
generator, the disks that have left so far), and the later steps of a silo experiment
(breaking the clogging arch, resuming) are methods on that state.

Reduced units: lengths [d], time [sqrt(d/g)].

Rules (stated in ``docs/silo.md``):

- **Fill**: :func:`~granarch.protocol.deposit.deposit` with the base closed (the lid is
  the closed base), then :func:`open_outlet` removes the part of the base over the outlet.
- **Leaving**: a disk whose centre is more than ``exit_depth`` below the base has left the
  silo (only a disk that fell through the outlet can get there). The time loop runs in
  chunks of ``chunk`` steps; after each chunk the disks that left are re-inserted at the
  top (default) or removed. A re-inserted disk is put at rest at a random free position in
  a band above the highest disk, drawn from the silo's own generator (seeded) in the order
  of the disks' indices, so a run is reproducible bit for bit for a given seed and chunk.
- **Clog**: no disk has left for ``clog_time`` *and* the supports have been unchanged for
  the simulation's ``settle_window`` steps (the paper's rest window). Both are checked at
  the end of each chunk. The avalanche is the flow between two clogs: its size is the
  number of disks that left, its duration the time from the start of the flow to the last
  chunk in which a disk left.
- **Breaking a clog** (the arch itself is found above this layer, by
  :func:`granarch.analysis.clog.clogging_arch`): :meth:`Silo.remove` takes one disk out
  (the arch's lowest, the analogue of an air jet) and puts it back at the top or drops it;
  :meth:`Silo.vibrate` shakes the silo, ``y = A (1 - cos(2 pi f t))``, at a fixed Γ or with
  Γ raised by ``dgamma`` every ``ramp_periods`` periods, in whole periods, until a disk has
  fallen ``fall_depth`` below the base (the arch broke and the flow restarted).
- **Checkpoints**: :meth:`Silo.state` holds the simulation's state, the generator's state
  and the exit count; every :meth:`Silo.run` starts with a new Verlet list, so a silo
  rebuilt from a state between two avalanches (:meth:`Silo.from_state`) discharges bit for
  bit as the one it was taken from.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..engine.params import VIBRATION_STEPS, Box
from ..engine.simulation import Simulation, SimulationError, _count, _real
from .deposit import deposit

__all__ = ["RESTARTS", "Avalanche", "Break", "Silo", "SiloEmptied", "open_outlet"]

#: the ways a clog is broken: take out one disk, or vibrate at a fixed Γ or a rising Γ
RESTARTS = ("remove", "vibrate", "ramp")


def open_outlet(sim: Simulation, outlet_width: float, outlet_x: float | None = None
                ) -> Simulation:
    """The bed of ``sim`` in the same box with an outlet opened in its base.

    Parameters
    ----------
    sim : Simulation
        A bed in a box with a closed base.
    outlet_width : float
        Width D of the outlet [d], > 0.
    outlet_x : float, optional
        Centre of the outlet [d]; the middle of the base by default.

    Returns
    -------
    Simulation
        A new simulation: the same disks and contacts; the base contact of a disk over the
        left (right) segment is kept in that segment's history column, the lid's contact of
        a disk over the outlet is gone (the lid was another body). Forces are computed
        again without the lid and the rest clock starts again.
    """
    if not isinstance(sim, Simulation):
        raise TypeError(f"sim must be a granarch.Simulation, got {type(sim).__name__}")
    if sim.box.has_outlet:
        raise ValueError("sim: the box already has an outlet")
    outlet_width = _real("outlet_width", outlet_width, positive=True)
    box = Box(**{**sim.box.to_dict(), "outlet_width": outlet_width, "outlet_x": outlet_x})
    a, b = box.outlet_edges
    st = sim.state_dict()
    x = st["positions"][:, 0]
    z, t0 = st["wall_zeta"], st["wall_since"]
    zeta = np.zeros((sim.n, 4))
    since = np.full((sim.n, 4), -1, np.int64)
    zeta[:, 1:3], since[:, 1:3] = z[:, 1:3], t0[:, 1:3]
    for col, on in ((0, x <= a), (3, x >= b)):
        zeta[on, col], since[on, col] = z[on, 0], t0[on, 0]
    st.update(box=box.to_dict(), wall_zeta=zeta, wall_since=since)
    st["istate"][1] = 0
    opened = Simulation.from_state(st)
    opened.threads = sim.threads
    opened._first_forces()  # the lid's forces go
    return opened


@dataclass(frozen=True)
class Avalanche:
    """The flow between the start of a discharge (or a clog) and the next clog.

    Attributes
    ----------
    size : int
        Disks that left the silo.
    start : float
        Time the flow started [sqrt(d/g)].
    last_exit : float
        End of the last chunk in which a disk left [sqrt(d/g)] (``start`` if none left).
    end : float
        Time the run stopped [sqrt(d/g)]: the clog was detected, or the time ran out.
    clogged : bool
        The flow stopped by the clog rule (False: ``max_time`` ran out first).
    exit_times : numpy.ndarray
        One value per disk that left: the end of the chunk in which it left
        [sqrt(d/g)], in order (the discharge curve).
    """

    size: int
    start: float
    last_exit: float
    end: float
    clogged: bool
    exit_times: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False)

    @property
    def duration(self) -> float:
        """``last_exit - start`` [sqrt(d/g)]: how long disks kept leaving."""
        return self.last_exit - self.start


class SiloEmptied(SimulationError):
    """Every disk left a silo without re-insertion: nothing is left to discharge."""


#: bands tried above the bed for a re-inserted disk before giving up
MAX_BAND_LEVELS = 50


@dataclass(frozen=True)
class Break:
    """How a clog was broken (:meth:`Silo.remove`, :meth:`Silo.vibrate`).

    Attributes
    ----------
    method : str
        One of :data:`!RESTARTS`.
    broken : bool
        The flow restarted (always True for ``"remove"``; False when the vibration reached
        ``max_time`` or ``gamma_max`` first).
    time : float
        Vibration time until the end of the chunk in which a disk had fallen through
        [sqrt(d/g)]; the whole vibration when not broken; 0 for ``"remove"``.
    gamma : float
        Γ [g] of the vibration when it broke (the ramp's level then); the last level when
        not broken; nan for ``"remove"``.
    disk : int
        The disk taken out (``"remove"``, its index before the removal), else -1.
    """

    method: str
    broken: bool
    time: float
    gamma: float
    disk: int = -1


class Silo:
    """A flat-bottomed silo being discharged: a :class:`~granarch.Simulation` whose box has
    an outlet, the rules for disks that leave, and the clog rule.

    Parameters
    ----------
    sim : Simulation
        The bed, in a box with an outlet (:func:`open_outlet`) and with support tracking.
    reinsert : bool
        Put the disks that left back at the top (constant load), or remove them.
    exit_depth : float
        A disk whose centre is this far below the base [d] has left (> 0).
    clog_time : float
        T_c [sqrt(d/g)]: the flow has stopped when no disk left for this long (> 0) and
        the supports were unchanged for ``sim.settle_window`` steps.
    chunk : int
        Steps per call of the time loop (>= 1); exits, re-insertion and the clog rule are
        checked between chunks.
    seed : int
        Seed of the generator of re-insertion positions.
    insert_band : float
        Height [d] of the band above the highest disk in which disks are re-inserted.

    Attributes
    ----------
    sim : Simulation
        The bed now (a new object after a removal).
    exits : int
        Disks that have left since the silo was made.
    """

    def __init__(self, sim: Simulation, *, reinsert: bool = True, exit_depth: float = 3.0,
                 clog_time: float = 5.0, chunk: int = 1000, seed: int = 0,
                 insert_band: float = 2.0) -> None:
        if not isinstance(sim, Simulation):
            raise TypeError(f"sim must be a granarch.Simulation, got {type(sim).__name__}")
        if not sim.box.has_outlet:
            raise ValueError("sim: the box has no outlet (use open_outlet or Silo.fill)")
        if not sim.track_supports:
            raise ValueError("sim: the clog rule needs support tracking (track_supports)")
        if not isinstance(reinsert, bool):
            raise TypeError(f"reinsert must be True or False, got {reinsert!r}")
        self.sim = sim
        self.reinsert = reinsert
        self.exit_depth = _real("exit_depth", exit_depth, positive=True)
        self.clog_time = _real("clog_time", clog_time, positive=True)
        self.chunk = _count("chunk", chunk, lo=1)
        self.insert_band = _real("insert_band", insert_band, positive=True)
        self.seed = _count("seed", seed)
        self._rng = np.random.default_rng(self.seed)
        self.exits = 0

    @classmethod
    def fill(cls, n: int, width: float, outlet_width: float, *, outlet_x: float | None = None,
             seed: int = 1, height: float | None = None, max_time: float = 500.0,
             sim_kwargs: dict | None = None, **silo_kwargs) -> Silo:
        """Deposit ``n`` disks with the outlet closed, then open it.

        Parameters
        ----------
        n : int
            Number of disks.
        width : float
            Distance of the side walls [d].
        outlet_width : float
            Width D of the outlet [d].
        outlet_x : float, optional
            Centre of the outlet [d]; the middle by default.
        seed : int
            Seed of the deposition; the re-insertion generator uses it too unless
            ``silo_kwargs`` gives its own ``seed``.
        height : float, optional
            Top of the random initial region [d]; ``2.5 n / width + 5`` by default (the
            paper's 100 d for 512 disks in 13.91 d, about).
        max_time : float
            Longest deposition [sqrt(d/g)].
        sim_kwargs : dict, optional
            Passed to :func:`~granarch.deposit` (``dt``, ``settle_window``, radii, ...).
        **silo_kwargs
            Passed to :class:`Silo`.
        """
        n = _count("n", n, lo=1)
        width = _real("width", width, positive=True)
        h = 2.5 * n / width + 5.0 if height is None else _real("height", height, positive=True)
        sim = deposit(n, width, seed, height=h, max_time=max_time, **(sim_kwargs or {}))
        silo_kwargs.setdefault("seed", seed)
        return cls(open_outlet(sim, outlet_width, outlet_x), **silo_kwargs)

    def _left_silo(self) -> np.ndarray:
        return np.flatnonzero(self.sim.positions[:, 1] < self.sim.box.base_y - self.exit_depth)

    def _free_positions(self, out: np.ndarray) -> np.ndarray:
        """Random positions without overlap, in the band above the top of the bed, for the
        disks ``out`` in order (rejection sampling).

        The bed is the disks that touch another disk or a wall: a disk re-inserted earlier
        and still falling does not raise the band (else each disk is put above the last
        one, the band climbs without end and the disks hit the bed ever faster), but no new
        disk overlaps it. When the band is full of disks still falling (a fast discharge),
        the next band above it is tried, and so on: a disk goes in at the lowest level with
        room, so it falls at most a few bands."""
        sim = self.sim
        pos, rad = sim.positions, sim.radii
        stay = np.ones(sim.n, bool)
        stay[out] = False
        c = sim.contacts()
        bed = np.zeros(sim.n, bool)
        bed[c["i"]] = bed[c["j"]] = bed[c["wall_disk"]] = True
        bed &= stay
        top = float(np.max(pos[bed, 1] + rad[bed])) if bed.any() else sim.box.base_y
        others, orad = pos[stay], rad[stay]
        new = np.empty((out.size, 2))
        band = self.insert_band
        for k, i in enumerate(out):
            r = rad[i]
            for level in range(MAX_BAND_LEVELS):
                lo = top + r + level * band
                # the first band gets 10 000 draws, a band above 1000
                for _ in range(10_000 if level == 0 else 1000):
                    x = self._rng.uniform(r, sim.box.width - r)
                    y = self._rng.uniform(lo, lo + band)
                    d2 = (others[:, 0] - x) ** 2 + (others[:, 1] - y) ** 2
                    if np.all(d2 >= (orad + r) ** 2):
                        break
                else:
                    continue
                break
            else:
                raise RuntimeError(f"no free position for disk {int(i)} in {MAX_BAND_LEVELS} "
                                   f"bands of {band:g} d above the bed: use a wider band")
            new[k] = x, y
            others = np.vstack([others, new[k]])
            orad = np.append(orad, r)
        return new

    def _handle_exits(self) -> int:
        out = self._left_silo()
        if out.size == 0:
            return 0
        if self.reinsert:
            self.sim.place(out, self._free_positions(out))
        elif out.size == self.sim.n:
            raise SiloEmptied("the silo emptied: every disk has left through the outlet "
                              "(re-insertion off), so no further record can be made")
        else:
            self.sim = self.sim.without(out)
        self.exits += int(out.size)
        return int(out.size)

    def clogged(self, last_exit: float) -> bool:
        """The clog rule now, with the last exit at ``last_exit`` [sqrt(d/g)]."""
        return (self.sim.time - last_exit >= self.clog_time
                and self.sim.stable_steps >= self.sim.settle_window)

    def run(self, max_time: float = 1000.0) -> Avalanche:
        """Discharge until the flow clogs or ``max_time`` [sqrt(d/g)] has passed.

        The Verlet list is built again first (:meth:`Simulation.rebuild_neighbours`), so
        that a discharge from a checkpoint (:meth:`from_state`) is the same bit for bit.

        Returns
        -------
        Avalanche
            The disks that left, when the flow started and last let a disk out, and whether
            it clogged.
        """
        max_time = _real("max_time", max_time, positive=True)
        self.sim.rebuild_neighbours()
        start = last = self.sim.time
        times: list[float] = []
        while self.sim.time - start < max_time:
            self.sim.run(self.chunk, chunk=self.chunk)
            k = self._handle_exits()
            if k:
                last = self.sim.time
                times.extend([last] * k)
            elif self.clogged(last):
                return Avalanche(len(times), start, last, self.sim.time, True,
                                 np.asarray(times))
        return Avalanche(len(times), start, last, self.sim.time, False, np.asarray(times))

    # ------------------------------------------------------------------ breaking a clog
    def remove(self, disk: int) -> Break:
        """Take ``disk`` out of the bed (the numerical air jet): it is re-inserted at the
        top like a disk that left (``reinsert``) or removed for good. It does not count as
        an exit.

        Parameters
        ----------
        disk : int
            Index of the disk, in ``[0, sim.n)``.
        """
        disk = _count("disk", disk)
        if disk >= self.sim.n:
            raise ValueError(f"disk must be < the number of disks {self.sim.n}, got {disk}")
        out = np.array([disk])
        if self.reinsert:
            self.sim.place(out, self._free_positions(out))
        elif out.size == self.sim.n:
            raise SiloEmptied("the silo emptied: every disk has left through the outlet "
                              "(re-insertion off), so no further record can be made")
        else:
            self.sim = self.sim.without(out)
        return Break("remove", True, 0.0, math.nan, disk)

    def _fallen(self, depth: float) -> bool:
        """A disk has fallen ``depth`` below the base (only through the outlet)."""
        return bool(np.any(self.sim.positions[:, 1] < self.sim.box.base_y - depth))

    def vibrate(self, gamma: float = 1.0, *, frequency: float = 0.5, dgamma: float = 0.0,
                ramp_periods: int = 5, gamma_max: float = 10.0, max_time: float = 200.0,
                fall_depth: float = 1.0) -> Break:
        """Shake the silo (base and walls) until the flow restarts.

        The law is :meth:`Simulation.vibrate`'s, ``y = A (1 - cos(2 pi f t))`` with
        ``Γ = A (2 pi f)²``, run in whole periods (the period rounded to whole steps, the
        frequency adjusted to it) so that it stops with base and walls at rest. At a fixed
        Γ (``dgamma = 0``) or a ramp: Γ, Γ + dΓ, ... each held for ``ramp_periods``
        periods. The flow has restarted when a disk's centre is ``fall_depth`` below the
        base (checked after every chunk); the vibration then ends with its period.

        Parameters
        ----------
        gamma : float
            Γ [g] (> 0), the first level of a ramp.
        frequency : float
            f [sqrt(g/d)] (> 0, below ``1 / (20 dt)``). 0.5: 50 Hz for disks of 1 mm.
        dgamma : float
            Ramp step [g] (>= 0; 0: a fixed Γ).
        ramp_periods : int
            Periods per level of the ramp (>= 1).
        gamma_max : float
            The ramp stops, unbroken, above this Γ [g].
        max_time : float
            Longest vibration [sqrt(d/g)] (> 0).
        fall_depth : float
            [d] (> 0) Below the base by this much, a disk has fallen through.

        Returns
        -------
        Break
            ``"vibrate"`` or (``dgamma > 0``) ``"ramp"``, whether it broke, after how long
            and at which Γ.
        """
        gamma = _real("gamma", gamma, positive=True)
        frequency = _real("frequency", frequency, positive=True)
        dgamma = _real("dgamma", dgamma)
        ramp_periods = _count("ramp_periods", ramp_periods, lo=1)
        gamma_max = _real("gamma_max", gamma_max, positive=True)
        max_time = _real("max_time", max_time, positive=True)
        fall_depth = _real("fall_depth", fall_depth, positive=True)
        sim = self.sim
        if frequency * sim.dt * VIBRATION_STEPS >= 1.0:
            raise ValueError(
                f"frequency = {frequency:g} is too high for dt = {sim.dt:g}: a period must last "
                f"more than {VIBRATION_STEPS:g} steps, frequency < 1 / ({VIBRATION_STEPS:g} dt)"
                f" = {1.0 / (VIBRATION_STEPS * sim.dt):.4g}")
        period = max(1, round(1.0 / (frequency * sim.dt)))
        f = 1.0 / (period * sim.dt)
        since, t0 = sim.step_count, sim.time
        method = "ramp" if dgamma > 0 else "vibrate"
        if gamma > gamma_max:
            raise ValueError(f"gamma must be <= gamma_max = {gamma_max:g}, got {gamma!r}")
        used, broke_at = gamma, None
        periods = 0
        while broke_at is None and sim.time - t0 < max_time:
            level = gamma + dgamma * (periods // ramp_periods)
            if level > gamma_max:
                break
            used = level
            left = period
            while left:
                k = sim.vibrate(level, min(self.chunk, left), frequency=f, since=since,
                                chunk=self.chunk)
                left -= k
                if broke_at is None and self._fallen(fall_depth):
                    broke_at = sim.time - t0
            periods += 1
        if broke_at is None:
            return Break(method, False, sim.time - t0, used)
        return Break(method, True, broke_at, used)

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        """What continues this silo bit for bit, between two avalanches: ``sim`` (the
        simulation's :meth:`~granarch.Simulation.state_dict`), ``rng`` (the re-insertion
        generator's state, JSON-able) and ``exits``."""
        return {"sim": self.sim.state_dict(), "rng": self._rng.bit_generator.state,
                "exits": int(self.exits)}

    @classmethod
    def from_state(cls, state: Mapping, **settings) -> Silo:
        """A silo from :meth:`state` and the settings it was made with (``reinsert``,
        ``exit_depth``, ``clog_time``, ``chunk``, ``seed``, ``insert_band``)."""
        if not isinstance(state, Mapping) or not {"sim", "rng", "exits"} <= set(state):
            raise ValueError("state must be a dict with 'sim', 'rng' and 'exits' "
                             "(Silo.state())")
        silo = cls(Simulation.from_state(state["sim"]), **settings)
        try:
            silo._rng.bit_generator.state = dict(state["rng"])
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(f"state['rng'] is not a generator state: {exc}") from None
        silo.exits = _count("state['exits']", state["exits"])
        return silo
