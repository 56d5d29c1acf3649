"""granarch: tapped two-dimensional granular packings and the arches inside them.

Implements and extends R. Arevalo, D. Maza, L. A. Pugnaloni, Phys. Rev. E 74, 021303 (2006).
Reduced units: disk diameter d, disk mass m, gravity g; time in sqrt(d/g).
"""

from .analysis.arches import (
    arch_labels,
    arch_table,
    arches_per_disk,
    mutual_pairs,
    size_distribution,
)
from .analysis.compare import compare_supports
from .analysis.randomwalk import sample_spans, span_histogram, span_mean, span_variance
from .analysis.static import CRITERIA, stabilizing_pairs, static_supports
from .analysis.structure import find_contacts, packing_fractions, structure
from .engine.params import Box, ContactParams
from .engine.simulation import (
    NotSettledError,
    SettleReport,
    Simulation,
    SimulationError,
    TapReport,
)
from .engine.state import State
from .imaging import ImageError, detect_disks, image_arches, render_bed
from .io.positions_csv import PositionsFileError, read_positions_csv
from .protocol.deposit import deposit, random_initial
from .protocol.silo import Avalanche, Silo, open_outlet

__all__ = [
    "CRITERIA",
    "Avalanche",
    "ImageError",
    "PositionsFileError",
    "arch_labels",
    "arch_table",
    "arches_per_disk",
    "compare_supports",
    "detect_disks",
    "find_contacts",
    "image_arches",
    "mutual_pairs",
    "packing_fractions",
    "read_positions_csv",
    "render_bed",
    "sample_spans",
    "size_distribution",
    "span_histogram",
    "span_mean",
    "span_variance",
    "stabilizing_pairs",
    "static_supports",
    "structure",
    "Box",
    "ContactParams",
    "NotSettledError",
    "SettleReport",
    "Simulation",
    "SimulationError",
    "State",
    "TapReport",
    "deposit",
    "random_initial",
    "Silo",
    "open_outlet",
]
__version__ = "0.1.0"
