"""Synthetic photographs of a bed: the test bench of the detection, ground truth known.

:func:`render_bed` draws a packing (positions, radii, box in d) as a camera would see it:

- the disks and the cell frame (two side walls and the base, ``frame`` d thick; a box with
  an outlet draws the base as its two segments, the opening between them) with
  analytic antialiasing: a pixel's coverage by a disk is ``clip(0.5 + r - dist, 0, 1)``
  from its centre's distance to the disk's centre (the exact area fraction for an edge along
  the pixel grid, and a 50 % level exactly on the edge for any orientation); the coverages
  of the disks and of the frame add (clipped at 1), as the area fractions of bodies that do
  not overlap do, so a pixel on a contact is covered by both bodies;
- ``lighting="back"``: a light box behind the cell, the disks and the frame opaque (they let
  ``transmission`` of the light through); ``"front"``: a dark field, the disks and the frame
  lit from the front, each disk's face slightly darker at its rim and carrying a specular
  highlight up and to the left of its centre;
- an illumination gradient (the light varies linearly across the image by ``gradient`` of
  its mean, from the top-left corner to the bottom-right one);
- a Gaussian point-spread function of ``blur_px`` px (:func:`scipy.ndimage.gaussian_filter`);
- Gaussian noise with a standard deviation of ``contrast / snr``; the result is quantized to
  8 bits.

Pixel ``(row, col)`` has its centre at ``(x, y) = (col, row)`` [px], the convention of
:func:`granarch.imaging.detect.detect_disks`.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np
import pandas as pd
from scipy import ndimage as ndi

__all__ = ["RenderedBed", "render_bed"]


class RenderedBed(NamedTuple):
    """A synthetic photograph and its ground truth.

    Attributes
    ----------
    image : ndarray of uint8, shape (H, W)
    disks : pandas.DataFrame
        ``x_px``, ``y_px``, ``r_px`` [px] of every disk, in the input's order.
    box_px : tuple of float
        (x0, x1, y_base) [px]: inner edges of the left wall, the right wall and the base.
    outlet_px : tuple of float or None
        (a, b) [px]: the edges of the outlet in the base (None without an outlet).
    px_per_d : float
        [px]
    """

    image: np.ndarray
    disks: pd.DataFrame
    box_px: tuple[float, float, float]
    px_per_d: float
    outlet_px: tuple[float, float] | None = None


def _real(name, value, lo=None, positive=False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if lo is not None and v < lo:
        raise ValueError(f"{name} must be >= {lo:g}, got {value!r}")
    return v


def _paint_disk(cov, cx, cy, r, shade=None):
    """Add one antialiased disk (optionally shaded) to ``cov``."""
    H, W = cov.shape
    i0, i1 = max(0, int(cy - r - 2)), min(H, int(cy + r + 3))
    j0, j1 = max(0, int(cx - r - 2)), min(W, int(cx + r + 3))
    if i0 >= i1 or j0 >= j1:
        return
    yy = np.arange(i0, i1)[:, None] - cy
    xx = np.arange(j0, j1)[None, :] - cx
    dist = np.sqrt(xx * xx + yy * yy)
    a = np.clip(0.5 + r - dist, 0.0, 1.0)
    if shade is not None:
        a = a * shade(xx, yy, r)
    cov[i0:i1, j0:j1] += a


def render_bed(positions, radii, box, *, px_per_d: float = 30.0, lighting: str = "back",
               blur_px: float = 1.0, snr: float = 10.0, gradient: float = 0.3,
               frame: float = 0.6, headroom: float = 1.5, transmission: float = 0.12,
               seed: int = 0) -> RenderedBed:
    """A synthetic photograph of a bed (module docstring: what it shows).

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Disk centres [d], box frame (left wall at x = 0, base at y = 0 or ``box.base_y``);
        every disk above the base (a disk that fell through an outlet is not drawn: leave it
        out).
    radii : float or array_like, shape (N,)
        [d]
    box : granarch.Box
        The cell; its ``width`` [d] sets the distance between the walls, its outlet (if any)
        the opening in the base.
    px_per_d : float
        [px] Pixels per disk diameter d (> 0; the detection needs >= 10).
    lighting : {"back", "front"}
    blur_px : float
        [px] Standard deviation of the Gaussian point-spread function (>= 0).
    snr : float
        Contrast between disk and field over the noise's standard deviation (> 0; ``inf``
        for no noise).
    gradient : float
        Relative change of the illumination across the image (0 <= gradient < 1).
    frame : float
        [d] Thickness of the walls and of the base drawn (> 0).
    headroom : float
        [d] Open field drawn above the highest disk (>= 0).
    transmission : float
        Back-lit: fraction of the light that passes through a disk (0 <= t < 1).
    seed : int
        Seed of the noise.

    Returns
    -------
    RenderedBed

    Raises
    ------
    ValueError, TypeError
        A bad argument, named in the message.
    """
    from ..engine.params import Box

    if not isinstance(box, Box):
        raise TypeError(f"box must be a granarch.Box, got {type(box).__name__}")
    pos = np.asarray(positions, float)
    if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] == 0:
        raise ValueError(f"positions must have shape (N, 2) with N >= 1, got {pos.shape}")
    try:
        rad = np.broadcast_to(np.asarray(radii, float), (pos.shape[0],)).copy()
    except ValueError:
        raise ValueError(f"radii must be a number or {pos.shape[0]} numbers") from None
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rad)) and np.all(rad > 0)):
        raise ValueError("positions must be finite and radii finite and > 0")
    below = np.flatnonzero(pos[:, 1] < float(box.base_y))
    if below.size:
        raise ValueError(f"positions: disk {int(below[0])} is below the base (y = "
                         f"{pos[below[0], 1]:g} d); leave out the disks that left the cell")
    s = _real("px_per_d", px_per_d, positive=True)
    if lighting not in ("back", "front"):
        raise ValueError(f"lighting must be 'back' or 'front', got {lighting!r}")
    blur_px = _real("blur_px", blur_px, lo=0.0)
    if isinstance(snr, bool) or not isinstance(snr, numbers.Real) or not snr > 0:
        raise ValueError(f"snr must be > 0 (inf for no noise), got {snr!r}")
    gradient = _real("gradient", gradient, lo=0.0)
    if gradient >= 1:
        raise ValueError(f"gradient must be < 1, got {gradient!r}")
    frame = _real("frame", frame, positive=True)
    headroom = _real("headroom", headroom, lo=0.0)
    transmission = _real("transmission", transmission, lo=0.0)
    if transmission >= 1:
        raise ValueError(f"transmission must be < 1, got {transmission!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")

    y_rel = pos[:, 1] - float(box.base_y)
    top = float(np.max(y_rel + rad)) + headroom
    t = frame * s
    W = int(math.ceil(box.width * s + 2 * t)) + 1
    H = int(math.ceil(top * s + t)) + 1
    x0 = t
    x1 = t + box.width * s
    yb = H - 1 - t
    cx = x0 + pos[:, 0] * s
    cy = yb - y_rel * s
    rp = rad * s

    cov = np.zeros((H, W))
    cols = np.arange(W)[None, :]
    rows = np.arange(H)[:, None]
    walls = np.maximum(np.clip(0.5 + x0 - cols, 0, 1), np.clip(0.5 + cols - x1, 0, 1))
    base = np.clip(0.5 + rows - yb, 0, 1)
    outlet_px = None
    if box.has_outlet:  # the base's two segments: covered left of a and right of b
        a, b = (x0 + e * s for e in box.outlet_edges)
        base = base * np.minimum(np.clip(0.5 + a - cols, 0, 1) + np.clip(0.5 + cols - b, 0, 1),
                                 1.0)
        outlet_px = (float(a), float(b))
    frame_cov = np.maximum(np.broadcast_to(walls, (H, W)), np.broadcast_to(base, (H, W)))

    if lighting == "front":
        def shade(xx, yy, r):
            rho2 = (xx * xx + yy * yy) / (r * r)
            hx, hy = -0.3 * r, -0.3 * r
            hl = np.exp(-((xx - hx) ** 2 + (yy - hy) ** 2) / (2 * (0.12 * r) ** 2))
            return 0.8 * (1.0 - 0.1 * np.minimum(rho2, 1.0)) + 0.6 * hl
    else:
        shade = None
    for k in range(pos.shape[0]):
        _paint_disk(cov, cx[k], cy[k], rp[k], shade)

    u = cols / max(W - 1, 1) + rows / max(H - 1, 1) - 1.0  # -1 .. 1 along the diagonal
    light = 1.0 + 0.5 * gradient * u
    if lighting == "back":
        material = np.minimum(cov + frame_cov, 1.0)
        img = 0.85 * light * (1.0 - (1.0 - transmission) * material)
        contrast = 0.85 * (1.0 - transmission)
    else:
        material = np.minimum(cov + 0.8 * frame_cov, 1.0)
        img = 0.06 + 0.75 * light * material
        contrast = 0.75 * 0.8
    if blur_px > 0:
        img = ndi.gaussian_filter(img, blur_px, mode="nearest")
    if math.isfinite(snr):
        img = img + np.random.default_rng(seed).normal(0.0, contrast / snr, img.shape)
    image = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    disks = pd.DataFrame({"x_px": cx, "y_px": cy, "r_px": rp})
    return RenderedBed(image, disks, (float(x0), float(x1), float(yb)), s, outlet_px)
