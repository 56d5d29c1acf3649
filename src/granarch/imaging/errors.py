"""The one error of the imaging layer: a photograph that cannot be turned into disks."""

from __future__ import annotations

__all__ = ["ImageError"]


class ImageError(ValueError):
    """A photograph that cannot be read or analysed.

    Attributes
    ----------
    path : str
        The file (``"<array>"`` for an image passed as an array).
    problem : str
        What is wrong, in words.
    """

    def __init__(self, path, problem: str):
        self.path = "<array>" if path is None else str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")
