"""Reproduce the paper from one command: runs, figures, claims with calibrated verdicts, and
a report.

:func:`reproduce` runs annealing ramps on independent beds and fixed-Γ runs from their end
(:mod:`.runs`), computes every claim of Secs. IV-V per bed and decides it across the
independent beds (:mod:`.beds`, :mod:`.claims`, :mod:`.verdicts`) against smallest effects
fixed in advance (:mod:`.deltas`), with false-positive rates and power measured by Monte
Carlo; it explains the claims it cannot confirm (:mod:`.explain`) and writes ``report.md``,
``claims.json``, ``taps.csv``, the per-configuration tallies and the figures
(:mod:`.report`).
"""

from .beds import BedEstimate, combine_beds, holm
from .claims import MIN_POWER, Claim, claims_table, consistency_checks, fig7_table
from .data import TAP_COLUMNS, ReproData
from .deltas import DELTAS
from .runs import PRESETS, ReproducePlan, estimate_core_hours, reproduce, tap_seconds
from .verdicts import (
    AGREES,
    DISAGREES,
    INCONCLUSIVE,
    NOT_MEASURED,
    WEAKER,
    Ramp,
    calibrate,
    decide_bed_effect,
    decide_bed_equivalent,
    decide_effect,
    decide_equivalent,
)

__all__ = [
    "AGREES",
    "DELTAS",
    "DISAGREES",
    "INCONCLUSIVE",
    "MIN_POWER",
    "NOT_MEASURED",
    "WEAKER",
    "BedEstimate",
    "combine_beds",
    "consistency_checks",
    "decide_bed_effect",
    "decide_bed_equivalent",
    "holm",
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
    "fig7_table",
    "reproduce",
    "tap_seconds",
]
