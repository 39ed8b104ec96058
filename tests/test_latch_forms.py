"""The post-latch mechanism forms of MODEL.md §7 (issue 8) against independent references.

- Tension-only cable loop: two taut cables are the linear loop; a slack cable transmits nothing;
  a loop with initial slack has a dead band of the width its slack gives.
- Latch stop and hook with their own stiffness and damping and the penetration-growing damping
  ``C x / (x + d)``, against the sharp piecewise law written out here.
- A rigid panel settling on a one-sided stop under a constant torque (1 DOF, integrated by diffrax,
  an integrator independent of ours) against the bouncing-ball series: free flights under T / I
  and contacts that are half-cycles of the damped oscillator about T / k, each solved in closed form.
- The Hunt-Crossley limit (d >> penetration): restitution from the exact energy integral of
  ``m x'' = -k x (1 + alpha x')``, ``alpha = C / (d k)``, which falls with the impact speed.
"""

from __future__ import annotations

import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import jaxarray  # noqa: F401  (enables float64)
from jaxarray.mechanisms import ccl_potential, ccl_torques, latch_potential, latch_torque
from jaxarray.params import Params
from jaxarray.params_file import load_params

LOCK = np.array([0.5 * math.pi, math.pi])
MODEL = load_params("model")[0]  # MODEL.md §2: the latch without free play or damping depth


def _p(**changes) -> Params:
    return MODEL.replace(**changes)


def _mismatch_thetas(m):
    """Hinge angles with mismatch theta_1 - theta_2 / 2 = m."""
    return jnp.array([0.5 + m, 1.0])


@pytest.mark.parametrize("m", [-2e-3, 1e-3, 3e-3])
def test_cables_taut_is_linear_loop(m):
    """Both cables taut (|K_c m / 2| < r_p T_0, away from the corner): the linear loop exactly."""
    p = Params(ccl_pretension=20.0, ccl_pulley_radius=0.02)  # r_p T_0 = 0.4 N m; K_c m / 2 <= 0.075
    th, thd = _mismatch_thetas(m), jnp.array([0.3, 0.5])
    lin, loop_lin = ccl_torques(th, thd, p)
    cab, loop_cab = ccl_torques(th, thd, p, cables=True)
    np.testing.assert_allclose(np.asarray(cab), np.asarray(lin), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(loop_cab), np.asarray(loop_lin), rtol=1e-12)


def test_cables_slack():
    """Past the slack point one cable alone pulls (torque r_p T_0 + K_c m / 2); with initial slack
    (T_0 < 0) nothing acts inside the dead band |m| < 2 r_p |T_0| / K_c."""
    p = Params(ccl_pretension=5.0, ccl_pulley_radius=0.02, ccl_damping=0.0)  # r_p T_0 = 0.1 N m
    m = 0.02  # K_c m / 2 = 0.5 N m > 0.1: cable B slack
    _, loop = ccl_torques(_mismatch_thetas(m), jnp.zeros(2), p, cables=True)
    assert abs(float(loop[0]) - (0.1 + 25.0 * m)) < 1e-12
    slack = p.replace(ccl_pretension=-5.0)  # dead band |m| < 4e-3
    for m in (-3.9e-3, 0.0, 3.9e-3):
        _, loop = ccl_torques(_mismatch_thetas(m), jnp.array([0.0, 0.0]), slack, cables=True)
        assert abs(float(loop[0])) < 1e-6, m  # the ramp's tail: w softplus(-0.5 / w) ~ 0
    _, loop = ccl_torques(_mismatch_thetas(0.01), jnp.zeros(2), slack, cables=True)
    assert abs(float(loop[0]) - (25.0 * 0.01 - 0.1)) < 1e-12
    # The potential's gradient is the (elastic) loop torque, away from the corners.
    th = _mismatch_thetas(0.02)
    grad = jax.grad(lambda t: ccl_potential(t, p, cables=True))(th)
    tau, _ = ccl_torques(th, jnp.zeros(2), p, cables=True)
    np.testing.assert_allclose(-np.asarray(grad), np.asarray(tau), rtol=1e-9)


def _latch_sharp(x, xd, g, ks, cs, kh, ch, d, hooked=True):
    def factor(o):
        return 1.0 if d == 0 else o / (o + d)
    if x > 0:
        return -ks * x - cs * xd * factor(x)
    if hooked and x < -g:
        o = -x - g
        return kh * o - ch * xd * factor(o)
    return 0.0


@pytest.mark.parametrize("d", [0.0, 0.01])
def test_latch_stop_hook_depth(d):
    p = _p(latch_free_play=0.02, hook_stiffness_ratio=3.0, hook_damping_ratio=0.5, latch_damping_depth=d)
    ks, cs = 5.0e3, 10.0
    for x in (-0.05, -0.021, -0.01, 0.001, 0.03):
        for xd in (-1.0, 0.7):
            for hooked in (False, True):
                th = jnp.asarray(LOCK + x)
                got = np.asarray(latch_torque(th, jnp.full(2, xd), jnp.array([True, True]), p,
                                             jnp.array([hooked, hooked])))
                ref = _latch_sharp(x, xd, 0.02, ks, cs, 3 * ks, 0.5 * cs, d, hooked)
                # Corners are smoothed over latch_width = 1e-5 rad; all x here are >= 100 widths away.
                np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)
    # Potential's gradient = elastic torque.
    th = jnp.asarray(LOCK + np.array([0.01, -0.03]))
    eng = jnp.array([True, True])
    grad = jax.grad(lambda t: latch_potential(t, eng, p, eng))(th)
    np.testing.assert_allclose(-np.asarray(grad), np.asarray(latch_torque(th, jnp.zeros(2), eng, p, eng)), rtol=1e-9)


def _bounce(params: Params, torque: float, inertia: float, gap: float, t_end: float):
    """1-DOF panel: I x'' = T + latch stop torque (hinge 1's law), x = theta - theta_L, from rest at -gap."""
    def rhs(t, y, args):
        x, v = y
        th = jnp.stack([LOCK[0] + x, LOCK[1]])
        tl = latch_torque(th, jnp.stack([v, 0.0]), jnp.array([True, True]), params, jnp.array([False, False]))
        return jnp.stack([v, (torque + tl[0]) / inertia])
    ts = jnp.linspace(0.0, t_end, 200001)
    controller = diffrax.PIDController(rtol=1e-10, atol=1e-12)
    sol = diffrax.diffeqsolve(diffrax.ODETerm(rhs), diffrax.Dopri8(), 0.0, t_end, 1e-5, jnp.array([-gap, 0.0]),
                              saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller, max_steps=2_000_000)
    return np.asarray(ts), np.asarray(sol.ys[:, 0]), np.asarray(sol.ys[:, 1])


def test_bouncing_ball_series():
    """Impact times of a panel settling on a linear spring-damper stop under a constant torque."""
    k, c, inertia, torque, gap = 5.0e3, 10.0, 0.5, 0.5, 0.02
    p = _p(latch_stiffness=k, latch_damping=c, latch_width=1e-9)
    ts, x, _ = _bounce(p, torque, inertia, gap, 1.5)
    # Impacts: upward crossings of x = 0.
    up = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    t_hit = ts[up] + (0 - x[up]) / (x[up + 1] - x[up]) * (ts[1] - ts[0])
    ref = _bounce_series(k, c, inertia, torque, gap, 5)
    # Measured: the five impact times agree within 4.1e-11 s.
    np.testing.assert_allclose(t_hit[:5], ref, atol=2e-10)


def _bounce_series(k, c, inertia, torque, gap, n):
    """Exact impact times: free flight under a = T / I, then the damped oscillator about
    x_eq = T / k from x = 0 at speed v until x returns to 0 (found by brentq)."""
    a = torque / inertia
    omega = math.sqrt(k / inertia)
    zeta = c / (2 * math.sqrt(k * inertia))
    wd = omega * math.sqrt(1 - zeta**2)
    x_eq = torque / k
    t = math.sqrt(2 * gap / a)
    v = a * t
    hits = [t]
    for _ in range(n - 1):
        b0 = -x_eq
        d0 = (v + zeta * omega * b0) / wd

        def x(s, b0=b0, d0=d0):
            return x_eq + math.exp(-zeta * omega * s) * (b0 * math.cos(wd * s) + d0 * math.sin(wd * s))
        s_exit = brentq(x, 0.5 * math.pi / wd, 1.5 * math.pi / wd)
        h = 1e-7
        v_exit = (x(s_exit + h) - x(s_exit - h)) / (2 * h)
        t += s_exit + 2 * (-v_exit) / a
        v = -v_exit
        hits.append(t)
    return np.array(hits)


def _hc_restitution(v0, alpha):
    """Rebound speed of m x'' = -k x (1 + alpha x') from the energy integral: Phi(v0) = Phi(-v_r),
    Phi(u) = u / alpha - ln(1 + alpha u) / alpha^2."""
    phi = lambda u: u / alpha - math.log1p(alpha * u) / alpha**2  # noqa: E731
    return brentq(lambda vr: phi(-vr) - phi(v0), 1e-12, min(v0, 1 / alpha) * (1 - 1e-12)) / v0


def test_depth_damping_restitution_falls_with_speed():
    """d >> penetration: the stop is Hunt-Crossley-like, e(v) from the exact integral, falling with v."""
    k, inertia, d = 5.0e3, 0.5, 2.0
    c = 400.0  # alpha = C / (d k) = 0.04 s/rad
    p = _p(latch_stiffness=k, latch_damping=c, latch_damping_depth=d, latch_width=1e-9)
    alpha = c / (d * k)
    measured = []
    for v0 in (0.3, 1.5):
        # Start just outside the stop moving at v0 (no torque): one impact, then free flight.
        def rhs(t, y, args):
            th = jnp.stack([LOCK[0] + y[0], LOCK[1]])
            tl = latch_torque(th, jnp.stack([y[1], 0.0]), jnp.array([True, True]), p, jnp.array([False, False]))
            return jnp.stack([y[1], tl[0] / inertia])
        sol = diffrax.diffeqsolve(diffrax.ODETerm(rhs), diffrax.Dopri8(), 0.0, 0.2, 1e-5, jnp.array([-1e-6, v0]),
                                  stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-12), max_steps=200000)
        e = -float(sol.ys[-1, 1]) / v0
        ref = _hc_restitution(v0, alpha)
        # The factor x / (x + d) is x / d to first order in x_max / d, x_max ~ v0 sqrt(I / k) (<= 0.75 %
        # of d); measured |e - ref| = 6.9e-6 (v0 = 0.3) and 1.6e-4 (1.5), ~0.5 x_max / d (1 - e).
        x_max = v0 * math.sqrt(inertia / k)
        assert abs(e - ref) < 1.2 * x_max / d * (1 - ref), (v0, e, ref)
        measured.append(e)
    assert measured[1] < measured[0]
