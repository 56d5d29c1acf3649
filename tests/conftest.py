"""Shared fixtures and helpers of the physics tests; the matplotlib backend (Agg) is set
here, once, and every test's figures are closed after it. Hand-built scenes and the tiny
run config live in ``tests/scenes.py``.

Reduced units throughout: lengths [d], masses [m], time [sqrt(d/g)].
"""

from __future__ import annotations

import math
import signal
import sys

import matplotlib

matplotlib.use("Agg")  # once, for every test module: no display needed

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

import granarch as ga  # noqa: E402

# no wall clock in any test: on shared cores neither a per-example deadline nor the speed of
# input generation says anything about the code
settings.register_profile("granarch", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("granarch")

# a suite started in the background (``&`` in a script, nohup) inherits an ignored SIGINT,
# which granarch rightly leaves ignored; the tests of Ctrl-C need Python's own handler (and
# the commands they start inherit the default disposition from it)
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# a small bed, deposited once per session: 100 monodisperse disks in a box 6 d wide,
# dropped from at most 30 d (the paper's 512 disks are in the slow tests)
SMALL_N = 100
SMALL_WIDTH = 6.0
SMALL_HEIGHT = 30.0
SMALL_SEED = 3


@pytest.fixture(autouse=True)
def _close_figures():
    """Close the figures a test opened (pyplot keeps them alive otherwise)."""
    yield
    if "matplotlib.pyplot" in sys.modules:  # no pyplot import for tests that draw nothing
        sys.modules["matplotlib.pyplot"].close("all")


@pytest.fixture(scope="session")
def small_bed() -> ga.Simulation:
    """A settled ~100-disk bed (do not modify: copy it with ``.copy()``)."""
    return ga.deposit(n=SMALL_N, width=SMALL_WIDTH, seed=SMALL_SEED, height=SMALL_HEIGHT,
                      max_time=300.0)


@pytest.fixture(scope="session")
def paper_bed() -> ga.Simulation:
    """The paper's 512-disk bed in a 13.91 d box, deposited once (slow tests only)."""
    return ga.deposit(n=512, width=13.91, seed=1)


@pytest.fixture(scope="session")
def mono_bed():
    """The photographs' monodisperse test bed: (positions, radii, box), 150 disks 8 d wide."""
    sim = ga.deposit(n=150, width=8.0, seed=2, height=40.0, max_time=300.0)
    return sim.positions.copy(), sim.radii.copy(), sim.box


@pytest.fixture(scope="session")
def bi_bed():
    """The photographs' bidisperse test bed: 120 disks of radii 0.5 and 0.35 d, 8 d wide."""
    radii = np.where(np.arange(120) % 2 == 0, 0.5, 0.35)
    sim = ga.random_initial(120, 8.0, 40.0, seed=4, radii=radii)
    sim.settle(300.0)
    return sim.positions.copy(), sim.radii.copy(), sim.box


@pytest.fixture(scope="session")
def silo_clog_bed():
    """The photographs' silo: 150 disks 8 d wide, an outlet of 2.5 d, discharged until it
    clogged."""
    silo = ga.Silo.fill(150, 8.0, 2.5, seed=1)
    for _ in range(10):
        if silo.run(100.0).clogged:
            break
    else:
        raise RuntimeError("the test silo did not clog")
    return silo.sim.positions.copy(), silo.sim.radii.copy(), silo.sim.box


def record(sim: ga.Simulation, nsteps: int, every: int = 1) -> dict[str, np.ndarray]:
    """Advance ``sim`` by ``nsteps`` in chunks of ``every`` and keep the trajectory.

    Returns a dict of arrays with one row per chunk: ``left``, ``right`` (T, N),
    ``pos``, ``vel`` (T, N, 2), ``step`` (T,).
    """
    out: dict[str, list] = {"left": [], "right": [], "pos": [], "vel": [], "step": []}
    for _ in range(nsteps // every):
        sim.run(every)
        out["left"].append(sim.left.copy())
        out["right"].append(sim.right.copy())
        out["pos"].append(sim.positions.copy())
        out["vel"].append(sim.velocities.copy())
        out["step"].append(sim.step_count)
    return {k: np.array(v) for k, v in out.items()}


def transitions(traj: dict[str, np.ndarray], i: int,
                start: tuple[int, int] = (-2, -2)) -> list[tuple[int, int]]:
    """The sequence of distinct ``(left, right)`` states disk ``i`` went through."""
    seq = [start]
    for lft, rgt in zip(traj["left"][:, i], traj["right"][:, i], strict=True):
        s = (int(lft), int(rgt))
        if s != seq[-1]:
            seq.append(s)
    return seq


def contact_point(pi: np.ndarray, ri: float, pj: np.ndarray, rj: float) -> np.ndarray:
    """Contact point of disk i with disk j: where the radical line of the two circles crosses
    the line of centres, ``(D^2 + r_i^2 - r_j^2) / (2 D)`` from ``i`` (written here again,
    independently of :mod:`granarch.supports.geometry`)."""
    dvec = pj - pi
    D = math.hypot(*dvec)
    a = (D * D + ri * ri - rj * rj) / (2.0 * D)
    return pi + a / D * dvec


def centre_above_chord(pi: np.ndarray, pl: np.ndarray, pr: np.ndarray) -> bool:
    """Is the centre ``pi`` strictly above the segment ``pl``-``pr`` at ``x = pi[0]``?"""
    if not pr[0] > pl[0]:
        return False
    yc = pl[1] + (pr[1] - pl[1]) * (pi[0] - pl[0]) / (pr[0] - pl[0])
    return bool(pi[1] > yc)
