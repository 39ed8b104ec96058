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
import jax.numpy as jnp
from jaxtyping import Array, Float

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


def penetration(e, e_dot, params: Params):
    """(delta [m], delta_dot [m/s], unit normal n) of eccentricity ``e`` and its rate."""
    length = jnp.sqrt(e @ e + params.normal_epsilon**2)
    n = e / length
    return length - params.clearance, n @ e_dot, n


def normal_force(delta, delta_dot, approach_speed, params: Params):
    """Smoothed Lankarani-Nikravesh normal force [N]."""
    w = params.contact_width
    dp = ramp(delta, w) + _TINY
    elastic = params.contact_stiffness * dp**1.5 * step(delta, w)
    hysteresis = 0.75 * (1.0 - params.restitution**2)
    factor = smooth_positive(1.0 + hysteresis * delta_dot / approach_speed, params.hysteresis_width)
    return elastic * factor


def dynamic_friction_factor(speed, params: Params):
    """Ambrosio's correction c_d(|v_T|): 0 below v0, linear ramp, 1 above v1 (smoothed corners)."""
    w = params.friction_width
    v0, v1 = params.friction_v0, params.friction_v1
    return (ramp(speed - v0, w) - ramp(speed - v1, w)) / (v1 - v0)


def clearance_force(e, e_dot, omega_journal, omega_bearing, approach_speed, params: Params) -> ContactForce:
    """Contact and friction forces of one clearance joint (MODEL.md §3)."""
    delta, delta_dot, n = penetration(e, e_dot, params)
    t = jnp.stack([-n[1], n[0]])
    fn = normal_force(delta, delta_dot, approach_speed, params)
    v_t = e_dot @ t + params.journal_radius * omega_journal - params.bearing_radius * omega_bearing
    speed = smooth_abs(v_t, params.friction_width)
    ft = -params.friction * dynamic_friction_factor(speed, params) * fn * v_t / speed
    return ContactForce(
        force=-fn * n + ft * t,
        moment_journal=params.journal_radius * ft,
        moment_bearing=-params.bearing_radius * ft,
        normal=fn,
        tangential=ft,
    )


def contact_potential(e, params: Params):
    """Elastic contact energy ``(2/5) K delta_+^2.5`` [J]."""
    delta, _, _ = penetration(e, jnp.zeros(2), params)
    return 0.4 * params.contact_stiffness * ramp(delta, params.contact_width) ** 2.5


def update_impact_velocity(e, e_dot, approach_speed, params: Params):
    """Impact-velocity memory after a step: out of contact it follows the approach speed
    ``max(delta_dot, floor)``; in contact it holds the value of the impact's onset [m/s]."""
    delta, delta_dot, _ = penetration(e, e_dot, params)
    in_contact = step(delta, params.contact_width)
    free = jnp.maximum(delta_dot, params.impact_velocity_floor)
    return in_contact * approach_speed + (1.0 - in_contact) * free
