"""Verification of the clearance joint (jaxarray.joints.clearance) against the sharp laws.

References (MODEL.md §3): the journal-bearing Hertz stiffness, the sharp Lankarani-Nikravesh (LN)
normal force, Ambrosio's piecewise-linear dynamic friction factor, rigid-body statics for the
friction moments, and a 1-DOF impact integrated with diffrax: Hertz's peak indentation
(5 m v^2 / (4 K))^(2/5) and, for LN, a restitution close to c_e (LN derive their hysteresis factor
for c_e near 1, so a small excess is expected).
"""

from __future__ import annotations

import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray  # noqa: F401  (enables float64)
from jaxarray.joints.clearance import (
    clearance_force,
    clearance_force_jacobian,
    contact_potential,
    dynamic_friction_factor,
    normal_force,
    penetration,
    update_impact_velocity,
)
from jaxarray.params import Params

# MODEL.md §2, written out independently of Params.
R_J, R_B = 0.01, 0.01005
C = R_B - R_J
E_J, NU_J, E_B, NU_B = 207e9, 0.30, 105e9, 0.34
C_E, MU, V0, V1 = 0.9, 0.1, 1e-4, 1e-3


def _k_reference():
    s_j = (1 - NU_J**2) / E_J
    s_b = (1 - NU_B**2) / E_B
    return 4.0 / (3.0 * (s_j + s_b)) * math.sqrt(R_J * R_B / (R_B - R_J))


K_REF = _k_reference()


def _ln_sharp(delta, delta_dot, approach, ce=C_E):
    if delta <= 0:
        return 0.0
    return K_REF * delta**1.5 * (1.0 + 0.75 * (1.0 - ce**2) * delta_dot / approach)


def _cd_sharp(speed):
    return min(1.0, max(0.0, (speed - V0) / (V1 - V0)))


@pytest.fixture(scope="module")
def params():
    return Params()


def test_contact_stiffness(params):
    assert abs(K_REF / 1.47e11 - 1.0) < 5e-3  # the value quoted in MODEL.md §3
    assert abs(float(params.contact_stiffness) / K_REF - 1.0) < 1e-13
    assert abs(float(params.clearance) - 5e-5) < 1e-18


def _widths(scale):
    return dict(contact_width=scale * C, normal_epsilon=scale * C, friction_width=scale * V0,
                hysteresis_width=scale * 1e-2)


SCALES = (1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8)


@pytest.fixture(scope="module")
def normal_fn():
    return jax.jit(lambda d, dd, a, p: normal_force(d, dd, a, p))


def test_normal_force_sharp_limit(params, normal_fn):
    """Relative error of the smoothed F_N against LN, at sample (delta, delta_dot), vs widths.

    The error is normalized by K |delta|^1.5 (also for delta < 0, where the sharp force is 0).
    """
    approach = 0.05
    samples = [(d * C, dd * approach) for d in (0.3, 0.03, 0.003, -0.003, -0.03)
               for dd in (0.0, 0.8, -0.8)]
    errors = []
    for s in SCALES:
        p = params.replace(**_widths(s))
        err = 0.0
        for d, dd in samples:
            got = float(normal_fn(d, dd, approach, p))
            err = max(err, abs(got - _ln_sharp(d, dd, approach)) / (K_REF * abs(d) ** 1.5))
        errors.append(err)
    errors = np.array(errors)
    assert errors[0] > 1e-2  # the widest smoothing is visibly different (test not vacuous)
    assert np.all(np.diff(errors) <= 1e-12), errors
    # All four widths shrink together; the damping factor's smooth max biases F_N by w^2 / (4 x),
    # x = 1 + 3 (1 - c_e^2) / 4 * dd / approach, so the error keeps falling with the widths.
    assert errors[-1] < 1e-12, errors


def test_friction_factor_sharp_limit(params):
    speeds = [0.0, 0.5 * V0, V0, V0 + 0.3 * (V1 - V0), 0.5 * (V0 + V1), V1, 1.5 * V1, 10 * V1]
    fn = jax.jit(lambda v, p: dynamic_friction_factor(v, p))
    errors = []
    for s in SCALES:
        p = params.replace(**_widths(s))
        got = np.array([float(fn(v, p)) for v in speeds])
        assert np.all(got >= 0.0) and np.all(got <= 1.0 + 1e-15)
        errors.append(np.max(np.abs(got - np.array([_cd_sharp(v) for v in speeds]))))
    errors = np.array(errors)
    assert errors[0] > 1e-3  # corner error width ln 2 / (v1 - v0) = 7.7e-3 at width 1e-5
    assert np.all(np.diff(errors) < 0), errors
    # At the corners the error is width * ln 2 / (v1 - v0): first order in the width.
    widths = np.array(SCALES) * V0
    np.testing.assert_allclose(errors, widths * math.log(2.0) / (V1 - V0), rtol=1e-6)
    assert errors[-1] < 1e-9, errors


def _sharp_joint(e, e_dot, w_j, w_b, approach):
    """The sharp joint law of MODEL.md §3 (force on the journal, F_N, F_T)."""
    length = np.linalg.norm(e)
    n = e / length
    t = np.array([-n[1], n[0]])
    fn = _ln_sharp(length - C, n @ e_dot, approach)
    v_t = e_dot @ t + R_J * w_j - R_B * w_b
    ft = -MU * _cd_sharp(abs(v_t)) * fn * np.sign(v_t)
    return -fn * n + ft * t, fn, ft


def _joint_samples():
    rng = np.random.default_rng(3)
    out = []
    for depth in (0.2, 0.02, -0.05):
        for slide in (0.3 * V0, 0.5 * (V0 + V1), 5 * V1, -5 * V1):
            ang = rng.uniform(-math.pi, math.pi)
            n = np.array([math.cos(ang), math.sin(ang)])
            t = np.array([-n[1], n[0]])
            w_j, w_b = rng.normal(0, 0.01, 2)
            # choose the eccentricity rate so that the tangential speed equals ``slide``
            tangential = slide - R_J * w_j + R_B * w_b
            e_dot = 0.01 * n + tangential * t
            out.append(((1 + depth) * C * n, e_dot, w_j, w_b))
    return out


def test_clearance_force_sharp_limit(params):
    fn = jax.jit(lambda e, ed, wj, wb, a, p: clearance_force(e, ed, wj, wb, a, p))
    approach = 0.02
    samples = _joint_samples()
    errors = []
    for s in SCALES:
        p = params.replace(**_widths(s))
        err = 0.0
        for e, ed, wj, wb in samples:
            got = fn(jnp.asarray(e), jnp.asarray(ed), wj, wb, approach, p)
            ref, fn_ref, ft_ref = _sharp_joint(e, ed, wj, wb, approach)
            scale = K_REF * abs(np.linalg.norm(e) - C) ** 1.5
            err = max(err, np.max(np.abs(np.asarray(got.force) - ref)) / scale,
                      abs(float(got.normal) - fn_ref) / scale, abs(float(got.tangential) - ft_ref) / scale)
        errors.append(err)
    errors = np.array(errors)
    assert errors[0] > 1e-2
    assert np.all(np.diff(errors) <= 1e-12), errors
    assert errors[-1] < 1e-9, errors  # all widths shrink together (no fixed floor)


@pytest.fixture(scope="module")
def impact_solver():
    """One journal-in-bearing impact as a 1-DOF problem, m x'' = -F_N(delta, delta_dot), delta = x.

    Starts 1 um outside contact at speed v towards the wall; returns (rebound speed, peak delta).
    """
    gap, t_end = 1e-6, 2e-3

    @jax.jit
    def solve(p, mass, speed):
        def rhs(t, y, args):
            return jnp.stack([y[1], -normal_force(y[0], y[1], speed, p) / mass])

        ts = jnp.linspace(0.0, t_end, 4001)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(rhs), diffrax.Tsit5(), 0.0, t_end, 1e-7, jnp.stack([-gap, speed]),
            stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-14),
            saveat=diffrax.SaveAt(ts=ts), max_steps=100_000,
        )
        return -sol.ys[-1, 1], jnp.max(sol.ys[:, 0]), sol.ys[-1, 0]

    return solve


@pytest.mark.parametrize("mass, speed", [(1.0, 0.05), (5.0, 0.2)])
def test_impact_restitution(params, impact_solver, mass, speed):
    rebound, peak, x_end = (float(a) for a in impact_solver(params, mass, speed))
    assert x_end < -1e-5  # separated well before the end
    restitution = rebound / speed
    # LN's hysteresis factor assumes c_e near 1; for c_e = 0.9 the effective value is 0.9132 (measured), 1.5 %
    # high: the band holds that known bias with a 2x margin.
    assert abs(restitution / C_E - 1.0) < 0.03, restitution


def test_impact_restitution_similarity(params, impact_solver):
    """With delta_dot^- = v, LN's restitution depends on c_e only (scale m, v, K out of the ODE)."""
    r1 = float(impact_solver(params, 1.0, 0.05)[0]) / 0.05
    r2 = float(impact_solver(params, 5.0, 0.2)[0]) / 0.2
    assert abs(r1 / r2 - 1.0) < 1e-6


@pytest.mark.parametrize("mass, speed", [(1.0, 0.05), (5.0, 0.2)])
def test_impact_elastic_hertz(params, impact_solver, mass, speed):
    rebound, peak, _ = (float(a) for a in impact_solver(params.replace(restitution=1.0), mass, speed))
    # Energy conserved: (rebound / speed)^2 = 1.
    assert abs((rebound / speed) ** 2 - 1.0) < 1e-6
    # Hertz: 1/2 m v^2 = (2/5) K delta_max^2.5.
    peak_ref = (1.25 * mass * speed**2 / K_REF) ** 0.4
    assert abs(peak / peak_ref - 1.0) < 1e-3


def test_contact_potential_gradient(params):
    """-dV/de equals the elastic normal force -F_N(delta, 0) n."""
    grad = jax.jit(jax.grad(lambda e, p: contact_potential(e, p)))
    for depth, ang in ((0.3, 0.4), (0.01, -2.0), (-0.01, 1.0), (1e-4, 3.0)):
        n = np.array([math.cos(ang), math.sin(ang)])
        e = (1 + depth) * C * n
        g = np.asarray(grad(jnp.asarray(e), params))
        delta = np.linalg.norm(e) - C
        f_el = float(normal_force(delta, 0.0, 0.05, params))
        # Relative 1e-6: normal_force carries the hysteresis_width^2 / 4 = 2.5e-7 bias of its damping factor
        # smooth max even at delta_dot = 0. Absolute 1e-12 N: out of contact both are ~1e-55 N and
        # differ through normal_force's 1e-30 m guard on delta_+.
        assert np.linalg.norm(g - f_el * n) <= 1e-6 * abs(f_el) + 1e-12, (depth, g, f_el)
        # and against the sharp Hertz force where the onset smoothing is negligible; the
        # eccentricity floor eps shifts delta by eps^2 / (2 |e|) ~ 1e-16 m, so F by 1.5 times that / delta.
        if depth > 0.005:
            bias = 1.5 * float(params.normal_epsilon) ** 2 / (2 * np.linalg.norm(e) * delta)
            assert abs(np.linalg.norm(g) / (K_REF * delta**1.5) - 1.0) < 1.01 * bias + 1e-12


def test_friction_opposes_sliding_and_moments(params):
    fn = jax.jit(lambda e, ed, wj, wb, a: clearance_force(e, ed, wj, wb, a, params))
    rng = np.random.default_rng(7)
    for _ in range(40):
        ang = rng.uniform(-math.pi, math.pi)
        n = np.array([math.cos(ang), math.sin(ang)])
        e = C * (1 + rng.uniform(0.001, 0.2)) * n
        e_dot = rng.normal(0, 2e-3, 2)
        w_j, w_b = rng.normal(0, 0.2, 2)
        out = fn(jnp.asarray(e), jnp.asarray(e_dot), w_j, w_b, 0.05)
        fn_, ft = float(out.normal), float(out.tangential)
        t = np.array([-n[1], n[0]])
        v_t = e_dot @ t + R_J * w_j - R_B * w_b  # relative sliding speed of the contact points
        assert fn_ > 0
        assert ft * v_t <= 0.0
        assert abs(ft) <= MU * fn_ * (1 + 1e-12)
        # Force on the journal: -F_N n + F_T t.
        np.testing.assert_allclose(np.asarray(out.force), -fn_ * n + ft * t, rtol=1e-12, atol=1e-12 * fn_)
        # Moments of the friction force F_T t acting at the contact point, about each pin centre:
        # journal: (R_J n) x (F_T t) = R_J F_T; bearing: (R_B n) x (-F_T t) = -R_B F_T.
        cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
        assert abs(float(out.moment_journal) - cross(R_J * n, ft * t)) <= 1e-12 * abs(R_J * ft) + 1e-300
        assert abs(float(out.moment_bearing) - cross(R_B * n, -ft * t)) <= 1e-12 * abs(R_B * ft) + 1e-300
        # Power of the joint forces on the relative motion: -F_N delta_dot + F_T v_T (friction dissipates).
        power = (np.asarray(out.force) @ e_dot + float(out.moment_journal) * w_j
                 + float(out.moment_bearing) * w_b)
        assert abs(power - (-fn_ * (n @ e_dot) + ft * v_t)) <= 1e-9 * (abs(power) + fn_ * 1e-6)
    # Fast sliding (v_T = 0.1 m/s): full Coulomb friction mu F_N, up to the smoothed sign
    # v / sqrt(v^2 + w^2) = 1 - w^2 / (2 v^2) = 1 - 5e-9 (w = friction_width = 1e-5).
    e = 1.1 * C * np.array([1.0, 0.0])
    out = fn(jnp.asarray(e), jnp.array([0.0, 0.1]), 0.0, 0.0, 0.05)
    assert abs(float(out.tangential) / (-MU * float(out.normal)) - 1.0) < 1e-8


def test_penetration_kinematics(params):
    e = jnp.array([3e-5, 4e-5])  # |e| = 5e-5 = c
    delta, delta_dot, n = penetration(e, jnp.array([0.6, 0.8]) * 0.01, params)
    # normal_epsilon = 1e-10 biases |e| by eps^2 / (2 |e|) = 1e-16 m and n by eps^2 / (2 |e|^2) = 2e-12.
    assert abs(float(delta)) < 1e-15
    assert abs(float(delta_dot) / 0.01 - 1.0) < 1e-11
    np.testing.assert_allclose(np.asarray(n), [0.6, 0.8], rtol=1e-11)
    # Centred journal: the smoothed normal stays finite.
    delta, delta_dot, n = penetration(jnp.zeros(2), jnp.array([0.1, 0.0]), params)
    assert abs(float(delta) + C) < 1e-9 and np.all(np.isfinite(np.asarray(n)))


def test_update_impact_velocity(params):
    floor = float(params.impact_velocity_floor)
    upd = jax.jit(lambda e, ed, a: update_impact_velocity(e, ed, a, params))
    n = np.array([0.8, -0.6])
    outside = 0.9 * C * n
    for rate, expected in ((0.03, 0.03), (-0.03, floor), (1e-6, floor), (0.0, floor)):
        got = float(upd(jnp.asarray(outside), jnp.asarray(rate * n), 0.07))
        assert abs(got - expected) < 1e-12 * max(expected, 1.0), (rate, got)
    deep = 1.05 * C * n  # 2.5e-6 m deep, 250 contact widths
    for rate in (0.03, -0.03, 0.0):
        got = float(upd(jnp.asarray(deep), jnp.asarray(rate * n), 0.07))
        assert abs(got - 0.07) < 1e-12, (rate, got)


def test_closed_form_jacobian_equals_forward_mode(params):
    """clearance_force_jacobian's chain rule against forward-mode autodiff of clearance_force (moments
    divided by R_J and -R_B give F_T) at states that cross every corner of the smoothed law: free flight,
    the onset (|delta| within a few contact widths), deep contact, stick and slip. Row-scaled errors measured:
    <= 4.4e-15, and 1.1e-11 at one state where the Lankarani-Nikravesh factor cancels (separating fast, F_N ~ 0,
    the Jacobian a difference of terms ~1e7 times larger); a wrong term gives an error of order 1."""
    def reference(u, c):
        f = clearance_force(u[:2], u[2:4], u[4] / R_J, 0.0, c, params)
        return jnp.concatenate([f.force, f.tangential[None]])

    def closed(u, c):
        f, jac = clearance_force_jacobian(u[:2], u[2:4], u[4], c, params)
        return jnp.concatenate([f.force, f.tangential[None]]), jac

    rng = np.random.default_rng(7)
    n = 400
    angle = rng.uniform(0, 2 * np.pi, n)
    depth = np.concatenate([rng.normal(0, 3e-8, n // 4), rng.normal(5e-6, 4e-6, n // 4),
                            rng.uniform(-2e-5, 0, n // 4), rng.uniform(0, 3e-5, n - 3 * (n // 4))])
    e = (C + depth)[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1)
    e_dot = rng.normal(0, 0.05, (n, 2)) * rng.choice([1e-4, 1.0], (n, 1))
    slip = rng.normal(0, 1e-3, n) * rng.choice([1e-2, 1.0, 30.0], n)
    u = jnp.asarray(np.concatenate([e, e_dot, slip[:, None]], 1))
    c = jnp.asarray(rng.uniform(1e-3, 0.2, n))
    f_ref, j_ref = jax.jit(jax.vmap(lambda x, a: (reference(x, a), jax.jacfwd(reference)(x, a))))(u, c)
    f_new, j_new = jax.jit(jax.vmap(closed))(u, c)
    scale = np.abs(np.asarray(j_ref)).max(axis=2, keepdims=True) + 1e-300
    err = np.abs(np.asarray(j_new) - np.asarray(j_ref)) / scale
    in_contact = np.abs(np.asarray(j_ref)).max(axis=(1, 2)) > 1e-200
    assert in_contact.sum() > n // 2
    assert err[in_contact].max() < 5e-11
    np.testing.assert_allclose(np.asarray(f_new), np.asarray(f_ref), rtol=1e-14, atol=1e-300)
