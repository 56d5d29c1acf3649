"""One consistent look for every figure: sizes, fonts, colours, number formats and the save
helper.

Figures are saved as PNG (200 dpi) and PDF. Colours: Γ = 0.71 (the dense, ordered state)
blue, Γ = 4.99 (the loose state) red, the random-walk model black; each fit of n(s) has the
colour of its points. Numbers shown to people (legends, tables, the report) go through
:func:`format_value` and :func:`format_polynomial`: a value is rounded where its error
starts, a negative zero prints as 0, and a sum of terms never reads "+ -0.162 s".
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

__all__ = ["RC", "GAMMA_COLORS", "BRANCH_STYLE", "MINUS", "format_polynomial", "format_value",
           "gamma_color", "save", "new_figure"]

#: The minus sign of printed numbers (U+2212, the typographic minus).
MINUS = "\u2212"

RC = {
    "font.size": 9,
    "axes.labelsize": 9,
    "axes.titlesize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "lines.linewidth": 1.2,
    "lines.markersize": 4,
    "savefig.bbox": "tight",
    "figure.dpi": 100,
}

GAMMA_COLORS = {0.71: "tab:blue", 4.99: "tab:red"}
BRANCH_STYLE = {
    "reversible": {"color": "k", "marker": "o", "linestyle": "-"},
    "irreversible": {"color": "tab:orange", "marker": "s", "linestyle": "--"},
    "fixed": {"color": "tab:green", "marker": "D", "linestyle": "none"},
}
_CYCLE = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown", "tab:gray"]


def gamma_color(gamma: float, index: int = 0) -> str:
    """Colour of a tapping amplitude ``gamma`` [g] (the paper's two Γ get fixed colours)."""
    for g, c in GAMMA_COLORS.items():
        if abs(float(gamma) - g) < 1e-6:
            return c
    return _CYCLE[index % len(_CYCLE)]


def new_figure(nrows: int = 1, ncols: int = 1, *, width: float = 3.4, height: float = 2.6,
               **kwargs):
    """A figure with the house style; ``width``/``height`` per panel [inch]."""
    import matplotlib.pyplot as plt

    with matplotlib.rc_context(RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows),
                                 squeeze=False, **kwargs)
    return fig, axes


def save(fig, outdir: str | Path, name: str) -> list[Path]:
    """Write ``name.png`` (200 dpi) and ``name.pdf`` into ``outdir``; returns both paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    with matplotlib.rc_context(RC):
        for ext, kw in (("png", {"dpi": 200}), ("pdf", {})):
            p = outdir / f"{name}.{ext}"
            fig.savefig(p, **kw)
            paths.append(p)
    return paths


def _signed(text: str, minus: str) -> str:
    """``text`` (a formatted number) with a negative zero written as zero."""
    body = text.lstrip("-")
    if body.strip("0.") == "" or float(body) == 0.0:
        return body
    return (minus + body) if text.startswith("-") else body


def format_value(value: float, err: float | None = None, *, digits: int = 3,
                 err_digits: int = 2, minus: str = MINUS) -> str:
    """A measured value, with its error when given, for people to read.

    Parameters
    ----------
    value : float
        The value (any unit; the caller writes the unit).
    err : float, optional
        Its standard error (same unit). With an error the value is rounded at the error's
        last significant digit (``0.80412 ± 0.0021`` -> ``"0.8041 ± 0.0021"``).
    digits : int
        Significant digits of the value without an error.
    err_digits : int
        Significant digits of the error.
    minus : str
        The minus sign (default U+2212; ``"-"`` for ASCII).

    Returns
    -------
    str
        ``"n/a"`` for a missing or non-finite value. A value that rounds to zero prints
        as ``0`` (never ``-0``): ``format_value(-0.0004, 0.026) == "0.000 ± 0.026"``.
    """
    if value is None or not math.isfinite(value):
        return "n/a"
    if err is None or not math.isfinite(err) or err <= 0:
        text = f"{value:.{digits}g}"
        if "e" in text:
            mant, ex = text.split("e")
            return f"{_signed(mant, minus)}e{_signed(str(int(ex)), minus)}"
        return _signed(text, minus)
    decimals = max(0, err_digits - 1 - math.floor(math.log10(abs(err))))
    if abs(value) >= 1e6 or err >= 1e6:
        return f"{format_value(value, digits=digits, minus=minus)} ± {err:.{err_digits}g}"
    return f"{_signed(f'{value:.{decimals}f}', minus)} ± {err:.{decimals}f}"


def format_polynomial(coefficients, variable: str = "s", *, digits: int = 3,
                      minus: str = MINUS) -> str:
    """A polynomial ``c0 x^k + ... + ck`` (highest power first, like ``numpy.polyfit``) with
    signs folded into the operators: ``[-0.081, -0.162, 6.0] -> "−0.081 s² − 0.162 s + 6"``.

    Parameters
    ----------
    coefficients : sequence of float
        Highest power first.
    variable : str
        The name of the variable.
    digits : int
        Significant digits of each coefficient.
    minus : str
        The minus sign (default U+2212).
    """
    sup = {2: "\u00b2", 3: "\u00b3"}
    coeffs = [float(c) for c in coefficients]
    k = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        p = k - i
        mag = format_value(abs(c), digits=digits, minus=minus)
        if mag == "0" and len(coeffs) > 1:
            continue
        x = "" if p == 0 else variable if p == 1 else variable + sup.get(p, f"^{p}")
        term = f"{mag} {x}".strip()
        neg = c < 0
        if not terms:
            terms.append((minus if neg else "") + term)
        else:
            terms.append((f" {minus} " if neg else " + ") + term)
    return "".join(terms) if terms else "0"
