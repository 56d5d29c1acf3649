"""The tap laws: the paper's half sine and the smooth ``A (1 - cos w t)``, against the
motion of one disk on the base worked out by hand."""

from __future__ import annotations

import math

import pytest

import granarch as ga
from granarch.engine import kernel as K
from granarch.engine.runparams import TAP_W
from granarch.io.config import ConfigError, RunConfig


def _disk_on_base(r=0.5):
    sim = ga.Simulation.from_arrays([[1.0, r - 1e-5]], box=ga.Box(width=2.0))
    sim.run(5000)
    return sim


def test_wall_motion_follows_each_law():
    """Offset and velocity of the base: ``A sin(w t)``, ``A w cos(w t)`` and
    ``A (1 - cos(w t))``, ``A w sin(w t)``; at rest outside the tap."""
    sim = _disk_on_base()
    amp, w = 0.3, TAP_W
    for law in ("sine", "cosine"):
        p = sim._run_params(True, False, amp, 100, 400, law=law)
        for step in (100, 150, 333, 400):
            t = (step - 100) * sim.dt
            y, v = K.wall_motion(step, p)
            if law == "sine":
                assert (y, v) == pytest.approx((amp * math.sin(w * t), amp * w * math.cos(w * t)))
            else:
                assert (y, v) == pytest.approx((amp * (1 - math.cos(w * t)),
                                                amp * w * math.sin(w * t)))
        assert K.wall_motion(99, p) == (0.0, 0.0)
        assert K.wall_motion(401, p) == (0.0, 0.0)


def test_cosine_lift_lasts_one_period():
    sim = _disk_on_base()
    assert sim.lift(0.5, law="cosine") == round(2 * math.pi / TAP_W / sim.dt)
    assert sim.lift(0.5) == round(math.pi / TAP_W / sim.dt)


def test_cosine_law_carries_the_disk_without_a_kick():
    """Γ = 0.5 < 1 and no velocity jump: the disk never leaves the base. It rides it at the
    overlap that balances gravity and the base's acceleration, ``m (g + y'') / kn``. The
    acceleration jumps from 0 to Γ g at the start (and back at the end): the damped spring
    answers a step of Γ g by at most twice its static compression, so the disk stays within
    ``2 Γ / kn`` of ``base + r - 1 / kn``, and rises by 2 A at mid-tap. The half sine, with
    its velocity jump ``A w``, throws the disk off the base (checked too)."""
    gamma, r = 0.5, 0.5
    amp = gamma / TAP_W**2
    worst = {}
    for law, period in (("cosine", 2 * math.pi), ("sine", math.pi)):
        sim = _disk_on_base(r)
        kn = sim.params.kn
        nsteps = int(round(period / TAP_W / sim.dt))
        tap0 = sim.step_count
        dev, peak = 0.0, 0.0
        for _ in range(nsteps // 50):
            sim._kernel(50, track=True, stop=False, amp=amp, tap0=tap0, tap1=tap0 + nsteps,
                        law=law)
            base = K.wall_motion(sim.step_count, sim._run_params(True, False, amp, tap0,
                                                                 tap0 + nsteps, law=law))[0]
            dev = max(dev, abs(sim.positions[0, 1] - (base + r - 1.0 / kn)))
            peak = max(peak, sim.positions[0, 1] - r)
        worst[law] = dev
        if law == "cosine":
            assert dev <= 2 * gamma / kn
            assert peak == pytest.approx(2 * amp, abs=2 / kn)
    assert worst["sine"] > 10 * worst["cosine"]


def test_cosine_law_throws_the_disk_above_one_g():
    """Γ = 2: the base decelerates faster than g from ``cos(w t) = -1/Γ`` on, so the disk
    leaves it and flies: it is above the base by more than the overlap at some point."""
    gamma, r = 2.0, 0.5
    amp = gamma / TAP_W**2
    sim = _disk_on_base(r)
    nsteps = int(round(2 * math.pi / TAP_W / sim.dt))
    tap0 = sim.step_count
    gap = 0.0
    for _ in range(nsteps // 50):
        sim._kernel(50, track=True, stop=False, amp=amp, tap0=tap0, tap1=tap0 + nsteps,
                    law="cosine")
        base = K.wall_motion(sim.step_count, sim._run_params(True, False, amp, tap0,
                                                             tap0 + nsteps, law="cosine"))[0]
        gap = max(gap, sim.positions[0, 1] - r - base)
    assert gap > 0.05


def test_bad_tap_law_is_named():
    sim = _disk_on_base()
    with pytest.raises(ValueError, match="law"):
        sim.tap(0.71, law="square")
    with pytest.raises(ConfigError, match="tap_law"):
        RunConfig().replace(**{"protocol.tap_law": "square"})


def test_tap_law_is_stored_only_when_it_is_not_the_papers():
    """Archives of the paper's protocol keep the bytes they had before the key existed; a
    cosine run stores its law and reads it back."""
    sine = RunConfig()
    assert "tap_law" not in sine.to_toml()
    assert RunConfig.from_toml(sine.to_toml()) == sine
    cosine = RunConfig().replace(**{"protocol.tap_law": "cosine"})
    assert 'tap_law = "cosine"' in cosine.to_toml()
    assert RunConfig.from_toml(cosine.to_toml()) == cosine
