"""Assembled system against limits: zero clearance -> ideal joint, stiff panel -> rigid panel,
stiff cable loop -> theta_2 = 2 theta_1, latches at the lock angles and the latched statics; energy and, with
the attitude controller off, angular momentum conserved (chains of 1, 2 and 3 panels)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import LOSSLESS, chain_params, momentum_scale, stack_params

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


# --- the default system (flexible panels, clearance joints) against independent references ---------------------

#: Through the first impacts (the springs drive the centred journals into their bearings within milliseconds),
#: well before latching.
FIRST_IMPACTS = ja.Config(system="flexible", t_end=0.1, rho_inf=1.0, output_interval=1e-4)


#: Relative changes of K (0: DESIGN itself) whose frictionless energy drifts the time-step check compares.
ENERGY_PERTURBATIONS = (0.0, 1e-12, -1e-12, 1e-10, -1e-10, 1e-9)


def _pair(config, a: ja.Params, b: ja.Params, design: ja.Design = DESIGN):
    """Two runs of ``design`` in one program, every Params leaf batched: pairs that differ in any fields compile the
    same program (the first-impacts and energy tests share the one at dt 1e-5), and so do other designs."""
    return jax.vmap(lambda p: simulate_unchecked(p, design, config))(stack_params(a, b))


@pytest.fixture(scope="module")
def default_energy():
    """Energy and angular momentum (over helpers.momentum_scale) of the default system with rho_inf = 1, the attitude
    controller off and no dissipation but friction (0 and 0.1), at dt = 1e-5 and 5e-6
    (``benchmarks/verification_numbers.py`` computes the same quantities, one run at a time)."""
    out = {}
    for dt in (1e-5, 5e-6):
        config = FIRST_IMPACTS.replace(dt=dt)
        pair = [ja.Params().replace(**(LOSSLESS | {"friction": mu})) for mu in (0.0, 0.1)]
        r = _pair(config, *pair)
        assert not np.any(np.asarray(r.failed))
        scale = momentum_scale(config, r.t[0], r.q[0], ja.Params())
        out[dt] = np.asarray(r.energy)  # (2, n): friction off, on
        out[("L", dt)] = np.asarray(r.angular_momentum) / scale
        # The frictionless drift of DESIGN with K moved by round-off-sized amounts (the same program: the design is
        # an argument of the compiled simulate): the impacts make a single drift a sample of a spread.
        drifts = []
        for e in ENERGY_PERTURBATIONS:
            rp = _pair(config, *pair, design=ja.Design(DESIGN.stiffness * (1 + e), DESIGN.residual_preload)) \
                if e else r
            en = np.asarray(rp.energy)[0]
            drifts.append(np.max(np.abs(en - en[0])) / en[0])
        out[("drift", dt)] = np.array(drifts)
    return out


def test_default_system_conserves_energy_to_its_time_step_error(default_energy):
    """Friction off: the energy drift is time-discretization error, not a modelling one: it falls with the step.
    The impacts make each drift a sample of a spread, so the check compares medians over DESIGN with K moved by
    1e-12-1e-9 of itself (ENERGY_PERTURBATIONS; one pair of samples fell only 1.7x under XLA's default CPU code
    generator). Measured, classic / default generator: dt 1e-5 9.6e-6-2.0e-5 / 7.7e-6-1.4e-5 (medians 1.18e-5 /
    1.10e-5), dt 5e-6 2.6e-6-5.7e-6 / 2.4e-6-8.8e-6 (medians 3.0e-6 / 4.0e-6): 3.9x / 2.75x. Not a clean 4x: the
    journals' impacts last a few steps, and where they fall between steps moves the error. The
    contact step 2e-5 s is not used here: with rho_inf = 1 and no dissipation an impact at that step can gain
    energy without bound (this pair of runs gained 8.6 E0 there on the AMD machine; one run alone 3.7e-4 and 6.3e-4
    in two regenerations of benchmarks/results/verification.json there, and 1.6e-4 on the Intel machine), which the
    default rho_inf = 0.8 damps."""
    drift = {dt: float(np.median(default_energy[("drift", dt)])) for dt in (1e-5, 5e-6)}
    assert drift[5e-6] < 1e-5, drift
    assert drift[1e-5] / drift[5e-6] > 2.0, drift  # first order would be 2


def test_default_system_friction_only_dissipates(default_energy):
    """Friction on (the only dissipation), dt 1e-5: the energy never rises by more than the time-step error
    (measured 4.1e-6 of E0, as one run alone in benchmarks/results/verification.json), and it ends below the
    frictionless run's by the friction work (9.8e-5 of E0 in 0.1 s, measured; the frictionless run's own change
    6.9e-6). At dt 2e-5 the step error is as large as the friction work, or larger (the energy test): not judged."""
    off, on = default_energy[1e-5]
    rise = np.max(np.maximum.accumulate(on[::-1])[::-1] - on) / on[0]
    assert rise < 2e-5, rise
    dissipated = (off[-1] - on[-1]) / on[0]
    assert 5e-5 < dissipated < 2e-4, dissipated
    assert abs(off[-1] - off[0]) / off[0] < 0.2 * dissipated  # the frictionless run keeps its energy


def test_default_system_conserves_angular_momentum_without_friction(default_energy):
    """The attitude controller off, every force is internal: the total angular momentum about the origin stays
    zero (ArraySystem.angular_momentum, judged against the bodies' own momenta, helpers.momentum_scale). Friction off
    it is the time-discretization error (measured 5.2e-9 and 2.9e-9 of the scale at dt 1e-5 and 5e-6; up to
    1.6e-8 under XLA's default CPU code generator: the impacts' timing moves it). Friction on, the friction force,
    applied at the journal's centre and at the bearing's, has the moment (|e| - c) F_T about the two together,
    penetration times F_T, which the total keeps (measured 1.1e-7 and 1.6e-8). A friction coordinate with the
    bearing radius 10 % off (R_J alpha_J - 0.9 R_B alpha_B) leaves 5.2e-5 (measured)."""
    off = {dt: np.max(np.abs(default_energy[("L", dt)][0])) for dt in (1e-5, 5e-6)}
    on = {dt: np.max(np.abs(default_energy[("L", dt)][1])) for dt in (1e-5, 5e-6)}
    assert max(off.values()) < 3e-8, off
    assert max(on.values()) < 5e-7, on


@pytest.mark.parametrize("n_panels, t_end", [(1, 0.8), (3, 1.4)])
def test_chains_of_one_and_three_panels_latch_and_conserve_angular_momentum(n_panels, t_end):
    """Other chain lengths than the seed's two (per-hinge parameters given for each hinge; lock angles
    0.05 pi, 0.1 pi, ...): every latch engages and, the attitude controller off, the total angular momentum stays
    zero to the time-step error (rigid panels, ideal joints, dt 1e-4 s, Newton to 1e-12 m: measured 2.3e-8 and
    1.8e-8 of the bodies' momenta for 1 and 3 panels; in a probe it fell 3.6x on halving dt, and at the default
    Newton stop, 1e-9 m, the 3-panel chain's was 26x larger: the stop's own error)."""
    params = chain_params(n_panels)
    config = ja.Config(system="rigid", joints="ideal", n_panels=n_panels, t_end=t_end, newton_stop_tol=1e-12)
    r = ja.simulate(params, DESIGN, config)
    assert not bool(r.failed) and r.theta.shape[1] == n_panels
    assert np.all(np.isfinite(np.asarray(r.latch_time))) and np.max(np.asarray(r.latch_time)) < t_end - 0.1
    drift = np.max(np.abs(np.asarray(r.angular_momentum))) / momentum_scale(config, r.t, r.q, params)
    assert drift < 8e-8, drift


def test_stiff_flexible_panels_follow_rigid_panels_through_the_first_impacts():
    """Default system (clearance joints, friction on) with E x 1000 against rigid panels over the first 0.1 s, at
    rho_inf = 1 and dt 1e-5 (the program of ``default_energy``): the momentum the joints transmit (impulse per
    joint) agrees to 9.0e-5 (measured; 9.7e-5 under XLA's default CPU code generator; 1.5e-2 at the default E, so
    the limit is approached), the hinge angles to
    1.2e-4 rad. The impact peaks themselves are not compared: a journal impact lasts microseconds, shorter than the
    stiff panel's axial wave transit (~20 us at E x 1000), so the peak sees the root's local mass (143 N flexible vs
    250 N rigid, measured at rho_inf 0.8, dt 2e-5)."""
    config = FIRST_IMPACTS.replace(dt=1e-5)
    with pytest.warns(UserWarning, match="rigid panels on clearance joints with contact damping"):  # 0.1 s: it runs
        rigid = ja.simulate(ja.Params(), DESIGN, config.replace(system="rigid"))
    flex = _pair(config, ja.Params().replace(panel_modulus=4e9), ja.Params().replace(panel_modulus=4e12))
    assert not np.any(np.asarray(flex.failed)) and not bool(rigid.failed)
    ref = np.asarray(rigid.impulse[-1])
    err = np.max(np.abs(np.asarray(flex.impulse[:, -1]) / ref - 1.0), axis=1)
    assert err[1] < 3e-4, err
    assert err[0] > 10 * err[1], err
    theta_err = np.max(np.abs(np.asarray(flex.theta[1]) - np.asarray(rigid.theta)))
    assert theta_err < 5e-4, theta_err


@pytest.mark.parametrize(("system", "joints"), [("flexible", "clearance"), ("rigid", "clearance"),
                                             ("flexible", "ideal"), ("rigid", "ideal")])
def test_iteration_matrix_blocks_equal_the_dense_inverse(system, joints):
    """The refreshed iteration matrix by blocks equals the dense inverse's product on random vectors, at a deformed,
    moving state: with clearance joints block by block (ArraySystem.kkt_blocks: hub and panels independent), with
    ideal ones by the Schur complement of the constraints on the bodies' blocks (ArraySystem.body_blocks). So no
    term couples two blocks. Measured: 2.1e-15 / 1.3e-16 (flexible / rigid, clearance) and 3.3e-15 / 2.6e-16
    (ideal) relative, round-off; a coupling would show at its own size."""
    import dataclasses

    from jaxarray.integrators import GeneralizedAlpha
    from jaxarray.simulate import step_problem
    from jaxarray.system import ArraySystem

    config = ja.Config(system=system, joints=joints)
    arr, params = ArraySystem(config), ja.Params()
    problem = step_problem(arr, params, ja.Design(0.3, 1.5 * math.pi), arr.initial_mechanism_state(params))
    assert problem.blocks == arr.kkt_blocks
    assert (problem.blocks is None) == (joints == "ideal")
    dense_problem = dataclasses.replace(problem, blocks=None, coordinate_blocks=None)
    integ = GeneralizedAlpha(h=config.dt)
    rng = np.random.default_rng(1)
    q0 = arr.initial_coords(params)
    q, v = q0 + 1e-3 * rng.normal(size=q0.shape), 0.1 * rng.normal(size=q0.shape)
    b = jnp.asarray(rng.normal(size=(4, q0.shape[0] + arr.n_constraints)))

    @jax.jit
    def products(q, v, b):
        state = integ.init(problem, q, v)
        blocked = integ.iteration_matrix(problem, state)
        dense = integ.iteration_matrix(dense_problem, state)
        return jax.vmap(blocked.apply_inverse)(b), jax.vmap(dense.apply_inverse)(b)

    xb, xd = products(q, v, b)
    err = float(jnp.max(jnp.abs(xb - xd)) / jnp.max(jnp.abs(xd)))
    assert err < 1e-14, err
