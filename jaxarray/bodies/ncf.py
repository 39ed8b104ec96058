"""Planar rigid bodies in the Natural Coordinate Formulation (Garcia de Jalon; standard).

A body is described by two basic points ``r_i, r_j`` (4 coordinates) and the constraint
``|r_j - r_i|^2 = d^2``. A body point with local coordinates (a, b) in units of ``d`` is
``r = (1 - a) r_i + a r_j + b R90 (r_j - r_i)``, linear in the coordinates, so the mass
matrix ``M = int C^T C dm`` is constant.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..params import Params
from .base import AbstractPanel

#: Rotation by +90°; a NumPy constant so that importing jaxarray does not start a JAX backend (which
#: would make a later ``jax.distributed.initialize()`` fail).
R90 = np.array([[0.0, -1.0], [1.0, 0.0]])


def ncf_mass_matrix(mass, polar, d) -> Float[Array, "4 4"]:
    """Mass matrix of a planar NCF body whose point i is its centre of mass.

    mass [kg], polar: moment of inertia about the centre [kg m^2], d: |r_j - r_i| [m].
    With J = polar / d^2: ``M = [[(m + J) I, -J I], [-J I, J I]]``.
    """
    eye = jnp.eye(2)
    jn = polar / d**2
    return jnp.block([[(mass + jn) * eye, -jn * eye], [-jn * eye, jn * eye]])


class NCFHub:
    """The spacecraft hub: point i at the centre, point j on its local x axis at d = side / 2."""

    n_coords = 4
    n_constraints = 1

    @staticmethod
    def mass_matrix(params: Params) -> Float[Array, "4 4"]:
        return ncf_mass_matrix(params.hub_mass, params.hub_inertia, params.hub_side / 2)

    @staticmethod
    def initial_coords(params: Params, centre, angle) -> Float[Array, " 4"]:
        d = params.hub_side / 2
        axis = jnp.stack([jnp.cos(angle), jnp.sin(angle)])
        return jnp.concatenate([centre, centre + d * axis])

    @staticmethod
    def point(q, local_xy, params: Params) -> Float[Array, " 2"]:
        """Global position of the hub point at local (x, y) [m]."""
        d = params.hub_side / 2
        a, b = local_xy[0] / d, local_xy[1] / d
        ri, rj = q[0:2], q[2:4]
        return (1 - a) * ri + a * rj + b * (R90 @ (rj - ri))

    @staticmethod
    def axis(q) -> Float[Array, " 2"]:
        """The hub's local x axis (r_j - r_i)."""
        return q[2:4] - q[0:2]

    @staticmethod
    def constraints(q, params: Params) -> Float[Array, " 1"]:
        u = q[2:4] - q[0:2]
        return jnp.atleast_1d(u @ u - (params.hub_side / 2) ** 2)


class NCFPanel(AbstractPanel):
    """A rigid panel: basic points at root and tip, the mass and inertia of a slender beam."""

    @property
    def n_coords(self) -> int:
        return 4

    @property
    def n_constraints(self) -> int:
        return 1

    def mass_matrix(self, params: Params) -> Float[Array, "4 4"]:
        m = params.panel_density * params.panel_width * params.panel_thickness * params.panel_length
        eye = jnp.eye(2)
        return m / 6.0 * jnp.block([[2 * eye, eye], [eye, 2 * eye]])

    def initial_coords(self, root, direction, params: Params):
        return jnp.concatenate([root, root + params.panel_length * direction])

    def root(self, q):
        return q[0:2], q[2:4] - q[0:2]

    def tip(self, q):
        return q[2:4], q[2:4] - q[0:2]

    def internal_force(self, q, v, params: Params):
        return jnp.zeros(4)

    def internal_jacobians(self, q, v, params: Params):
        return jnp.zeros((4, 4)), jnp.zeros((4, 4))

    def elastic_energy(self, q, params: Params):
        return jnp.zeros(())

    def constraints(self, q, params: Params):
        u = q[2:4] - q[0:2]
        return jnp.atleast_1d(u @ u - params.panel_length**2)
