"""Finding checks (jaxarray.findings) on analytic response surfaces whose verdicts are known by construction."""

import math

import numpy as np
import pytest

import jaxarray as ja
from jaxarray.design import design_grid
from jaxarray.findings import check
from jaxarray.indices import INDEX_NAMES
from jaxarray.results import SweepResult

GRID = (5, 5)
D = design_grid((0.1, 0.5), (0.5 * math.pi, 2.5 * math.pi), GRID)
K = np.asarray(D.stiffness)
TH = np.asarray(D.residual_preload)
TORQUE = K * TH


def fake(**indices) -> SweepResult:
    n = K.size
    ind = {name: np.asarray(indices.get(name, np.ones(n)), float) for name in INDEX_NAMES}
    z = np.zeros(n)
    return SweepResult(designs={"stiffness": K, "residual_preload": TH}, varied={}, indices=ind,
                       status=np.zeros(n, int), failure_time=z * np.nan, hinge_latch_time=np.zeros((n, 2)),
                       newton_iterations=z, newton_correction=z, params=ja.Params(), config=ja.Config(),
                       grid_shape=GRID)


def both(flexible: SweepResult, rigid: SweepResult) -> dict:
    return {"flexible": flexible, "rigid": rigid}


def test_finding_1_latch_time_falls_and_flattens():
    falling = fake(latch_time=1.0 / np.sqrt(TORQUE))          # decreasing, convex: flattens
    assert check(1, both(falling, falling))["holds"]
    linear = fake(latch_time=10.0 - TORQUE)                    # decreasing, but the drop per step does not shrink
    assert not check(1, both(falling, linear))["holds"]
    bump = 1.0 / np.sqrt(TORQUE)
    bump[7] += 1.0                                             # one non-monotone pair
    item = check(1, both(fake(latch_time=bump), falling))
    assert not item["holds"] and item["numbers"]["flexible"]["decreasing_pairs"] < 1.0


def test_finding_2_sign_of_the_rank_correlation():
    assert check(2, both(fake(), fake(stabilization_time=1.0 / TORQUE)))["holds"]
    item = check(2, both(fake(), fake(stabilization_time=TORQUE)))
    assert not item["holds"] and item["numbers"]["spearman_K"] > 0


def test_finding_4_lock_torque_monotone_in_the_driving_torque():
    assert check(4, both(fake(max_lock_torque=TORQUE), fake(max_lock_torque=2 * TORQUE)))["holds"]
    assert not check(4, both(fake(max_lock_torque=TORQUE), fake(max_lock_torque=-TORQUE)))["holds"]


@pytest.mark.parametrize("shift, holds", [(-0.1, True), (0.05, False)])
def test_finding_5_flexible_latches_earlier(shift, holds):
    base = 1.0 / np.sqrt(TORQUE)
    item = check(5, both(fake(latch_time=base + shift), fake(latch_time=base)))
    assert item["holds"] is holds
    assert item["numbers"]["median_difference_s"] == pytest.approx(shift)


def test_findings_6_and_7_ratio_thresholds():
    ts = 0.1 + TORQUE
    assert check(6, both(fake(stabilization_time=10 * ts), fake(stabilization_time=ts)))["holds"]
    assert not check(6, both(fake(stabilization_time=2 * ts), fake(stabilization_time=ts)))["holds"]
    item = check(7, both(fake(impulse_sum=12 * ts), fake(impulse_sum=ts)))
    assert item["holds"] and item["numbers"]["median_ratio"] == pytest.approx(12)
    assert not check(7, both(fake(impulse_sum=1.5 * ts), fake(impulse_sum=ts)))["holds"]


def test_finding_8_compares_the_optima_in_the_box():
    box = {"lower": [0.1, 0.5], "upper": [0.5, 2.5]}
    optima = {"flexible": {"x": [0.15, 2.0]} | box, "rigid": {"x": [0.3, 1.0]} | box}
    item = check(8, {}, optima)
    assert item["holds"]
    assert item["numbers"]["K_shift_of_box"] == pytest.approx(-0.375)
    assert item["numbers"]["theta_r_shift_of_box"] == pytest.approx(0.5)
    same = {"flexible": {"x": [0.139, 0.5]} | box, "rigid": {"x": [0.1414, 0.5]} | box}
    assert not check(8, {}, same)["holds"]
    with pytest.raises(ValueError, match="optima of both systems"):
        check(8, {})
    with pytest.raises(ValueError, match="1-8"):
        check(9, {})


def test_spearman_matches_scipy_with_ties():
    from scipy.stats import spearmanr

    from jaxarray.findings import spearman

    rng = np.random.default_rng(0)
    x = np.round(rng.normal(size=40), 1)  # many ties
    y = np.round(x + rng.normal(size=40), 0)
    assert spearman(x, y) == pytest.approx(spearmanr(x, y).statistic, abs=1e-14)
    x[3] = np.nan
    ok = np.isfinite(x)
    assert spearman(x, y) == pytest.approx(spearmanr(x[ok], y[ok]).statistic, abs=1e-14)
    assert np.isnan(spearman(np.ones(5), np.arange(5.0)))


def _with_ccl(res: SweepResult, rms: np.ndarray) -> SweepResult:
    """A copy whose CCL torque series has the given RMS about its final value in the window after latching."""
    t = np.linspace(0.0, 8.0, 801)
    n = len(res)
    ccl = np.zeros((n, t.size, 1))
    sign = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)
    for i in range(n):
        ccl[i, :, 0] = np.where((t >= 1.0) & (t <= 3.0), rms[i] * sign, 0.0)
    res.indices["latch_time"] = np.ones(n)
    res.series = {"t": t, "ccl_torque": ccl}
    return res


def test_ccl_unsettled_is_the_rms_about_the_final_value():
    from jaxarray.findings import ccl_unsettled

    rms = np.linspace(0.1, 0.5, K.size)
    got = ccl_unsettled(_with_ccl(fake(), rms))
    np.testing.assert_allclose(got, rms, rtol=1e-12)


def test_finding_3_criterion_on_the_ensemble_median():
    from jaxarray.design import ENSEMBLE_PERTURBATIONS, ensemble_designs, ensemble_median

    worst = int(np.argmin(TORQUE))           # K = 0.1, theta_r = 0.5 pi: inside the seed's region
    fm = 1000.0 + 100.0 * np.sin(3 * TORQUE)  # not monotone in K theta_r
    fm[worst] = 3000.0
    rms = np.full(K.size, 0.2)
    rms[worst] = 0.5
    rigid = _with_ccl(fake(max_contact_force=fm), rms)
    item = check(3, both(fake(), rigid))
    assert item["holds"] and item["numbers"]["statistic"] == "single run"
    # A single chaotic run at the worst design: the ensemble median overrules it.
    m = len(ENSEMBLE_PERTURBATIONS)
    members = np.repeat(fm[:, None], m, axis=1)
    members[worst] = [3000.0, 900.0, 950.0, 920.0, 980.0]
    median = ensemble_median(members.ravel(), m)
    assert median[worst] == 950.0
    item = check(3, both(fake(), rigid), fmax_median=median)
    assert not item["holds"] and not item["numbers"]["worst_in_region"]
    # Monotone in the drive fails; an untied CCL fails.
    assert not check(3, both(fake(), _with_ccl(fake(max_contact_force=TORQUE), rms)))["holds"]
    rigid = _with_ccl(fake(max_contact_force=fm), np.full(K.size, 0.2))
    assert not check(3, both(fake(), rigid))["numbers"]["ccl_tied"]
    k, t = ensemble_designs(K[:2], TH[:2])
    assert k.shape == (2 * m,) and k[1] == pytest.approx(K[0] * (1 + ENSEMBLE_PERTURBATIONS[1]))
