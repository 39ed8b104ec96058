"""Hierarchical optimization (jaxarray.optimize.hierarchical): each layer against an analytic reference,
the refinement loop with a known truth, the files and figures, and ``jaxarray optimize`` end to end."""

import csv
import dataclasses
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray as ja
from jaxarray.cli import main
from jaxarray.indices import INDEX_NAMES
from jaxarray.optimize.hierarchical import (
    HierarchicalSettings,
    TrainingSet,
    feasible_region,
    fit_surrogates,
    gross_errors,
    optimize_design,
    pareto_front,
    spread_indices,
    training_set,
    weighted_choice,
)
from jaxarray.optimize.report import save_optimization
from jaxarray.plots import plot_optimization
from jaxarray.results import SweepResult, jsonable

LOWER = np.array([0.1, 0.5])
UPPER = np.array([0.5, 2.5])


def _latch(x):
    """A latch-time law of the right shape: T = 0.6 / sqrt(K theta_r) [s] (x = (K, theta_r/pi))."""
    return 0.6 / jnp.sqrt(x[0] * x[1])


def _truth(x: np.ndarray) -> dict[str, np.ndarray]:
    """Smooth 'simulated' indices over x (n, 2); F_max and T_s conflict, so the front is a curve."""
    k, t = x[:, 0], x[:, 1]
    return {"latch_time": 0.6 / np.sqrt(k * t), "stabilization_time": 0.5 + 0.6 * (k - 0.3) ** 2 + 0.3 / t,
            "max_contact_force": 200.0 + 400.0 * k * t, "impulse_sum": 20.0 + 30.0 * k * t + 5.0 * t,
            "max_lock_torque": 25.0 + 40.0 * k * t}


def _fake_sweep(n: int = 5, truth=_truth) -> SweepResult:
    kk, tt = np.meshgrid(np.linspace(0.1, 0.5, n), np.linspace(0.5, 2.5, n), indexing="ij")
    x = np.stack([kk.ravel(), tt.ravel()], 1)
    z = np.zeros(len(x))
    return SweepResult(designs={"stiffness": x[:, 0], "residual_preload": x[:, 1] * math.pi}, varied={},
                       indices=truth(x), status=z.astype(int), failure_time=z * np.nan,
                       hinge_latch_time=np.zeros((len(x), 2)), newton_iterations=z, newton_correction=z,
                       params=ja.Params(), config=ja.Config(system="rigid"), grid_shape=(n, n))


def _simulator(truth=_truth):
    calls = []

    def simulate(x, number):
        calls.append((number, len(x)))
        return truth(np.asarray(x)), np.zeros(len(x), int)

    simulate.calls = calls
    return simulate


FAST = dict(asa_chains=4, asa_evaluations=500, population_size=24, generations=30)


# --- layer 1 --------------------------------------------------------------------------------------------------

def test_layer1_samples_exactly_the_feasible_region():
    """The feasible share of the box agrees with the analytic area, every sample labelled feasible is
    inside the range, the chains cover the region, and the box of the feasible samples is the region's."""
    settings = HierarchicalSettings(latch_range=(0.6, 0.9), **FAST)
    region = feasible_region(_latch, LOWER, UPPER, settings, jax.random.PRNGKey(0))
    t = np.asarray(jax.vmap(_latch)(jnp.asarray(region.samples)))
    inside = (t >= 0.6) & (t <= 0.9)
    np.testing.assert_array_equal(region.feasible, inside)
    # T in [0.6, 0.9] s <=> K theta in [c, 1], c = (0.6 / 0.9)^2; analytic area by quadrature over K.
    c = (0.6 / 0.9) ** 2
    k = np.linspace(0.1, 0.5, 20001)
    width = np.clip(1.0 / k, 0.5, 2.5) - np.clip(c / k, 0.5, 2.5)
    area = np.trapezoid(width, k) / (0.4 * 2.0)
    assert region.grid_fraction == pytest.approx(area, abs=0.01)
    assert region.coverage > 0.9
    assert region.feasible.mean() > 0.5  # once inside, a chain random-walks there (zero cost everywhere)
    fx = region.samples[region.feasible]
    np.testing.assert_allclose(region.lower, fx.min(0))
    # The region's box: K theta = c meets theta = 2.5 at K = c / 2.5 and K = 0.5 at theta = c / 0.5.
    span = UPPER - LOWER
    np.testing.assert_allclose(region.lower / span, np.array([c / 2.5, c / 0.5]) / span, atol=0.03)
    np.testing.assert_allclose(region.upper / span, UPPER / span, atol=0.03)


def test_layer1_unreachable_range_is_a_clear_error():
    settings = HierarchicalSettings(latch_range=(10.0, 20.0), **FAST)
    with pytest.raises(ValueError, match=r"no design reaches the latch range \[10.0, 20.0\] s"):
        feasible_region(_latch, LOWER, UPPER, settings, jax.random.PRNGKey(0))


# --- layer 2 and the choice -----------------------------------------------------------------------------------

def test_layer2_front_of_a_known_problem():
    """Objectives f1 = K and f2 = theta (as 'F_max' and 'I_sum') with the latch-range constraint
    T = 1 / (K theta) <= 1 / 0.3: the Pareto set is the curve K theta = 0.3, K in [0.12, 0.5]; NSGA-II's
    designs lie on it and span it."""
    sur = {"latch_time": lambda x: 1.0 / (x[0] * x[1]), "max_contact_force": lambda x: x[0],
           "impulse_sum": lambda x: x[1]}
    settings = HierarchicalSettings(latch_range=(0.1, 1.0 / 0.3), objectives=("max_contact_force", "impulse_sum"),
                                    weights=(1, 1), ts_weight_factors=(1.0,), asa_chains=8, asa_evaluations=600)
    region = feasible_region(sur["latch_time"], LOWER, UPPER, settings, jax.random.PRNGKey(1))
    front = pareto_front(sur, region, LOWER, UPPER, settings, jax.random.PRNGKey(2))
    dev = front.x[:, 0] * front.x[:, 1] / 0.3 - 1.0
    # pymoo's NSGA-II on this problem at the same budget (60 x 101, seeds 0-4): median deviation
    # 0.2-0.3 %, largest 2.0-4.4 %; ours (seeds 0-4): median 0.3-0.7 %, largest 3.1-4.8 %.
    assert np.all(dev >= -1e-6)  # feasible
    assert np.median(dev) < 0.01 and dev.max() < 0.06
    assert front.x[:, 0].min() < 0.15 and front.x[:, 0].max() > 0.45
    assert len(np.unique(np.round(front.x, 9), axis=0)) == len(front.x)  # copies removed


def test_settings_validation_names_the_bad_value():
    with pytest.raises(ValueError, match="objectives must be distinct names"):
        HierarchicalSettings(objectives=("max_contact_force", "speed"), weights=(1, 1), ts_weight_factors=(1.0,))
    with pytest.raises(ValueError, match="weights must be 3"):
        HierarchicalSettings(weights=(1, 1))
    with pytest.raises(ValueError, match="latch_range"):
        HierarchicalSettings(latch_range=(3.0, 2.0))
    with pytest.raises(ValueError, match="population_size must be even"):
        HierarchicalSettings(population_size=61)
    with pytest.raises(ValueError, match="ts_weight_factors need stabilization_time"):
        HierarchicalSettings(objectives=("max_contact_force", "impulse_sum"), weights=(1, 1))


def test_weighted_choice_and_spread_on_a_linear_front():
    f = np.stack([np.linspace(0, 1, 11), np.linspace(1, 0, 11) ** 2], 1)  # convex front
    # Equal weights on min-max normalized objectives: argmin of u + (1-u)^2 is u = 0.5.
    assert weighted_choice(f, (1, 1)) == 5
    assert weighted_choice(f, (1, 0)) == 0
    assert weighted_choice(f, (0, 1)) == 10
    picked = spread_indices(f, 2, start=[5])
    assert sorted(picked) == [0, 10]  # the two ends are farthest from the middle
    assert len(spread_indices(f, 50)) == 11


def test_gross_error_rejection_finds_a_corrupted_design():
    sweep = _fake_sweep()
    data = training_set(sweep)
    clean = fit_surrogates(data, LOWER, UPPER)
    settings = HierarchicalSettings()
    assert gross_errors(data, clean, settings) == {}
    y = {k: v.copy() for k, v in data.y.items()}
    y["max_contact_force"][12] *= 1.6  # one noise point in the middle of the grid
    bad = TrainingSet(data.x, y, data.status.copy(), data.source)
    bad.status[3] = 1  # and one failed run
    found = gross_errors(bad, fit_surrogates(bad, LOWER, UPPER), settings)
    assert set(found) == {3, 12}
    assert "max_contact_force" in found[12][0] and found[3] == ["run failed"]


# --- the whole pipeline ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pipeline():
    sweep = _fake_sweep()
    sim = _simulator()
    settings = HierarchicalSettings(latch_range=(0.8, 1.6), **FAST)
    return sweep, sim, settings, optimize_design(sweep, settings, simulate=sim, progress=False)


def test_pipeline_converges_on_a_smooth_truth_and_its_choice_is_the_weighted_optimum(pipeline):
    sweep, sim, settings, opt = pipeline
    assert opt.converged and len(opt.rounds) == 1
    rd = opt.final
    v = rd.verification
    assert v.role.count("choice") >= 1 and len(v.x) >= settings.n_verify
    assert v.max_error < 0.05
    # The chosen design satisfies the latch range and is the brute-force weighted optimum of the truth
    # over the feasible part of a fine grid (objectives normalized over the grid's Pareto set).
    k, t = np.meshgrid(np.linspace(0.1, 0.5, 81), np.linspace(0.5, 2.5, 81), indexing="ij")
    g = np.stack([k.ravel(), t.ravel()], 1)
    y = _truth(g)
    ok = (y["latch_time"] >= 0.8) & (y["latch_time"] <= 1.6)
    f = np.stack([y[n] for n in settings.objectives], 1)[ok]
    nd = ~np.array([np.any(np.all(f <= fi, 1) & np.any(f < fi, 1)) for fi in f])
    front = f[nd]
    lo, span = front.min(0), np.ptp(front, axis=0)
    score = ((front - lo) / span) @ (np.asarray(settings.weights) / np.sum(settings.weights))
    mine = np.stack([_truth(opt.choice.x[None])[n] for n in settings.objectives], 1)[0]
    mine_score = ((mine - lo) / span) @ (np.asarray(settings.weights) / np.sum(settings.weights))
    assert mine_score <= score.min() + 0.02  # scores range over [0, 1]
    # Raising the T_s weight moves the choice toward the T_s-minimal end of the front.
    ts = [c.predicted["stabilization_time"] for c in rd.choices]
    assert all(b <= a + 1e-9 for a, b in zip(ts, ts[1:], strict=False))


def test_refinement_adds_the_verified_designs_until_the_errors_drop():
    """A truth with a sharp ridge the 5 x 5 surrogate misses: verification fails, the verified designs join
    the training set, and the error at the verified designs falls round by round."""
    def ridge(x):
        out = _truth(x)
        out["max_contact_force"] = out["max_contact_force"] + 150.0 * np.exp(-((x[:, 0] - 0.2) / 0.04) ** 2)
        return out

    sweep = _fake_sweep(truth=ridge)
    sim = _simulator(ridge)
    settings = HierarchicalSettings(latch_range=(0.8, 1.6), tolerance=0.02, max_rounds=2, **FAST)
    opt = optimize_design(sweep, settings, simulate=sim, progress=False)
    errors = [r.verification.max_error for r in opt.rounds]
    assert len(opt.rounds) >= 2 and errors[0] > 0.02
    sizes = [len(r.data) for r in opt.rounds]
    assert sizes[1] > sizes[0] == 25
    assert np.all(opt.rounds[1].data.source[25:] == 1)
    assert [c[0] for c in sim.calls] == list(range(1, len(opt.rounds) + 1))
    assert opt.converged == (errors[-1] <= 0.02)
    assert min(errors[1:]) < errors[0]


def test_verification_ensemble_judges_the_median_of_each_index():
    """verify_members = 5: every verified design runs five times, K scaled by 1 + ENSEMBLE_PERTURBATIONS (design
    by design), and each index is the members' median, so one wild member (a chaotic impact peak, +1000 N here)
    and one failed member move nothing; a design fails only where every member failed."""
    from jaxarray.design import ENSEMBLE_PERTURBATIONS

    def run(fail_all: bool):
        seen = []

        def simulate(x, number):
            x = np.asarray(x)
            seen.append(x)
            y, status = _truth(x), np.zeros(len(x), int)
            y["max_contact_force"][4::5] += 1000.0  # the +2e-6 member of each design
            failed = np.arange(5) if fail_all else np.array([0])  # members of the first design
            for v in y.values():
                v[failed] = np.nan
            status[failed] = 1
            return y, status

        settings = HierarchicalSettings(latch_range=(0.8, 1.6), max_rounds=1, verify_members=5, **FAST)
        return seen, optimize_design(_fake_sweep(), settings, simulate=simulate, progress=False).final.verification

    seen, v = run(fail_all=False)
    (x,) = seen
    assert len(x) == 5 * len(v.x)
    np.testing.assert_allclose(x[:, 0].reshape(-1, 5) / v.x[:, :1] - 1.0, np.tile(ENSEMBLE_PERTURBATIONS,
                                                                                   (len(v.x), 1)), atol=1e-15)
    np.testing.assert_array_equal(x[:, 1].reshape(-1, 5), np.repeat(v.x[:, 1:], 5, axis=1))
    truth = _truth(v.x)
    for name in INDEX_NAMES:  # the median of members 2e-6 apart: the truth at x to ~1e-6
        np.testing.assert_allclose(v.simulated[name], truth[name], rtol=3e-6)
    assert np.all(v.status == 0)
    _, v = run(fail_all=True)
    assert v.status[0] & 1 and np.all(v.status[1:] == 0) and np.isnan(v.simulated["latch_time"][0])
    with pytest.raises(ValueError, match="verify_members must be 1-5"):
        HierarchicalSettings(verify_members=6)


def test_files_and_figures(pipeline, tmp_path):
    _, _, settings, opt = pipeline
    ref = {"system": "flexible", "optimum": {"x": [0.2, 1.5]}}
    files = save_optimization(tmp_path, opt, reference=ref)
    summary = json.loads(files["json"].read_text())
    assert summary["system"] == "rigid" and summary["converged"] is True
    np.testing.assert_allclose(summary["optimum"]["x"], opt.choice.x)
    with open(files["optimum"]) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["quantity", "surrogate", "simulation", "relative_error"]
    assert rows[1][0] == "stiffness [N m/rad]" and float(rows[1][1]) == pytest.approx(opt.choice.x[0])
    assert {r[0] for r in rows[3:]} == {f"{k} [{u}]" for k, u in ja.results.INDEX_UNITS.items() if k in INDEX_NAMES}
    with open(files["redesign"]) as fh:
        red = list(csv.DictReader(fh))
    assert len(red) == len(settings.ts_weight_factors)
    d = float(red[0]["distance_to_reference_optimum [-]"])
    assert d == pytest.approx(np.linalg.norm((opt.choice.x - [0.2, 1.5]) / (UPPER - LOWER)))
    with open(files["pareto"]) as fh:
        assert sum(1 for _ in fh) == len(opt.final.front.x) + 1
    md = files["markdown"].read_text()
    assert "## Optimal design" in md and "distance to the flexible optimum" in md
    figs = plot_optimization(opt, tmp_path, reference=("flexible optimum", (0.2, 1.5)))
    assert [p.name for p in figs] == ["feasible_region_rigid.png", "pareto_front_rigid.png",
                                      "verification_rigid.png", "redesign_rigid.png"]
    assert all(p.stat().st_size > 10_000 for p in figs)


def test_training_set_refuses_a_sweep_that_varies_other_parameters():
    sweep = _fake_sweep()
    sweep.varied["friction"] = np.zeros(len(sweep))
    with pytest.raises(ValueError, match=r"varies \['friction'\]"):
        training_set(sweep)


# --- the command line, on a small real sweep ------------------------------------------------------------------

@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    """Rigid panels, ideal joints, 3 x 3 designs that latch in 1.1-1.6 s; 2 s runs, 0.3 s impulse window."""
    out = tmp_path_factory.mktemp("sweep")
    params = ja.Params(impulse_window=0.3)
    config = ja.Config(system="rigid", joints="ideal", t_end=2.0)
    designs = ja.design_grid((0.3, 0.5), (1.5 * math.pi, 2.5 * math.pi), (3, 3))
    ja.sweep(params, designs, config, out=out, progress=False, grid_shape=(3, 3))
    return out


def test_cli_optimize_end_to_end(small_sweep, tmp_path, capsys):
    r = ja.load_sweep(small_sweep)
    lo, hi = np.nanquantile(r.indices["latch_time"], [0.2, 0.9])
    out = tmp_path / "opt"
    args = ["optimize", "--sweep", str(small_sweep), "--out", str(out), "--latch-range", f"{lo:.4f}", f"{hi:.4f}",
            "--generations", str(FAST["generations"]), "--population", str(FAST["population_size"]),
            "--asa-chains", str(FAST["asa_chains"]), "--asa-evaluations", str(FAST["asa_evaluations"]),
            "--verify", "2", "--max-rounds", "1", "--quiet"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "optimum K =" in text and "verification:" in text
    for name in ("tables.md", "optimum.csv", "redesign.csv", "pareto_front.csv", "verification.csv",
                 "feasible_samples.csv", "optimization.json", "feasible_region_rigid.png", "pareto_front_rigid.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "optimization.json").read_text())
    v = summary["rounds"][0]["verification"]
    # The verification simulated the chosen design with the sweep's model (params, config, horizon).
    runs = ja.load_sweep(out / "verify" / "round_1")
    assert runs.config == r.config
    assert jsonable(dataclasses.asdict(runs.params)) == jsonable(dataclasses.asdict(r.params))
    i = v["role"].index("choice")
    np.testing.assert_allclose(runs.designs["stiffness"][i], summary["optimum"]["x"][0], rtol=1e-12)
    np.testing.assert_allclose(runs.indices["latch_time"][i], v["simulated"]["latch_time"][i], rtol=1e-12)
    # Rerunning the same command resumes the stored verification runs (same result, nothing recomputed).
    assert main(args) == 0
    capsys.readouterr()
    assert json.loads((out / "optimization.json").read_text())["rounds"][0]["verification"]["simulated"] == \
        v["simulated"]


@pytest.mark.parametrize("extra, message", [
    (["--system", "flexible"], "the sweep in"),
    (["--weights", "1,1"], "weights must be 3"),
    (["--objectives", "max_contact_force,speed", "--weights", "1,1"], "objectives must be distinct names"),
    (["--latch-range", "3", "2"], "latch_range"),
    (["--population", "7"], "population_size must be even"),
    (["--verify-members", "6"], "verify_members must be 1-5"),
])
def test_cli_optimize_rejects_bad_input(small_sweep, tmp_path, capsys, extra, message):
    assert main(["optimize", "--sweep", str(small_sweep), "--out", str(tmp_path / "o"), "--quiet", *extra]) == 2
    assert message in capsys.readouterr().err


def test_cli_optimize_needs_a_sweep_folder(tmp_path, capsys):
    assert main(["optimize", "--sweep", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "is not a finished sweep folder" in capsys.readouterr().err
