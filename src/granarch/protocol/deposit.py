"""Initial states and the paper's deposition to rest (Sec. IV)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..engine.params import Box, ContactParams
from ..engine.simulation import Simulation, _count, _real


def random_positions(n: int, width: float, height: float, rng: np.random.Generator,
                     radii: np.ndarray, base_y: float = 0.0, max_tries: int = 10_000) -> np.ndarray:
    """Random sequential placement of ``n`` disks without overlap in
    ``[r, width - r] x [base_y + r, base_y + height]`` [d] (a cell grid keeps it O(N))."""
    rmax = float(radii.max())
    cs = 2.0 * rmax
    ncx = max(1, int(width / cs))
    grid: dict[tuple[int, int], list[int]] = {}
    pos = np.empty((n, 2))
    for k in range(n):
        r = radii[k]
        for _ in range(max_tries):
            x = rng.uniform(r, width - r)
            y = rng.uniform(base_y + r, base_y + max(height, 2 * r))
            cx, cy = min(int(x / cs), ncx - 1), int((y - base_y) / cs)
            ok = True
            for ox in (-1, 0, 1):
                for oy in (-1, 0, 1):
                    for q in grid.get((cx + ox, cy + oy), ()):
                        if (pos[q, 0] - x) ** 2 + (pos[q, 1] - y) ** 2 < (radii[q] + r) ** 2:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pos[k] = x, y
                grid.setdefault((cx, cy), []).append(k)
                break
        else:
            raise ValueError(f"could not place disk {k} of {n} without overlap in a "
                             f"{width:g} x {height:g} region: too dense, give more height")
    return pos


def random_radii(n: int, radius: float, spread: float, seed: int) -> np.ndarray:
    """Radii uniform in ``radius * [1 - spread, 1 + spread]`` [d], drawn from their own
    stream, ``numpy.random.default_rng([seed, 1])``, so that the initial positions of a
    seed do not depend on the spread.

    Parameters
    ----------
    n : int
        Number of disks.
    radius : float
        Mean radius [d] (> 0).
    spread : float
        Relative half-width of the distribution, ``0 <= spread < 1``.
    seed : int
        The run's seed (>= 0).
    """
    n = _count("n", n, lo=1)
    radius = _real("radius", radius, positive=True)
    spread = _real("spread", spread)
    if not spread < 1.0:
        raise ValueError(f"spread must be < 1, got {spread!r}")
    seed = _count("seed", seed)
    rng = np.random.default_rng([seed, 1])
    return radius * (1.0 + spread * rng.uniform(-1.0, 1.0, n))


def random_initial(n: int = 512, width: float = 13.91, height: float = 100.0, seed: int = 1, *,
                   radii=None, velocity_std: float = 1.0, box: Box | None = None,
                   params: ContactParams | None = None, **sim_kwargs) -> Simulation:
    """The paper's initial state: disks at random without overlap with ``y`` from 0 up to
    ``height`` [d], velocities from a zero-mean Gaussian, all from one ``seed``.

    Parameters
    ----------
    n : int
        Number of disks. Paper: 512.
    width : float
        Box width [d]. Paper: 13.91.
    height : float
        Top of the initial region [d]. Paper: 100.
    seed : int
        Seed of the NumPy generator that draws positions and velocities.
    radii : (N,) array_like or float, optional
        [d]; monodisperse 0.5 by default. For polydisperse beds masses follow the area.
    velocity_std : float
        Standard deviation of each initial velocity component [sqrt(g d)] (the paper gives
        no value; 1 is our choice).
    box, params, **sim_kwargs
        Passed to :meth:`Simulation.from_arrays` (``box`` defaults to a box of ``width``).
    """
    n = _count("n", n, lo=1)
    width = _real("width", width, positive=True)
    height = _real("height", height, positive=True)
    seed = _count("seed", seed)
    velocity_std = _real("velocity_std", velocity_std)
    rng = np.random.default_rng(seed)
    try:
        rad = np.full(n, 0.5) if radii is None else np.broadcast_to(
            np.asarray(radii, float), (n,)).copy()
    except ValueError as exc:
        raise ValueError(f"radii must be a number or {n} numbers ({exc})") from None
    if not np.all(np.isfinite(rad)) or np.any(rad <= 0):
        raise ValueError("radii must be finite and > 0")
    if 2.0 * rad.max() > width:
        raise ValueError(f"width = {width:g} d is narrower than the largest disk "
                         f"(diameter {2.0 * rad.max():g} d)")
    box = Box(width=width) if box is None else box
    if not isinstance(box, Box):
        raise TypeError(f"box must be a granarch.Box, got {type(box).__name__}")
    if abs(box.width - width) > 1e-12:
        raise ValueError(f"width {width} differs from box.width {box.width}")
    pos = random_positions(n, width, height, rng, rad, box.base_y)
    vel = rng.normal(0.0, velocity_std, size=(n, 2))
    return Simulation.from_arrays(pos, vel, rad, box=box, params=params, **sim_kwargs)


RENUMBER_FROM = 4096  # beds at least this large are renumbered in space after deposition


def deposit(n: int = 512, width: float = 13.91, seed: int = 1, *, height: float = 100.0,
            max_time: float = 500.0, progress: Callable[[int], None] | None = None,
            **kwargs) -> Simulation:
    """The paper's deposition: :func:`random_initial`, then fall under gravity until the
    supports are unchanged for the settle window. Returns the settled simulation; its
    ``last_settle`` attribute holds the :class:`~granarch.engine.simulation.SettleReport`.

    Beds of ``RENUMBER_FROM`` (4096) disks or more come back renumbered in space
    (:meth:`~granarch.engine.simulation.Simulation.renumbered`): the numbering of a fresh
    deposit is arbitrary, and neighbours with nearby numbers make every later tap faster.
    """
    max_time = _real("max_time", max_time, positive=True)
    sim = random_initial(n, width, height, seed, **kwargs)
    sim.last_settle = sim.settle(max_time, progress=progress)
    if sim.n >= RENUMBER_FROM:
        sim = sim.renumbered()  # last_settle's disks renumbered with the rest
    return sim
