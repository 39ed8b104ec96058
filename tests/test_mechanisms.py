"""Verification of the mechanism torques (jaxarray.mechanisms) against the laws of MODEL.md §3.

References: torsion springs K_i (theta_p,i - theta_i) with K_i = K (1, 1/2) and
theta_p,i = theta_L,i + theta_r; the written-out cable-loop potential 1/2 K_c (theta_1 - theta_2/2)^2
and its damping; the piecewise latch law (stop at theta_L, hook at theta_L - g); the PD attitude law.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray  # noqa: F401  (enables float64)
from jaxarray.mechanisms import (
    attitude_potential,
    attitude_torque,
    ccl_potential,
    ccl_torques,
    latch_potential,
    latch_torque,
    spring_potential,
    spring_torque,
)
from jaxarray.params import Design
from jaxarray.params_file import load_params

LOCK = np.array([0.5 * math.pi, math.pi])  # MODEL.md §2
KC, CC = 50.0, 0.5
K_LK, C_LK = 5.0e3, 10.0
KP, KD = 200.0, 100.0


@pytest.fixture(scope="module")
def params():
    """MODEL.md §2's values (the "model" preset; the package defaults carry the issue-8 calibration)."""
    return load_params("model")[0]


@pytest.mark.parametrize(
    "stiffness, preload", [(0.1, 0.5 * math.pi), (0.37, 1.7 * math.pi), (0.5, 2.5 * math.pi)]
)
def test_spring_torque(params, stiffness, preload):
    design = Design(stiffness=stiffness, residual_preload=preload)
    theta = np.array([0.3, 1.1])
    got = np.asarray(spring_torque(jnp.asarray(theta), design, params))
    k = stiffness * np.array([1.0, 0.5])
    theta_p = LOCK + preload
    np.testing.assert_allclose(got, k * (theta_p - theta), rtol=1e-14)
    # At the lock angles the residual torque is K_i theta_r.
    got = np.asarray(spring_torque(jnp.asarray(LOCK), design, params))
    np.testing.assert_allclose(got, k * preload, rtol=1e-14)
    # The torque is the negative gradient of the spring potential.
    grad = np.asarray(jax.grad(spring_potential)(jnp.asarray(theta), design, params))
    np.testing.assert_allclose(-grad, k * (theta_p - theta), rtol=1e-14)
    pot = float(spring_potential(jnp.asarray(theta), design, params))
    assert abs(pot / (0.5 * np.sum(k * (theta_p - theta) ** 2)) - 1.0) < 1e-14


def _ccl_reference_potential(theta):
    return 0.5 * KC * (theta[0] - theta[1] / 2.0) ** 2


def test_ccl_torques(params):
    rng = np.random.default_rng(0)
    grad = jax.grad(_ccl_reference_potential)
    for _ in range(5):
        theta = rng.uniform(0, 3, 2)
        theta_dot = rng.normal(0, 1, 2)
        tau, loop = ccl_torques(jnp.asarray(theta), jnp.asarray(theta_dot), params)
        mismatch_rate = theta_dot[0] - theta_dot[1] / 2.0
        # Damping C_c * mismatch_rate acts on the same mismatch: generalized force -C_c m_dot dm/dtheta.
        damping = -CC * mismatch_rate * np.array([1.0, -0.5])
        expected = -np.asarray(grad(jnp.asarray(theta))) + damping
        np.testing.assert_allclose(np.asarray(tau), expected, rtol=1e-12, atol=1e-13)
        mismatch = theta[0] - theta[1] / 2.0
        np.testing.assert_allclose(np.asarray(loop), [KC * mismatch + CC * mismatch_rate], rtol=1e-12)
        pot = float(ccl_potential(jnp.asarray(theta), params))
        assert abs(pot - float(_ccl_reference_potential(jnp.asarray(theta)))) <= 1e-12 * max(pot, 1e-12)
    # Synchronized (theta_2 = 2 theta_1, theta_dot_2 = 2 theta_dot_1): no torque.
    tau, _ = ccl_torques(jnp.array([0.7, 1.4]), jnp.array([0.3, 0.6]), params)
    np.testing.assert_allclose(np.asarray(tau), 0.0, atol=1e-13)


def _latch_sharp(theta, theta_dot, g):
    """MODEL.md §3: -K (theta - theta_L) - C theta_dot above the stop, 0 in the play,
    -K (theta - theta_L + g) - C theta_dot below the hook."""
    x = theta - LOCK
    out = np.zeros(2)
    for i in range(2):
        if x[i] > 0:
            out[i] = -K_LK * x[i] - C_LK * theta_dot[i]
        elif x[i] < -g:
            out[i] = -K_LK * (x[i] + g) - C_LK * theta_dot[i]
    return out


@pytest.mark.parametrize("free_play", [0.0, 0.05])
def test_latch_torque_piecewise(params, free_play):
    p = params.replace(latch_free_play=free_play)
    theta_dot = np.array([0.4, -0.9])
    engaged = jnp.array([True, True])
    # Offsets from the lock angle, each >= 1e3 latch widths (1e-5 rad) from a corner.
    offsets = [0.01, 0.2, -0.01 - free_play, -0.3 - free_play]
    if free_play > 0:
        offsets += [-0.5 * free_play, -0.1 * free_play, -0.9 * free_play]
    for a in offsets:
        for b in offsets:
            theta = LOCK + np.array([a, b])
            got = np.asarray(latch_torque(jnp.asarray(theta), jnp.asarray(theta_dot), engaged, p))
            ref = _latch_sharp(theta, theta_dot, free_play)
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    if free_play > 0:
        # Inside the play (away from the corners) the latch exerts nothing, whatever the rate.
        theta = LOCK - 0.5 * free_play
        got = np.asarray(latch_torque(jnp.asarray(theta), jnp.array([5.0, -5.0]), engaged, p))
        np.testing.assert_allclose(got, 0.0, atol=1e-12)
    else:
        # Two-sided spring-damper about theta_L; exactly at theta_L only the damper acts.
        got = np.asarray(latch_torque(jnp.asarray(LOCK), jnp.asarray(theta_dot), engaged, p))
        np.testing.assert_allclose(got, -C_LK * theta_dot, rtol=1e-12, atol=1e-12)


def test_latch_not_engaged(params):
    for free_play in (0.0, 0.05):
        p = params.replace(latch_free_play=free_play)
        for a in (0.2, 0.0, -0.02, -0.3):
            theta = LOCK + a
            got = np.asarray(latch_torque(jnp.asarray(theta), jnp.array([1.0, -2.0]),
                                          jnp.array([False, False]), p))
            np.testing.assert_array_equal(got, 0.0)
            assert float(latch_potential(jnp.asarray(theta), jnp.array([False, False]), p)) == 0.0
    # Mixed: only the engaged hinge feels its latch.
    theta = LOCK + 0.1
    got = np.asarray(latch_torque(jnp.asarray(theta), jnp.zeros(2), jnp.array([False, True]), params))
    np.testing.assert_allclose(got, [0.0, -K_LK * 0.1], rtol=1e-12)


@pytest.mark.parametrize("free_play", [0.0, 0.05])
def test_latch_potential_gradient(params, free_play):
    """-dV/dtheta equals the elastic part of the latch torque (theta_dot = 0), corners included."""
    p = params.replace(latch_free_play=free_play)
    engaged = jnp.array([True, True])
    grad = jax.jit(jax.grad(lambda th: latch_potential(th, engaged, p)))
    torque = jax.jit(lambda th: latch_torque(th, jnp.zeros(2), engaged, p))
    w = float(p.latch_width)
    for a in (0.1, 3 * w, 0.0, -w, -0.5 * free_play, -free_play, -free_play - 2 * w, -free_play - 0.1):
        theta = jnp.asarray(LOCK + np.array([a, -a - free_play]))
        np.testing.assert_allclose(-np.asarray(grad(theta)), np.asarray(torque(theta)),
                                   rtol=1e-12, atol=1e-12 * K_LK * w)
    # Sharp potential away from the corners: 1/2 K overlap^2.
    theta = jnp.asarray(LOCK + np.array([0.02, -free_play - 0.03]))
    pot = float(latch_potential(theta, engaged, p))
    assert abs(pot / (0.5 * K_LK * (0.02**2 + 0.03**2)) - 1.0) < 1e-12


def test_attitude_torque(params):
    for phi, phi_dot in ((0.01, -0.2), (-0.3, 0.05), (0.0, 1.0)):
        got = float(attitude_torque(phi, phi_dot, params))
        assert abs(got - (-KP * phi - KD * phi_dot)) < 1e-12
        grad = float(jax.grad(attitude_potential)(phi, params))
        assert abs(-grad - (-KP * phi)) < 1e-12
        assert abs(float(attitude_potential(phi, params)) - 0.5 * KP * phi**2) < 1e-15
