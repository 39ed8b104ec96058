"""Generalized-alpha: convergence order against diffrax, energy conservation, failure flags."""

import contextlib
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import LOSSLESS, dopri8_hinge_angles, stack_params

import jaxarray as ja
from jaxarray.simulate import simulate_unchecked

DESIGN = ja.Design(0.3, 1.5 * math.pi)


def test_second_order_convergence_against_diffrax():
    """Rigid panels, ideal joints (smooth, constrained): error(h) ~ h^2 against Dopri8. Newton to 1e-12 m, so the
    stop's own error stays below the time-step error: measured orders 1.9998, 1.9997, 1.9963 (errors 8.8e-7 …
    1.4e-8 rad); at the default stop 1e-9 m the two finest steps read 2.097 (its error adds ~3e-9 rad there)."""
    params = ja.Params()
    t_end = 0.2
    base = ja.Config(system="rigid", joints="ideal", t_end=t_end, output_interval=0.02, newton_stop_tol=1e-12)
    ref = dopri8_hinge_angles(base, params, DESIGN, t_end)
    errors = []
    for dt in (4e-3, 2e-3, 1e-3, 5e-4):  # three observed orders
        r = ja.simulate(params, DESIGN, base.replace(dt=dt))
        assert not bool(r.failed)
        errors.append(np.max(np.abs(np.asarray(r.theta[-1]) - ref)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 1e-5 * np.max(np.abs(ref))
    assert np.all(np.abs(orders - 2.0) < 0.02), (errors, orders)  # measured within 0.0037 of 2


def test_energy_conserved_without_dissipation():
    """rho_inf = 1, no damping, friction, control or restitution loss: total energy drifts <= 1.5e-3 of E0 over a
    full deployment (both latches engage, with impacts at the clearance joints). The impacts make the drift chaotic:
    this design's 4.5e-5 (the tests' classic code generator; 3.0e-4 under XLA's default one) is one sample of a
    spread of 4.5e-5-4.5e-4 over K changed by 1e-12-1e-9 of itself under either generator
    (``benchmarks/energy_drift_spread.py`` -> ``energy_drift_spread.json``), so the bound is ~3x the spread's top,
    not the sample's: any change of the compiled program moves the sample within the spread."""
    params = ja.Params().replace(**LOSSLESS)
    config = ja.Config(system="rigid", t_end=1.5, dt=1e-5, rho_inf=1.0)
    r = ja.simulate(params, ja.Design(0.5, 2.5 * math.pi), config)
    assert not bool(r.failed)
    assert np.all(np.isfinite(np.asarray(r.latch_time)))
    energy = np.asarray(r.energy)
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift <= 1.5e-3, drift  # measured 4.5e-5; the round-off spread's largest 4.5e-4
    # The same program with the default dissipation must lose energy (the check can fail), but for the contact
    # damping: with it rigid clearance joints fail Newton at rho_inf 1 (1.43 s here, energy_drift_spread.json;
    # config.CONTACT_RHO_INF_MAX), with friction, latch and cable damping and the controller they run through
    # (rho_inf_dissipation.json).
    lossy = ja.simulate(ja.Params().replace(restitution=1.0), ja.Design(0.5, 2.5 * math.pi), config)
    assert not bool(lossy.failed)
    assert float(lossy.energy[-1]) < 0.9 * energy[0]  # measured 0.63 E0


def test_newton_failure_is_flagged_not_numbers():
    """A Newton tolerance that cannot be met marks the run failed at the first step."""
    config = ja.Config(system="rigid", t_end=0.01, dt=1e-4, newton_tol=1e-300, output_interval=1e-3)
    r = ja.simulate(ja.Params(), DESIGN, config)
    assert bool(r.failed)
    assert float(r.failure_time) == pytest.approx(1e-4)
    ind = ja.compute_indices(r, ja.Params())
    assert int(ind.status) & 1
    assert all(np.isnan(float(getattr(ind, k))) for k in ("max_contact_force", "impulse_sum"))


def test_an_energy_gain_is_flagged_and_the_numbers_kept():
    """An impact under-resolved by the step can pump energy in without any Newton trouble: rigid panels, clearance
    joints, no dissipation, dt 2e-4 s (ten times the contact step), rho_inf 0.8: the energy rises by 0.95-1.21 E0
    within 0.2 s (measured over K changed by 0-1e-6 of itself, a batch of 8; 0.95-1.13 under XLA's default code
    generator). At dt 1e-4 the rise is bimodal under
    round-off (0.16-0.27 or 9.5-11.5 E0 over the same perturbations), so a clean clone once drew the low branch;
    at 2e-4 every perturbation gains. The run is not failed, so only the energy shows it: bit ENERGY_ROSE is set
    and the indices are kept. The same program's second run, the default (dissipative) parameters, may itself be
    chaotic at this step, so its bit is checked against its own rise only (that a resolved default run is not
    flagged: every status-0 assertion on default runs, e.g. test_sensitivity's bounds); under jaxarray's XLA options
    (jaxarray.xla_flags) it diverges at 0.058 s, and a failed run carries FAILED, not ENERGY_ROSE."""
    from jaxarray.indices import ENERGY_RISE_TOLERANCE, ENERGY_ROSE, FAILED

    config = ja.Config(system="rigid", t_end=0.2, dt=2e-4, output_interval=1e-3)
    params = stack_params(ja.Params().replace(**LOSSLESS), ja.Params())
    r = jax.vmap(lambda p: simulate_unchecked(p, DESIGN, config))(params)
    ind = jax.vmap(lambda x, p: ja.compute_indices(x, p, config))(r, params)
    e = np.asarray(r.energy)
    rise = (e.max(axis=1) - e[:, 0]) / e[:, 0]
    failed = np.asarray(r.failed)
    assert not failed[0]
    assert rise[0] > 5 * ENERGY_RISE_TOLERANCE, rise  # 0.95-1.21 measured (tolerance 0.1)
    status = [int(s) for s in np.asarray(ind.status)]
    assert [bool(s & FAILED) for s in status] == failed.tolist()
    assert [bool(s & ENERGY_ROSE) for s in status] == [True, bool(rise[1] > ENERGY_RISE_TOLERANCE and not failed[1])]
    assert np.isfinite(float(ind.max_contact_force[0]))  # a warning: the numbers stay
    assert "smaller dt" in " ".join(ja.describe_status(int(ind.status[0])))


def test_one_trace_per_configuration():
    """Different parameter and design values reuse the compiled program."""
    config = ja.Config(system="rigid", t_end=0.002, dt=1e-4, output_interval=1e-3)
    counted = jax.jit(eqx.debug.assert_max_traces(simulate_unchecked.__wrapped__, max_traces=1), static_argnums=2)
    for k, c in ((0.1, 5e-5), (0.4, 2e-5)):
        counted(ja.Params().replace(bearing_radius=0.01 + c), ja.Design(k, 2.0), config)


def test_refresh_interval_defaults_to_the_longest_whole_one_up_to_2_ms_and_refuses_others():
    """The iteration matrix is refreshed every Config.outputs_per_refresh outputs: 2 (of 1 ms) where t_end holds a
    whole number of 2 ms, else the longest interval up to 2 ms that divides it (rigid panels on ideal joints: every
    output); an explicit value must be a
    whole number of outputs and divide t_end, or it is refused with the nearest valid values."""
    assert ja.Config().outputs_per_refresh == 2 and ja.Config(system="rigid").outputs_per_refresh == 2
    assert ja.Config(joints="ideal").outputs_per_refresh == 2
    assert ja.Config(system="rigid", joints="ideal").outputs_per_refresh == 1  # every output (config.py)
    assert ja.Config(t_end=1.234).outputs_per_refresh == 2 and ja.Config(t_end=0.757).outputs_per_refresh == 1
    assert ja.Config(output_interval=5e-4).outputs_per_refresh == 4
    assert ja.Config(output_interval=5e-4, t_end=1.0005).outputs_per_refresh == 3  # 2001 outputs: 1.5 ms
    assert ja.Config(t_end=0.1, output_interval=1e-2).outputs_per_refresh == 1
    assert ja.Config(refresh_interval=4e-3).outputs_per_refresh == 4
    for changes, message in ((dict(refresh_interval=2.5e-3), "nearest valid: refresh_interval = 0.002 or 0.003"),
                             (dict(t_end=1.001, refresh_interval=2e-3), "nearest valid: t_end = 1 or 1.002"),
                             (dict(refresh_interval=-1e-3), "refresh_interval = -0.001 must be"),
                             (dict(refresh_interval=float("inf")), "refresh_interval = inf must be")):
        with pytest.raises(ja.InvalidParameterError, match=message):
            ja.Config(**changes)


def test_unpivoted_solve_matches_lapack():
    """The Woodbury system's elimination without pivoting, on I + W H with W symmetric positive
    semi-definite and H with a positive semi-definite symmetric part plus a 10 % skew part."""
    from jaxarray.integrators._dense import solve_unpivoted

    rng = np.random.default_rng(0)
    for n in (1, 2, 4, 7, 8):
        a = rng.normal(size=(n, n))
        w = a @ a.T
        b = rng.normal(size=(n, n))
        h = 1e3 * (b @ b.T) + 1e2 * (b - b.T)
        m = np.eye(n) + w @ h
        rhs = rng.normal(size=(n, 3))
        x = np.asarray(solve_unpivoted(jnp.asarray(m), jnp.asarray(rhs)))
        np.testing.assert_allclose(m @ x, rhs, atol=1e-9 * np.abs(m).max() * np.abs(x).max())


@pytest.mark.slow
def test_gradient_through_a_short_run_matches_finite_differences():
    """d theta_1(T) / d K by reverse mode (fixed Newton count) against a central difference. Slow
    (24 s, mostly compiling the reverse pass); tests/test_sensitivity.py checks forward and reverse
    mode against finite differences by default."""
    config = ja.Config(system="rigid", joints="ideal", t_end=0.02, dt=1e-3, output_interval=1e-2,
                       newton_iterations=3, newton_max_iterations=3)
    params = ja.Params()

    def theta1(k):
        return simulate_unchecked(params, ja.Design(k, 1.5 * math.pi), config).theta[-1, 0]

    grad = float(jax.jit(jax.grad(theta1))(0.3))
    f = jax.jit(theta1)
    fd = (float(f(0.3 + 1e-4)) - float(f(0.3 - 1e-4))) / 2e-4
    assert grad == pytest.approx(fd, rel=1e-5)
    assert grad > 0  # a stiffer spring deploys faster


def test_default_time_step_per_model_follows_its_convergence_study():
    """The default dt of each (system, joints) is a step of its committed time-step study at which every index
    but the flexible latch-engagement F_max spike agrees with the finest step (independent reference: the run
    at the finest dt of ``benchmarks/results/timestep_*.json``, ``benchmarks/timestep_convergence.py``)."""
    import json
    from pathlib import Path

    from jaxarray.config import DEFAULT_DT

    assert ja.Config().dt == DEFAULT_DT["flexible", "clearance"] == 2e-5
    assert ja.Config(system="rigid").dt == 2e-5
    assert ja.Config(joints="ideal").dt == DEFAULT_DT["flexible", "ideal"] == 5e-5
    assert ja.Config(system="rigid", joints="ideal").dt == DEFAULT_DT["rigid", "ideal"] == 1e-4
    assert ja.Config().replace(joints="ideal").dt == 5e-5  # a default dt follows the model
    assert ja.Config(joints="ideal").replace(system="rigid").dt == 1e-4
    assert ja.Config(joints="ideal").replace(joints="clearance").dt == 2e-5
    assert ja.Config(dt=5e-5).replace(joints="ideal", system="rigid").dt == 5e-5  # a chosen dt is kept
    # the Newton cap likewise: 50 for flexible panels on ideal joints (config.py), 20 elsewhere
    assert ja.Config().newton_max_iterations == 20 and ja.Config(joints="ideal").newton_max_iterations == 50
    assert ja.Config().replace(joints="ideal").newton_max_iterations == 50
    assert ja.Config(joints="ideal").replace(system="rigid").newton_max_iterations == 20
    assert ja.Config(newton_max_iterations=30).replace(joints="ideal").newton_max_iterations == 30
    results = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    # (file, model, {index: largest change from the finest step}), 2-4x the measured changes: times absolute
    # [s], the rest relative; F_max is left out for the flexible ideal system (its latch-engagement spike does
    # not converge: 33 % apart at 5e-5 s) and held to the README's 10 % criterion on the flexible clearance
    # system (6.9 % measured).
    cases = [
        # measured: T_l 2.5e-5 s, T_s 2.5e-5 s, impulse 1.0e-4
        ("timestep_flexible_ideal.json", ("flexible", "ideal"),
         {"latch_time": 1e-4, "stabilization_time": 1e-4, "impulse_sum": 4e-4}),
        # measured: T_l 7.5e-5 s, T_s 7.5e-5 s, impulse 7.3e-5, F_max 2e-3
        ("timestep_rigid_ideal.json", ("rigid", "ideal"),
         {"latch_time": 2e-4, "stabilization_time": 2e-4, "impulse_sum": 3e-4, "max_contact_force": 6e-3}),
        # measured: T_l 1e-5 s, T_s 1e-5 s, impulse 5.2e-5, F_max 6.9e-2
        ("timestep_flexible.json", ("flexible", "clearance"),
         {"latch_time": 5e-5, "stabilization_time": 5e-5, "impulse_sum": 2e-4, "max_contact_force": 0.1}),
        # measured: T_l 8e-5 s, T_s 3e-5 s, impulse 1.2e-3, F_max 2.1e-2
        ("timestep_rigid.json", ("rigid", "clearance"),
         {"latch_time": 2e-4, "stabilization_time": 1e-4, "impulse_sum": 4e-3, "max_contact_force": 0.05}),
    ]
    for name, model, limits in cases:
        rows = json.loads((results / name).read_text())["rows"]
        finest = min(r["dt"] for r in rows)
        default = [r for r in rows if math.isclose(r["dt"], DEFAULT_DT[model])]
        ref = {(r["stiffness"], r["residual_preload_pi"]): r for r in rows if r["dt"] == finest}
        assert default and len(ref) == len(default), name
        for r in default:
            f = ref[(r["stiffness"], r["residual_preload_pi"])]
            assert r["status"] == 0 or r["status"] == f["status"], (name, r)
            for index, limit in limits.items():
                if math.isfinite(f[index]):
                    scale = 1.0 if index.endswith("_time") else abs(f[index])
                    assert abs(r[index] - f[index]) <= limit * scale, (name, index, r[index], f[index])


def test_default_newton_stopping_rule_matches_a_converged_reference():
    """The default rule (one iteration, on while the last correction exceeds newton_stop_tol = 1e-9 m, the
    iteration matrix refreshed every 2 ms) on the default system (flexible panels, clearance joints) through both
    latches, against the same model solved to 1e-10 with three iterations at least and a matrix refreshed at every
    1 ms output (independent of where the default stops and of how stale its matrix is). Measured: latch steps
    equal, theta within 1.65e-10 rad, F_max 1.6e-7 and lock torque 9.5e-10 relative, 1.0076 iterations per step.

    The opt-in extrapolated start (``newton_start="extrapolated"``: each step's iteration starts from the acceleration
    and multipliers extrapolated through the last two steps; the same stopping rule): latch steps equal, theta within
    6.1e-11 rad, F_max 2.0e-7 and lock torque 9.0e-10 relative, 1.0068 iterations per step.

    The opt-in contraction rule (``newton_stop="contraction"``: the distance to the solution estimated from the
    contraction rate stays below 1e-9) against the same reference. Measured: latch steps equal, theta within
    1.65e-9 rad, F_max 2.8e-6 and lock torque 6.7e-8 relative (the error the rule allows, ~1e-9 m, where the
    correction rule stops about ten times closer), 1.0021 iterations per step."""
    params = ja.Params(lock_angle=(0.05 * math.pi, 0.1 * math.pi))
    runs = {}
    reference = dict(newton_iterations=3, newton_stop_tol=1e-10, refresh_interval=1e-3, newton_start="previous")
    for name, changes in (("default", {}), ("reference", reference), ("contraction", dict(newton_stop="contraction")),
                          ("extrapolated", dict(newton_start="extrapolated"))):
        config = ja.Config(t_end=0.8, **changes)
        result = ja.simulate(params, DESIGN, config)
        runs[name] = (result, ja.compute_indices(result, params, config))
    ref, ref_ind = runs["reference"]
    assert np.all(np.isfinite(ref.latch_time)) and ref.latch_time[1] < 0.79 and float(ref.newton_iterations) >= 3.0

    def near_reference(name, theta, force, lock):
        r, ind = runs[name]
        np.testing.assert_array_equal(r.latch_time, ref.latch_time)
        assert float(np.max(np.abs(r.theta - ref.theta))) < theta, name
        assert abs(float(ind.max_contact_force) / float(ref_ind.max_contact_force) - 1) < force, name
        assert abs(float(ind.max_lock_torque) / float(ref_ind.max_lock_torque) - 1) < lock, name
        return float(r.newton_iterations)

    default = near_reference("default", 5e-10, 5e-7, 3e-9)
    assert 1.0 <= default < 1.03
    assert 1.0 <= near_reference("extrapolated", 2.5e-10, 6e-7, 3e-9) < default
    assert 1.0 <= near_reference("contraction", 5e-9, 1e-5, 2e-7) < default


@pytest.mark.slow  # ~20 s: three rigid ideal-joint runs of 4 s
def test_undamped_integrator_lets_ideal_joint_reactions_grow_while_the_motion_holds():
    """Why Config warns above IDEAL_JOINT_RHO_INF_MAX: at rho_inf = 1 the algorithmic multipliers have no numerical
    damping and the joint reactions grow from round-off (measured, dt 1e-4 s, 4 s: 31.3 kN at the end against 2.14 N
    at 0.8, F_max 31.3 kN against 210.6 N), while the latch time is the same; at 0.95 F_max is 0.8's to 2e-5."""
    config = ja.Config(system="rigid", joints="ideal", t_end=4.0, dt=1e-4)
    params, design = ja.Params(), ja.Design()
    runs = {}
    for rho in (0.8, 0.95, 1.0):
        with pytest.warns(UserWarning) if rho > 0.95 else contextlib.nullcontext():
            c = config.replace(rho_inf=rho)
        r = ja.simulate(params, design, c)
        runs[rho] = (ja.compute_indices(r, params, c), float(np.max(r.contact_force_peak[-1])))
    (base, end_base), (near, _), (undamped, end_undamped) = runs[0.8], runs[0.95], runs[1.0]
    assert float(near.max_contact_force) == pytest.approx(float(base.max_contact_force), rel=1e-4)  # 1.9e-5 measured
    assert end_undamped > 1e3 * end_base and float(undamped.max_contact_force) > 10 * float(base.max_contact_force)
    for ind in (near, undamped):
        assert abs(float(ind.latch_time - base.latch_time)) <= config.dt
