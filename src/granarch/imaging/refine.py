"""Centres refined by fitting a model of the photograph: blurred disks and cell edges.

The circles of :mod:`granarch.imaging.detect` come from half-level crossings along rays,
which a neighbour's blurred edge shifts when it is closer than a few blur widths, and which
leave out the rays that run into a contact. Here every disk is fitted again to the pixels of
its edge band (``|rho - R| <= 3 sigma + 1.5`` px from its centre), with the photograph
modelled as what it is: the sum of blurred disks and blurred cell edges,

    c(p) = a + b [ Phi((R' - |p - c_i|) / sigma) + sum_j Phi((R_j' - |p - c_j|) / sigma)
                   + frame(p) ],

``Phi`` the normal distribution function (the profile of a step blurred by a Gaussian point
spread function of ``sigma`` px), ``R' = R - sigma^2 / (2 R)`` (a blurred circle's level
curves lie that far inside it), ``frame`` the largest of the walls' and the base's blurred
edges. Blur is linear, so two disks that touch are the sum of their blurred images: the
pixels of a contact and of a narrow pore inform the fit instead of being left out. The
offset ``a`` and gain ``b`` of each disk's band absorb what the flat field left of the
illumination and of a shaded rim; pixels inside a neighbour (more than the band's width
inside its edge) or inside the frame are left out.

Each disk's ``(x, y, a, b)`` (and ``R`` where it is measured, not a class's) is a small
Gauss-Newton problem with its neighbours held fixed; the disks are swept in turn
(Gauss-Seidel) until the centres settle. A first sweep also fits ``sigma`` and ``R`` of every
disk: their medians are the blur and the radii the later sweeps hold. The cell's three edges
are fitted the same way, with the disks held. The standard error of each centre is the
Gauss-Newton one, ``sqrt(s^2 (J^T J)^-1)``: at the noise of the photograph it is the
Cramér-Rao bound of an edge, which the rays' crossings are not.

The Gauss-Newton solve of 6 unknowns is written out inside the kernel (a small pivoted
elimination): a LAPACK call per disk from Numba would cost more than the solve.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..jit import jit

__all__ = ["fit_blur", "refine_disks"]

_SQRT2 = math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_BAND_SIGMAS = 3.0  # the band reaches 3 sigma (+ 1.5 px) either side of an edge
_BAND_PX = 1.5
_MIN_PIXELS = 24  # a disk with fewer band pixels keeps its circle
_MAX_ITER = 8  # Gauss-Newton iterations per disk and sweep
_STEP_DONE = 1e-3  # [px] a step shorter than this ends a disk's iterations


@jit
def _cdf(u):
    return 0.5 * math.erfc(-u / _SQRT2)


@jit
def _solve(A, g, n):
    """Solve ``A[:n, :n] x = g[:n]`` in place of ``g`` (partial pivoting); False if
    singular. ``A`` is overwritten."""
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        if not abs(A[p, k]) > 1e-300:
            return False
        if p != k:
            for j in range(n):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
            t = g[k]
            g[k] = g[p]
            g[p] = t
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            for j in range(k, n):
                A[i, j] -= f * A[k, j]
            g[i] -= f * g[k]
    for k in range(n - 1, -1, -1):
        s = g[k]
        for j in range(k + 1, n):
            s -= A[k, j] * g[j]
        g[k] = s / A[k, k]
    return True


@jit
def _level(R, rho, s):
    """The argument ``u`` of a blurred disk's profile ``Phi(u)`` at ``rho`` [px] from its
    centre: ``(R' - rho) / s``, ``R' = R - s^2 / (2 R)`` (radius ``R``, blur ``s`` [px])."""
    return (R - s * s / (2.0 * R) - rho) / s


@jit
def _disks_on(x, y, cx, cy, R, idx, lo, hi, s, w):
    """What the disks ``idx[lo:hi]`` put on pixel (x, y): the sum of their blurred profiles
    where it lies in their edge bands (half width ``w``), and whether it lies deeper inside
    one of them (then no other disk's fit may use it)."""
    o = 0.0
    for q in range(lo, hi):
        j = idx[q]
        dx = x - cx[j]
        dy = y - cy[j]
        if abs(dx) > R[j] + w or abs(dy) > R[j] + w:
            continue
        rj = math.sqrt(dx * dx + dy * dy)
        if rj < R[j] - w:
            return o, True
        if rj < R[j] + w:
            o += _cdf(_level(R[j], rj, s))
    return o, False


@jit
def _gain_ok(b):
    """A band's fitted gain is a disk's or an edge's: between a fifth and five times the
    flat field's."""
    return 0.2 < b < 5.0


@jit
def _frame_cover(x, y, frame, s):
    """The blurred cell frame at pixel (x, y): the largest of the walls' and the base's
    profiles; the base's is the blurred step times the blurred opening ``frame[3:5]`` of an
    outlet (exact for a Gaussian blur, which is separable; infinite without an outlet)."""
    base = _cdf((y - frame[2]) / s) * (_cdf((frame[3] - x) / s) + _cdf((x - frame[4]) / s))
    return max(_cdf((frame[0] - x) / s), _cdf((x - frame[1]) / s), base)


@jit
def _disk_sweeps(c, cx, cy, R, fit_r, ptr, nbr, frame, sigma, fit_sigma, n_sweeps,
                 se, npix, sig_out, r_out):
    """Gauss-Seidel sweeps over the disks (module docstring); updates ``cx``, ``cy`` (and
    ``R`` where ``fit_r``) in place, writes each disk's standard error [px], band pixels,
    fitted blur and radius (``fit_sigma``: the first sweep fits both for every disk)."""
    H, W = c.shape
    N = cx.shape[0]
    s = sigma
    w = _BAND_SIGMAS * s + _BAND_PX  # every band's half width
    r_max = 0.0
    for i in range(N):
        r_max = max(r_max, R[i])
    # an annulus of half width w around the largest radius a fit may reach (1.5 R); a band
    # that still would not fit (a measured radius grown over sweeps) keeps its first pixels
    m = int(2.0 * math.pi * (1.5 * r_max + w) * (2.0 * w + 2.0)) + 64
    PX = np.empty(m)
    PY = np.empty(m)
    V = np.empty(m)
    O = np.empty(m)
    A = np.zeros((6, 6))
    Ak = np.zeros((6, 6))
    g = np.zeros(6)
    Jr = np.zeros(6)
    for sweep in range(n_sweeps):
        full = fit_sigma and sweep == 0
        for i in range(N):
            Ri = R[i]
            xi = cx[i]
            yi = cy[i]
            # the band's pixels, with what the neighbours and the frame put on them
            n = 0
            r0 = max(int(math.floor(yi - Ri - w)), 0)
            r1 = min(int(math.ceil(yi + Ri + w)), H - 1)
            for row in range(r0, r1 + 1):
                dy = row - yi
                q_out = (Ri + w) ** 2 - dy * dy
                if q_out <= 0.0:
                    continue
                h_out = math.sqrt(q_out)
                q_in = (Ri - w) ** 2 - dy * dy if Ri > w else -1.0
                h_in = math.sqrt(q_in) if q_in > 0.0 else -1.0
                c0 = max(int(math.ceil(xi - h_out)), 0)
                c1 = min(int(math.floor(xi + h_out)), W - 1)
                for col in range(c0, c1 + 1):
                    dx = col - xi
                    if h_in > 0.0 and abs(dx) < h_in:
                        continue
                    fr = 0.0
                    if col < frame[0] + w or col > frame[1] - w or row > frame[2] - w:
                        # near the frame (the outlet's sides lie below the base's edge)
                        fr = _frame_cover(col, row, frame, s)
                        if fr > 0.5:
                            continue
                    o, inside = _disks_on(col, row, cx, cy, R, nbr, ptr[i], ptr[i + 1], s, w)
                    if inside or n == m:
                        continue
                    PX[n] = col
                    PY[n] = row
                    V[n] = c[row, col]
                    O[n] = fr + o
                    n += 1
            npix[i] = n
            if n < _MIN_PIXELS:
                continue
            # unknowns: x, y, a, b, then R (fit_r or a full sweep), then sigma (full sweep)
            p = 6 if full else (5 if fit_r[i] else 4)
            ai = 0.0
            bi = 1.0
            ri = Ri
            si = s
            x = xi
            y = yi
            ss = 0.0
            ok = True
            for it in range(_MAX_ITER):
                for u1 in range(6):
                    g[u1] = 0.0
                    for u2 in range(6):
                        A[u1, u2] = 0.0
                ss = 0.0
                for k in range(n):
                    ex = PX[k] - x
                    ey = PY[k] - y
                    rho = math.sqrt(ex * ex + ey * ey) + 1e-12
                    u = _level(ri, rho, si)
                    ph = _INV_SQRT_2PI * math.exp(-0.5 * u * u)
                    cov = _cdf(u) + O[k]
                    res = V[k] - (ai + bi * cov)
                    ss += res * res
                    Jr[0] = bi * ph * ex / (rho * si)
                    Jr[1] = bi * ph * ey / (rho * si)
                    Jr[2] = 1.0
                    Jr[3] = cov
                    Jr[4] = bi * ph * (1.0 / si + si / (2.0 * ri * ri))
                    Jr[5] = bi * ph * (-(ri - rho) / (si * si) - 1.0 / (2.0 * ri))
                    for u1 in range(p):
                        g[u1] += Jr[u1] * res
                        for u2 in range(u1 + 1):
                            A[u1, u2] += Jr[u1] * Jr[u2]
                for u1 in range(p):
                    for u2 in range(p):
                        if u2 > u1:
                            A[u1, u2] = A[u2, u1]
                        Ak[u1, u2] = A[u1, u2]  # the normal matrix at this estimate
                if it == _MAX_ITER - 1:
                    break
                if not _solve(A, g, p):
                    ok = False
                    break
                step = math.sqrt(g[0] * g[0] + g[1] * g[1])
                if step > 1.0:  # a Gauss-Newton step of over a pixel: go a pixel
                    for u1 in range(p):
                        g[u1] /= step
                x += g[0]
                y += g[1]
                ai += g[2]
                bi += g[3]
                if p >= 5:
                    ri = min(max(ri + g[4], 0.5 * Ri), 1.5 * Ri)
                if p == 6:
                    si = min(max(si + g[5], 0.3), 5.0)
                if step < _STEP_DONE:
                    break  # Ak and ss describe the estimate to within the step
            if not ok or not _gain_ok(bi) or (x - xi) ** 2 + (y - yi) ** 2 > (0.25 * Ri) ** 2:
                npix[i] = 0
                continue
            cx[i] = x
            cy[i] = y
            sig_out[i] = si
            r_out[i] = ri
            if fit_r[i] and not full:
                R[i] = ri
            # the centre's standard error: the x and y entries of (J^T J)^-1, times s^2
            s2 = ss / max(n - p, 1)
            var_x = var_y = 0.0
            solved = True
            for axis in range(2):
                for u1 in range(p):
                    g[u1] = 0.0
                g[axis] = 1.0
                A[:p, :p] = Ak[:p, :p]
                solved = _solve(A, g, p) and solved
                if axis == 0:
                    var_x = g[0]
                else:
                    var_y = g[1]
            if solved and var_x > 0.0 and var_y > 0.0:
                se[i] = math.sqrt(0.5 * (var_x + var_y) * s2)


@jit
def _edge_fit(c, which, frame, cx, cy, R, sigma):
    """Refit one edge of the cell (0 left wall, 1 right wall, 2 base) to its band of pixels,
    the disks held; returns the edge [px] (unchanged when the fit fails)."""
    H, W = c.shape
    s = sigma
    w = _BAND_SIGMAS * s + _BAND_PX
    e0 = frame[which]
    every = np.arange(cx.shape[0])
    # the band: across the edge from e0 - w to e0 + w, along it between the other edges
    lo, hi = max(int(math.ceil(e0 - w)), 0), int(math.floor(e0 + w))
    if which == 2:
        hi = min(hi, H - 1)
        o_lo, o_hi = int(math.ceil(frame[0] + w)), min(int(math.floor(frame[1] - w)), W - 1)
    else:
        hi = min(hi, W - 1)
        o_lo, o_hi = 0, min(int(math.floor(frame[2] - w)), H - 1)
    o_lo = max(o_lo, 0)
    m = max((hi - lo + 1) * (o_hi - o_lo + 1), 1)
    T = np.empty(m)  # [px] across the edge
    V = np.empty(m)
    O = np.empty(m)
    n = 0
    for t in range(o_lo, o_hi + 1):
        if which == 2 and frame[3] - w < t < frame[4] + w:
            continue  # the outlet, and its corners
        for k in range(lo, hi + 1):
            x = float(t) if which == 2 else float(k)
            y = float(k) if which == 2 else float(t)
            o, inside = _disks_on(x, y, cx, cy, R, every, 0, every.shape[0], s, w)
            if inside:
                continue
            T[n] = k
            V[n] = c[k, t] if which == 2 else c[t, k]
            O[n] = o
            n += 1
    if n < _MIN_PIXELS:
        return e0
    # the edge's profile: Phi((e - x) / s) for the left wall, Phi((x - e) / s) for the right
    # one and the base (rows grow downwards, into the base)
    sign = 1.0 if which == 0 else -1.0
    e = e0
    a = 0.0
    b = 1.0
    A = np.zeros((3, 3))
    g = np.zeros(3)
    for _ in range(_MAX_ITER):
        A[:, :] = 0.0
        g[:] = 0.0
        for q in range(n):
            u = sign * (e - T[q]) / s
            cov = _cdf(u) + O[q]
            res = V[q] - (a + b * cov)
            J0 = sign * b * _INV_SQRT_2PI * math.exp(-0.5 * u * u) / s
            J2 = cov
            g[0] += J0 * res
            g[1] += res
            g[2] += J2 * res
            A[0, 0] += J0 * J0
            A[0, 1] += J0
            A[0, 2] += J0 * J2
            A[1, 1] += 1.0
            A[1, 2] += J2
            A[2, 2] += J2 * J2
        A[1, 0] = A[0, 1]
        A[2, 0] = A[0, 2]
        A[2, 1] = A[1, 2]
        if not _solve(A, g, 3):
            return e0
        step = min(max(g[0], -1.0), 1.0)
        e += step
        a += g[1]
        b += g[2]
        if abs(step) < _STEP_DONE:
            break
    if abs(e - e0) > 2.0 or not _gain_ok(b):
        return e0
    return e


def _band(sigma):
    """[px] The half width of an edge's band for a blur of ``sigma`` [px]."""
    return _BAND_SIGMAS * float(sigma) + _BAND_PX


def _neighbours(cx, cy, R, reach):
    """CSR lists of the disks whose edge bands can meet: ``ptr`` (N + 1) and ``nbr``."""
    N = cx.shape[0]
    if N < 2:
        return np.zeros(N + 1, np.int64), np.zeros(0, np.int64)
    pairs = cKDTree(np.c_[cx, cy]).query_pairs(2.0 * float(R.max()) + 2.0 * reach + 1.0,
                                               output_type="ndarray")
    i = np.r_[pairs[:, 0], pairs[:, 1]]
    j = np.r_[pairs[:, 1], pairs[:, 0]]
    order = np.argsort(i, kind="stable")
    ptr = np.searchsorted(i[order], np.arange(N + 1)).astype(np.int64)
    return ptr, j[order].astype(np.int64)


def _edges(c, frame, cx, cy, R, sigma, reach):
    """Refit the cell's three edges in place, each with the disks that reach its band."""
    gaps = (cx - R - frame[0], frame[1] - cx - R, frame[2] - cy - R)
    for which in range(3):
        near = gaps[which] < 2.0 * reach + 1.0
        frame[which] = _edge_fit(c, which, frame, cx[near], cy[near], R[near], sigma)


def _start(c, cx, cy, r, box_px):
    c = np.ascontiguousarray(c, np.float64)
    cx = np.array(cx, np.float64)
    cy = np.array(cy, np.float64)
    R = np.array(r, np.float64)
    if not (cx.shape == cy.shape == R.shape and cx.ndim == 1):
        raise ValueError(f"cx, cy and r must have one shape (N,), got {cx.shape}, "
                         f"{cy.shape}, {R.shape}")
    frame = np.array(box_px, np.float64).ravel()
    if frame.shape == (3,):  # no outlet: an opening at infinity
        frame = np.r_[frame, np.inf, np.inf]
    if frame.shape != (5,):
        raise ValueError(f"box_px must be (x0, x1, y_base) or (x0, x1, y_base, a, b) with "
                         f"the outlet's edges, got {box_px!r}")
    return c, cx, cy, R, frame


def fit_blur(c, cx, cy, r, box_px, *, sigma: float = 1.0):
    """The photograph's blur and every disk's radius, fitted with its centre (one sweep of
    the model fit, module docstring).

    Parameters
    ----------
    c : ndarray, shape (H, W)
        The flat-fielded coverage of the photograph, unsmoothed (0 field, 1 disk).
    cx, cy, r : ndarray, shape (N,)
        [px] Starting centres (image coordinates: x = column, y = row) and radii.
    box_px : (x0, x1, y_base) or (x0, x1, y_base, a, b)
        [px] Inner edges of the left wall, the right wall and the base, and the edges of an
        outlet in the base.
    sigma : float
        [px] Starting blur.

    Returns
    -------
    dict
        ``cx``, ``cy`` [px] (the sweep's centres; a disk whose fit fails keeps its start),
        ``r_fit`` [px] (NaN where the fit failed), ``sigma`` [px] (the median blur; the start
        if no fit succeeded), ``ok`` (bool, the disks fitted).
    """
    c, cx, cy, R, frame = _start(c, cx, cy, r, box_px)
    N = cx.shape[0]
    se, npix = np.full(N, np.inf), np.zeros(N, np.int64)
    sig, r_fit = np.full(N, np.nan), np.full(N, np.nan)
    # the first sweep's blur may grow: the bands' reach at twice the start
    ptr, nbr = _neighbours(cx, cy, R, _band(2.0 * sigma))
    _disk_sweeps(c, cx, cy, R, np.zeros(N, np.bool_), ptr, nbr, frame, float(sigma), True, 1,
                 se, npix, sig, r_fit)
    ok = npix > 0
    return {"cx": cx, "cy": cy, "r_fit": np.where(ok, r_fit, np.nan),
            "sigma": float(np.median(sig[ok])) if ok.any() else float(sigma), "ok": ok}


def refine_disks(c, cx, cy, r, box_px, *, sigma: float, fit_r=None, sweeps: int = 3):
    """Centres (and measured radii) refined against the model of the photograph, the blur
    held; the cell's edges refitted before and after.

    Parameters
    ----------
    c : ndarray, shape (H, W)
        The flat-fielded coverage of the photograph, unsmoothed (0 field, 1 disk).
    cx, cy, r : ndarray, shape (N,)
        [px] Starting centres (image coordinates: x = column, y = row) and radii.
    box_px : (x0, x1, y_base) or (x0, x1, y_base, a, b)
        [px] Inner edges of the left wall, the right wall and the base, and the edges of an
        outlet in the base.
    sigma : float
        [px] The blur (:func:`fit_blur`).
    fit_r : ndarray of bool, shape (N,), optional
        The disks whose radius is measured (polydisperse, or no classes); the others keep
        ``r`` (their class's radius). Default: none.
    sweeps : int
        Gauss-Seidel sweeps (>= 1).

    Returns
    -------
    dict
        ``cx``, ``cy``, ``r`` [px] (refined; a disk whose fit fails keeps its start),
        ``se`` [px] (standard error of each coordinate of the centre; inf where not
        refined), ``n_px`` (band pixels fitted, 0 where not refined), ``box_px`` (the cell's
        refitted edges [px], the outlet's as given).
    """
    c, cx, cy, R, frame = _start(c, cx, cy, r, box_px)
    N = cx.shape[0]
    fit_r = np.zeros(N, np.bool_) if fit_r is None else np.asarray(fit_r, np.bool_).copy()
    if fit_r.shape != (N,):
        raise ValueError(f"fit_r must have shape ({N},), got {fit_r.shape}")
    if not (isinstance(sweeps, int) and sweeps >= 1):
        raise ValueError(f"sweeps must be an integer >= 1, got {sweeps!r}")
    se, npix = np.full(N, np.inf), np.zeros(N, np.int64)
    reach = _band(sigma)
    ptr, nbr = _neighbours(cx, cy, R, reach)
    _edges(c, frame, cx, cy, R, float(sigma), reach)
    _disk_sweeps(c, cx, cy, R, fit_r, ptr, nbr, frame, float(sigma), False, int(sweeps), se,
                 npix, np.full(N, np.nan), np.full(N, np.nan))
    _edges(c, frame, cx, cy, R, float(sigma), reach)
    return {"cx": cx, "cy": cy, "r": R, "se": np.where(npix > 0, se, np.inf), "n_px": npix,
            "box_px": tuple(float(v) for v in frame[:3]) + (
                () if not np.isfinite(frame[3]) else (float(frame[3]), float(frame[4])))}
