"""Arches of a photographed packing: detection, contacts with a tolerance set by the
detection error, then the static criteria of ``granarch static``.

Contact tolerance rule
----------------------
Two disks (or a disk and a wall or the base) are in contact when the gap between their
surfaces is at most ``tol`` [d]. A gap is a difference of two measured centres, each with a
standard error ``sigma_pos`` [d] (the median of the per-disk errors of one coordinate from
the model fit), so its error is ``sqrt(2) sigma_pos``; the radii come from the class sizes
and add nothing. The default is::

    tol = max(0.02, 3 * sqrt(2) * sigma_pos)

0.02 d being ``granarch static``'s default for measured positions: at 30 px per d the
detection error is about 0.001 d and the floor applies. ``contact_tol`` overrides it.

Tie tolerance rule
------------------
The same length is the tie tolerance of the static criterion's side and chord tests
(``tie_tol`` of :func:`granarch.static_supports`): a neighbour whose ``x`` is within
``tol`` of the disk's counts on either side, and a pair stabilises only if the centre
clears its chord by more than ``tol``. The contact tolerance already says that the analysis
does not resolve lengths under ``tol``; without the margins a disk stacked on another, whose
``x`` the deposition makes equal within 1e-4 d, would be paired by the sign of a difference
far below the detection error. ``tie_tol=0`` gives the plain criterion of
``granarch static``; ``tie_tol=`` overrides it.

Confidence of an arch
---------------------
A gap within the detection error of the tolerance is decided by the error, not by the
packing, and so is an arch that holds such a contact. :func:`arch_confidence` carries the
error into the arches: the centres are drawn again, each coordinate with its own standard
error (``sigma`` of the detection), ``samples`` times, the arches found with the same
criterion, seed and tolerances, and each arch of the photograph gets the fraction of the
draws that hold the same arch (the same set of disks). On the synthetic beds at 30 px per d
the arches with a confidence of 0.95 or more are 99.8 % identical to the true ones, those
under 0.95 about 70 % (``docs/imaging.md``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..analysis.clog import blocking_arch
from ..analysis.static import CRITERIA
from ..analysis.structure import static_arches
from ..engine.params import Box
from .accuracy import arches_held
from .detect import detect_disks

__all__ = ["ImageArches", "SUMMARY_KEYS", "arch_confidence", "contact_tolerance",
           "image_arches", "image_box", "positions_arches"]

#: the statistics of one packing reported per image, as ``granarch static`` reports them
SUMMARY_KEYS = ("n_disks", "n_arches", "arches_per_disk", "n_s", "n_without_two_supports",
                "z_support_eq1", "z_support_direct", "z_mean", "phi_bulk", "phi_bed")

TOL_FLOOR = 0.02  # [d]


def contact_tolerance(sigma_pos: float) -> float:
    """The default contact tolerance [d] for centres measured with error ``sigma_pos`` [d]:
    ``max(0.02, 3 sqrt(2) sigma_pos)`` (module docstring)."""
    if isinstance(sigma_pos, bool) or not isinstance(sigma_pos, numbers.Real) \
            or not math.isfinite(sigma_pos) or sigma_pos < 0:
        raise ValueError(f"sigma_pos must be a finite number >= 0 [d], got {sigma_pos!r}")
    return max(TOL_FLOOR, 3.0 * math.sqrt(2.0) * float(sigma_pos))


@dataclass
class ImageArches:
    """The arches of one photograph, with what they were computed from.

    Attributes
    ----------
    disks : pandas.DataFrame
        :func:`~granarch.imaging.detect.detect_disks`'s table (``x``, ``y``, ``radius`` [d],
        box frame; image coordinates in px), plus ``left``, ``right`` (supports) and
        ``arch`` (label, 0 = in no arch).
    box : granarch.Box
        The cell in d (walls and base, ``base_y = 0``).
    contact_tol : float
        [d] The contact tolerance used.
    criterion : str
    seed : int
    table : pandas.DataFrame
        :func:`granarch.analysis.arches.arch_table` of the packing.
    structure : dict
        :func:`granarch.analysis.structure.structure` of the packing.
    source : str
        The file, or ``"<array>"``.
    tie_tol : float
        [d] The tie tolerance of the side and chord tests used (module docstring).
    """

    disks: pd.DataFrame
    box: Box
    contact_tol: float
    criterion: str
    seed: int
    table: pd.DataFrame
    structure: dict = field(repr=False)
    source: str = "<array>"
    tie_tol: float = 0.0

    @property
    def px_per_d(self) -> float:
        """[px] The scale of the photograph."""
        return float(self.disks.attrs["px_per_d"])

    def blocking_arch(self) -> np.ndarray:
        """The chain of touching disks that closes a silo's outlet from above
        (:func:`granarch.analysis.clog.blocking_arch`, contacts within the contact
        tolerance), as rows of :attr:`disks`; empty without an outlet or when it is open."""
        if not self.box.has_outlet:
            return np.zeros(0, np.int64)
        return blocking_arch(self.disks[["x", "y"]].to_numpy(),
                             self.disks["radius"].to_numpy(), self.box,
                             contact_tol=self.contact_tol)

    def confidence(self, samples: int = 100, rng_seed: int = 0) -> np.ndarray:
        """Each arch's confidence (:func:`arch_confidence`), in the order of :attr:`table`."""
        d = self.disks
        return arch_confidence(d[["x", "y"]].to_numpy(), d["radius"].to_numpy(), self.box,
                               d["sigma"].to_numpy(), criterion=self.criterion,
                               seed=self.seed, contact_tol=self.contact_tol,
                               tie_tol=self.tie_tol, samples=samples, rng_seed=rng_seed)

    def summary(self) -> dict:
        """The packing's statistics (:data:`SUMMARY_KEYS`, as ``granarch static`` reports
        them) and the detection's: ``px_per_d`` [px], ``width`` [d], ``outlet_width`` [d]
        (0 without an outlet), ``blocking_arch_size`` (the disks of the chain that closes
        the outlet, 0 if it is open; None without an outlet), ``sigma_pos`` [d],
        ``contact_tol`` [d], ``tie_tol`` [d], ``lighting``, ``criterion``, ``seed``."""
        st = self.structure
        out = {"source": self.source}
        for k in SUMMARY_KEYS:
            v = st["N"] if k == "n_disks" else st[k]
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        out.update({"px_per_d": self.px_per_d, "width": float(self.box.width),
                    "outlet_width": float(self.box.outlet_width),
                    "blocking_arch_size": (int(self.blocking_arch().size)
                                           if self.box.has_outlet else None),
                    "sigma_pos": float(self.disks.attrs["sigma_pos"]),
                    "contact_tol": float(self.contact_tol), "tie_tol": float(self.tie_tol),
                    "lighting": self.disks.attrs["lighting"], "criterion": self.criterion,
                    "seed": int(self.seed)})
        return out


def arch_confidence(positions, radii, box, sigma, *, criterion: str = "random",
                    seed: int = 0, contact_tol: float = 0.02, tie_tol: float = 0.0,
                    samples: int = 100, rng_seed: int = 0) -> np.ndarray:
    """The confidence of each arch of measured positions: the fraction of redraws of the
    centres within their errors that hold the same arch (module docstring).

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Measured centres [d], box frame.
    radii : array_like, shape (N,)
        [d]
    box : granarch.Box
    sigma : float or array_like, shape (N,)
        [d] Standard error of each coordinate of each centre (> 0, finite).
    criterion, seed, contact_tol, tie_tol
        As in :func:`granarch.analysis.structure.static_arches` (the tolerances in d).
    samples : int
        Redraws (>= 1).
    rng_seed : int
        Seed of the redraws (>= 0): the same seed gives the same confidences.

    Returns
    -------
    ndarray of float64, shape (n_arches,)
        In [0, 1], one per arch of ``static_arches(positions, ...)``, in its table's order.
    """
    _check_common(criterion, seed, contact_tol, tie_tol)
    if isinstance(samples, bool) or not isinstance(samples, numbers.Integral) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    if isinstance(rng_seed, bool) or not isinstance(rng_seed, numbers.Integral) \
            or rng_seed < 0:
        raise ValueError(f"rng_seed must be an integer >= 0, got {rng_seed!r}")
    pos = np.asarray(positions, float)
    try:
        sig = np.broadcast_to(np.asarray(sigma, float), (pos.shape[0],))
    except ValueError:
        raise ValueError(f"sigma must be a number or {pos.shape[0]} numbers [d]") from None
    if not (np.all(np.isfinite(sig)) and np.all(sig > 0)):
        raise ValueError("sigma must be finite and > 0 [d]")
    kw = {"criterion": criterion, "seed": seed, "contact_tol": contact_tol,
          "tie_tol": tie_tol}
    *_, table, _ = static_arches(pos, radii, box, **kw)
    arches = list(table["disks"])
    held = np.zeros(len(arches))
    rng = np.random.default_rng(int(rng_seed))
    for _ in range(int(samples)):
        drawn = pos + rng.standard_normal(pos.shape) * sig[:, None]
        *_, t, _ = static_arches(drawn, radii, box, **kw)
        held += arches_held(arches, t["disks"])
    return held / int(samples)


def _check_common(criterion, seed, contact_tol, tie_tol=None):
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if contact_tol is not None:
        if isinstance(contact_tol, bool) or not isinstance(contact_tol, numbers.Real) \
                or not math.isfinite(contact_tol) or contact_tol < 0:
            raise ValueError(f"contact_tol must be a finite number >= 0 [d], got "
                             f"{contact_tol!r}")
    if tie_tol is not None:
        if isinstance(tie_tol, bool) or not isinstance(tie_tol, numbers.Real) \
                or not math.isfinite(tie_tol) or tie_tol < 0:
            raise ValueError(f"tie_tol must be a finite number >= 0 [d], got {tie_tol!r}")


def image_box(disks: pd.DataFrame) -> Box:
    """The cell of a detection (:func:`~granarch.imaging.detect.detect_disks`'s table) in
    d: walls, base at ``y = 0`` and the outlet, if the photograph shows one."""
    a = disks.attrs
    outlet = a.get("outlet")
    if outlet is None:
        return Box(width=float(a["width"]), walls=True, base=True, base_y=0.0)
    return Box(width=float(a["width"]), walls=True, base=True, base_y=0.0,
               outlet_width=float(outlet[0]), outlet_x=float(outlet[1]))


#: the arches of a packing known from positions: the one pipeline that ``granarch static``
#: and the photographs share, under the name of this package's API
positions_arches = static_arches


def image_arches(image, *, px_per_d: float | None = None, lighting: str = "auto", box=None,
                 radius_classes="auto", contact_tol: float | None = None,
                 criterion: str = "random", seed: int = 0, tie_tol: float | None = None,
                 path=None, **detect_kwargs) -> ImageArches:
    """Arches of a photographed packing.

    Parameters
    ----------
    image : path-like or array_like
        The photograph (see :func:`~granarch.imaging.detect.detect_disks`).
    px_per_d, lighting, box, radius_classes, path, **detect_kwargs
        Passed to :func:`~granarch.imaging.detect.detect_disks` (``px_per_d`` [px], ``box``
        [px]).
    contact_tol : float, optional
        [d] Largest gap counted as a contact; default :func:`!contact_tolerance` of the
        detection's ``sigma_pos``.
    criterion : {"random", "lowest"}
        Static criterion (:func:`granarch.analysis.static.static_supports`).
    seed : int
        Seed of the random criterion (the disks are numbered by height, then x).
    tie_tol : float, optional
        [d] Tie tolerance of the criterion's side and chord tests; default the contact
        tolerance (module docstring); 0 is ``granarch static``'s plain criterion.

    Returns
    -------
    ImageArches

    Raises
    ------
    ImageError
        The photograph cannot be analysed (see :func:`detect_disks`).
    ValueError, TypeError
        A bad argument, named in the message.
    """
    _check_common(criterion, seed, contact_tol, tie_tol)
    disks = detect_disks(image, px_per_d=px_per_d, lighting=lighting, box=box,
                         radius_classes=radius_classes, path=path, **detect_kwargs)
    tol = contact_tolerance(disks.attrs["sigma_pos"]) if contact_tol is None \
        else float(contact_tol)
    ties = tol if tie_tol is None else float(tie_tol)
    bx = image_box(disks)
    pos = disks[["x", "y"]].to_numpy()
    rad = disks["radius"].to_numpy()
    left, right, labels, table, st = positions_arches(pos, rad, bx, criterion=criterion,
                                                      seed=seed, contact_tol=tol,
                                                      tie_tol=ties)
    disks = disks.copy()
    disks["left"] = left
    disks["right"] = right
    disks["arch"] = np.asarray(labels, np.int64)
    return ImageArches(disks=disks, box=bx, contact_tol=tol, criterion=criterion,
                       seed=int(seed), table=table, structure=st,
                       source=str(disks.attrs["source"]), tie_tol=ties)
