"""Assembled system against limits: zero clearance -> ideal joint, stiff panel -> rigid panel,
stiff cable loop -> theta_2 = 2 theta_1, latches at the lock angles and the latched statics."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray as ja
from jaxarray.params_file import load_params
from jaxarray.simulate import simulate_unchecked

DESIGN = ja.Design(0.3, 1.5 * math.pi)
SHORT = ja.Config(system="rigid", joints="ideal", t_end=0.5, dt=2e-5)


@pytest.fixture(scope="module")
def rigid_ideal():
    return ja.simulate(ja.Params(), DESIGN, SHORT)


def test_initial_configuration_matches_model_geometry():
    """MODEL.md §2: panel 1 from (0.5, 0.5) down to (0.5, -0.5), panel 2 back up to (0.5, 0.5)."""
    for system in ("rigid", "flexible"):
        sys_ = ja.ArraySystem(ja.Config(system=system))
        q = sys_.initial_coords(ja.Params())
        frames = sys_.hinge_frames(q, ja.Params())
        np.testing.assert_allclose(frames[0][0], [0.5, 0.5], atol=1e-15)
        np.testing.assert_allclose(frames[0][2], [0.5, 0.5], atol=1e-15)
        np.testing.assert_allclose(frames[1][2], [0.5, -0.5], atol=1e-15)
        np.testing.assert_allclose(sys_.hinge_angles(q, ja.Params()), [0.0, 0.0], atol=1e-14)
    assert ja.ArraySystem(ja.Config(system="flexible")).n_coords == 52


def test_zero_clearance_limit_reaches_ideal_joint(rigid_ideal):
    """Frictionless clearance joints: max |theta_clearance - theta_ideal| shrinks in proportion to c."""
    clearances = jnp.array([5e-5, 5e-6, 5e-7])
    run = jax.vmap(lambda c: simulate_unchecked(ja.Params().replace(bearing_radius=0.01 + c, friction=0.0), DESIGN,
                                       SHORT.replace(joints="clearance")))
    r = run(clearances)
    assert not np.any(np.asarray(r.failed))
    err = np.max(np.abs(np.asarray(r.theta) - np.asarray(rigid_ideal.theta)[None]), axis=(1, 2))
    ratios = err[:-1] / err[1:]
    assert np.all(ratios > 5.0), (err, ratios)
    assert err[-1] < 1e-5


def test_stiff_flexible_panel_reproduces_rigid_panel(rigid_ideal):
    """E x 1e3: the ANCF panels' hinge and chord angles follow the rigid panels' (error ~ 1/E)."""
    moduli = jnp.array([4e9, 4e12])
    run = jax.vmap(lambda e: simulate_unchecked(ja.Params().replace(panel_modulus=e), DESIGN,
                                       SHORT.replace(system="flexible")))
    r = run(moduli)
    assert not np.any(np.asarray(r.failed))
    err_theta = np.max(np.abs(np.asarray(r.theta) - np.asarray(rigid_ideal.theta)[None]), axis=(1, 2))
    err_psi = np.max(np.abs(np.asarray(r.psi) - np.asarray(rigid_ideal.psi)[None]), axis=(1, 2))
    scale = np.max(np.abs(np.asarray(rigid_ideal.theta)))
    assert err_theta[1] < 2e-5 and err_psi[1] < 2e-5, (err_theta, err_psi, scale)  # measured 4.1e-6 rad
    assert err_theta[1] < 0.01 * err_theta[0]


@pytest.fixture(scope="module")
def deployments():
    """Rigid panels, ideal joints, a full deployment at three cable-loop stiffnesses (MODEL.md §2's zero-play
    latch: the model preset)."""
    config = ja.Config(system="rigid", joints="ideal", t_end=5.0, dt=1e-4, output_interval=1e-4)
    k_c = jnp.array([50.0, 500.0, 5000.0])
    design = ja.Design(0.5, 2.5 * math.pi)
    r = jax.vmap(lambda k: simulate_unchecked(load_params("model")[0].replace(ccl_stiffness=k), design, config))(k_c)
    return r, k_c, design


def test_cable_loop_synchronizes_theta2_to_twice_theta1(deployments):
    """theta_2 = 2 theta_1 is the stiff-loop limit: the mismatch falls monotonically and like 1/K_c
    once the loop is stiff; with the default loop (50 N m/rad) and the strongest seed spring it stays
    under 10 % of the lock angle pi before latching."""
    r, k_c, _ = deployments
    mismatch = []
    for i in range(len(k_c)):
        t = np.asarray(r.t[i])
        before = t < np.min(np.asarray(r.latch_time[i]))
        theta = np.asarray(r.theta[i])[before]
        mismatch.append(np.max(np.abs(theta[:, 1] - 2 * theta[:, 0])))
    mismatch = np.array(mismatch)
    assert mismatch[0] < 0.1 * math.pi, mismatch
    ratios = mismatch[:-1] / mismatch[1:]
    assert np.all(ratios > 2.0), (mismatch, ratios)
    assert 5.0 < ratios[-1] < 20.0, (mismatch, ratios)


def test_latches_engage_at_lock_angles_and_hold_the_static_deflection(deployments):
    """Each latch engages on the first step with theta_i >= theta_Li; after settling, the hinges sit
    at the static equilibrium of springs, cable loop and latch springs (a 2 x 2 linear solve)."""
    r, k_c, design = deployments
    p = load_params("model")[0]  # the latched statics of MODEL.md §3's zero-play latch
    lock = np.array(p.lock_angle)
    t = np.asarray(r.t[0])
    theta = np.asarray(r.theta[0])
    for i in range(2):
        t_l = float(r.latch_time[0][i])
        k = int(np.argmin(np.abs(t - t_l)))
        assert abs(t[k] - t_l) < 1e-9
        assert theta[k, i] >= lock[i] and theta[k - 1, i] < lock[i]
    # Statics: K_i (lock_i + theta_r - theta_i) + tau_ccl,i - K_L (theta_i - lock_i) = 0.
    k1, k2, kl, kc = design.stiffness, design.stiffness * 0.5, p.latch_stiffness, p.ccl_stiffness
    a = np.array([[k1 + kl + kc, -kc / 2], [-kc / 2, k2 + kl + kc / 4]])
    b = np.array([k1 * design.residual_preload, k2 * design.residual_preload])
    deflection = np.linalg.solve(a, b)
    np.testing.assert_allclose(theta[-1] - lock, deflection, rtol=0.01)
