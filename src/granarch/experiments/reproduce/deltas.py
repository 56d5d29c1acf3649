"""The smallest effect each claim's wording allows, fixed before the run, in absolute units.

Every verdict of the reproduction compares a measured effect with the value here; nothing
is derived from the data being judged (a δ taken from the measured curve grows or shrinks
with the sample and with a single odd bed). The values that scale a "slight" change or a
"range" are 10 % of the scale measured in the 2-bed standard run of the same protocol made
before this table was fixed (φ falls by 0.059 from Γ ≈ 0 to its minimum, ⟨z⟩ by 1.25,
⟨z⟩_support by 0.28, arches per disk rise by 0.061; the range of φ along the reversible
branch is 0.060, of arches per disk 0.070; arches with s ≥ 3 per disk at Γ = 4.99: 0.084).
The report cites this module; change a value only before a run, never after looking at it.

Each entry: ``value`` (the δ, or the tolerance of an "≈" claim), ``unit``, ``why``; "≈"
claims also have ``target``; claims on ln n(s) have ``s_max``, the largest size fitted (the
curvature's δ bends ln n(s) by a factor 2 over ``s = 2 .. s_max``).
"""

from __future__ import annotations

import math

__all__ = ["DELTAS", "delta"]

_LN2 = math.log(2.0)

DELTAS: dict[str, dict] = {
    "z_support_low": {"target": 3.5, "value": 0.1, "unit": "contacts per disk",
                      "why": "'≈ 3.5' read as 3.5 ± 0.1"},
    "zs_narrower": {"value": 0.125, "unit": "contacts per disk",
                    "why": "10 % of the fall of ⟨z⟩ (1.25) from Γ ≈ 0 to its minimum"},
    "phi_minimum": {"value": 0.006, "unit": "packing fraction",
                    "why": "a 'slight' rise: 10 % of the fall of φ (0.059)"},
    "z_minimum": {"value": 0.125, "unit": "contacts per disk",
                  "why": "a 'slight' rise: 10 % of the fall of ⟨z⟩ (1.25)"},
    "z_support_minimum": {"value": 0.028, "unit": "contacts per disk",
                          "why": "a 'slight' rise: 10 % of the fall of ⟨z⟩_support (0.28)"},
    "arches_peak": {"value": 0.006, "unit": "arches per disk",
                    "why": "a 'slight' fall: 10 % of the rise of arches per disk (0.061)"},
    "irreversible_below": {"value": 0.006, "unit": "packing fraction",
                           "why": "10 % of the range of φ along the reversible branch (0.060)"},
    "branches_merge": {"target": 0.0, "value": 0.006, "unit": "packing fraction",
                       "why": "within 10 % of the range of φ (0.060)"},
    "phi_dense_vs_loose": {"value": 0.006, "unit": "packing fraction",
                           "why": "10 % of the range of φ along the reversible branch (0.060)"},
    "more_arches_loose": {"value": 0.007, "unit": "arches per disk",
                          "why": "10 % of the range of arches per disk (0.070)"},
    "large_arches_loose": {"value": 0.008, "unit": "arches (s ≥ 3) per disk",
                           "why": "10 % of the value at Γ = 4.99 (0.084)"},
    "two_disk_majority_0.71": {"target": 0.5, "value": 0.1, "unit": "fraction of arches",
                               "why": "'most': at least 60 % of the arches"},
    "largest_arch_4.99": {"target": 6.0, "value": 1.0, "unit": "disks",
                          "why": "'up to six' read as 6 ± 1"},
    "ns_concave_0.71": {"s_max": 6, "value": 4 * _LN2 / 16, "unit": "1 / size²",
                        "why": "bends ln n(s) by a factor 2 over s = 2..6: |c| ≥ 4 ln 2 / 4²"},
    "ns_concave_4.99": {"s_max": 9, "value": 4 * _LN2 / 49, "unit": "1 / size²",
                        "why": "bends ln n(s) by a factor 2 over s = 2..9: |c| ≥ 4 ln 2 / 7²"},
    "spans_discrete_0.71": {"value": 0.10, "unit": "fraction of spans",
                            "why": "10 points more of the spans on lattice values than the "
                                   "random-walk model"},
    "spans_discrete_4.99": {"value": 0.10, "unit": "fraction of spans",
                            "why": "10 points more of the spans on lattice values than the "
                                   "random-walk model"},
    "random_matches_4.99": {"target": 1.0, "value": 0.15, "unit": "ratio found / true",
                            "why": "±15 %"},
    "lowest_fewer_4.99": {"value": 0.15, "unit": "ratio found / true",
                          "why": "at least 15 % fewer"},
    "random_over_0.71": {"value": 0.15, "unit": "ratio found / true",
                         "why": "by at least 15 %"},
    "lowest_under_0.71": {"value": 0.15, "unit": "ratio found / true",
                          "why": "by at least 15 %"},
    "fig7": {"value": 0.15, "unit": "ratio found / true",
             "why": "a static criterion matches the truth size by size within ±15 %"},
}


def delta(cid: str) -> dict:
    """The entry of claim ``cid`` (KeyError naming it and the known ids if missing)."""
    try:
        return DELTAS[cid]
    except KeyError:
        raise KeyError(f"no smallest effect fixed for claim {cid!r}; known: "
                       f"{', '.join(DELTAS)}") from None
