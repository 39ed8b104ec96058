"""Positions of the bodies and journal eccentricities from generalized coordinates (pure functions).

``q`` is one sample of :attr:`jaxarray.Result.q` (laid out as :meth:`jaxarray.ArraySystem.initial_coords`);
every function here takes one sample and is jit/vmap friendly. The ``*_series`` helpers vmap over
the leading (sample) axis of ``Result.q``. All positions are in the global (inertial) frame [m].

- Hub (NCF, MODEL.md §1): a body point with local coordinates (x, y) [m] is
  ``r = (1 - a) r_i + a r_j + b R90 (r_j - r_i)``, ``a = x / d``, ``b = y / d``, ``d = side / 2``
  (:meth:`jaxarray.bodies.NCFHub.point`); the outline is the four corners (±side/2, ±side/2).
- Rigid NCF panel: its basic points are the root and the tip, so the centreline is the segment
  between them.
- ANCF panel (gradient-deficient planar beam): within element e of length l = L / n_elements, the
  centreline is ``r(xi) = S(xi) e_e`` with the cubic Hermite shape functions
  ``S = [1 - 3 xi^2 + 2 xi^3, l (xi - 2 xi^2 + xi^3), 3 xi^2 - 2 xi^3, l (xi^3 - xi^2)]`` acting on the
  element's nodal (position, slope) pairs, ``xi = x / l`` in [0, 1] (:func:`jaxarray.bodies.ancf.shape_functions`).
- Journal eccentricity of clearance joint k: ``e_k = r_J,k - r_B,k`` [m], the journal centre (panel k's
  root) minus the bearing centre (the hub's bearing corner for k = 0, panel k-1's tip otherwise): the
  first two interface coordinates of the joint in :meth:`jaxarray.ArraySystem.interface`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .bodies import ANCFPanel, NCFHub
from .bodies.ancf import shape_functions
from .config import Config
from .params import Params
from .system import ArraySystem

__all__ = ["as_system", "hub_outline", "panel_centrelines", "body_outlines", "journal_eccentricity",
           "body_outlines_series", "journal_eccentricity_series", "body_angular_momenta_series", "centreline_length"]


def as_system(system_or_config: ArraySystem | Config) -> ArraySystem:
    """The :class:`ArraySystem` of a config (a system is returned as is)."""
    return system_or_config if isinstance(system_or_config, ArraySystem) else ArraySystem(system_or_config)


def hub_outline(q: Float[Array, " c"], params: Params) -> Float[Array, "4 2"]:
    """The hub's four corners [m], counter-clockwise from local (-side/2, -side/2): the NCF body point
    ``r = (1 - a) r_i + a r_j + b R90 (r_j - r_i)`` at local (±side/2, ±side/2) (module doc)."""
    h = jnp.asarray(params.hub_side) / 2
    local = jnp.stack([jnp.stack([-h, -h]), jnp.stack([h, -h]), jnp.stack([h, h]), jnp.stack([-h, h])])
    return jax.vmap(lambda p: NCFHub.point(q[:4], p, params))(local)


def _ancf_centreline(panel: ANCFPanel, qk: Float[Array, " n"], params: Params, points_per_element: int):
    """Centreline points of one ANCF panel, ``points_per_element`` per element plus the tip [m]."""
    l = jnp.asarray(params.panel_length) / panel.n_elements
    xi = jnp.asarray(np.arange(points_per_element) / points_per_element)
    s, _, _ = shape_functions(xi, l)                                   # (p, 4)
    nodes = qk.reshape(-1, 4)                                 # (n_e + 1, [r, r_x])
    elements = jnp.concatenate([nodes[:-1], nodes[1:]], axis=1).reshape(panel.n_elements, 4, 2)
    pts = jnp.einsum("pi,eid->epd", s, elements).reshape(-1, 2)
    return jnp.concatenate([pts, nodes[-1:, :2]])


def panel_centrelines(system: ArraySystem | Config, q: Float[Array, " c"], params: Params,
                      points_per_element: int = 8) -> Float[Array, "p m 2"]:
    """Each panel's centreline from root to tip [m], shape (n_panels, m, 2).

    Rigid NCF panels: m = 2 (root, tip). ANCF panels: m = n_elements * points_per_element + 1, the
    beam evaluated through its shape functions at xi = k / points_per_element in every element (module doc).
    """
    system = as_system(system)
    out = []
    for k, panel in enumerate(system.panels):
        qk = system.panel_coords(q, k)
        if isinstance(panel, ANCFPanel):
            out.append(_ancf_centreline(panel, qk, params, points_per_element))
        else:
            out.append(jnp.stack([panel.root(qk)[0], panel.tip(qk)[0]]))
    return jnp.stack(out)


def body_outlines(system: ArraySystem | Config, q: Float[Array, " c"], params: Params,
                  points_per_element: int = 8) -> dict[str, Array]:
    """The geometry of one sample in the global frame [m].

    ``hub`` (4, 2): the hub's corners (:func:`hub_outline`); ``panels`` (n_panels, m, 2): each panel's
    centreline, root first (:func:`panel_centrelines`); ``bearings`` (n_panels, 2): each hinge's bearing
    centre (the hub's corner (side/2, side/2) for hinge 1, the parent panel's tip otherwise);
    ``journals`` (n_panels, 2): each hinge's journal centre (the child panel's root).
    """
    system = as_system(system)
    frames = system.hinge_frames(q, params)
    return {
        "hub": hub_outline(q, params),
        "panels": panel_centrelines(system, q, params, points_per_element),
        "bearings": jnp.stack([f[0] for f in frames]),
        "journals": jnp.stack([f[2] for f in frames]),
    }


def journal_eccentricity(system: ArraySystem | Config, q: Float[Array, " c"], params: Params) -> Float[Array, "j 2"]:
    """Eccentricity ``e = r_J - r_B`` of each hinge's journal in its bearing [m], shape (n_panels, 2).

    Taken from :meth:`ArraySystem.eccentricities`. With ideal joints the same expression is evaluated
    (the coordinate layout does not depend on the joint model), so the result is the pin-constraint
    violation, ~0.
    """
    system = as_system(system)
    if not system.clearance:
        system = ArraySystem(system.config.replace(joints="clearance"))
    return system.eccentricities(q, params)


@eqx.filter_jit
def _vmapped(fn, system: ArraySystem, q, params: Params, *args):
    """``fn(system, q_k, params, *args)`` for every row q_k of ``q`` (one compile per function and shapes)."""
    return jax.vmap(lambda x: fn(system, x, params, *args))(q)


def body_outlines_series(system: ArraySystem | Config, q: Float[Array, "n c"], params: Params,
                         points_per_element: int = 8) -> dict[str, Array]:
    """:func:`body_outlines` of every sample of ``q`` (n, c): each entry gains a leading axis n."""
    return _vmapped(body_outlines, as_system(system), jnp.asarray(q), params, points_per_element)


def journal_eccentricity_series(system: ArraySystem | Config, q: Float[Array, "n c"],
                                params: Params) -> Float[Array, "n j 2"]:
    """:func:`journal_eccentricity` of every sample of ``q`` (n, c) [m], shape (n, n_panels, 2)."""
    return _vmapped(journal_eccentricity, as_system(system), jnp.asarray(q), params)


def body_angular_momenta_series(system: ArraySystem | Config, t: Float[Array, " n"], q: Float[Array, "n c"],
                                params: Params) -> Float[Array, "n b"]:
    """Each body's angular momentum about the origin at every sample [kg m^2/s] (hub first;
    :meth:`jaxarray.ArraySystem.body_angular_momenta`), the velocities by central differences of the samples
    (one-sided at the ends; second-order accurate in the output interval between impacts). The run's total is
    sampled exactly in :attr:`jaxarray.Result.angular_momentum`; this per-body split is the size of the momenta the
    bodies exchange, the scale a conservation check judges the total against."""
    arr = as_system(system)
    v = jnp.asarray(np.gradient(np.asarray(q), np.asarray(t), axis=0))
    return jax.vmap(lambda qk, vk: arr.body_angular_momenta(qk, vk, params))(jnp.asarray(q), v)


def centreline_length(points: Float[Array, "... m 2"]) -> Float[Array, "..."]:
    """Length of a polyline (sum of its segment lengths) [m]; a lower bound of the arc length of the
    curve it samples, which it approaches as O(1/m^2)."""
    return jnp.sum(jnp.linalg.norm(jnp.diff(points, axis=-2), axis=-1), axis=-1)
