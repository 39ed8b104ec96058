"""Planar gradient-deficient ANCF Euler-Bernoulli beam (Shabana; Berzeri & Shabana 2000).

Node coordinates ``[r, dr/dx]`` (4 per node), cubic Hermite shape functions in xi = x / l:
S1 = 1 - 3 xi^2 + 2 xi^3, S2 = l (xi - 2 xi^2 + xi^3), S3 = 3 xi^2 - 2 xi^3, S4 = l (xi^3 - xi^2).

Strain measures (documented choice, MODEL.md §1): axial Green strain
``eps = (r_x . r_x - 1) / 2`` and exact curvature ``kappa = (r_x x r_xx) / |r_x|^3``; elastic
energy ``U = 1/2 int (EA eps^2 + EI kappa^2) dx`` by Gauss-Legendre quadrature. Structural
damping is Kelvin-Voigt: the generalized stresses are ``EA (eps + eta eps_dot)`` and
``EI (kappa + eta kappa_dot)``. Both measures are invariant under rigid motion, so a rigid
rotation stores no energy.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..params import Params
from .base import AbstractPanel


def _gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def shape_functions(xi: Array, l: Array) -> tuple[Array, Array, Array]:
    """Shape functions and their first and second xi-derivatives, each ``(len(xi), 4)``.

    The polynomials in xi are evaluated with NumPy where xi is concrete (the Gauss points), so a traced
    element length ``l`` adds one scaling of the columns ``[1, l, 1, l]`` to the program, not the polynomials."""
    xp = np if isinstance(xi, np.ndarray) else jnp
    xi2, xi3 = xi * xi, xi * xi * xi
    s = xp.stack([1 - 3 * xi2 + 2 * xi3, xi - 2 * xi2 + xi3, 3 * xi2 - 2 * xi3, xi3 - xi2], -1)
    ds = xp.stack([-6 * xi + 6 * xi2, 1 - 4 * xi + 3 * xi2, 6 * xi - 6 * xi2, 3 * xi2 - 2 * xi], -1)
    dds = xp.stack([-6 + 12 * xi, -4 + 6 * xi, 6 - 12 * xi, 6 * xi - 2], -1)
    scale = jnp.stack([jnp.ones_like(l), l, jnp.ones_like(l), l]) if isinstance(l, jax.Array) else \
        np.array([1.0, l, 1.0, l])
    return s * scale, ds * scale, dds * scale


def element_mass_matrix(rho_a, l) -> Float[Array, "8 8"]:
    """``rho A int_0^l S^T S dx`` for one element (exact with 4 Gauss points)."""
    xi, w = _gauss01(4)
    s, _, _ = shape_functions(xi, l)
    m4 = jnp.einsum("g,gi,gj->ij", jnp.asarray(w), s, s) * rho_a * l
    return jnp.kron(m4, jnp.eye(2))


def element_strains(e: Float[Array, " 8"], l, n_gauss: int) -> tuple[Array, Array]:
    """Axial Green strain and curvature [1/m] at the element's Gauss points."""
    xi, _ = _gauss01(n_gauss)
    _, ds, dds = shape_functions(xi, l)
    nodes = e.reshape(4, 2)
    rx = ds @ nodes / l
    rxx = dds @ nodes / l**2
    g = jnp.sum(rx * rx, -1)
    eps = 0.5 * (g - 1.0)
    cross = rx[:, 0] * rxx[:, 1] - rx[:, 1] * rxx[:, 0]
    kappa = cross / (g * jnp.sqrt(g))
    return eps, kappa


class ANCFPanel(AbstractPanel):
    """A panel of ``n_elements`` ANCF beam elements: ``4 (n_elements + 1)`` coordinates."""

    n_elements: int = eqx.field(static=True)
    n_gauss: int = eqx.field(static=True, default=5)

    @property
    def n_coords(self) -> int:
        return 4 * (self.n_elements + 1)

    @property
    def n_constraints(self) -> int:
        return 0

    @property
    def _element_index(self) -> np.ndarray:
        return 4 * np.arange(self.n_elements)[:, None] + np.arange(8)[None, :]

    def _section(self, params: Params):
        area = params.panel_width * params.panel_thickness
        inertia = params.panel_width * params.panel_thickness**3 / 12.0
        return (params.panel_density * area, params.panel_modulus * area,
                params.panel_modulus * inertia, params.panel_length / self.n_elements)

    def mass_matrix(self, params: Params) -> Float[Array, "n n"]:
        rho_a, _, _, l = self._section(params)
        me = element_mass_matrix(rho_a, l)
        idx = self._element_index
        m = jnp.zeros((self.n_coords, self.n_coords))
        return m.at[idx[:, :, None], idx[:, None, :]].add(jnp.broadcast_to(me, (self.n_elements, 8, 8)))

    def initial_coords(self, root, direction, params: Params):
        l = params.panel_length / self.n_elements
        s = jnp.arange(self.n_elements + 1) * l
        pos = root[None, :] + s[:, None] * direction[None, :]
        slope = jnp.broadcast_to(direction, pos.shape)
        return jnp.concatenate([pos, slope], axis=1).reshape(-1)

    def root(self, q):
        return q[0:2], q[2:4]

    def tip(self, q):
        return q[-4:-2], q[-2:]

    def _element_force(self, e, ev, params: Params):
        """Elastic and Kelvin-Voigt damping force of one element [N]: ``-sum_g w_g l (N_g deps_g/de +
        M_g dkappa_g/de)`` with ``N = EA (eps + eta eps_dot)``, ``M = EI (kappa + eta kappa_dot)``, in closed
        form: ``deps = r_x . dr_x`` and, with ``g = |r_x|^2``, ``dkappa = (dr_x x r_xx + r_x x dr_xx) / g^1.5
        - 3 kappa (r_x . dr_x) / g`` (the gradient of :func:`element_strains`; ~2x faster than its autodiff
        vjp inside the step, equal to it to round-off)."""
        _, ea, ei, l = self._section(params)
        xi, w = _gauss01(self.n_gauss)
        _, ds, dds = shape_functions(xi, l)
        d1, d2 = ds / l, dds / l**2                                          # d/dx, d^2/dx^2 (g, 4)
        nodes, vel = e.reshape(4, 2), ev.reshape(4, 2)
        rx, rxx, vx, vxx = d1 @ nodes, d2 @ nodes, d1 @ vel, d2 @ vel         # (g, 2)
        g = rx[:, 0] ** 2 + rx[:, 1] ** 2
        eps, eps_dot = 0.5 * (g - 1.0), rx[:, 0] * vx[:, 0] + rx[:, 1] * vx[:, 1]
        cross = rx[:, 0] * rxx[:, 1] - rx[:, 1] * rxx[:, 0]
        cross_dot = vx[:, 0] * rxx[:, 1] - vx[:, 1] * rxx[:, 0] + rx[:, 0] * vxx[:, 1] - rx[:, 1] * vxx[:, 0]
        inv15 = 1.0 / (g * jnp.sqrt(g))  # g^-1.5: sqrt and a division cost a fraction of a pow
        kappa = cross * inv15
        kappa_dot = (cross_dot - 3.0 * cross * eps_dot / g) * inv15
        eta, wl = params.panel_damping, jnp.asarray(w) * l
        n_ = wl * ea * (eps + eta * eps_dot)
        m_ = wl * ei * (kappa + eta * kappa_dot)
        dk_rx = jnp.stack([rxx[:, 1], -rxx[:, 0]], -1) * inv15[:, None] - (3.0 * kappa / g)[:, None] * rx
        dk_rxx = jnp.stack([-rx[:, 1], rx[:, 0]], -1) * inv15[:, None]
        a = n_[:, None] * rx + m_[:, None] * dk_rx                            # dU/dr_x per Gauss point
        b = m_[:, None] * dk_rxx                                             # dU/dr_xx
        return -(d1.T @ a + d2.T @ b).reshape(8)

    @staticmethod
    def _elements(x):
        """Element coordinates ``(n_elements, 8)`` by slicing the node array (no gather)."""
        nodes = x.reshape(-1, 4)
        return jnp.concatenate([nodes[:-1], nodes[1:]], axis=1)

    @staticmethod
    def _assemble(fe):
        """Sum element vectors ``(n_elements, 8)`` into nodes by padding (no scatter)."""
        zero = jnp.zeros((1, 4), fe.dtype)
        nodes = jnp.concatenate([fe[:, :4], zero]) + jnp.concatenate([zero, fe[:, 4:]])
        return nodes.reshape(-1)

    def internal_force(self, q, v, params: Params):
        fe = jax.vmap(self._element_force, (0, 0, None))(self._elements(q), self._elements(v), params)
        return self._assemble(fe)

    def internal_jacobians(self, q, v, params: Params):
        idx = self._element_index
        jac = jax.vmap(jax.jacfwd(self._element_force, argnums=(0, 1)), (0, 0, None))
        dq, dv = jac(q[idx], v[idx], params)
        z = jnp.zeros((self.n_coords, self.n_coords))
        ii, jj = idx[:, :, None], idx[:, None, :]
        return z.at[ii, jj].add(-dq), z.at[ii, jj].add(-dv)

    def elastic_energy(self, q, params: Params):
        _, ea, ei, l = self._section(params)
        _, w = _gauss01(self.n_gauss)
        eps, kap = jax.vmap(lambda e: element_strains(e, l, self.n_gauss))(self._elements(q))
        return 0.5 * l * jnp.sum(jnp.asarray(w) * (ea * eps**2 + ei * kap**2))

    def constraints(self, q, params: Params):
        return jnp.zeros((0,))
