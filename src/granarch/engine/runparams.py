"""The parameters of one call of the time loop, as one named record.

A :class:`RunParams` is a :class:`typing.NamedTuple`: Numba passes it as a struct and
reads its fields as constants of the call, so naming them costs nothing (measured in
``benchmarks/bench_engine.py``, see ``docs/performance.md``). The field types are fixed
(float, bool, int): :meth:`granarch.Simulation._run_params` builds every record through
:func:`run_params`, so the compiled loop is specialised once.

The integer state that the loop updates in place stays an int64 array (``istate``), indexed
by the ``S_*`` constants below.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["TAP_LAWS", "TAP_W", "RunParams", "run_params"]

#: angular frequency of the tap, w = 2 sqrt(g/d) (Sec. IV)
TAP_W = 2.0

#: the tap laws: the paper's half sine ``A sin(w t)``, 0 <= t <= pi/w (the base starts with
#: the velocity A w, a jump), and ``A (1 - cos(w t))``, 0 <= t <= 2 pi/w (no jump in
#: position or velocity); both have peak acceleration Γ = A w² [g]
TAP_LAWS = ("sine", "cosine")

# indices into istate (int64, updated in place by the loop)
S_STEP = 0  # step counter (time = step * dt)
S_STILL = 1  # steps since the supports last changed (the settling counter)
S_REBUILDS = 2  # Verlet-list rebuilds
S_ERROR = 3  # error code: ERR_NONE, ERR_NONFINITE, ERR_ESCAPED
S_ERROR_DISK = 4  # disk of the error
S_ERROR_STEP = 5  # step of the error
S_CHANGED = 6  # disks whose supports changed in the last step
ISTATE_SIZE = 7


class RunParams(NamedTuple):
    """Everything one call of :func:`granarch.engine.kernel.run_steps` reads but does not
    change. Reduced units: lengths in d, times in sqrt(d/g), masses in m."""

    dt: float  #: time step
    g: float  #: gravity [g]
    kn: float  #: normal stiffness [mg/d]
    gn: float  #: normal damping [m sqrt(g/d)]
    ks: float  #: tangential stiffness [mg/d]
    gs: float  #: tangential damping [m sqrt(g/d)]
    mu: float  #: friction coefficient
    width: float  #: box width (right wall at x = width)
    base_y: float  #: height of the base at rest
    ceiling: float  #: a centre above it has left the box
    skin: float  #: Verlet skin (the largest, with ``adapt``)
    amp: float  #: tap amplitude A (0: no tap)
    wall_w: float  #: angular frequency w of the base's motion (a tap, a vibration) [sqrt(g/d)]
    air_speed: float  #: a disk without supports faster than this is still flying [sqrt(g d)]
    has_base: bool
    has_left: bool
    has_right: bool
    track: bool  #: apply the support rules
    stop: bool  #: return when settled
    rebuild: bool  #: rebuild the Verlet list before the first step
    adapt: bool  #: adaptive skin
    window: int  #: steps of unchanged supports that mean "settled"
    tap0: int  #: first step of the tap (the walls move from tap0 to tap1)
    tap1: int  #: last step of the tap
    threads: int  #: threads of the force loop (1: serial)
    law: int  #: index into :data:`TAP_LAWS`
    has_outlet: bool  #: the base has an outlet: two segments ``[0, out_a]``, ``[out_b, width]``
    out_a: float  #: x of the outlet's left corner (the left segment's inner end)
    out_b: float  #: x of the outlet's right corner


def run_params(*, dt, g, kn, gn, ks, gs, mu, width, base_y, ceiling, skin, amp=0.0,
               wall_w=TAP_W, air_speed, has_base, has_left, has_right, track, stop,
               rebuild=False, adapt, window, tap0=-1, tap1=-2, threads=1,
               law="sine", has_outlet=False, out_a=0.0, out_b=0.0) -> RunParams:
    """A :class:`RunParams` with every field cast to its declared type (one compiled
    specialisation); ``law`` is a name of :data:`TAP_LAWS` (checked by the caller,
    :meth:`granarch.Simulation.lift`)."""
    f = float
    return RunParams(f(dt), f(g), f(kn), f(gn), f(ks), f(gs), f(mu), f(width), f(base_y),
                     f(ceiling), f(skin), f(amp), f(wall_w), f(air_speed), bool(has_base),
                     bool(has_left), bool(has_right), bool(track), bool(stop), bool(rebuild),
                     bool(adapt), int(window), int(tap0), int(tap1), int(threads),
                     TAP_LAWS.index(law), bool(has_outlet), f(out_a), f(out_b))
