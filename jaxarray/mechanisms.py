"""Torques of the deployment mechanisms on the hinge angles and the hub angle (MODEL.md §3).

All act on angles; the generalized force of a torque T on an angle alpha(q) is
``T d alpha / dq``, formed by the assembled system with a vector-Jacobian product.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from .params import Design, Params
from .smoothing import ramp, step


def spring_torque(theta, design: Design, params: Params) -> Float[Array, " h"]:
    """Torsion springs ``T_d,i = K_i (theta_p,i - theta_i)``, ``K_i = K * spring_ratio_i``,
    ``theta_p,i = lock_angle_i + theta_r`` (seed) [N m]."""
    k = design.stiffness * jnp.asarray(params.spring_ratio)
    preload = jnp.asarray(params.lock_angle) + design.residual_preload
    return k * (preload - theta)


def spring_potential(theta, design: Design, params: Params) -> Float[Array, ""]:
    k = design.stiffness * jnp.asarray(params.spring_ratio)
    preload = jnp.asarray(params.lock_angle) + design.residual_preload
    return 0.5 * jnp.sum(k * (preload - theta) ** 2)


def _ccl_mismatch(theta, params: Params):
    """Synchronization error of each cable loop between hinges i and i+1,
    ``theta_i - theta_{i+1} lock_i / lock_{i+1}`` (= theta_1 - theta_2 / 2 for the seed)."""
    lock = jnp.asarray(params.lock_angle)
    ratio = lock[:-1] / lock[1:]
    return theta[:-1] - ratio * theta[1:], ratio


def _cable_tensions(m, m_dot, params: Params):
    """Torques ``r_p T`` [N m] of the two cables of each loop (tension-only, MODEL.md §7):
    ``max(0, r_p T_0 +- (K_c m + C_c m_dot) / 2)``, so both taut sum to the linear loop."""
    pre = params.ccl_pulley_radius * params.ccl_pretension
    stretch = 0.5 * (params.ccl_stiffness * m + params.ccl_damping * m_dot)
    w = params.ccl_width
    return ramp(pre + stretch, w), ramp(pre - stretch, w)


def ccl_torques(theta, theta_dot, params: Params, cables: bool = False) -> tuple[Array, Array]:
    """Closed cable loop on the mismatch m (assumed 2:1 pulley loop). Linear (default): potential
    ``K_c m^2 / 2`` and damping ``C_c m_dot``. ``cables=True``: two tension-only cables over pulleys of
    radius r_p with pretension T_0 (negative: initial slack), each of torque stiffness K_c / 2, so a
    slack cable transmits nothing and two taut ones give the linear loop. Returns (torques on the
    hinge angles [N m], loop torque of each loop [N m])."""
    m, ratio = _ccl_mismatch(theta, params)
    m_dot, _ = _ccl_mismatch(theta_dot, params)
    if cables:
        a, b = _cable_tensions(m, m_dot, params)
        loop = a - b
    else:
        loop = params.ccl_stiffness * m + params.ccl_damping * m_dot
    tau = jnp.zeros_like(theta).at[:-1].add(-loop).at[1:].add(ratio * loop)
    return tau, loop


def ccl_potential(theta, params: Params, cables: bool = False) -> Float[Array, ""]:
    m, _ = _ccl_mismatch(theta, params)
    if not cables:
        return 0.5 * params.ccl_stiffness * jnp.sum(m**2)
    a, b = _cable_tensions(m, jnp.zeros_like(m), params)
    a0, b0 = _cable_tensions(jnp.zeros_like(m), jnp.zeros_like(m), params)
    k = jnp.maximum(params.ccl_stiffness, 1e-300)
    return jnp.sum(a**2 + b**2 - a0**2 - b0**2) / k


def _latch_overlaps(theta, params: Params):
    x = theta - jnp.asarray(params.lock_angle)
    w = params.latch_width
    beyond_stop = ramp(x, w)
    below_hook = ramp(-x - params.latch_free_play, w)
    return beyond_stop, below_hook, step(x, w), step(-x - params.latch_free_play, w)


def _depth_factor(overlap, depth):
    """Damping factor ``overlap / (overlap + d)``: grows with penetration over the depth d and
    tends to 1 (today's jump to the full damping at contact) as d -> 0."""
    safe = jnp.where(depth > 0, depth, 1.0)
    return jnp.where(depth > 0, overlap / (overlap + safe), 1.0)


def latch_torque(theta, theta_dot, engaged, params: Params, hooked=None) -> Float[Array, " h"]:
    """Latches (assumed form, MODEL.md §3 and §7): a stop at the lock angle, acting once the hinge
    has reached it (``engaged``), and a hook ``g_L`` below it, acting once the pin has dropped in
    (``hooked``, default: ``engaged``). Stop: ``-K_Lk x - C_Lk f(x) theta_dot`` for an overlap x > 0;
    hook: the same with ``K_Lk, C_Lk`` times ``hook_stiffness_ratio, hook_damping_ratio``; zero in the
    free play. The damping factor ``f(x) = x / (x + d)``, d = ``latch_damping_depth``, grows with
    penetration (Hunt-Crossley-like for x << d); d = 0 gives the full damping at contact [N m]."""
    hooked = engaged if hooked is None else hooked
    stop, hook, in_stop, in_hook = _latch_overlaps(theta, params)
    d = params.latch_damping_depth
    kh = params.latch_stiffness * params.hook_stiffness_ratio
    ch = params.latch_damping * params.hook_damping_ratio
    ks, cs = params.latch_stiffness, params.latch_damping
    t_stop = -ks * stop * in_stop - cs * theta_dot * in_stop * _depth_factor(stop, d)
    t_hook = kh * hook * in_hook - ch * theta_dot * in_hook * _depth_factor(hook, d)
    return jnp.where(engaged, t_stop, 0.0) + jnp.where(hooked, t_hook, 0.0)


def latch_potential(theta, engaged, params: Params, hooked=None) -> Float[Array, ""]:
    hooked = engaged if hooked is None else hooked
    stop, hook, _, _ = _latch_overlaps(theta, params)
    kh = params.latch_stiffness * params.hook_stiffness_ratio
    return jnp.sum(jnp.where(engaged, 0.5 * params.latch_stiffness * stop**2, 0.0)
                   + jnp.where(hooked, 0.5 * kh * hook**2, 0.0))


def attitude_torque(phi, phi_dot, params: Params) -> Float[Array, ""]:
    """Hub attitude PD controller ``T_a = -K_p phi - K_d phi_dot`` (assumed form) [N m]."""
    return -params.attitude_kp * phi - params.attitude_kd * phi_dot


def attitude_potential(phi, params: Params) -> Float[Array, ""]:
    return 0.5 * params.attitude_kp * phi**2
