"""Time estimates that granarch prints: the rate of the same kind of tap, the cores free.

One source for every estimate: :func:`granarch.experiments.reproduce.runs.tap_seconds`, the
wall seconds of one tap and its settling at Γ on one core (the steps of a tap grow with Γ:
a tap at Γ = 4.99 takes about three times one at 0.71), scaled by ``speed`` (this
machine's seconds over ``tap_seconds``' for a tap measured here, 1 for the committed run's
rate), and divided among the cores that are free now (:func:`free_cores`: the cores this
process may use, less the load average).
"""

from __future__ import annotations

import os

__all__ = ["LONG_PLAN", "format_duration", "free_cores", "machine_speed", "plan_seconds",
           "run_seconds", "taps_seconds"]

#: a plan longer than this [core seconds] is refused by the commands without ``--yes``
LONG_PLAN = 7 * 86400.0


def free_cores() -> tuple[int, float]:
    """The cores this process may use and how many of them are free now.

    Returns
    -------
    usable : int
        ``len(os.sched_getaffinity(0))`` (``os.cpu_count()`` where there is no affinity).
    free : float
        ``usable`` less the 1-minute load average, at least 0.
    """
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        usable = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = 0.0
    return usable, max(usable - load, 0.0)


def taps_seconds(gamma: float, taps: int, n: int = 512, *, speed: float = 1.0) -> float:
    """Wall seconds of ``taps`` taps at ``gamma`` [g] of an ``n``-disk bed on one core.

    Parameters
    ----------
    gamma : float
        Tapping amplitude [g].
    taps : int
        Number of taps.
    n : int
        Disks in the bed.
    speed : float
        This machine's time over ``tap_seconds``' (:func:`machine_speed`).
    """
    from .reproduce.runs import tap_seconds

    return taps * tap_seconds(gamma, n) * speed


def machine_speed(seconds_per_tap: float, gamma: float, n: int = 512) -> float:
    """This machine's time over ``tap_seconds``' from one measured tap.

    Parameters
    ----------
    seconds_per_tap : float
        Wall seconds of one tap measured here [s].
    gamma : float
        The Γ of the measured taps [g]: a tap at another Γ is scaled by ``tap_seconds``'
        dependence on Γ, never taken as equal.
    n : int
        Disks in the measured bed.
    """
    from .reproduce.runs import tap_seconds

    return float(seconds_per_tap) / tap_seconds(gamma, n)


def run_seconds(core_seconds: float, workers: int = 1, *, own_load: float = 0.0
                ) -> tuple[float, int, float]:
    """Wall seconds of ``core_seconds`` of work split among ``workers`` processes here.

    Each worker gets a whole core while enough are free; when the machine is busier, the
    ``usable`` cores are shared among the load and the workers.

    Parameters
    ----------
    core_seconds : float
        The work, in seconds of one core [s].
    workers : int
        Processes that share it (capped at the usable cores).
    own_load : float
        The part of the load average that is the calling process's own work, which stops
        before the run starts (a process busy for ``t`` seconds adds ``1 - exp(-t / 60)`` to
        the 1-minute load average).

    Returns
    -------
    seconds : float
        The estimated wall time [s].
    usable : int
        The cores this process may use.
    free : float
        Of those, the cores free now (see :func:`free_cores`).
    """
    usable, free = free_cores()
    free = min(float(usable), free + max(float(own_load), 0.0))
    workers = max(1, min(int(workers), usable))
    load = usable - free
    share = min(1.0, usable / (load + workers))  # of a core, for each worker
    return core_seconds / (workers * share), usable, free


def format_duration(seconds: float) -> str:
    """``"40 s"``, ``"12 min"``, ``"2.3 h"``, ``"9.5 days"``, ``"3.1e+04 years"``: a
    duration for people to read."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    if seconds < 2 * 365 * 86400:
        return f"{seconds / 86400:.1f} days"
    return f"{seconds / (365 * 86400):.3g} years"


def plan_seconds(cfg) -> float:
    """Core seconds of the taps a tapping config plans (``tap_seconds`` at each planned Γ;
    the deposition not counted), from the arithmetic of its schedule, so that an absurd
    plan is estimated without being built."""
    import numpy as np

    from .reproduce.runs import tap_seconds
    from .runner import planned_taps

    p, n = cfg.protocol, cfg.bed.n
    taps = planned_taps(cfg)
    if p.kind == "fixed":
        return taps * tap_seconds(p.gamma, n)
    g = np.linspace(0.0, p.gamma_max, 64)  # a ramp visits every Γ alike
    return taps * float(np.mean([tap_seconds(x, n) for x in g]))
