"""Engine layer (above supports): parameters, contact law, time loop, Simulation."""

from .state import State

__all__ = ["State"]
