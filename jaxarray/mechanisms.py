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


def ccl_torques(theta, theta_dot, params: Params) -> tuple[Array, Array]:
    """Closed cable loop (assumed 2:1 pulley loop): potential ``K_c m^2 / 2`` and damping
    ``C_c m_dot`` on the mismatch m. Returns (torques on the hinge angles [N m],
    loop torque ``K_c m + C_c m_dot`` of each loop [N m])."""
    m, ratio = _ccl_mismatch(theta, params)
    m_dot, _ = _ccl_mismatch(theta_dot, params)
    loop = params.ccl_stiffness * m + params.ccl_damping * m_dot
    tau = jnp.zeros_like(theta).at[:-1].add(-loop).at[1:].add(ratio * loop)
    return tau, loop


def ccl_potential(theta, params: Params) -> Float[Array, ""]:
    m, _ = _ccl_mismatch(theta, params)
    return 0.5 * params.ccl_stiffness * jnp.sum(m**2)


def _latch_overlaps(theta, params: Params):
    x = theta - jnp.asarray(params.lock_angle)
    w = params.latch_width
    beyond_stop = ramp(x, w)
    below_hook = ramp(-x - params.latch_free_play, w)
    return beyond_stop, below_hook, step(x, w), step(-x - params.latch_free_play, w)


def latch_torque(theta, theta_dot, engaged, params: Params) -> Float[Array, " h"]:
    """Latches (assumed form): once engaged, a stop at the lock angle and a hook ``g_L`` below it,
    each a spring-damper ``-K_Lk overlap - C_Lk theta_dot``; zero in the free play [N m]."""
    stop, hook, in_stop, in_hook = _latch_overlaps(theta, params)
    elastic = -params.latch_stiffness * (stop * in_stop - hook * in_hook)
    damping = -params.latch_damping * theta_dot * (in_stop + in_hook)
    return jnp.where(engaged, elastic + damping, 0.0)


def latch_potential(theta, engaged, params: Params) -> Float[Array, ""]:
    stop, hook, _, _ = _latch_overlaps(theta, params)
    return jnp.sum(jnp.where(engaged, 0.5 * params.latch_stiffness * (stop**2 + hook**2), 0.0))


def attitude_torque(phi, phi_dot, params: Params) -> Float[Array, ""]:
    """Hub attitude PD controller ``T_a = -K_p phi - K_d phi_dot`` (assumed form) [N m]."""
    return -params.attitude_kp * phi - params.attitude_kd * phi_dot


def attitude_potential(phi, params: Params) -> Float[Array, ""]:
    return 0.5 * params.attitude_kp * phi**2
