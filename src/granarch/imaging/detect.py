"""Disks, their radii and the cell from a photograph of a 2D packing.

The pipeline, every image operation from scikit-image or ``scipy.ndimage``:

1. **Read and polarity.** The image becomes grey floats (:func:`skimage.util.img_as_float`,
   :func:`skimage.color.rgb2gray`) and is turned so that the disks are bright: a back-lit
   photograph (dark disks on a bright field) is inverted, a front-lit one (bright disks with
   a specular highlight on a dark field) is kept. ``lighting="auto"`` compares the bottom of
   the image (the base, opaque like the disks) with its top (the open field above the bed):
   a darker bottom means back-lit.
2. **Flat field.** Otsu's threshold (:func:`skimage.filters.threshold_otsu`) on the
   smoothed image (:func:`scipy.ndimage.gaussian_filter`, 1 px) splits disks from field; a
   quadratic surface fitted to each class (robust least squares) gives the local field and
   disk levels, so an illumination gradient drops out: the *coverage* ``c`` is 0 on the
   field and 1 on a disk.
3. **Cell.** The frame (side walls and base) is foreground like the disks: the walls are the
   columns covered from top to base, the base the rows covered across the image. Each inner
   edge is refined to sub-pixel as the median of the per-row (per-column) 50 % crossings of
   ``c``, rows where a disk touches the wall left out; a wall or base that drifts across the
   image by more than 0.5 deg is a tilted photograph and an error. An outlet (a silo's) is
   the one opening in the base's rows, narrower than half the image; its sides come from
   the crossings along the base's rows.
4. **Seeds.** The distance transform of ``c > 0.5`` inside the cell
   (:func:`scipy.ndimage.distance_transform_edt`) peaks at each disk centre with a value
   close to its radius, also for touching disks; :func:`skimage.feature.peak_local_max`
   gives one seed per disk.
5. **Sub-pixel fit.** From each seed, ``n_rays`` rays sample ``c``
   (:func:`scipy.ndimage.map_coordinates`, bilinear); the 50 % crossing on each ray is an edge
   point. Rays that meet a neighbour or a wall before the field (no crossing, or the field not
   reached within 2 px) are left out. A least-squares circle (algebraic fit, one round of
   outlier rejection) through the edge points gives the centre and radius; the fit is done
   twice, the second time from the first fit's centre. A circle whose interior, 1.5 blur
   widths inside its edge, has a coverage under 0.7 anywhere holds a pore and is not one
   disk (a circle fitted across two touching disks, or through a neighbour's edge: a risk
   when few rays see the field, at 20 px per d); like a disk with too few edge points it is
   refitted with the radius of its class.
6. **Radius classes.** The circles' radii are classified (``radius_classes="auto"``: split
   at gaps in the sorted radii; or nearest of given nominal radii; or ``None``: measured
   radii kept); a given ``px_per_d`` that disagrees with the disks by more than 15 % is an
   error.
7. **Model fit** (:mod:`granarch.imaging.refine`). The circles only start it: the
   photograph is fitted as the sum of blurred disks and blurred cell edges, disk by disk, its
   neighbours held. A first sweep fits the blur and every radius: the unit d is the diameter
   of the largest class, so ``px_per_d`` is twice its median fitted radius unless given; then
   the centres, with the classes' radii, and the cell's edges. Each centre's standard error
   ``sigma`` is the fit's.

Coordinates: a pixel ``(row, col)`` has its centre at ``(x, y) = (col, row)`` [px]. The
output is in the box frame of :mod:`granarch.io.positions_csv`: ``x`` from the left wall's
inner edge, ``y`` up from the base [d] (rows grow downwards in the image: gravity is down).
"""

from __future__ import annotations

import math
import numbers
import os
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import ndimage as ndi

from .errors import ImageError
from .refine import fit_blur, refine_disks

__all__ = ["LIGHTINGS", "detect_disks", "read_image"]

LIGHTINGS = ("back", "front", "auto")

_SMOOTH_PX = 1.0  # [px] smoothing before thresholding and sampling
_MIN_RADIUS_PX = 5.0  # [px] smallest disk radius the fit is accurate for
_SCALE_TOL = 0.15  # relative disagreement accepted between a given scale and the disks
_TILT_DEG = 0.5  # [deg] largest drift of a wall or of the base across the image
_RAY_REACH_PX = 7.0  # [px] rays sample the edge from this far inside it to this far outside
_MIN_EDGE_FREE = 10  # edge points for a free circle (centre and radius)
_MIN_EDGE_FIXED = 5  # edge points for a circle of known radius (a caged disk)
_COARSE_SEED_R_PX = 12.0  # [px] disk radius from which seeds come from a 2x coarser grid
_RAY_STEP_PX = 0.45  # [px] about the distance between samples on a ray
# Gauss-Seidel sweeps of the model fit after the one that fits the blur: more move the
# centres of the synthetic beds by under 0.0002 d at 20-40 px per d
_SWEEPS = 1
# a disk's own coverage 1.5 blur widths inside its edge is Phi(1.5) = 0.93; 0.7 leaves four
# standard deviations of the smoothed noise at SNR 5 (0.056): lower is a pore
_INTERIOR_BLURS = 1.5
_INTERIOR_MIN = 0.7


# ----------------------------------------------------------------------------- reading
def read_image(image, path=None) -> tuple[np.ndarray, str]:
    """A photograph as a 2-D float array in [0, 1].

    Parameters
    ----------
    image : path-like or array_like
        A PNG, TIFF or JPEG file (read with imageio, the reader scikit-image uses), or an
        array of shape (H, W) (grey) or (H, W, 3|4) (RGB, RGBA; alpha ignored), any numeric
        dtype.
    path : str, optional
        The name used in error messages for an array.

    Returns
    -------
    grey : ndarray of float64, shape (H, W)
    name : str
        The file, ``path``, or ``"<array>"``.

    Raises
    ------
    ImageError
        Missing or unreadable file, wrong shape, non-finite values, an image under 32 px.
    """
    import imageio.v3 as iio
    from skimage import color, util

    if isinstance(image, (str, os.PathLike)):
        name = str(image)
        p = Path(image)
        if not p.is_file():
            raise ImageError(name, "file not found")
        try:
            # from the bytes: a reader that fails on a broken file would leave it open;
            # imageio's trials of its legacy plugins warn on the way: the reason a file is
            # no image is the one failure, however warnings are set
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arr = iio.imread(p.read_bytes())
        except Exception as exc:  # every reader's failure is the same to the user
            why = " ".join(str(exc).split())
            why = why if len(why) <= 100 else why[:97] + "..."
            raise ImageError(name, f"cannot be read as an image ({type(exc).__name__}: "
                             f"{why})") from None
    else:
        name = "<array>" if path is None else str(path)
        arr = np.asarray(image)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ImageError(name, f"not a numeric image (dtype {arr.dtype})")
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        arr = arr[..., :3]
        arr = color.rgb2gray(util.img_as_float(arr) if arr.dtype != bool else arr.astype(float))
    elif arr.ndim != 2:
        raise ImageError(name, f"expected a grey (H, W) or RGB(A) (H, W, 3|4) image, got shape "
                         f"{arr.shape}")
    if arr.dtype == bool:
        grey = arr.astype(np.float64)
    elif np.issubdtype(arr.dtype, np.integer):
        grey = util.img_as_float(arr).astype(np.float64)
    else:
        grey = np.asarray(arr, np.float64)
    if not np.all(np.isfinite(grey)):
        raise ImageError(name, "the image holds NaN or infinite values")
    if min(grey.shape) < 32:
        raise ImageError(name, f"image of {grey.shape[1]} x {grey.shape[0]} px is too small "
                         "(need at least 32 px each way)")
    return grey, name


# ----------------------------------------------------------------------------- helpers
def _auto_lighting(grey: np.ndarray, name: str) -> str:
    """``"back"`` if the bottom band (the base) is darker than the top band (the field)."""
    H = grey.shape[0]
    k = max(2, H // 50)
    top, bottom = float(np.median(grey[:k])), float(np.median(grey[-k:]))
    span = float(np.percentile(grey, 99) - np.percentile(grey, 1))
    if not span > 0 or abs(top - bottom) < 0.2 * span:
        raise ImageError(name, "cannot tell a back-lit from a front-lit photograph (the "
                         "bottom of the image, where the base is, and its top, the open field "
                         "above the bed, look alike); pass lighting='back' or 'front'")
    return "back" if bottom < top else "front"


def _poly_terms(y: np.ndarray, x: np.ndarray, H: int, W: int) -> np.ndarray:
    u, v = x / max(W - 1, 1) - 0.5, y / max(H - 1, 1) - 0.5
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=-1)


def _surface(values, y, x, H, W) -> np.ndarray:
    """Coefficients of a quadratic surface through ``values`` (one round of 3-sigma
    rejection)."""
    A = _poly_terms(y, x, H, W)
    keep = np.ones(values.shape[0], bool)
    coef = None
    for _ in range(2):
        coef, *_ = np.linalg.lstsq(A[keep], values[keep], rcond=None)
        res = values - A @ coef
        s = 1.4826 * np.median(np.abs(res[keep])) + 1e-12
        keep = np.abs(res) < 3 * s
    return coef


def _eval_surface(coef, H: int, W: int) -> np.ndarray:
    """The quadratic surface of :func:`_poly_terms` on every pixel (broadcast, no grid)."""
    u = (np.arange(W, dtype=float) / max(W - 1, 1) - 0.5)[None, :]
    v = (np.arange(H, dtype=float) / max(H - 1, 1) - 0.5)[:, None]
    a0, a1, a2, a3, a4, a5 = (float(x) for x in coef)
    out = v * (a2 + a4 * u)
    out += a0 + a1 * u + a3 * u * u
    out += a5 * v * v
    return out


def _window_extreme(f: np.ndarray, stride: int, half: int, fn) -> np.ndarray:
    """``fn`` (np.max or np.min) of ``f`` over the (2 half + 1)^2 window around every pixel
    of the grid ``f[::stride, ::stride]`` (edges repeated): a max/min filter evaluated only
    where it is used."""
    if stride == 1:
        filt = ndi.maximum_filter if fn is np.max else ndi.minimum_filter
        return filt(f, size=2 * half + 1, mode="nearest")
    H, W = f.shape
    off = np.arange(-half, half + 1)
    ri = np.clip(np.arange(0, H, stride)[:, None] + off[None, :], 0, H - 1)
    ci = np.clip(np.arange(0, W, stride)[:, None] + off[None, :], 0, W - 1)
    a = fn(f[ri.ravel()].reshape(ri.shape[0], ri.shape[1], W), axis=1)
    return fn(a[:, ci.ravel()].reshape(a.shape[0], ci.shape[0], ci.shape[1]), axis=2)


def _coverage(f: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Coverage ``c`` (0 field, 1 disk) of the smoothed, polarity-turned image, the same
    of the image itself (for the model fit, which wants the noise uncorrelated), and the
    contrast (disk minus field level, median over the image)."""
    from skimage.filters import threshold_otsu

    H, W = f.shape
    fs = ndi.gaussian_filter(f, _SMOOTH_PX, mode="nearest")
    if float(fs.max() - fs.min()) < 1e-6:
        raise ImageError(name, "the image is uniform: no disks found")
    stride = max(1, int(math.sqrt(H * W / 60000)))
    sub = fs[::stride, ::stride]
    t = float(threshold_otsu(sub))
    lo, hi = sub[sub < t], sub[sub >= t]
    if lo.size < 20 or hi.size < 20:
        raise ImageError(name, "no disks found (the image has one grey level)")
    yy, xx = np.mgrid[0:H:stride, 0:W:stride]
    # the levels from pixels 3 px or more from any edge (blur lifts a narrow pore's floor)
    hi_w = _window_extreme(fs, stride, 3, np.max)
    lo_w = _window_extreme(fs, stride, 3, np.min)
    bg, fg = hi_w < t, lo_w > t
    if bg.sum() < 20 or fg.sum() < 20:
        bg, fg = sub < t, sub >= t
    cb = _surface(sub[bg], yy[bg].astype(float), xx[bg].astype(float), H, W)
    cf = _surface(sub[fg], yy[fg].astype(float), xx[fg].astype(float), H, W)
    # the contrast from a coarse grid; the surfaces themselves evaluated exactly
    gy = np.linspace(0, H - 1, min(H, 64))
    gx = np.linspace(0, W - 1, min(W, 64))
    GY, GX = np.meshgrid(gy, gx, indexing="ij")
    T = _poly_terms(GY, GX, H, W)
    contrast = float(np.median(T @ cf - T @ cb))
    if not contrast > 0.02:
        raise ImageError(name, f"no disks found (contrast {contrast:.3g} between disks and "
                         "field is too low)")
    Bf = _eval_surface(cb, H, W)
    span = _eval_surface(cf - cb, H, W)
    np.maximum(span, 0.5 * contrast, out=span)
    c = fs
    c -= Bf
    c /= span
    raw = f - Bf
    raw /= span
    return c, raw, contrast


def _first_crossing(P: np.ndarray, reach: int, level=0.5):
    """Where each profile (rows of ``P``, starting inside the foreground) first falls below
    ``level`` (a number or one per row); valid where it started above, crossed, and fell
    below 0.25 within ``reach`` samples after the crossing. Returns (position in samples,
    valid, slope at the crossing per sample)."""
    lev = np.broadcast_to(np.asarray(level, float), P.shape[:1])[:, None]
    below = P < lev
    j = np.argmax(below, axis=1)
    n, S = P.shape
    rows = np.arange(n)
    ok = below[rows, j] & (j >= 1)
    jm = np.maximum(j - 1, 0)
    a, b = P[rows, jm], P[rows, j]
    d = np.where(a - b > 1e-12, a - b, 1.0)
    pos = jm + np.clip(np.where(ok, (a - lev[:, 0]) / d, 0.0), 0.0, 1.0)
    idx = np.minimum(j[:, None] + np.arange(reach)[None, :], S - 1)
    low = P[rows[:, None], idx].min(axis=1) < 0.25
    return pos, ok & low, a - b, ok & (P[rows[:, None], idx].min(axis=1) < 0.45)


def _longest_run(flags: np.ndarray) -> tuple[int, int]:
    """``(start, stop)`` of the longest run of True in a 1-D bool array ((0, 0) if none)."""
    f = np.r_[False, flags, False].astype(np.int8)
    d = np.diff(f)
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    if starts.size == 0:
        return 0, 0
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def _base_row(row: np.ndarray) -> bool:
    """A row of the base: covered across the image but for at most one opening (an outlet)
    narrower than half the image and away from its sides."""
    W = row.size
    a, b = _longest_run(~row)
    if b - a < 3 or a == 0 or b == W or b - a > W // 2:
        return bool(row.mean() > 0.97)
    return bool(np.delete(row, np.s_[a:b]).mean() > 0.97)


def _frame(c: np.ndarray, name: str):
    """Inner edges of the left wall, the right wall and the base [px], and the edges
    ``(a, b)`` [px] of an outlet in the base (None without one)."""
    H, W = c.shape
    hint = ("; is this a photograph of the cell with gravity pointing down the image "
            "columns? rotate it, or pass box=(x0, x1, y_base) in px")
    fgm = c > 0.5
    k = H - 1
    while k >= 0 and _base_row(fgm[k]):
        k -= 1
    if k == H - 1 or k < H // 4:
        raise ImageError(name, "no cell found: no base (a band of foreground rows across the "
                         "bottom of the image)" + hint)
    cols = fgm[: k + 1].mean(axis=0)
    left = 0
    while left < W and cols[left] > 0.97:
        left += 1
    right = W - 1
    while right >= 0 and cols[right] > 0.97:
        right -= 1
    if left == 0 or right == W - 1 or right - left < W // 4:
        which = ("left wall" if left == 0 else "right wall" if right == W - 1
                 else "cell (the walls are closer than a quarter of the image)")
        raise ImageError(name, f"no cell found: no {which} (a band of foreground columns "
                         "from the top of the image to the base)" + hint)
    # an outlet: the columns open in most of the base's rows
    oa, ob = _longest_run(fgm[k + 1:].mean(axis=0) < 0.5)
    has_outlet = ob - oa >= 3 and oa > left and ob <= right
    S = 10
    r0, r1 = 0, k - 2
    ys = np.arange(r0, r1 + 1)
    xs = np.arange(S) - 2.0

    def edge(pos_rows, axis_start, sign, along_rows):
        if along_rows:  # profiles along x in each row
            Y = np.repeat(pos_rows[:, None], S, 1).astype(float)
            X = axis_start + sign * xs[None, :] + 0.0 * Y
        else:  # profiles along y (upwards) in each column
            X = np.repeat(pos_rows[:, None], S, 1).astype(float)
            Y = axis_start + sign * xs[None, :] + 0.0 * X
        P = ndi.map_coordinates(c, [Y.ravel(), X.ravel()], order=1,
                                mode="nearest").reshape(Y.shape)
        p, ok, _, _ = _first_crossing(P, 3)
        return axis_start + sign * (p - 2.0), ok

    xl, okl = edge(ys, float(left - 1), +1, True)
    xr, okr = edge(ys, float(right + 1), -1, True)
    xcols = np.arange(left + 2, right - 1)
    if has_outlet:  # the base's edge away from the outlet's corners
        xcols = xcols[(xcols < oa - 3) | (xcols >= ob + 3)]
    yb, okb = edge(xcols, float(k + 1), -1, False)
    out = []
    for what, v, ok, t in (("left wall", xl, okl, ys), ("right wall", xr, okr, ys),
                           ("base", yb, okb, xcols)):
        if ok.sum() < 10:
            raise ImageError(name, f"no cell found: the inner edge of the {what} is nowhere "
                             "visible" + hint)
        vv, tt = v[ok], t[ok].astype(float)
        slope = np.polyfit(tt, vv, 1)[0]
        if abs(math.degrees(math.atan(slope))) > _TILT_DEG:
            raise ImageError(name, f"the {what} is tilted by "
                             f"{math.degrees(math.atan(slope)):.2f} deg from the image's "
                             f"{'columns' if what != 'base' else 'rows'} (more than "
                             f"{_TILT_DEG} deg): rotate the photograph so that gravity "
                             "points down the columns")
        out.append(float(np.median(vv)))
    outlet = None
    if has_outlet:
        # the outlet's sides from the base's rows, 2 px clear of its edge and of the image
        band = np.arange(int(math.ceil(out[2])) + 2, H - 2)
        if band.size >= 3:
            ea, oka = edge(band, float(oa - 1), +1, True)
            eb, okb2 = edge(band, float(ob), -1, True)
            if oka.sum() >= 3 and okb2.sum() >= 3:
                outlet = (float(np.median(ea[oka])), float(np.median(eb[okb2])))
    return out[0], out[1], out[2], outlet


def _fit_circles(c, cy, cx, r0, n_rays, half_px=_RAY_REACH_PX):
    """Sub-pixel circles from rays; returns cy, cx, r, rms residual, number of edge points,
    the edge's blur width [px], and the edge points (x, y relative to the start, and which
    rays have one, before the circle's outlier rejection)."""
    N = cy.shape[0]
    th = 2.0 * np.pi * np.arange(n_rays) / n_rays
    cos, sin = np.cos(th), np.sin(th)
    # samples from half_px inside the expected edge (at most 0.55 of the way to the centre)
    # to half_px outside it, about 0.45 px apart: the cost grows with the number of disks,
    # not with their size
    inner = np.maximum(0.45 * r0, r0 - half_px)
    S = int(math.ceil(2.0 * half_px / _RAY_STEP_PX)) + 1
    step = (r0 + half_px - inner) / (S - 1)  # [px] per sample, per disk
    rho = inner[:, None] + step[:, None] * np.arange(S)[None, :]  # (N, S)
    Y = cy[:, None, None] + rho[:, None, :] * sin[None, :, None]
    X = cx[:, None, None] + rho[:, None, :] * cos[None, :, None]
    P = ndi.map_coordinates(c, [Y.ravel(), X.ravel()], order=1, mode="nearest")
    P = P.reshape(N * n_rays, S)
    reach = int(np.maximum(2, np.ceil(4.0 / step)).max())
    pos, ok, _, dip = _first_crossing(P, reach)
    # the local level of each ray: half the disk's level 3 px inside the crossing (a shading
    # of the face the flat field missed drops out); rays on which the field is not reached
    # (a neighbour or a wall closer than about 2 blur widths) are left out
    k_in = np.clip(np.rint(pos - 3.0 / np.repeat(step, n_rays)), 0, S - 1).astype(int)
    rows = np.arange(N * n_rays)
    j_out = np.minimum(np.floor(pos).astype(int)[:, None] + np.arange(reach + 1)[None, :],
                       S - 1)
    c_in = P[rows, k_in]
    c_out = P[rows[:, None], j_out].min(axis=1)
    pos1 = pos
    pos, ok2, drop, _ = _first_crossing(P, reach, 0.5 * c_in)
    strict = ok & ok2 & (c_out < 0.15) & (c_in > 0.7)
    # a disk caged by close neighbours keeps its looser rays (field reached within 4 px)
    few = np.repeat(strict.reshape(N, n_rays).sum(1) < 12, n_rays)
    ok = np.where(few, ok, strict)
    pos = np.where(few, pos1, pos)
    slope = drop / np.maximum(c_in, 1e-6) / np.repeat(step, n_rays)  # [1/px]
    pos = pos.reshape(N, n_rays)
    ok = ok.reshape(N, n_rays)
    re = inner[:, None] + pos * step[:, None]  # [px] edge radius on each ray
    ex = re * cos[None, :]  # relative to the seed
    ey = re * sin[None, :]
    # for a caged disk: every ray that crosses the half level into a dip below 0.45 (a
    # narrow pore: its floor lifted by the blur, the crossing a little outside the edge)
    ok_rays = np.where(ok.sum(1, keepdims=True) < 2 * _MIN_EDGE_FIXED,
                       dip.reshape(N, n_rays), ok)
    re_loose = inner[:, None] + pos1.reshape(N, n_rays) * step[:, None]
    ex_l = np.where(ok, re, re_loose) * cos[None, :]
    ey_l = np.where(ok, re, re_loose) * sin[None, :]
    w = ok.astype(np.float64)
    for _ in range(2):
        a, b, r, res = _kasa(ex, ey, w)
        mad = np.sum(np.abs(res) * w, 1) / np.maximum(w.sum(1), 1)
        w = w * (np.abs(res) < np.maximum(3.0 * 1.2533 * mad, 0.3)[:, None])
    a, b, r, res = _kasa(ex, ey, w)
    n = w.sum(1)
    rms = np.sqrt(np.sum(res * res * w, 1) / np.maximum(n - 3, 1))
    sl = slope[w.ravel() > 0]
    # the edge's width: a Gaussian-blurred step has slope 1 / (sqrt(2 pi) sigma) at its middle
    sigma_edge = float(1.0 / (math.sqrt(2 * math.pi) * np.median(sl))) if sl.size else 0.0
    return cy + b, cx + a, r, rms, n, sigma_edge, (ex_l, ey_l, ok_rays)


def _interior_min(c, cy, cx, r, n_rays=24, n_rings=4):
    """The least coverage of each circle's interior [0-1], sampled on ``n_rings`` rings
    from its centre out to radius ``r`` [px] (bilinear)."""
    th = 2.0 * np.pi * np.arange(n_rays) / n_rays
    rho = r[:, None] * (np.arange(1, n_rings + 1) / n_rings)[None, :]  # (N, rings)
    Y = cy[:, None, None] + rho[:, :, None] * np.sin(th)[None, None, :]
    X = cx[:, None, None] + rho[:, :, None] * np.cos(th)[None, None, :]
    v = ndi.map_coordinates(c, [Y.ravel(), X.ravel()], order=1, mode="nearest")
    return np.minimum(v.reshape(r.shape[0], -1).min(axis=1), c[
        np.clip(np.rint(cy).astype(int), 0, c.shape[0] - 1),
        np.clip(np.rint(cx).astype(int), 0, c.shape[1] - 1)])


def _fixed_radius_centres(ex, ey, ok, radius):
    """Centres of circles of known radius through edge points (relative to the start):
    for disks caged by close neighbours, whose few visible edge points do not fix a free
    circle (robust least squares, :func:`scipy.optimize.least_squares`). Returns the
    offsets (dx, dy) [px], the rms residual [px] and the number of points kept."""
    from scipy.optimize import least_squares

    N = ex.shape[0]
    dx, dy = np.zeros(N), np.zeros(N)
    rms = np.full(N, np.inf)
    n = np.zeros(N)
    for k in range(N):
        px, py = ex[k][ok[k]], ey[k][ok[k]]
        if px.size < _MIN_EDGE_FIXED:
            continue
        R = float(radius[k])

        def res(p, px=px, py=py, R=R):
            return np.hypot(px - p[0], py - p[1]) - R

        sol = least_squares(res, np.zeros(2), loss="soft_l1", f_scale=0.3)
        e = res(sol.x)
        keep = np.abs(e) < max(3.0 * 1.2533 * float(np.mean(np.abs(e))), 0.3)
        if keep.sum() < _MIN_EDGE_FIXED:
            continue
        sol = least_squares(res, sol.x, kwargs={"px": px[keep], "py": py[keep]})
        e = res(sol.x, px[keep], py[keep])
        dx[k], dy[k] = sol.x
        n[k] = keep.sum()
        rms[k] = float(np.sqrt(np.sum(e * e) / max(n[k] - 2, 1)))
    return dx, dy, rms, n


def _caged_fits(sy, sx, ex, ey, ok, Rk, sig_edge, cy, cx, r):
    """Centres of caged disks of class radius ``Rk`` [px] from their seeds ``(sy, sx)`` and
    first-pass edge points, kept when the fit is supported (enough points, a small residual,
    within 0.3 radii of the seed) and does not overlap a fitted disk ``(cy, cx, r)`` (a seed
    on a neck or a double seed). Returns y, x, radius, rms residual, points [px]."""
    dx, dy, frms, fn = _fixed_radius_centres(
        ex, ey, ok, Rk - sig_edge**2 / (2.0 * np.maximum(Rk, 1.0)))
    wy, wx = sy + dy, sx + dx
    acc = (fn >= _MIN_EDGE_FIXED) & (np.hypot(dx, dy) < 0.3 * Rk) & (frms < 0.15 * Rk + 0.5)
    if acc.any():
        from scipy.spatial import cKDTree

        near = cKDTree(np.c_[cx, cy]).query(np.c_[wx, wy], k=1)[1]
        acc &= np.hypot(wx - cx[near], wy - cy[near]) > 0.8 * (Rk + r[near])
    return wy[acc], wx[acc], Rk[acc], frms[acc], fn[acc]


def _kasa(x, y, w):
    """Batched weighted algebraic circle fit x^2 + y^2 + D x + E y + F = 0."""
    z = x * x + y * y
    cols = (x, y, np.ones_like(x))
    M = np.empty(x.shape[:1] + (3, 3))
    v = np.empty(x.shape[:1] + (3,))
    for i in range(3):
        v[:, i] = -np.sum(w * cols[i] * z, 1)
        for j in range(3):
            M[:, i, j] = np.sum(w * cols[i] * cols[j], 1)
    M += np.eye(3)[None] * 1e-9
    sol = np.linalg.solve(M, v[..., None])[..., 0]
    a, b = -0.5 * sol[:, 0], -0.5 * sol[:, 1]
    r = np.sqrt(np.maximum(a * a + b * b - sol[:, 2], 0.0))
    res = np.hypot(x - a[:, None], y - b[:, None]) - r[:, None]
    return a, b, r, res


def _classes_auto(r: np.ndarray, sr: np.ndarray, max_classes: int):
    """Class labels (0 = largest) from gaps in the sorted radii, and whether each class is
    narrow enough to be one nominal size."""
    order = np.argsort(r)
    rs = r[order]
    gaps = np.diff(rs)
    med = float(np.median(r))
    cut = np.flatnonzero(gaps > max(0.06 * med, 1.0))
    # a class holds at least 3 disks and 1 % of them: a lone outlier is no size class
    m = max(3, int(0.01 * r.size))
    cut = cut[(cut + 1 >= m) & (r.size - cut - 1 >= m)]
    if cut.size > max_classes - 1:
        cut = np.sort(cut[np.argsort(gaps[cut])[::-1][: max_classes - 1]])
    while cut.size > 1 and np.min(np.diff(cut)) < m:
        q = int(np.argmin(np.diff(cut)))
        cut = np.delete(cut, q if gaps[cut[q]] < gaps[cut[q + 1]] else q + 1)
    lab_sorted = np.zeros(r.size, np.int64)
    for k in cut:
        lab_sorted[k + 1:] += 1
    lab = np.empty_like(lab_sorted)
    lab[order] = lab_sorted
    K = int(lab.max()) + 1
    lab = K - 1 - lab  # 0 = largest
    narrow = []
    for k in range(K):
        rk = r[lab == k]
        spread = 1.4826 * float(np.median(np.abs(rk - np.median(rk))))
        narrow.append(spread <= max(5.0 * float(np.median(sr[lab == k])), 0.01 * med))
    return lab, narrow


def _positive(name: str, value, lo: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > lo):
        raise ValueError(f"{name} must be finite and > {lo:g}, got {value!r}")
    return v


def _check_box(box, shape):
    """``(x0, x1, y_base, outlet)`` from a given box of 3 numbers, or of 5 with the
    outlet's edges ``a < b`` in the base [px]; a bad one is a ``ValueError`` naming it."""
    try:
        vals = [float(v) for v in box]
    except (TypeError, ValueError):
        vals = []
    if len(vals) not in (3, 5):
        raise ValueError(f"box must be three numbers (x0, x1, y_base) in px, or five with the "
                         f"outlet's edges (x0, x1, y_base, a, b), got {box!r}")
    x0, x1, yb = vals[:3]
    H, W = shape
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"box must be finite, got {box!r}")
    if not (0 <= x0 < x1 <= W - 1):
        raise ValueError(f"box: need 0 <= x0 < x1 <= {W - 1} px (the image width), got "
                         f"x0 = {x0:g}, x1 = {x1:g}")
    if not (0 < yb <= H - 1):
        raise ValueError(f"box: need 0 < y_base <= {H - 1} px (the image height), got "
                         f"y_base = {yb:g}")
    outlet = None
    if len(vals) == 5:
        oa, ob = vals[3:]
        if not x0 <= oa < ob <= x1:
            raise ValueError(f"box: the outlet's edges need x0 <= a < b <= x1, got a = {oa:g}, "
                             f"b = {ob:g}")
        outlet = (oa, ob)
    return x0, x1, yb, outlet


def _classify(r, sig_r_px, cx, cy, nominal, radius_classes, max_classes, px_per_d, name):
    """Radius classes of the circles ``r`` [px]: each disk's class (0 = largest) and
    whether its radius is measured rather than its class's. A given scale or nominal radii
    that disagree with the disks by more than 15 % is an :class:`ImageError`."""
    if nominal is not None:
        if px_per_d is None:
            px0 = 2.0 * float(np.percentile(r, 95)) / (2.0 * nominal[0])
        else:
            px0 = px_per_d
        lab = np.argmin(np.abs(r[:, None] / px0 - nominal[None, :]), axis=1)
        scale = px0
        if px_per_d is None and np.any(lab == 0):
            scale = float(np.median(r[lab == 0])) / nominal[0]
            lab = np.argmin(np.abs(r[:, None] / scale - nominal[None, :]), axis=1)
        off = np.abs(r / scale / nominal[lab] - 1.0)
        if np.any(off > _SCALE_TOL):
            k = int(np.argmax(off))
            raise ImageError(name, f"a disk at ({cx[k]:.0f}, {cy[k]:.0f}) px measures "
                             f"{r[k] / scale:.3f} d in radius, {100 * off[k]:.0f} % from the "
                             f"nearest nominal radius {nominal[lab[k]]:g} d: wrong scale "
                             f"(px_per_d = {scale:.4g} px) or radius classes")
        return lab, np.zeros(r.size, bool)
    if radius_classes is None:
        lab = np.zeros(r.size, np.int64)
        narrow = np.array([False])
    else:
        lab, narrow = _classes_auto(r, sig_r_px, max_classes)
        narrow = np.asarray(narrow, bool)
    big = float(np.median(r[lab == 0]))
    if px_per_d is not None and abs(2.0 * big / px_per_d - 1.0) > _SCALE_TOL:
        raise ImageError(name, f"wrong scale: the largest disks measure {2 * big:.1f} px "
                         f"across, but px_per_d = {px_per_d:g} px makes them "
                         f"{2 * big / px_per_d:.3f} d (d is the diameter of the largest "
                         "disks)")
    return lab, ~narrow[lab]


def _class_radii(r, lab, measured, nominal, px):
    """Each disk's radius [d] (its class's, or its measured ``r`` [px] over ``px``) and the
    class radii [d]. Without nominal radii d is the largest class's diameter: its radius is
    0.5 d and the others' follow from the ratio of the medians (an edge bias common to all
    disks cancels)."""
    if nominal is not None:
        return nominal[lab], [float(v) for v in nominal]
    big = float(np.median(r[lab == 0]))
    classes = [0.5 * float(np.median(r[lab == k])) / big for k in range(int(lab.max()) + 1)]
    return np.where(measured, r / px, np.asarray(classes)[lab]), classes


# ----------------------------------------------------------------------------- public
def detect_disks(image, *, px_per_d: float | None = None, lighting: str = "auto",
                 box=None, radius_classes="auto", max_classes: int = 3, n_rays: int = 64,
                 path=None) -> pd.DataFrame:
    """Disk centres and radii, and the cell, from a photograph (module docstring: method).

    Parameters
    ----------
    image : path-like or array_like
        The photograph (PNG, TIFF, JPEG file or a grey/RGB array). Gravity points down the
        image (rows grow downwards); the cell's side walls and base are in the image unless
        ``box`` is given.
    px_per_d : float, optional
        [px] The diameter d of the largest disks in pixels. Measured when not given; a given
        value that disagrees with the disks by more than 15 % is an error.
    lighting : {"auto", "back", "front"}
        ``"back"``: dark disks on a bright field (back-lit); ``"front"``: bright disks, with or
        without a specular highlight, on a dark field; ``"auto"``: from the base and the field
        above the bed (module docstring).
    box : (x0, x1, y_base) or (x0, x1, y_base, a, b), optional
        [px] Inner edges of the left wall, the right wall and the base, in pixel coordinates
        (x = column, y = row, pixel centres at integers), and the edges ``a < b`` of an
        outlet in the base (a silo's). Detected from the frame when not given.
    radius_classes : "auto", sequence of float, or None
        ``"auto"``: cluster the measured radii into at most ``max_classes`` classes and give
        every disk its class's radius, 0.5 d times the class's median over the largest
        class's median (a class much wider than the measurement error
        is polydisperse: its disks keep their measured radii); a sequence: nominal radii [d],
        each disk gets the nearest one and a disk more than 15 % from it is an error; ``None``:
        every disk keeps its measured radius.
    max_classes : int
        Most classes for ``"auto"`` (>= 1).
    n_rays : int
        Rays per disk for the sub-pixel fit (>= 16).
    path : str, optional
        Name of an array image in error messages.

    Returns
    -------
    pandas.DataFrame
        One row per disk, sorted by height then x. Columns: ``x``, ``y`` [d] (box frame:
        left wall at x = 0, base at y = 0, y up), ``radius`` [d] (the class radius, or the
        measured one), ``radius_class`` (0 = largest), ``r_measured`` [d] (the model fit's
        radius), ``sigma`` [d] (standard error of one coordinate of the centre, from the
        model fit), ``x_px``, ``y_px``, ``r_px`` [px] (image coordinates; ``r_px`` the radius
        used), ``n_edge`` (the edge pixels fitted; for a disk the model fit could not take,
        the edge points of its circle). ``attrs``: ``px_per_d`` [px], ``box_px`` (x0, x1,
        y_base) [px], ``width`` [d], ``lighting``, ``outlet_px`` ((a, b) [px], None without
        an outlet), ``outlet`` ((width, centre x) [d], box frame, or None), ``blur_px`` (the
        fitted blur [px]), ``sigma_pos`` [d] (median ``sigma``), ``radius_classes`` (the
        class radii [d]), ``source``.

    Raises
    ------
    ImageError
        Unreadable file, no disks, no cell (or a tilted one), disks smaller than 5 px in
        radius, a scale or nominal radii that disagree with the disks.
    ValueError, TypeError
        A bad argument, named in the message.
    """
    if lighting not in LIGHTINGS:
        raise ValueError(f"lighting must be one of {', '.join(LIGHTINGS)}, got {lighting!r}")
    if px_per_d is not None:
        px_per_d = _positive("px_per_d", px_per_d)
    if isinstance(max_classes, bool) or not isinstance(max_classes, numbers.Integral) \
            or max_classes < 1:
        raise ValueError(f"max_classes must be an integer >= 1, got {max_classes!r}")
    if isinstance(n_rays, bool) or not isinstance(n_rays, numbers.Integral) or n_rays < 16:
        raise ValueError(f"n_rays must be an integer >= 16, got {n_rays!r}")
    nominal = None
    if isinstance(radius_classes, str):
        if radius_classes != "auto":
            raise ValueError(f"radius_classes must be 'auto', None or nominal radii [d], got "
                             f"{radius_classes!r}")
    elif radius_classes is not None:
        try:
            nominal = np.sort(np.asarray(radius_classes, float).ravel())[::-1]
        except (TypeError, ValueError):
            raise ValueError(f"radius_classes must be 'auto', None or nominal radii [d], got "
                             f"{radius_classes!r}") from None
        if nominal.size == 0 or not np.all(np.isfinite(nominal)) or np.any(nominal <= 0):
            raise ValueError(f"radius_classes: nominal radii must be finite and > 0 [d], got "
                             f"{radius_classes!r}")

    grey, name = read_image(image, path)
    H, W = grey.shape
    # a bad box is an argument error, named before the image's content is judged
    given = _check_box(box, (H, W)) if box is not None else None
    light = _auto_lighting(grey, name) if lighting == "auto" else lighting
    f = 1.0 - grey if light == "back" else grey
    c, c_raw, _ = _coverage(f, name)
    x0, x1, yb, outlet = given if given is not None else _frame(c, name)

    mask = c > 0.5
    inside = np.zeros_like(mask)
    inside[: int(math.floor(yb)) + 1, int(math.ceil(x0)): int(math.floor(x1)) + 1] = True
    if outlet is not None:  # a disk of a clog may hang into the outlet
        inside[:, int(math.ceil(outlet[0])): int(math.floor(outlet[1])) + 1] = True
    mask &= inside
    from skimage.feature import peak_local_max

    def seed_map(k):
        # the distance transform on every k-th pixel, in px: large disks need no finer grid
        # (the fit starts 7 px either side of the edge)
        return ndi.distance_transform_edt(mask[::k, ::k]) * float(k)

    k = 2 if (px_per_d is not None and px_per_d >= 4 * _COARSE_SEED_R_PX) \
        or (px_per_d is None and H * W > 2_000_000) else 1
    dt = seed_map(k)
    if px_per_d is not None:
        r_hint = 0.5 * px_per_d
    else:
        while True:
            p0 = peak_local_max(dt, min_distance=max(1, 3 // k), threshold_abs=3.0,
                                exclude_border=False)
            if p0.shape[0] == 0:
                raise ImageError(name, "no disks found inside the cell")
            r_hint = float(np.percentile(dt[p0[:, 0], p0[:, 1]], 90))
            if k == 1 or r_hint >= 2 * _COARSE_SEED_R_PX:
                break
            k = 1
            dt = seed_map(1)
    if r_hint < _MIN_RADIUS_PX:
        raise ImageError(name, f"the disks are too small for sub-pixel detection (radius "
                         f"about {r_hint:.1f} px; need at least {_MIN_RADIUS_PX:g} px, i.e. "
                         f"{2 * _MIN_RADIUS_PX:g} px per d)")
    seeds = peak_local_max(dt, min_distance=max(2, int(0.35 * r_hint / k)),
                           threshold_abs=max(0.3 * r_hint, 2.0), exclude_border=False)
    if seeds.shape[0] == 0:
        raise ImageError(name, "no disks found inside the cell")
    sy, sx = k * seeds[:, 0].astype(float), k * seeds[:, 1].astype(float)
    r0 = np.maximum(dt[seeds[:, 0], seeds[:, 1]], 0.3 * r_hint)
    n_rays = int(n_rays)
    cy1, cx1, r1, _, n1, _, (ex, ey, ok_rays) = _fit_circles(c, sy, sx, r0, n_rays)
    good1 = (n1 >= _MIN_EDGE_FREE) & np.isfinite(r1) & (r1 > 0.5 * r0) & (r1 < 1.6 * r0 + 1.0)
    idx1 = np.flatnonzero(good1)
    cy, cx, r, rms, n, sig_edge, _ = _fit_circles(c, cy1[good1], cx1[good1], r1[good1],
                                                  n_rays, half_px=5.0)
    # a blurred circle's half-level contour lies sigma^2 / (2 r) inside the circle
    r = r + sig_edge**2 / (2.0 * np.maximum(r, 1.0))
    good = (n >= _MIN_EDGE_FREE) & np.isfinite(r) & (r > 0.25 * r_hint) & (rms < 0.15 * r + 0.5)
    # a circle whose inside reaches down to a pore is not one disk (a circle fitted across
    # two touching disks, or through a neighbour's edge): refitted as caged
    inner_r = np.maximum(r - _INTERIOR_BLURS * max(sig_edge, 0.5), 0.0)
    good &= _interior_min(c, cy, cx, inner_r) > _INTERIOR_MIN
    cy, cx, r, rms, n = cy[good], cx[good], r[good], rms[good], n[good]
    # a disk caged by close neighbours shows too few edge points for a free circle: its
    # centre is fitted with the radius of its class (the free fits' classes; the seed's
    # distance-transform value picks the class), from the first pass's edge points
    strong = idx1[good]
    weak = np.setdiff1d(np.arange(seeds.shape[0]), strong)
    if radius_classes is not None and cy.size >= 3:
        lab_s, _ = _classes_auto(r, rms / np.sqrt(np.maximum(n, 1)), int(max_classes))
        med = np.array([np.median(r[lab_s == q]) for q in range(int(lab_s.max()) + 1)])
        # a free circle more than 15 % off its class is a bad fit: refitted as caged
        off = np.abs(r / med[lab_s] - 1.0) > _SCALE_TOL
        if off.any():
            weak = np.union1d(weak, strong[off])
            cy, cx, r, rms, n = cy[~off], cx[~off], r[~off], rms[~off], n[~off]
    if weak.size and radius_classes is not None and cy.size >= 3:
        Rk = med[np.argmin(np.abs(r0[weak][:, None] - med[None, :]), axis=1)]
        wy, wx, wr, wrms, wn = _caged_fits(sy[weak], sx[weak], ex[weak], ey[weak],
                                           ok_rays[weak], Rk, sig_edge, cy, cx, r)
        cy, cx = np.concatenate([cy, wy]), np.concatenate([cx, wx])
        r, rms, n = np.concatenate([r, wr]), np.concatenate([rms, wrms]), np.concatenate([n, wn])
        # a disk caged so closely that the distance transform has no maximum on it (a small
        # disk among large ones at 20 px per d) is left uncovered by the circles found: the
        # distance transform of what they leave of the mask seeds it
        rest = mask.copy()
        for yc, xc, rc in zip(cy, cx, r, strict=True):
            ya, yb_ = max(int(yc - rc - 2), 0), int(yc + rc + 3)
            xa, xb = max(int(xc - rc - 2), 0), int(xc + rc + 3)
            gy, gx = np.ogrid[ya:yb_, xa:xb]
            rest[ya:yb_, xa:xb] &= (gy - yc) ** 2 + (gx - xc) ** 2 > (rc + 0.5) ** 2
        dt2 = ndi.distance_transform_edt(rest[::k, ::k]) * float(k)
        s2 = peak_local_max(dt2, min_distance=max(2, int(0.35 * med.min() / k)),
                            threshold_abs=max(0.5 * med.min(), 2.0), exclude_border=False)
        if s2.shape[0]:
            y2, x2 = k * s2[:, 0].astype(float), k * s2[:, 1].astype(float)
            d2 = dt2[s2[:, 0], s2[:, 1]]
            R2 = med[np.argmin(np.abs(d2[:, None] - med[None, :]), axis=1)]
            *_, (ex2, ey2, ok2) = _fit_circles(c, y2, x2, R2, n_rays)
            wy, wx, wr, wrms, wn = _caged_fits(y2, x2, ex2, ey2, ok2, R2, sig_edge, cy, cx, r)
            cy, cx = np.concatenate([cy, wy]), np.concatenate([cx, wx])
            r, rms = np.concatenate([r, wr]), np.concatenate([rms, wrms])
            n = np.concatenate([n, wn])
    # one disk, two seeds: both fits land on the same circle; keep the better supported one
    if cy.size > 1:
        from scipy.spatial import cKDTree

        pairs = cKDTree(np.c_[cx, cy]).query_pairs(0.5 * float(np.median(r)),
                                                   output_type="ndarray")
        drop = np.zeros(cy.size, bool)
        for i, j in pairs:
            if not (drop[i] or drop[j]):
                drop[j if n[i] >= n[j] else i] = True
        keep = ~drop
        cy, cx, r, rms, n = cy[keep], cx[keep], r[keep], rms[keep], n[keep]
    if cy.size == 0:
        raise ImageError(name, "no disks found inside the cell")
    sig_px = rms * np.sqrt(2.0 / np.maximum(n, 1))
    sig_r_px = rms / np.sqrt(np.maximum(n, 1))

    # the radius classes from the circles; then the model fit
    # (granarch.imaging.refine): the blur and every radius, the scale from the radii, and
    # the centres with the classes' radii held
    lab, measured = _classify(r, sig_r_px, cx, cy, nominal, radius_classes, int(max_classes),
                              px_per_d, name)
    blur0 = math.sqrt(max(sig_edge**2 - _SMOOTH_PX**2, 0.25))
    frame = (x0, x1, yb) if outlet is None else (x0, x1, yb, *outlet)
    fb = fit_blur(c_raw, cx, cy, r, frame, sigma=blur0)
    rf = np.where(fb["ok"], fb["r_fit"], r)
    px = px_per_d
    if px is None:  # d is the largest class's diameter
        big = float(np.median(rf[lab == 0]))
        px = 2.0 * big if nominal is None else big / nominal[0]
    radius_d, classes = _class_radii(rf, lab, measured, nominal, px)
    fit = refine_disks(c_raw, fb["cx"], fb["cy"], np.where(measured, rf, radius_d * px),
                       frame, sigma=fb["sigma"], fit_r=measured, sweeps=_SWEEPS)
    cx, cy, x0, x1, yb = fit["cx"], fit["cy"], *fit["box_px"][:3]
    refined = fit["n_px"] > 0
    radius_d = np.where(measured, fit["r"] / px, radius_d)
    sig_px = np.where(refined, fit["se"], sig_px)
    n = np.where(refined, fit["n_px"], n)

    x = (cx - x0) / px
    y = (yb - cy) / px
    df = pd.DataFrame({
        "x": x, "y": y, "radius": radius_d, "radius_class": lab.astype(np.int64),
        "r_measured": np.where(measured, fit["r"], rf) / px, "sigma": sig_px / px,
        "x_px": cx, "y_px": cy, "r_px": radius_d * px, "n_edge": n.astype(np.int64),
    })
    df = df.sort_values(["y", "x"], kind="stable").reset_index(drop=True)
    df.attrs.update({
        "px_per_d": float(px), "box_px": (float(x0), float(x1), float(yb)),
        "width": float((x1 - x0) / px), "lighting": light,
        "outlet_px": outlet,
        "outlet": None if outlet is None else (float((outlet[1] - outlet[0]) / px),
                                               float((0.5 * (outlet[0] + outlet[1]) - x0) / px)),
        "sigma_pos": float(np.median(df["sigma"])), "radius_classes": classes,
        "blur_px": float(fb["sigma"]), "source": name,
    })
    return df
