"""Reproduce the paper from one command: runs, figures, claims with calibrated verdicts, and
a report.

:func:`reproduce` runs annealing ramps on independent beds and fixed-Γ runs from their end
(:mod:`.runs`), computes every claim of Secs. IV-V as a statistical test whose false-positive
rate and power are measured by Monte Carlo (:mod:`.claims`, :mod:`.verdicts`), explains the
claims it cannot confirm (:mod:`.explain`), and writes ``report.md``, ``claims.json``,
``taps.csv`` and the figures (:mod:`.report`).
"""

from .claims import MIN_POWER, Claim, claims_table, fig7_table
from .data import TAP_COLUMNS, ReproData
from .runs import PRESETS, ReproducePlan, estimate_core_hours, reproduce, tap_seconds
from .verdicts import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    Ramp,
    calibrate,
    decide_effect,
    decide_equivalent,
    extremum_contrast,
)

__all__ = [
    "AGREES",
    "DISAGREES",
    "INCONCLUSIVE",
    "MIN_POWER",
    "PRESETS",
    "TAP_COLUMNS",
    "Claim",
    "Ramp",
    "ReproData",
    "ReproducePlan",
    "calibrate",
    "claims_table",
    "decide_effect",
    "decide_equivalent",
    "estimate_core_hours",
    "extremum_contrast",
    "fig7_table",
    "reproduce",
    "tap_seconds",
]
