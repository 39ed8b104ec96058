"""The interface every panel body offers to the assembled system."""

from __future__ import annotations

import abc

import equinox as eqx
from jaxtyping import Array, Float

from ..params import Params

Vec2 = Float[Array, "2"]


class AbstractPanel(eqx.Module):
    """A panel between two hinges: its coordinates, constant mass matrix, end frames and forces.

    ``q`` and ``v`` are the body's own coordinates and velocities (shape ``(n_coords,)``).
    An end frame is ``(position, direction)``; the direction need not be a unit vector.
    """

    @property
    @abc.abstractmethod
    def n_coords(self) -> int: ...

    @property
    @abc.abstractmethod
    def n_constraints(self) -> int: ...

    @abc.abstractmethod
    def mass_matrix(self, params: Params) -> Float[Array, "n n"]:
        """Constant mass matrix [kg, kg m, kg m^2 by coordinate kind]."""

    @abc.abstractmethod
    def initial_coords(self, root: Vec2, direction: Vec2, params: Params) -> Float[Array, " n"]:
        """Undeformed coordinates of a panel whose root is at ``root`` pointing along unit ``direction``."""

    @abc.abstractmethod
    def root(self, q: Float[Array, " n"]) -> tuple[Vec2, Vec2]:
        """Root point [m] and root direction (slope or body axis)."""

    @abc.abstractmethod
    def tip(self, q: Float[Array, " n"]) -> tuple[Vec2, Vec2]:
        """Tip point [m] and tip direction."""

    @abc.abstractmethod
    def internal_force(self, q, v, params: Params) -> Float[Array, " n"]:
        """Generalized elastic and structural-damping force [N, N m]."""

    @abc.abstractmethod
    def internal_jacobians(self, q, v, params: Params) -> tuple[Array, Array]:
        """(K, C) = (-dF/dq, -dF/dv) of :meth:`internal_force`, dense ``(n, n)``."""

    @abc.abstractmethod
    def elastic_energy(self, q, params: Params) -> Float[Array, ""]:
        """Strain energy [J]."""

    @abc.abstractmethod
    def constraints(self, q, params: Params) -> Float[Array, " k"]:
        """Holonomic constraints of the body's own coordinates (rigidity), zero when satisfied."""
