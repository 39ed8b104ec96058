"""Planar bodies: the NCF rigid hub and panels, and the ANCF beam panel."""

from .ancf import ANCFPanel
from .base import AbstractPanel
from .ncf import NCFHub, NCFPanel

__all__ = ["AbstractPanel", "ANCFPanel", "NCFHub", "NCFPanel"]
