"""Smooth indices and their autodiff sensitivities (jaxarray.indices.smooth_indices, jaxarray.sensitivity).

References are independent of the code under test: the plain indices with analytic bounds on the
smoothing, and central finite differences of the SAME smoothed model. Short rigid runs (0.3 s)
with small lock angles, so both latches engage (at ~0.16 s and ~0.22 s) and the impulse window
(0.05 s) and the settling fit inside the horizon.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray as ja
from jaxarray.indices import smooth_indices
from jaxarray.params_file import load_params
from jaxarray.sensitivity import INDEX_NAMES, compare_with_surrogate, sensitivity, sensitivity_report

DESIGN = ja.Design(0.5, 2.5 * math.pi)
# MODEL.md §2's latch (the model preset): the short horizons here need the ringing latch to settle. The LN
# approach-speed floor stays at 1e-4 m/s, the value the AD/FD tolerances were measured at: at today's 1e-3
# the clearance-joint impulse and lock-torque derivatives differ from central differences by up to 2 %
# (measured; not yet investigated, issue 12).
BASE = load_params("model")[0].replace(lock_angle=(0.01 * math.pi, 0.02 * math.pi), impulse_window=0.05,
                                       impact_velocity_floor=1e-4,
                                       settle_tolerance=6e-3)
# Widest admissible smoothing: the contact width is c/10 (wider ones push a centred journal out, see
# docs/sensitivity.md), the friction, latch and hysteresis corners 1000x, 1000x and 100x the defaults.
WIDE = BASE.replace(contact_width=5e-6, normal_epsilon=1e-7, friction_width=1e-2, latch_width=1e-2,
                    hysteresis_width=1e-1)
IDEAL = ja.Config(system="rigid", joints="ideal", t_end=0.3, newton_iterations=3, newton_max_iterations=3)
CLEARANCE = ja.Config(system="rigid", joints="clearance", t_end=0.3, newton_iterations=3, newton_max_iterations=3)
WRT_IDEAL = ("stiffness", "residual_preload", "latch_stiffness")
WRT_CLEARANCE = ("stiffness", "residual_preload")


def _run_fn(config, wrt):
    """(x, params, temperature) -> Result at the design and params with ``wrt`` set to x (public API)."""

    @jax.jit
    def run(x, params, temperature):
        changes = {n: x[i] for i, n in enumerate(wrt)}
        design = ja.Design(changes.pop("stiffness", DESIGN.stiffness),
                           changes.pop("residual_preload", DESIGN.residual_preload))
        return ja.simulate(params.replace(**changes), design, config, softmax_temperature=temperature)

    return run


def _x0(params, wrt):
    return np.array([float(getattr(DESIGN if n in ("stiffness", "residual_preload") else params, n)) for n in wrt])


def _central(run, params, wrt, x0, k, rel):
    """Central difference of the smooth indices in parameter k, step rel times the parameter's scale
    (the clearance R_B - R_J for bearing_radius: it sets the contact, R_B itself is 200x larger);
    also whether the plain latch steps stayed the same."""
    e = np.zeros_like(x0)
    scale = float(params.clearance) if wrt[k] == "bearing_radius" else abs(x0[k])
    e[k] = rel * scale
    out = []
    for x in (x0 + e, x0 - e):
        p = params.replace(**{n: x[i] for i, n in enumerate(wrt) if n not in ("stiffness", "residual_preload")})
        r = run(x, params, 1e-3)
        idx = smooth_indices(r, p)
        out.append((np.array([float(getattr(idx, n)) for n in INDEX_NAMES]), np.asarray(r.latch_time)))
    (yp, lp), (ym, lm) = out
    return (yp - ym) / (2 * e[k]), bool(np.all(lp == lm))


@pytest.fixture(scope="module")
def ideal_fn():
    return _run_fn(IDEAL, WRT_IDEAL)


@pytest.fixture(scope="module")
def clearance_fn():
    return _run_fn(CLEARANCE, WRT_CLEARANCE)


@pytest.fixture(scope="module")
def ideal_run(ideal_fn):
    r = ideal_fn(_x0(BASE, WRT_IDEAL), BASE, 1e-3)
    return r, ja.compute_indices(r, BASE), smooth_indices(r, BASE)


@pytest.fixture(scope="module")
def ideal_forward():
    return sensitivity(BASE, DESIGN, IDEAL, wrt=WRT_IDEAL, mode="forward")


@pytest.fixture(scope="module")
def clearance_forward():
    return sensitivity(WIDE, DESIGN, CLEARANCE, wrt=WRT_CLEARANCE, mode="forward")


def _check_bounds(r, plain, smooth, config):
    """The analytic bounds of smooth_indices' docstring."""
    assert plain.status == smooth.status == 0
    dt, dt_out = config.dt, config.output_interval
    d_latch = float(smooth.latch_time - plain.latch_time)
    assert -dt < d_latch <= 1e-4 * math.log(2) + 1e-15
    d_stab = float(smooth.stabilization_time - plain.stabilization_time)
    assert -dt_out - 1e-4 * math.log(2) - 1e-12 <= d_stab <= dt + 1e-12
    n = config.n_steps + 1
    for name, count in (("max_contact_force", 2), ("max_lock_torque", 2)):
        ratio = float(getattr(smooth, name) / getattr(plain, name))
        assert 1.0 - 1e-12 <= ratio <= (n * count) ** 1e-3
    # |I_s - I_p| <= F_bar * 2 (|T_s - T_p| + 2 s ln 2): a shifted and sigmoid-smoothed window edge,
    # F_bar the largest interval-mean total force (the plain index takes F constant per interval).
    f_bar = float(jnp.max(jnp.sum(jnp.diff(r.impulse, axis=0), axis=-1)) / dt_out)
    bound = f_bar * 2 * (abs(d_latch) + 2 * 1e-3 * math.log(2))
    assert abs(float(smooth.impulse_sum - plain.impulse_sum)) <= bound


def test_smooth_indices_within_analytic_bounds_of_plain_ideal(ideal_run):
    _check_bounds(*ideal_run, IDEAL)


@pytest.mark.parametrize("criterion", [dict(settle_angle="absolute"), dict(settle_measure="final")])
def test_smooth_stabilization_time_follows_the_configured_criterion(ideal_run, criterion):
    """Within the docstring's bound of the plain index under the same Config criterion (it used the chord
    deviation from the lock angle whatever the Config said), and away from the default criterion's."""
    r, _, default = ideal_run
    config = IDEAL.replace(**criterion)
    plain, smooth = ja.compute_indices(r, BASE, config), smooth_indices(r, BASE, config=config)
    assert plain.status == smooth.status == 0
    d_stab = float(smooth.stabilization_time - plain.stabilization_time)
    assert -IDEAL.output_interval - 1e-4 * math.log(2) - 1e-12 <= d_stab <= IDEAL.dt + 1e-12
    assert abs(float(smooth.stabilization_time - default.stabilization_time)) > 2 * IDEAL.output_interval, (
        float(smooth.stabilization_time), float(default.stabilization_time))


def test_a_peak_that_stays_zero_is_zero_in_the_smooth_indices_too(ideal_run):
    """A run whose lock torque is 0 at every step (no latch engaged): the p-norm of zeros is 0 (it read the log
    floor, 1e-300 times (n_steps + 1)^(1/p), which the docstring's bound [plain, C plain] excludes)."""
    import equinox as eqx

    r, _, _ = ideal_run
    zero = jnp.zeros_like(r.lock_torque_peak)
    floor = jnp.exp(r.softmax_temperature * (math.log(IDEAL.n_steps + 1) + math.log(1e-300) / r.softmax_temperature))
    r = eqx.tree_at(lambda x: (x.lock_torque, x.lock_torque_peak, x.lock_torque_softmax), r,
                    (zero, zero, jnp.full_like(r.lock_torque_softmax, floor)))
    assert float(floor) > 0 and float(ja.compute_indices(r, BASE).max_lock_torque) == 0.0
    assert float(smooth_indices(r, BASE).max_lock_torque) == 0.0


def test_smooth_impulse_tends_to_the_interpolated_window_as_its_width_vanishes(ideal_run):
    """s -> 0: the sigmoid window becomes the plain index's window [T_l, T_l + W], placed at the
    smooth latch time, on the cumulative impulse interpolated linearly (computed here with jnp.interp)."""
    r, _, smooth = ideal_run
    t_l = float(smooth.latch_time)
    total = np.sum(np.asarray(r.impulse), axis=-1)
    t = np.asarray(r.t)
    ref = np.interp(t_l + float(BASE.impulse_window), t, total) - np.interp(t_l, t, total)
    sharp = smooth_indices(r, BASE, window_width=1e-9)
    assert float(sharp.impulse_sum) == pytest.approx(ref, rel=1e-9)


def test_soft_max_tends_to_the_plain_peak_as_the_temperature_falls(ideal_fn):
    r = ideal_fn(_x0(BASE, WRT_IDEAL), BASE, 1e-5)
    plain, smooth = ja.compute_indices(r, BASE), smooth_indices(r, BASE)
    bound = (2 * (IDEAL.n_steps + 1)) ** 1e-5
    for name in ("max_contact_force", "max_lock_torque"):
        assert 1.0 - 1e-12 <= float(getattr(smooth, name) / getattr(plain, name)) <= bound


def test_smooth_indices_within_analytic_bounds_of_plain_clearance(clearance_fn):
    r = clearance_fn(_x0(WIDE, WRT_CLEARANCE), WIDE, 1e-3)
    _check_bounds(r, ja.compute_indices(r, WIDE), smooth_indices(r, WIDE), CLEARANCE)


def _compare(jac, fd, x0, values, rtol):
    """Relative agreement where the elasticity |dI/dp p / I| is >= 1e-3; below that the FD's round-off
    dominates and the elasticities are compared absolutely (1e-7)."""
    scale = x0[None, :] / np.abs(values)[:, None]
    big = np.abs(fd * scale) >= 1e-3
    assert np.all(np.abs(jac - fd)[big] <= rtol * np.abs(fd)[big]), (jac, fd)
    assert np.all(np.abs((jac - fd) * scale)[~big] <= 1e-7), (jac, fd)


def test_forward_gradient_matches_central_differences_ideal_joints(ideal_forward, ideal_fn):
    x0 = _x0(BASE, WRT_IDEAL)
    jac, values = np.asarray(ideal_forward.jacobian), np.asarray(ideal_forward.values)
    assert np.all(np.isfinite(values))
    for rel in (1e-6, 1e-5):
        fd = np.zeros_like(jac)
        for k in range(len(WRT_IDEAL)):
            fd[:, k], same_steps = _central(ideal_fn, BASE, WRT_IDEAL, x0, k, rel)
            # The latch engages at the first step past its angle: a difference across a change of
            # that step would see the jump, not the derivative of the (piecewise smooth) model.
            assert same_steps
        _compare(jac, fd, x0, values, 1e-4)


def test_forward_gradient_matches_central_differences_clearance_joints(clearance_forward, clearance_fn):
    """Wide-smoothing clearance joints through the latching impacts. The reference is the Richardson
    extrapolation (4 D(h/2) - D(h)) / 3 of central differences (error O(h^4)), with h scaled to the
    elasticity E = dI/dp p / I: F_max has |E| ~ 300 in K and its central difference's h^2 error is
    ~2e-3 at h = 1e-6 K, while the other indices (|E| < 3) are round-off limited at small h (the
    impacts amplify round-off). So h = 2e-7 where |E| > 30, else 2e-6. (Derivatives in the radii are
    not checked here: see docs/sensitivity.md.)"""
    x0 = _x0(WIDE, WRT_CLEARANCE)
    jac, values = np.asarray(clearance_forward.jacobian), np.asarray(clearance_forward.values)
    assert np.all(np.isfinite(values))
    rich = {}
    for h in (2e-6, 2e-7):
        r = np.zeros_like(jac)
        for k in range(len(WRT_CLEARANCE)):
            d1, same1 = _central(clearance_fn, WIDE, WRT_CLEARANCE, x0, k, h)
            d2, same2 = _central(clearance_fn, WIDE, WRT_CLEARANCE, x0, k, h / 2)
            assert same1 and same2
            r[:, k] = (4 * d2 - d1) / 3
        rich[h] = r
    elasticity = rich[2e-6] * x0[None, :] / np.abs(values)[:, None]
    fd = np.where(np.abs(elasticity) > 30, rich[2e-7], rich[2e-6])
    _compare(jac, fd, x0, values, 1e-4)


def test_forward_and_reverse_modes_agree(ideal_forward):
    rev = sensitivity(BASE, DESIGN, IDEAL, wrt=WRT_IDEAL, mode="reverse")
    assert rev.mode == "reverse" and ideal_forward.mode == "forward"
    # measured: 1.1e-8 under the tests' classic XLA CPU code generator (tests/conftest.py), 3.2e-14 under the
    # default one; the largest is d F_max / dK, a Lagrange-multiplier peak whose round-off the conditioning of the
    # index-3 iteration matrix scales (test_sweep.py, MULTIPLIER_RTOL)
    np.testing.assert_allclose(np.asarray(rev.jacobian), np.asarray(ideal_forward.jacobian), rtol=5e-8, atol=0)
    # two XLA programs (jvp and vjp) sum in other orders: the values agree to round-off, not bitwise
    np.testing.assert_allclose(np.asarray(rev.values), np.asarray(ideal_forward.values), rtol=1e-10)


@pytest.mark.parametrize("wrt, fragment", [
    (("stiffness", "frobnication"), "'frobnication' is not a Design or Params field"),
    (("lock_angle",), "'lock_angle' is a per-hinge (vector) field"),
    (("friction", "friction"), "names a parameter twice"),
    ((), "wrt is empty"),
])
def test_bad_wrt_is_rejected_with_the_name_and_allowed_names(wrt, fragment):
    with pytest.raises(ja.InvalidParameterError) as err:
        sensitivity(BASE, DESIGN, IDEAL, wrt=wrt)
    assert fragment in str(err.value)
    if wrt and "twice" not in fragment:
        assert "allowed names: stiffness, residual_preload, hub_side" in str(err.value)


def test_derivatives_refresh_ideal_joints_at_every_output_unless_told():
    """Ideal joints' tangents converge less with the 2 ms refresh of the simulations (benchmarks/results/
    derivative_refresh.json): derivatives refresh them at every output; clearance joints and a chosen interval stay."""
    from jaxarray.sensitivity import derivative_config

    ideal = ja.Config(joints="ideal", t_end=1.0)
    assert ideal.outputs_per_refresh == 2 and derivative_config(ideal).outputs_per_refresh == 1
    assert derivative_config(ideal.replace(refresh_interval=4e-3)).outputs_per_refresh == 4
    clearance = ja.Config(t_end=1.0)
    assert derivative_config(clearance) == clearance


def test_reverse_mode_with_an_adaptive_newton_loop_is_rejected():
    with pytest.raises(ja.InvalidParameterError, match="newton_max_iterations == newton_iterations"):
        sensitivity(BASE, DESIGN, ja.Config(system="rigid", joints="ideal", t_end=0.3), mode="reverse")


def test_report_is_json_ready_and_matches_the_sensitivity(ideal_forward):
    report = sensitivity_report(BASE, DESIGN, IDEAL, wrt=WRT_IDEAL, mode="forward")
    json.dumps(report, allow_nan=False)
    assert report["wrt"] == list(WRT_IDEAL)
    assert set(report["gradient"]) == set(INDEX_NAMES)
    jac = np.asarray(ideal_forward.jacobian)
    for i, name in enumerate(INDEX_NAMES):
        assert report["gradient"][name] == {p: float(jac[i, k]) for k, p in enumerate(WRT_IDEAL)}
    assert report["units"]["max_contact_force"]["stiffness"] == "N per N m/rad"


def test_surrogate_comparison_rows(ideal_forward, monkeypatch):
    """The surrogate of an exactly linear index has gradient = the slope; against the simulated one."""
    from jaxarray import sensitivity as sens_mod

    k = np.repeat([0.4, 0.5, 0.6], 3)
    th = np.tile([2.0, 2.5, 3.0], 3) * math.pi
    jac = np.asarray(ideal_forward.jacobian)
    vals = np.asarray(ideal_forward.values)
    indices = {n: vals[i] + jac[i, 0] * (k - 0.5) + jac[i, 1] * (th - 2.5 * math.pi) for i, n in enumerate(INDEX_NAMES)}
    sweep = ja.SweepResult(designs={"stiffness": k, "residual_preload": th}, varied={}, indices=indices,
                           status=np.zeros(9, int), failure_time=np.full(9, np.nan),
                           hinge_latch_time=np.zeros((9, 2)), newton_iterations=np.zeros(9),
                           newton_correction=np.zeros(9), params=BASE, config=IDEAL)
    monkeypatch.setattr(sens_mod, "sensitivity", lambda *a, **kw: ideal_forward)
    rows = compare_with_surrogate(sweep, designs=[(0.5, 2.5 * math.pi)])
    assert len(rows) == len(INDEX_NAMES)
    for row in rows:
        i = INDEX_NAMES.index(row["index"])
        assert row["d_dK_sim"] == float(jac[i, 0])
        assert row["d_dK_surrogate"] == pytest.approx(jac[i, 0], rel=1e-6, abs=1e-9 * abs(jac[i, 0]) + 1e-12)
        assert row["d_dtheta_r_surrogate"] == pytest.approx(jac[i, 1], rel=1e-6, abs=1e-12)


#: The case of ``IDEAL``/``BASE``/``DESIGN`` as CLI options (its programs are the API tests', so none compiles anew).
CLI_CASE = ["--system", "rigid", "--joints", "ideal", "--t-end", "0.3", "--stiffness", "0.5", "--residual-preload",
            "2.5pi", "--wrt", ",".join(WRT_IDEAL), "--params", "model", "--set", "lock_angle=0.01pi,0.02pi",
            "--set", "impulse_window=0.05", "--set", "impact_velocity_floor=1e-4", "--set", "settle_tolerance=6e-3"]


def _as_json(s) -> dict:
    jac = np.asarray(s.jacobian)
    return {n: {p: float(jac[i, k]) for k, p in enumerate(WRT_IDEAL)} for i, n in enumerate(INDEX_NAMES)}


def test_cli_sensitivity_prints_the_gradients_as_json(capsys, ideal_forward):
    from jaxarray.cli import main

    assert main(["sensitivity", *CLI_CASE, "--newton-iterations", "3", "--mode", "forward", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == list(INDEX_NAMES) and all(list(v) == list(WRT_IDEAL) for v in out.values())
    assert out == _as_json(ideal_forward)
    assert main(["sensitivity", *CLI_CASE, "--wrt", "stiffnes"]) == 2  # the last --wrt wins
    assert "stiffnes" in capsys.readouterr().err
    assert main(["sensitivity", *CLI_CASE, "--newton-iterations", "0"]) == 2
    assert "newton_iterations = 0 must be >= 1" in capsys.readouterr().err


def test_cli_reverse_mode_needs_a_fixed_newton_count_and_equals_the_api(capsys):
    """``--mode reverse`` without ``--newton-iterations`` is refused; with it, the API's reverse mode (the program
    of test_forward_and_reverse_modes_agree)."""
    from jaxarray.cli import main

    assert main(["sensitivity", *CLI_CASE, "--mode", "reverse", "--json"]) == 2
    assert "newton_max_iterations == newton_iterations" in capsys.readouterr().err
    assert main(["sensitivity", *CLI_CASE, "--newton-iterations", "3", "--mode", "reverse", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == _as_json(sensitivity(BASE, DESIGN, IDEAL, wrt=WRT_IDEAL, mode="reverse"))


# The default system (flexible panels, calibrated preset) through both latches: lock angles 0.05 pi, 0.1 pi
# latch at ~0.74 s. (K, theta_r) = (0.3, 1.5 pi).
FLEX = ja.Params(lock_angle=(0.05 * math.pi, 0.1 * math.pi))
FLEX_K, FLEX_THETA = 0.3, 1.5 * math.pi


@pytest.mark.parametrize("joints, t_end, tight, wide", [
    # measured |AD - FD| / |FD| at the default dt (benchmarks/latch_ad_test_case.py -> latch_ad_test_case.json: this
    # test's computation under XLA's default CPU code generator and under the classic one tests/conftest.py sets):
    # ideal (5e-5 s) tight 3.04e-8 default, 6.29e-8 classic; wide 9.43e-3 both (1.1e-2 at dt 1e-4, 2.0e-3 at 2e-5);
    # clearance (2e-5 s) tight 2.91e-5, wide 1.82e-2 both.
    # The ideal tight bound, 1e-7, is 1.6x the classic and 3.3x the default reading: that difference is round-off of a
    # 7.5e-7 s latch-time change and moves with any change that only reorders floating-point arithmetic (2.6e-9 before
    # two refactors, the ANCF force in closed form and the panels in one vmap; 6.3e-9 and 1.4e-8 after them).
    # What it guards against, the tangent of an unconverged Newton count (issue 17's 4 %), is ~1e-2.
    ("ideal", 0.8, 1e-7, 3e-2),
    ("clearance", 0.76, 1e-4, 5e-2),
])
def test_flexible_latch_time_ad_against_central_differences(joints, t_end, tight, wide):
    """Forward-mode AD of the smooth latch time on the flexible system, both joint models, against central
    differences of the same index (sensitivity_map: one vmapped call over K0 and K0 (1 +- h)).

    h = 1e-6 K0 moves no latch event across a time step, so it differentiates the same piece of the discrete
    map as AD: agreement to the differences' own error. h = 1e-3 K0 moves hinge 2's latching over ~20 steps and
    also sees the jumps of the discrete map where a latch switch crosses a step boundary (the stop acts from
    the step after its angle is passed), which AD cannot: their share shrinks with dt (docs/sensitivity.md,
    "Latch-time AD against differences"), so the wide bound is the time-step error of the sensitivity."""
    from jaxarray.sensitivity import sensitivity_map

    config = ja.Config(system="flexible", joints=joints, t_end=t_end)
    ks = [FLEX_K * (1 + s) for s in (0.0, 1e-6, -1e-6, 1e-3, -1e-3)]
    m = sensitivity_map(FLEX, config, ks, [FLEX_THETA], wrt=("stiffness",))
    latch = np.asarray(m.values[:, 0, 0])
    assert np.all(np.isfinite(latch)) and 0.7 < latch[0] < t_end - 0.01
    ad = float(m.jacobian[0, 0, 0, 0])
    fd_tight = (latch[1] - latch[2]) / (2e-6 * FLEX_K)
    fd_wide = (latch[3] - latch[4]) / (2e-3 * FLEX_K)
    assert abs(ad - fd_tight) <= tight * abs(fd_tight), (ad, fd_tight)
    assert abs(ad - fd_wide) <= wide * abs(fd_wide), (ad, fd_wide)
