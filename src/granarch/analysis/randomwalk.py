r"""A restricted random-walk model of arch spans, for the paper's Fig. 6.

Arévalo, Maza & Pugnaloni compare their span distributions with "the restricted random walk
model" of K. To, P.-Y. Lai and H. K. Pak, PRL 86, 71 (2001), proposed for the arch that
jams a two-dimensional hopper. The paper does not restate that model, and the 2001 paper is
not part of this repository, so this module is a **reconstruction**: the model below is
what granarch computes, and the list after it says where it follows To, Lai & Pak and what
was chosen here.

The model
---------
An arch of ``s`` equal disks of diameter 1 is a walk of ``s - 1`` unit steps from the centre
of its left end disk to the centre of its right end disk (neighbouring disks of an arch
touch). Step ``k`` makes the angle ``theta_k`` with the horizontal.

1. Before the restriction the angles are independent and uniform on ``(-pi/2, pi/2)``: every
   step goes to the right, in any direction.
2. *Restriction*: every inner disk is above the chord of its two neighbours' contact
   points, granarch's stability test (``docs/supports.md``). For inner disk ``k + 1`` the
   left neighbour is at elevation ``-theta_k`` and the right one at ``theta_{k+1}``; with
   contacts at the midpoints the chord passes below the centre exactly when the sum of the
   elevations is negative, ``theta_{k+1} < theta_k``. So the angles strictly decrease,
   ``theta_1 > theta_2 > ... > theta_{s-1}``: the walk turns clockwise at every disk, the
   shape of an arch.
3. *Sampling*: i.i.d. uniform angles conditioned on being ordered are exactly ``s - 1``
   uniform numbers sorted in descending order.
4. *Optional second restriction* (``reject_overlaps``, off by default and in the figures):
   walks in which two non-neighbouring disks overlap (centre distance < 1) are rejected.
5. *Span*: ``sum_k cos theta_k``. Without the overlap rule the ordering does not change the
   sum, so the span is a sum of ``s - 1`` i.i.d. ``cos theta``, ``theta ~ U(-pi/2, pi/2)``:

   .. math:: E[\mathrm{span}] = \frac{2 (s-1)}{\pi}, \qquad
             \mathrm{Var}[\mathrm{span}] = (s-1)\Big(\frac12 - \frac{4}{\pi^2}\Big),

   from ``E[cos] = 2/pi`` and ``E[cos^2] = 1/2``. Two disks two steps apart overlap when
   the bend between them exceeds ``2 pi/3``; for ``s = 3`` the overlap rule removes
   ``P(theta_1 - theta_2 > 2 pi / 3) = (1/3)^2 = 1/9`` of the walks, all with the end disks
   closer than 1, so only spans < 1 are removed and the distribution shifts up.

Where it follows To, Lai & Pak (2001), and where it departs
-----------------------------------------------------------
- Follows: an arch is the path of a walker with unit steps from one end disk to the other,
  restricted so that every disk of the arch is stable (the walk bends the same way at every
  disk), and no two disks overlap (here optional).
- Reconstructed: the distribution of the step angles before the restriction (uniform in
  angle over the half plane to the right) and the form of the stability restriction (the
  chord test with midpoint contacts, i.e. decreasing angles) are granarch's choices; they
  were not checked against the 2001 paper.
- Departs: in the hopper the two end disks rest on the hopper walls, so the walk is
  conditioned on its ends (the arch must span the opening, which gives the jamming
  probability). Arches inside a bed have no walls at their ends: here the ends are free,
  no opening enters, and the model predicts the span distribution of all ``s``-disk arches
  alike.
- Departs: no weight for how likely each arch is to form (the walk's measure is the
  uniform one of item 1), and no disk-size or wall-friction effects.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sample_walks", "sample_spans", "span_histogram", "span_mean", "span_variance"]


def span_mean(s: int) -> float:
    """Closed-form mean span [d] of an ``s``-disk arch, no overlap rule: ``2 (s-1) / pi``."""
    return 2.0 * (s - 1) / np.pi


def span_variance(s: int) -> float:
    """Closed-form span variance [d^2], no overlap rule: ``(s-1) (1/2 - 4/pi^2)``."""
    return (s - 1) * (0.5 - 4.0 / np.pi**2)


def _has_overlap(theta: np.ndarray) -> np.ndarray:
    """For walks ``theta`` (n, s-1): True where two non-neighbouring disks overlap."""
    n, m = theta.shape
    steps = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    pos = np.concatenate([np.zeros((n, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    bad = np.zeros(n, dtype=bool)
    for gap in range(2, m + 1):
        d = pos[:, gap:, :] - pos[:, :-gap, :]
        bad |= np.any(np.einsum("nkc,nkc->nk", d, d) < 1.0, axis=1)
    return bad


def sample_walks(
    s: int,
    n_samples: int,
    seed: int = 0,
    reject_overlaps: bool = False,
    return_acceptance: bool = False,
    max_draws: int = 10**8,
):
    """Step angles of ``n_samples`` restricted random walks for ``s``-disk arches.

    Parameters
    ----------
    s : int
        Arch size, >= 2.
    n_samples : int
        Number of walks.
    seed : int
        Seed of the ``numpy.random.Generator``.
    reject_overlaps : bool
        Reject walks with two non-neighbouring disks closer than 1 d.
    return_acceptance : bool
        Also return the fraction of drawn walks that was accepted.
    max_draws : int
        Give up (RuntimeError) after drawing this many walks.

    Returns
    -------
    theta : ndarray, shape (n_samples, s - 1)
        Angles [rad], each row strictly decreasing, in ``(-pi/2, pi/2)``.
    acceptance : float
        Only with ``return_acceptance``.
    """
    if int(s) != s or s < 2:
        raise ValueError(f"s must be an integer >= 2, got {s!r}")
    if n_samples < 0:
        raise ValueError(f"n_samples must be >= 0, got {n_samples!r}")
    s = int(s)
    rng = np.random.default_rng(seed)
    m = s - 1
    if not reject_overlaps or s < 3:
        theta = -np.sort(-rng.uniform(-np.pi / 2, np.pi / 2, size=(n_samples, m)), axis=1)
        return (theta, 1.0) if return_acceptance else theta
    kept: list[np.ndarray] = []
    got = drawn = 0
    batch = max(1024, n_samples)
    while got < n_samples:
        if drawn >= max_draws:
            raise RuntimeError(f"acceptance too low: {got} walks kept of {drawn} drawn")
        theta = -np.sort(-rng.uniform(-np.pi / 2, np.pi / 2, size=(batch, m)), axis=1)
        ok = theta[~_has_overlap(theta)]
        drawn += batch
        kept.append(ok)
        got += ok.shape[0]
    theta = np.concatenate(kept)[:n_samples]
    return (theta, got / drawn) if return_acceptance else theta


def sample_spans(s: int, n_samples: int, seed: int = 0, reject_overlaps: bool = False):
    """Horizontal spans [d] of ``n_samples`` model arches of ``s`` disks,
    ``sum_k cos theta_k``; shape ``(n_samples,)``. See :func:`!sample_walks`."""
    return np.cos(sample_walks(s, n_samples, seed, reject_overlaps)).sum(axis=1)


def span_histogram(
    s: int,
    bins: int | np.ndarray = 50,
    n_samples: int = 100_000,
    seed: int = 0,
    reject_overlaps: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Probability density of the model span of ``s``-disk arches on ``[0, s - 1]`` d.

    Returns
    -------
    density : ndarray, shape (n_bins,)
        [1/d], integrates to 1.
    edges : ndarray, shape (n_bins + 1,)
        [d]
    """
    spans = sample_spans(s, n_samples, seed, reject_overlaps)
    if np.ndim(bins) == 0:
        return np.histogram(spans, bins=int(bins), range=(0.0, float(s - 1)), density=True)
    return np.histogram(spans, bins=np.asarray(bins, dtype=float), density=True)
