"""Compare static-criterion supports with the dynamic truth (paper Sec. V, Fig. 7)."""

from __future__ import annotations

import numpy as np

from .arches import _as_supports, _mutual_pairs, arch_labels, size_distribution
from .stats import pad_counts

__all__ = ["compare_supports"]


def _arches_found(lab_t: np.ndarray, lab_g: np.ndarray, n_true: int) -> int:
    """Number of true arches (labels 1..n_true of ``lab_t``) whose disk set is exactly one
    guessed arch: all members carry the same guessed label g > 0 and arch g has no other
    disk. One pass over the disks (no loop over arches)."""
    in_arch = lab_t > 0
    kt, kg = lab_t[in_arch], lab_g[in_arch]
    gmin = np.full(n_true + 1, np.iinfo(np.int64).max, dtype=np.int64)
    gmax = np.full(n_true + 1, -1, dtype=np.int64)
    np.minimum.at(gmin, kt, kg)
    np.maximum.at(gmax, kt, kg)
    size_t = np.bincount(lab_t, minlength=n_true + 1)
    size_g = np.bincount(lab_g, minlength=1)
    one = (gmin == gmax) & (gmax > 0)
    one[0] = False
    same_size = size_g[np.where(one, gmax, 0)] == size_t
    return int(np.count_nonzero(one & same_size))


def compare_supports(true_left, true_right, guess_left, guess_right) -> dict:
    """How well a static guess of the supports reproduces the dynamic ones.

    Parameters
    ----------
    true_left, true_right : array_like of int, shape (N,)
        Supports from the deposition history (the truth).
    guess_left, guess_right : array_like of int, shape (N,)
        Supports from a static criterion (:func:`granarch.analysis.static.static_supports`).

    Returns
    -------
    dict
        - ``fraction_exact``: fraction of the ``N`` disks whose two supports are both right,
          side by side: ``left`` equal and ``right`` equal, so a left-wall pair ``(-1, j)``
          and a right-wall pair ``(j, -1)`` differ (nan for ``N = 0``).
        - ``n_mutual_true``, ``n_mutual_guess``, ``n_mutual_common``: mutually stable pairs.
        - ``precision``: common / guessed mutual pairs; ``recall``: common / true ones (nan
          when the denominator is 0).
        - ``fraction_arches_found``: fraction of the true arches whose disk set the guess
          reproduces exactly (nan without true arches).
        - ``s``: sizes ``1..s_max``; ``n_s_true``, ``n_s_guess``: n(s) padded with zeros to
          the same length ``s_max`` (index 0 = s 1, the disks in no arch).
    """
    tl, tr = _as_supports(true_left, true_right)
    gl, gr = _as_supports(guess_left, guess_right)
    if tl.shape != gl.shape:
        raise ValueError(f"truth has {tl.size} disks, guess {gl.size}")
    N = tl.size
    nan = float("nan")
    # ordered: (-1, j) (left wall, disk on the right) is not (j, -1) (disk, right wall)
    exact = (tl == gl) & (tr == gr)

    mt = _mutual_pairs(tl, tr)
    mg = _mutual_pairs(gl, gr)
    key_t = mt[:, 0] * max(N, 1) + mt[:, 1]
    key_g = mg[:, 0] * max(N, 1) + mg[:, 1]
    common = int(np.isin(key_g, key_t).sum())

    lab_t = arch_labels(tl, tr)
    lab_g = arch_labels(gl, gr)
    n_true = int(lab_t.max()) if N else 0
    found = _arches_found(lab_t, lab_g, n_true)

    ns_t, ns_g = pad_counts([size_distribution(lab_t), size_distribution(lab_g)],
                            dtype=np.int64)
    return {
        "fraction_exact": float(exact.mean()) if N else nan,
        "n_mutual_true": int(mt.shape[0]),
        "n_mutual_guess": int(mg.shape[0]),
        "n_mutual_common": common,
        "precision": common / mg.shape[0] if mg.shape[0] else nan,
        "recall": common / mt.shape[0] if mt.shape[0] else nan,
        "fraction_arches_found": found / n_true if n_true else nan,
        "s": np.arange(1, ns_t.size + 1),
        "n_s_true": ns_t,
        "n_s_guess": ns_g,
    }
