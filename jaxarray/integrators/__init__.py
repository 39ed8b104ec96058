"""Time integrators."""

from .generalized_alpha import AlphaState, GeneralizedAlpha, IterationMatrix

__all__ = ["AlphaState", "GeneralizedAlpha", "IterationMatrix"]
