"""The same seed gives the committed reproduction: the first taps of its first ramp, run again
with the engine of today, have the committed settle steps and structure.

``docs/reproduction/taps.csv`` was written by ``granarch reproduce --standard`` (one row per
tap of each archive). Any change to the engine, the support rules or their exact skip that
changes a single support at a single step changes some tap's settle step count (the rest
clock restarts at every change), so this checks, against a run made before the change, that
speed-ups of the support tracking left the results as they were.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from granarch.experiments.ensemble import child_seeds
from granarch.experiments.reproduce.runs import PRESETS
from granarch.experiments.runner import gamma_schedule, run
from granarch.io import archive as A
from granarch.io.config import RunConfig

TAPS_CSV = Path(__file__).parents[1] / "docs" / "reproduction" / "taps.csv"
TAPS = 25  # Γ = 0 .. 0.32: a few seconds of simulation each


@pytest.mark.slow
def test_first_taps_of_the_committed_standard_ramp(tmp_path):
    plan = PRESETS["standard"]
    committed = pd.read_csv(TAPS_CSV)
    ramp = committed[committed["run"] == "ramp-000"].sort_values("tap").head(TAPS)
    assert len(ramp) == TAPS and (ramp["tap"].to_numpy() == np.arange(TAPS)).all()
    # the config of the standard run's first ramp (experiments.reproduce.runs.run_archives)
    base = RunConfig().replace(**{
        "bed.n": plan.n, "bed.width": plan.width, "seed": plan.seed,
        "protocol.kind": "anneal", "protocol.gamma_max": plan.gamma_max,
        "protocol.dgamma": plan.dgamma, "protocol.cycles": plan.cycles})
    cfg = base.replace(seed=child_seeds(plan.seed, plan.runs)[0])
    assert [g for g, _, _ in gamma_schedule(cfg)[:TAPS]] == pytest.approx(ramp["gamma"])
    # run the first TAPS taps only: the same config, stopped early by a shorter ramp
    short = cfg.replace(**{"protocol.gamma_max": (TAPS - 1) * plan.dgamma,
                           "protocol.dgamma": plan.dgamma})
    out = tmp_path / "ramp.h5"
    run(short, out, progress=False)
    taps = A.read_taps(out).head(TAPS)
    assert (taps["settle_steps"].to_numpy() == ramp["settle_steps"].to_numpy()).all(), (
        "settle steps differ from the committed run")
    assert (taps["n_arches"].to_numpy() == ramp["n_arches"].to_numpy()).all()
    assert (taps["n_without_two_supports"].to_numpy()
            == ramp["n_without_two_supports"].to_numpy()).all()
    for key in ("z_mean", "z_support_direct", "phi_bulk"):  # taps.csv keeps 6 digits
        np.testing.assert_allclose(taps[key], ramp[key], rtol=2e-6, err_msg=key)
