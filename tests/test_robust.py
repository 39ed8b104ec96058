"""Robust design (issue 7): the uncertainty spec, QMC sampling, Sobol estimators, robust statistics and
the robust optimization on an analytic stand-in.

References are independent of the code under test: analytic distributions (uniform and normal moments,
scipy's truncated normal), the Ishigami function's analytic Sobol indices (literature values), the
zero-width limit (the nominal simulate result), and closed-form optima of an analytic stand-in.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import (
    ISHIGAMI_FIRST_ORDER,
    ISHIGAMI_TOTAL,
    ROUNDOFF_PERTURBATIONS,
    assert_within_roundoff,
    ishigami,
    roundoff_reference,
)

import jaxarray as ja
from jaxarray.params_file import load_params
from jaxarray.results import INDEX_NAMES
from jaxarray.uncertainty import (
    UNCERTAIN_NAMES,
    Normal,
    Relative,
    RobustSettings,
    SpecError,
    UncertaintySpec,
    Uniform,
    apply_samples,
    convergence,
    first_order_indices,
    load_spec,
    robust_indices,
    robust_optimize,
    robust_report,
    saltelli_indices,
    sample,
    statistics,
    unit_samples,
)

GOOD = """
[sampling]
n_samples = 8
method = "sobol"
seed = 0
[parameters.clearance]
distribution = "uniform"
low = 2.5e-5
high = 7.5e-5
[parameters.friction]
distribution = "normal"
mean = 0.1
std = 0.02
"""


def _write(tmp_path, text: str):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------------------------------------
# Spec file
# ---------------------------------------------------------------------------------------------------------


def test_good_spec_and_example_load(tmp_path):
    spec = load_spec(_write(tmp_path, GOOD))
    assert spec.names == ("clearance", "friction") and spec.n_samples == 8 and spec.method == "sobol"
    assert spec.parameters["clearance"] == Uniform(2.5e-5, 7.5e-5)
    example = load_spec("experiments/uncertainty_example.toml")
    bound = example.bound()
    pm = bound["panel_modulus"]  # "±5 %" of the nominal 4e9 Pa
    assert isinstance(pm, Uniform) and (pm.low, pm.high) == pytest.approx((3.8e9, 4.2e9), rel=1e-12)
    nominal = float(ja.Params().latch_stiffness)  # "±10 %" of the default (3e3 N m/rad since issue 8)
    assert bound["latch_stiffness"].mean == nominal and bound["latch_stiffness"].std == pytest.approx(0.1 * nominal)


@pytest.mark.parametrize("text", ['relative = "±5 %"', 'relative = "5%"', "relative = 0.05", 'relative = "5 %"'])
def test_relative_forms_are_equivalent(tmp_path, text):
    spec = load_spec(_write(tmp_path, f'[parameters.friction]\ndistribution = "uniform"\n{text}\n'))
    d = spec.bound()["friction"]
    assert isinstance(d, Uniform) and (d.low, d.high) == pytest.approx((0.095, 0.105), rel=1e-12)


_BAD = {
    "unknown parameter": ('[parameters.frictionn]\ndistribution = "uniform"\nlow = 0\nhigh = 1\n',
                          r"'frictionn' is not a parameter\. Allowed: .*clearance.*friction"),
    "vector field": ('[parameters.spring_ratio]\ndistribution = "uniform"\nlow = 0.5\nhigh = 1\n',
                     r"spring_ratio.*vector field"),
    "negative std": ('[parameters.friction]\ndistribution = "normal"\nmean = 0.1\nstd = -0.01\n',
                     r"parameters\.friction: std = -0\.01 must be >= 0"),
    "negative relative width": ('[parameters.friction]\ndistribution = "uniform"\nrelative = -0.05\n',
                                r"parameters\.friction: relative = -0\.05 must be >= 0"),
    "low equals high": ('[parameters.friction]\ndistribution = "uniform"\nlow = 0.1\nhigh = 0.1\n',
                        r"parameters\.friction: low = 0\.1 must be < high = 0\.1"),
    "low above high": ('[parameters.friction]\ndistribution = "uniform"\nlow = 0.2\nhigh = 0.1\n',
                       r"low = 0\.2 must be < high = 0\.1 \(the width is -0\.1\)"),
    "unknown distribution": ('[parameters.friction]\ndistribution = "lognormal"\nmean = 0.1\nstd = 0.01\n',
                             r"unknown distribution 'lognormal' \(one of: uniform, normal\)"),
    "missing distribution": ("[parameters.friction]\nlow = 0.1\nhigh = 0.2\n",
                             r"parameters\.friction: missing key 'distribution'"),
    "missing high": ('[parameters.friction]\ndistribution = "uniform"\nlow = 0.1\n',
                     r"missing key\(s\) \['high'\] for a uniform"),
    "missing std": ('[parameters.friction]\ndistribution = "normal"\nmean = 0.1\n',
                    r"missing key\(s\) \['std'\] for a normal"),
    "unknown key": ('[parameters.friction]\ndistribution = "uniform"\nlow = 0\nhigh = 0.2\nwidth = 3\n',
                    r"unknown key\(s\) \['width'\]"),
    "non-numeric value": ('[parameters.friction]\ndistribution = "uniform"\nlow = "a"\nhigh = 0.2\n',
                          r"low = 'a' must be a number"),
    "normal gives negative clearance": (
        '[parameters.clearance]\ndistribution = "normal"\nmean = 5e-5\nstd = 3e-5\n',
        r"clearance: normal\(mean=5e-05, std=3e-05\) gives invalid values \(clearance must be > 0\) with "
        r"probability 0\.0478; set truncate = true"),
    "uniform outside physical range": ('[parameters.restitution]\ndistribution = "uniform"\nlow = 0.8\nhigh = 1.2\n',
                                       r"restitution: uniform \[0\.8, 1\.2\] leaves the physical range "
                                       r"\(restitution must be > 0 and <= 1\)"),
    "bad method": ('[sampling]\nmethod = "halton"\n[parameters.friction]\ndistribution = "normal"\nmean = 0.1\n'
                   'std = 0.01\n', r"sampling\.method = 'halton' must be 'sobol' or 'lhs'"),
    "zero samples": ("[sampling]\nn_samples = 0\n[parameters.friction]\ndistribution = \"normal\"\nmean = 0.1\n"
                     "std = 0.01\n", r"sampling\.n_samples = 0 must be an integer >= 1"),
    "no parameters": ("[sampling]\nn_samples = 4\n", r"missing \[parameters\.<name>\] tables"),
    "unknown table": ("[sample]\nn_samples = 4\n", r"unknown top-level table\(s\) \['sample'\]"),
    "clearance and bearing radius": (
        '[parameters.clearance]\ndistribution = "uniform"\nlow = 2e-5\nhigh = 6e-5\n'
        '[parameters.bearing_radius]\ndistribution = "uniform"\nrelative = 0.001\n',
        r"clearance and bearing_radius cannot both be uncertain"),
    "not TOML": ("[parameters.friction\n", r"not valid TOML"),
}


@pytest.mark.parametrize("case", list(_BAD))
def test_bad_spec_is_rejected_with_a_clear_message(tmp_path, case):
    text, message = _BAD[case]
    with pytest.raises(SpecError, match=message):
        load_spec(_write(tmp_path, text))


def test_unknown_name_lists_every_allowed_name():
    with pytest.raises(SpecError) as e:
        UncertaintySpec({"stiffness": Uniform(0.1, 0.2)})
    for name in UNCERTAIN_NAMES:
        assert name in str(e.value)


def test_truncation_on_request_keeps_values_physical():
    spec = UncertaintySpec({"clearance": Normal(5e-5, 3e-5, truncate=True)}, n_samples=256)
    x = sample(spec)["clearance"]
    assert np.all(x > 0)
    assert spec.bound()["clearance"].low == 0.0


# ---------------------------------------------------------------------------------------------------------
# Sampling
# ---------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_samples_match_the_distributions(method):
    from scipy.stats import truncnorm

    n = 1024
    dists = {"clearance": Uniform(2.5e-5, 7.5e-5), "friction": Normal(0.1, 0.02),
             "restitution": Normal(0.9, 0.05, truncate=True)}
    x = sample(dists, n, seed=3, method=method)
    tn = truncnorm((0.0 - 0.9) / 0.05, (1.0 - 0.9) / 0.05, loc=0.9, scale=0.05)
    refs = {"clearance": (5e-5, 5e-5 / math.sqrt(12)), "friction": (0.1, 0.02), "restitution": (tn.mean(), tn.std())}
    for name, (mean, std) in refs.items():
        # QMC must beat half the standard error of plain Monte Carlo (sigma / sqrt(n) for the mean,
        # ~sigma / sqrt(2 n) for the standard deviation)
        assert abs(x[name].mean() - mean) < 0.5 * std / math.sqrt(n), name
        assert abs(x[name].std(ddof=1) - std) < 0.5 * std / math.sqrt(2 * n), name
    assert 2.5e-5 <= x["clearance"].min() and x["clearance"].max() <= 7.5e-5
    assert x["restitution"].max() <= 1.0 and x["restitution"].min() > 0.0
    assert x["friction"].min() >= 0.0  # silently truncated at the physical bound (P(mu < 0) = 3e-7)


def test_sampling_is_seeded_and_clearance_sets_the_bearing_radius():
    spec = UncertaintySpec({"clearance": Uniform(2.5e-5, 7.5e-5), "journal_radius": Relative(0.01)}, n_samples=16)
    a, b, c = sample(spec), sample(spec), sample(spec, seed=1)
    assert all(np.array_equal(a[k], b[k]) for k in a) and not np.array_equal(a["clearance"], c["clearance"])
    p = apply_samples(ja.Params(), a)
    np.testing.assert_allclose(np.asarray(p.bearing_radius) - np.asarray(p.journal_radius), a["clearance"],
                               rtol=1e-9)
    u = unit_samples(2, 16, 0)
    assert np.all((u > 0) & (u < 1))


# ---------------------------------------------------------------------------------------------------------
# Sobol indices vs the Ishigami function
# ---------------------------------------------------------------------------------------------------------


def test_ishigami_reference_values():
    # literature values (a = 7, b = 0.1): S = (0.3139, 0.4424, 0), S_T = (0.5576, 0.4424, 0.2437)
    np.testing.assert_allclose(ISHIGAMI_FIRST_ORDER, (0.3139, 0.4424, 0.0), atol=1e-4)
    np.testing.assert_allclose(ISHIGAMI_TOTAL, (0.5576, 0.4424, 0.2437), atol=1e-4)


def test_given_data_estimator_on_ishigami():
    n = 2**14
    x = -math.pi + 2 * math.pi * unit_samples(3, n, seed=0, method="sobol")
    np.testing.assert_allclose(first_order_indices(x, ishigami(x)), ISHIGAMI_FIRST_ORDER, atol=0.005)
    x = -math.pi + 2 * math.pi * unit_samples(3, n, seed=0, method="lhs")
    np.testing.assert_allclose(first_order_indices(x, ishigami(x), bias_correction=True), ISHIGAMI_FIRST_ORDER,
                               atol=0.015)


def test_saltelli_jansen_on_ishigami():
    dists = {f"x{i}": Uniform(-math.pi, math.pi) for i in range(3)}
    s = saltelli_indices(ishigami, dists, 2**13, seed=0)
    np.testing.assert_allclose(s["first"], ISHIGAMI_FIRST_ORDER, atol=0.01)
    np.testing.assert_allclose(s["total"], ISHIGAMI_TOTAL, atol=0.01)


def test_sensitivity_of_a_linear_model():
    # y = 2 x1 + x2 with independent uniforms: S = (4/5, 1/5); a constant input gets 0
    u = unit_samples(3, 4096, seed=1)
    u[:, 2] = 0.5
    s = first_order_indices(u, 2 * u[:, 0] + u[:, 1])
    np.testing.assert_allclose(s, (0.8, 0.2, 0.0), atol=0.01)


# ---------------------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------------------


def test_statistics_and_convergence_against_numpy():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(2, 16))
    v[1, :9] = np.nan  # fewer than half valid: no statistics
    t = np.array([np.linspace(1.0, 4.0, 16), np.full(16, np.nan)])
    st = statistics({"max_contact_force": v, "latch_time": t}, latch_range=(1.5, 3.5), q=0.9)
    assert st.mean["max_contact_force"][0] == pytest.approx(np.mean(v[0]))
    assert st.std["max_contact_force"][0] == pytest.approx(np.std(v[0], ddof=1))
    assert st.quantile["max_contact_force"][0] == pytest.approx(np.quantile(v[0], 0.9))
    assert np.isnan(st.mean["max_contact_force"][1]) and st.valid["max_contact_force"][1] == 7
    assert st.p_latch[0] == pytest.approx(np.mean((t[0] >= 1.5) & (t[0] <= 3.5))) and st.p_latch[1] == 0.0
    rows = convergence({"max_contact_force": v[:1], "latch_time": t[:1]}, sizes=(4, 8, 16))
    assert [r["n_samples"] for r in rows] == [4, 8, 16]
    m4, m8 = np.mean(v[0, :4]), np.mean(v[0, :8])
    assert rows[1]["max_contact_force_mean"] == pytest.approx(m8)
    assert rows[1]["change_max_contact_force_mean"] == pytest.approx(abs(m8 - m4) / abs(m4))


RIGID = ja.Config(system="rigid", t_end=2.0)
PARAMS = load_params("model")[0].replace(impulse_window=0.3)  # MODEL.md §2: settles within the 2 s run


def test_zero_width_uncertainty_gives_the_nominal_result():
    design = ja.Design(stiffness=0.4, residual_preload=2.0 * math.pi)
    spec = UncertaintySpec({"friction": Normal(0.1, 0.0)}, n_samples=2)
    r = robust_indices(PARAMS, design, spec, config=RIGID, latch_range=(1.0, 2.0))
    values, spread = roundoff_reference(PARAMS, ja.Design(stiffness=[0.4], residual_preload=[2.0 * math.pi]), RIGID,
                                        chunk_size=len(ROUNDOFF_PERTURBATIONS))
    ref = {k: float(v[0]) for k, v in values.items()}
    assert np.isfinite(ref["impulse_sum"]) and 1.0 < ref["latch_time"] < 2.0
    for k in INDEX_NAMES:
        # identical inputs in one compiled batch give bitwise equal outputs: std exactly 0, samples = nominal row
        assert r.stats.std[k][0] == 0.0, k
        assert r.evaluation.nominal[k][0] == r.evaluation.values[k][0, 0], k
    # against another compiled program (the K-batched sweep of the round-off spread): XLA sums in another order and
    # the clearance impacts amplify the round-off. For this design hinge 1 reaches its lock angle 1-4 steps apart
    # depending on the program (measured: simulate 1.42088 s; sweeps of 1 or 2 designs 1.42090 s; a 4-design batch
    # 1.42096 s; dt = 2e-5 s), which moves the impulse window and so the impulse sum by up to ~0.6 %
    # (23.43, 23.30, 23.35 N s). The contact and lock-torque peaks agreed to ~1e-9 with XLA's new CPU fusion
    # emitters and F_max by 3.4e-3 with the classic ones (tests/conftest.py): they are checked within three
    # times their round-off spread (runs with K scaled by 1 + O(1e-14), helpers.roundoff_spread).
    dt = RIGID.dt
    assert r.stats.mean["latch_time"][0] == pytest.approx(ref["latch_time"], rel=0, abs=5.5 * dt)
    assert r.stats.mean["stabilization_time"][0] == pytest.approx(ref["stabilization_time"], rel=0, abs=5.5 * dt)
    for k in ("max_contact_force", "max_lock_torque"):
        assert_within_roundoff(r.stats.mean[k][:1], [ref[k]], spread[k], name=k, rtol=1e-6)
    assert r.stats.mean["impulse_sum"][0] == pytest.approx(ref["impulse_sum"], rel=2e-2)
    assert r.stats.p_latch[0] == 1.0


# ---------------------------------------------------------------------------------------------------------
# Robust optimization on an analytic stand-in
# ---------------------------------------------------------------------------------------------------------

SPEC = UncertaintySpec({"friction": Uniform(0.0, 0.2)}, n_samples=16, seed=0)
SMALL = dict(objectives=("max_contact_force",), weights=(1.0,), population_size=16, generations=25, n_fresh=16,
             convergence_sizes=(4, 8, 16))


def analytic(params, designs, config):
    """F = 100 (K - 0.3)^2 + 100 (t - 2)^2 + 500 (mu - 0.1)(t - 0.5), t = theta_r / pi; T_l = t.
    Mean over mu is minimal at (0.3, 2); mean + std (std = 500 s_mu (t - 0.5)) at (0.3, 2 - 2.5 s_mu)."""
    k = np.asarray(designs.stiffness, float)
    t = np.asarray(designs.residual_preload, float) / math.pi
    mu = np.broadcast_to(np.asarray(params.friction, float), k.shape)
    out = {name: np.ones_like(k) for name in INDEX_NAMES}
    out["max_contact_force"] = 100 * (k - 0.3) ** 2 + 100 * (t - 2) ** 2 + 500 * (mu - 0.1) * (t - 0.5)
    out["latch_time"] = t.copy()
    return out, np.zeros(k.shape, int)


@pytest.fixture(scope="module")
def unconstrained():
    return robust_optimize(ja.Params(), RIGID, SPEC, RobustSettings(latch_range=(0.0, 10.0), **SMALL),
                           simulator=analytic)


def test_robust_optimum_of_the_analytic_stand_in(unconstrained):
    s_mu = np.std(sample(SPEC)["friction"], ddof=1)  # the robust objective uses the sample std
    np.testing.assert_allclose(unconstrained.robust.x, (0.3, 2.0 - 2.5 * s_mu), atol=0.01)
    np.testing.assert_allclose(unconstrained.nominal.x, (0.3, 2.0), atol=0.01)
    assert unconstrained.robust.feasible and unconstrained.nominal.feasible
    # re-evaluated on fresh samples: the robust optimum has the smaller mean + std
    f = "max_contact_force"
    assert unconstrained.robust_objective(0, f) < unconstrained.robust_objective(1, f)
    assert unconstrained.sensitivity["robust"]["max_contact_force"][0] > 0.9  # the only uncertain input


def test_constraints_bind_where_expected(unconstrained):
    study = robust_optimize(ja.Params(), RIGID, SPEC, RobustSettings(latch_range=(0.5, 1.5), **SMALL),
                            simulator=analytic)
    # nominal: T_l = t <= 1.5 (a linear surrogate, exact): the optimum moves from t = 2 to the bound
    np.testing.assert_allclose(study.nominal.x, (0.3, 1.5), atol=0.01)
    # robust: T_l = t has std 0, so the normal chance model P = Phi((1.5 - t) / floor) - Phi((0.5 - t) / floor)
    # reaches p_min = 0.9 at t = 1.5 - 1.2816 floor (floor 1e-3 s); the unconstrained optimum t = 1.85 is cut off
    assert study.robust.predicted["p_latch"] >= 0.9 - 1e-6
    np.testing.assert_allclose(study.robust.x, (0.3, 1.5 - 1.2816e-3), atol=0.01)


def test_report_files(unconstrained, tmp_path):
    paths = robust_report(unconstrained, tmp_path)
    for name in ("comparison.md", "comparison.csv", "convergence.csv", "convergence.json", "sensitivity.csv",
                 "sensitivity.json", "summary.json", "grid_statistics.csv", "figures/design_space.png",
                 "figures/distributions.png", "figures/convergence.png", "figures/sensitivity.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    summary = json.loads(paths["summary"].read_text())
    assert summary["optima"]["robust"]["x"] == pytest.approx(list(unconstrained.robust.x))
    assert "| F_max mean [N] |" in (tmp_path / "comparison.md").read_text()


def test_cli_robust_rejects_a_bad_spec_before_simulating(tmp_path, capsys):
    from jaxarray.cli import main

    spec = tmp_path / "bad.toml"
    spec.write_text('[parameters.friction]\ndistribution = "normal"\nmean = 0.1\nstd = -0.02\n')
    assert main(["robust", "--system", "rigid", "--uncertainty", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "friction" in err and "std" in err
    assert not (tmp_path / "o" / "sweeps").exists()
