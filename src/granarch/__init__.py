"""granarch: tapped two-dimensional granular packings and the arches inside them.

Implements and extends R. Arevalo, D. Maza, L. A. Pugnaloni, Phys. Rev. E 74, 021303 (2006).
Reduced units: disk diameter d, disk mass m, gravity g; time in sqrt(d/g).

The names below are the public API, grouped by layer (``docs/architecture.md``). The
simulation and analysis names are imported with the package; the configs, archives and
experiments (which import HDF5, pandas and Dask) are loaded on first use.
"""

from importlib import import_module as _import_module

from .analysis.arches import (
    arch_labels,
    arch_table,
    arches_per_disk,
    mutual_pairs,
    size_distribution,
)
from .analysis.clog import ArchShape, arch_shape, blocking_arch
from .analysis.compare import compare_supports
from .analysis.contacts import Contacts
from .analysis.randomwalk import sample_spans, span_histogram, span_mean, span_variance
from .analysis.static import CRITERIA, stabilizing_pairs, static_supports
from .analysis.structure import find_contacts, packing_fractions, static_arches, structure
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
from .protocol.silo import Avalanche, Break, Silo, open_outlet

# name -> module, imported when the name is first used
_LAZY = {
    # configs and archives
    "ArchiveError": "io.store",
    "ConfigError": "io.config",
    "RunConfig": "io.config",
    "load_config": "io.config",
    "load_checkpoint": "io.archive",
    "load_tap": "io.archive",
    "read_config": "io.archive",
    "read_taps": "io.archive",
    "load_clog": "io.silo_archive",
    "read_clogs": "io.silo_archive",
    "archive_info": "io.manage",
    # experiments
    "RunInterrupted": "experiments.runner",
    "resume": "experiments.runner",
    "run": "experiments.runner",
    "resume_silo": "experiments.silo",
    "run_silo": "experiments.silo",
    "aggregate": "experiments.ensemble",
    "run_ensemble": "experiments.ensemble",
    "run_demo": "experiments.demo",
    "make_figures": "experiments.figdata",
    "reproduce": "experiments.reproduce",
}

__all__ = [
    # simulation
    "Box",
    "ContactParams",
    "NotSettledError",
    "SettleReport",
    "Simulation",
    "SimulationError",
    "State",
    "TapReport",
    # protocols
    "Avalanche",
    "Break",
    "Silo",
    "deposit",
    "open_outlet",
    "random_initial",
    # analysis
    "CRITERIA",
    "ArchShape",
    "Contacts",
    "arch_labels",
    "arch_shape",
    "arch_table",
    "arches_per_disk",
    "blocking_arch",
    "compare_supports",
    "find_contacts",
    "mutual_pairs",
    "packing_fractions",
    "sample_spans",
    "size_distribution",
    "span_histogram",
    "span_mean",
    "span_variance",
    "stabilizing_pairs",
    "static_arches",
    "static_supports",
    "structure",
    # photographs and measured positions
    "ImageError",
    "PositionsFileError",
    "detect_disks",
    "image_arches",
    "read_positions_csv",
    "render_bed",
    # configs and archives (loaded on first use)
    "ArchiveError",
    "ConfigError",
    "RunConfig",
    "load_config",
    "load_checkpoint",
    "load_tap",
    "read_config",
    "read_taps",
    "load_clog",
    "read_clogs",
    "archive_info",
    # experiments (loaded on first use)
    "RunInterrupted",
    "resume",
    "run",
    "resume_silo",
    "run_silo",
    "aggregate",
    "run_ensemble",
    "run_demo",
    "make_figures",
    "reproduce",
]

__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(_import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
