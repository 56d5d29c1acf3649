"""Compare static-criterion supports with the dynamic truth (paper Sec. V, Fig. 7)."""

from __future__ import annotations

import numpy as np

from .arches import _as_supports, _mutual_pairs, arch_labels, size_distribution

__all__ = ["compare_supports"]


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n, dtype=np.int64)
    out[: a.size] = a
    return out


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
        - ``fraction_exact``: fraction of the ``N`` disks whose support pair is right as an
          unordered set ``{left, right}`` (nan for ``N = 0``).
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
    t_set = np.sort(np.stack([tl, tr], axis=1), axis=1)
    g_set = np.sort(np.stack([gl, gr], axis=1), axis=1)
    exact = np.all(t_set == g_set, axis=1)

    mt = _mutual_pairs(tl, tr)
    mg = _mutual_pairs(gl, gr)
    key_t = mt[:, 0] * max(N, 1) + mt[:, 1]
    key_g = mg[:, 0] * max(N, 1) + mg[:, 1]
    common = int(np.isin(key_g, key_t).sum())

    lab_t = arch_labels(tl, tr)
    lab_g = arch_labels(gl, gr)
    found = 0
    n_true = int(lab_t.max()) if N else 0
    for k in range(1, n_true + 1):
        members = np.flatnonzero(lab_t == k)
        g = lab_g[members]
        if g[0] > 0 and np.all(g == g[0]) and np.count_nonzero(lab_g == g[0]) == members.size:
            found += 1

    ns_t = size_distribution(lab_t)
    ns_g = size_distribution(lab_g)
    smax = max(ns_t.size, ns_g.size)
    return {
        "fraction_exact": float(exact.mean()) if N else nan,
        "n_mutual_true": int(mt.shape[0]),
        "n_mutual_guess": int(mg.shape[0]),
        "n_mutual_common": common,
        "precision": common / mg.shape[0] if mg.shape[0] else nan,
        "recall": common / mt.shape[0] if mt.shape[0] else nan,
        "fraction_arches_found": found / n_true if n_true else nan,
        "s": np.arange(1, smax + 1),
        "n_s_true": _pad(ns_t, smax),
        "n_s_guess": _pad(ns_g, smax),
    }
