"""Revolute clearance joint: journal in bearing, Lankarani-Nikravesh contact, Ambrosio friction.

Kinematics (MODEL.md §3): eccentricity ``e = r_J - r_B``, normal ``n = e / |e|``, penetration
``delta = |e| - c``, tangent ``t = R90 n``, sliding speed of the journal's contact point
``v_T = e_dot . t + R_J omega_J - R_B omega_B``.

Normal force (Lankarani & Nikravesh 1990): ``F_N = K delta^1.5 [1 + 3 (1 - c_e^2) / 4 *
delta_dot / delta_dot^-]`` with ``delta_dot^-`` the approach speed at the onset of the impact,
kept as a per-joint state. Friction (Coulomb with Ambrosio's dynamic correction):
``F_T = -mu c_d F_N sign(v_T)``, ``c_d`` = 0 below v0, linear to 1 at v1, 1 above.

Smoothing (all widths in :class:`~jaxarray.Params`): ``|e|`` is ``sqrt(e.e + eps^2)``; the onset
uses ``delta_+ = w softplus(delta / w)`` and the elastic force is the derivative of the
potential ``(2/5) K delta_+^2.5``, i.e. ``K delta_+^1.5 sigmoid(delta / w)``; the damping factor
is kept non-negative by a smooth max of width ``hysteresis_width``; the friction ramp's corners
and the sign function are smoothed at ``friction_width``. Each tends to the sharp law as its width shrinks.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..params import Params
from ..smoothing import ramp, smooth_abs, smooth_positive, step

_TINY = 1e-30


class ContactForce(eqx.Module):
    """Forces of one clearance joint. force: on the journal [N] (the bearing gets its opposite);
    moment_journal, moment_bearing: friction moments about the pin centres [N m];
    normal: F_N [N]; tangential: F_T [N]."""

    force: Float[Array, "2"]
    moment_journal: Float[Array, ""]
    moment_bearing: Float[Array, ""]
    normal: Float[Array, ""]
    tangential: Float[Array, ""]


def _contact_frame(e, params: Params):
    """(smoothed |e| [m], unit normal n, tangent t = R90 n) of eccentricity ``e``."""
    length = jnp.sqrt(e @ e + params.normal_epsilon**2)
    n = e / length
    return length, n, jnp.stack([-n[1], n[0]])


def penetration(e, e_dot, params: Params):
    """(delta [m], delta_dot [m/s], unit normal n) of eccentricity ``e`` and its rate."""
    length, n, _ = _contact_frame(e, params)
    return length - params.clearance, n @ e_dot, n


def normal_force(delta, delta_dot, approach_speed, params: Params):
    """Smoothed Lankarani-Nikravesh normal force [N]."""
    w = params.contact_width
    dp = ramp(delta, w) + _TINY
    elastic = params.contact_stiffness * dp * jnp.sqrt(dp) * step(delta, w)  # dp^1.5 without a pow
    hysteresis = 0.75 * (1.0 - params.restitution**2)
    factor = smooth_positive(1.0 + hysteresis * delta_dot / approach_speed, params.hysteresis_width)
    return elastic * factor


def dynamic_friction_factor(speed, params: Params):
    """Ambrosio's correction c_d(|v_T|): 0 below v0, linear ramp, 1 above v1 (smoothed corners)."""
    w = params.friction_width
    v0, v1 = params.friction_v0, params.friction_v1
    return (ramp(speed - v0, w) - ramp(speed - v1, w)) / (v1 - v0)


def slip_rate(omega_journal: ArrayLike, omega_bearing: ArrayLike, params: Params) -> Float[Array, ""]:
    """The pins' share of the sliding speed, ``R_J omega_J - R_B omega_B`` [m/s]: the rate of the slip
    coordinate ``R_J alpha_J - R_B alpha_B``, to which the friction force F_T is conjugate (its virtual
    work ``F_T (R_J d alpha_J - R_B d alpha_B)`` is that of the moments ``R_J F_T`` and ``-R_B F_T``)."""
    return params.journal_radius * omega_journal - params.bearing_radius * omega_bearing


def slip_force(e: Float[ArrayLike, "2"], e_dot: Float[ArrayLike, "2"], slip: ArrayLike, approach_speed: ArrayLike,
               params: Params) -> ContactForce:
    """Contact and friction forces of one clearance joint from its eccentricity, the eccentricity's rate
    and the slip rate (:func:`slip_rate`) (MODEL.md §3)."""
    length, n, t = _contact_frame(e, params)
    fn = normal_force(length - params.clearance, n @ e_dot, approach_speed, params)
    ft = -params.friction * friction_ratio(e_dot @ t + slip, params) * fn
    return _contact_force(fn, ft, n, t, params)


def _contact_force(fn, ft, n, t, params: Params) -> ContactForce:
    """Pack F_N, F_T and the contact frame (n, t) into a :class:`ContactForce`."""
    return ContactForce(
        force=-fn * n + ft * t,
        moment_journal=params.journal_radius * ft,
        moment_bearing=-params.bearing_radius * ft,
        normal=fn,
        tangential=ft,
    )


def clearance_force(e, e_dot, omega_journal, omega_bearing, approach_speed, params: Params) -> ContactForce:
    """Contact and friction forces of one clearance joint (MODEL.md §3)."""
    return slip_force(e, e_dot, slip_rate(omega_journal, omega_bearing, params), approach_speed, params)


def friction_ratio(v_t: ArrayLike, params: Params) -> Float[Array, ""]:
    """``F_T / (-mu F_N)`` as a function of the sliding speed: ``c_d(|v_T|) sign(v_T)``, both smoothed."""
    speed = smooth_abs(v_t, params.friction_width)
    return dynamic_friction_factor(speed, params) * v_t / speed


def clearance_force_jacobian(e: Float[ArrayLike, "2"], e_dot: Float[ArrayLike, "2"], slip: ArrayLike,
                             approach_speed: ArrayLike, params: Params) -> tuple[ContactForce, Float[Array, "3 5"]]:
    """The forces of :func:`slip_force` and the Jacobian of
    ``(F_x, F_y, F_T)`` with respect to ``u = (e, e_dot, slip)``, by the chain rule through the scalars the
    law is built from (MODEL.md §3). With ``P = dn/de = (I - n n^T) / |e|`` and ``t = R90 n``:
    ``d delta = n . de``, ``d delta_dot = P e_dot . de + n . de_dot``,
    ``d v_T = P R90^T e_dot . de + t . de_dot + d slip``; ``F = -F_N n + F_T t``,
    ``F_T = -mu F_N g(v_T)``. The derivatives of the scalar laws ``F_N(delta, delta_dot)`` and ``g`` come from
    autodiff, the rest is written out: a fraction of the cost of a forward-mode Jacobian over the inputs."""
    length, n, t = _contact_frame(e, params)
    fn, (fn_delta, fn_rate) = jax.value_and_grad(normal_force, argnums=(0, 1))(
        length - params.clearance, n @ e_dot, approach_speed, params)
    g, g_v = jax.value_and_grad(friction_ratio)(e_dot @ t + slip, params)
    ft = -params.friction * g * fn
    proj = (jnp.eye(2) - jnp.outer(n, n)) / length
    d_fn = jnp.concatenate([fn_delta * n + fn_rate * (proj @ e_dot), fn_rate * n, jnp.zeros(1)])
    d_vt = jnp.concatenate([proj @ jnp.stack([e_dot[1], -e_dot[0]]), t, jnp.ones(1)])
    d_ft = -params.friction * (g * d_fn + fn * g_v * d_vt)
    rot_proj = jnp.stack([-proj[1], proj[0]])  # R90 P = dt/de
    d_force = -jnp.outer(n, d_fn) + jnp.outer(t, d_ft)
    d_force = d_force.at[:, :2].add(-fn * proj + ft * rot_proj)
    return _contact_force(fn, ft, n, t, params), jnp.concatenate([d_force, d_ft[None]])


def contact_potential(e, params: Params):
    """Elastic contact energy ``(2/5) K delta_+^2.5`` [J]."""
    delta, _, _ = penetration(e, jnp.zeros(2), params)
    dp = ramp(delta, params.contact_width)
    return 0.4 * params.contact_stiffness * dp * dp * jnp.sqrt(dp)


def update_impact_velocity(e, e_dot, approach_speed, params: Params):
    """Impact-velocity memory after a step: out of contact it follows the approach speed
    ``max(delta_dot, floor)``; in contact it holds the value of the impact's onset [m/s]."""
    delta, delta_dot, _ = penetration(e, e_dot, params)
    in_contact = step(delta, params.contact_width)
    free = jnp.maximum(delta_dot, params.impact_velocity_floor)
    return in_contact * approach_speed + (1.0 - in_contact) * free
