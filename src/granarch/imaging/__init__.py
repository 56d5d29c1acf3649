"""Arches from photographs of real 2D packings: disk detection (scikit-image), synthetic
photographs with known ground truth, the arches of a photograph by the static criteria.

Layer: above ``granarch.plots`` (the overlay draws with matplotlib), below
``granarch.experiments`` (the series of photographs, ``granarch image``).
"""

from .accuracy import arch_agreement, arches_held, match_disks
from .arches import (
    ImageArches,
    arch_confidence,
    contact_tolerance,
    image_arches,
    image_box,
    positions_arches,
)
from .detect import LIGHTINGS, detect_disks, read_image
from .errors import ImageError
from .overlay import draw_overlay
from .synthetic import RenderedBed, render_bed

__all__ = ["LIGHTINGS", "ImageArches", "ImageError", "RenderedBed", "arch_agreement",
           "arch_confidence", "arches_held", "contact_tolerance", "detect_disks", "draw_overlay",
           "image_arches", "image_box", "match_disks", "positions_arches", "read_image",
           "render_bed"]
