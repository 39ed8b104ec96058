"""RBF surrogates (jaxarray.surrogate): interpolation, linear tail, convergence, Rippa's LOO, gradients."""

import csv
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray  # noqa: F401  (enables float64)
from jaxarray.surrogate import fit_rbf, loo_residuals, relative_errors

SWEEP_CSV = Path(__file__).resolve().parents[1] / "docs/study/sweeps/rigid/indices.csv"


def _grid(m: int, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    a = np.linspace(lo, hi, m)
    xx, yy = np.meshgrid(a, a, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


def _smooth(x: np.ndarray) -> np.ndarray:
    return np.exp(-x[:, 1]) / (1.0 + x[:, 0])


def _franke(x: np.ndarray) -> np.ndarray:
    a, b = 9.0 * x[:, 0], 9.0 * x[:, 1]
    return (0.75 * np.exp(-((a - 2) ** 2 + (b - 2) ** 2) / 4) + 0.75 * np.exp(-((a + 1) ** 2) / 49 - (b + 1) / 10)
            + 0.5 * np.exp(-((a - 7) ** 2 + (b - 3) ** 2) / 4) - 0.2 * np.exp(-((a - 4) ** 2) - (b - 7) ** 2))


def _scattered(n: int = 20, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform([0.1, 0.5], [0.5, 2.5], size=(n, 2))
    return x, np.sin(3 * x[:, 0]) * np.cos(x[:, 1]) + x[:, 0]


def test_interpolates_training_points_without_regularization():
    x, y = _scattered()
    s = fit_rbf(x, y, widths=[0.3], regularizations=[0.0])
    np.testing.assert_allclose(np.asarray(jax.vmap(s)(x)), y, rtol=1e-8, atol=1e-8 * np.abs(y).max())


def test_linear_function_recovered_by_tail():
    x, _ = _scattered()
    lin = lambda p: 2.0 - 3.0 * p[..., 0] + 0.5 * p[..., 1]  # noqa: E731
    s = fit_rbf(x, lin(x))
    assert np.max(np.abs(np.asarray(s.weights))) < 1e-8
    fresh = np.random.default_rng(1).uniform([0.0, 0.0], [1.0, 3.0], size=(50, 2))  # includes extrapolation
    np.testing.assert_allclose(np.asarray(jax.vmap(s)(fresh)), lin(fresh), atol=1e-8)


@pytest.mark.parametrize("fn", [_smooth, _franke])
def test_error_falls_with_finer_grid(fn):
    # Measured max errors on a fresh 20x20 grid (5x5 -> 9x9 training grid): 1/(1+x) exp(-y): 7.6e-4 ->
    # 4.1e-5 (18x); Franke's function: 0.19 -> 0.026 (7.5x).
    fresh = _grid(20, 0.01, 0.99)
    errors = []
    for m in (5, 9):
        s = fit_rbf(_grid(m), fn(_grid(m)))
        errors.append(np.max(np.abs(np.asarray(jax.vmap(s)(fresh)) - fn(fresh))))
    assert errors[1] < errors[0] / 3.0


@pytest.mark.parametrize("reg", [0.0, 1e-4])
def test_rippa_loo_matches_brute_force(reg):
    x, y = _scattered(15)
    lo, hi = x.min(axis=0), x.max(axis=0)
    width = 0.4
    rippa = loo_residuals(x, y, width, reg, lower=lo, upper=hi)
    brute = []
    for i in range(len(y)):
        mask = np.arange(len(y)) != i
        s = fit_rbf(x[mask], y[mask], lower=lo, upper=hi, widths=[width], regularizations=[reg])
        brute.append(y[i] - float(s(x[i])))
    np.testing.assert_allclose(rippa, brute, rtol=1e-8, atol=1e-10)
    s = fit_rbf(x, y, lower=lo, upper=hi, widths=[width], regularizations=[reg])
    np.testing.assert_allclose(np.asarray(s.loo_errors), rippa, rtol=1e-10, atol=1e-12)


def test_grad_matches_finite_difference():
    x, y = _scattered()
    s = fit_rbf(x, y)
    p = jnp.array([0.3, 1.4])
    g = np.asarray(jax.grad(s)(p))
    h = 1e-4  # weights ~1e4 (flat kernel chosen by LOO): evaluation noise ~1e-12, so not a smaller step
    fd = [(float(s(p + h * e)) - float(s(p - h * e))) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)
    assert np.all(np.isfinite(np.asarray(jax.grad(s)(jnp.asarray(x[0])))))  # at a center too


def test_vmap_over_points():
    x, y = _scattered()
    s = fit_rbf(x, y)
    pts = _grid(4, 0.2, 0.4)
    batched = np.asarray(jax.vmap(s)(pts))
    assert batched.shape == (16,)
    np.testing.assert_allclose(batched, [float(s(p)) for p in pts], rtol=1e-10)
    assert relative_errors(s, x, y).shape == (len(y),)


def test_nan_targets_dropped():
    x, y = _scattered()
    y_nan = y.copy()
    y_nan[[2, 7]] = np.nan
    keep = np.isfinite(y_nan)
    s = fit_rbf(x, y_nan, widths=[0.3], regularizations=[0.0])
    ref = fit_rbf(x[keep], y[keep], widths=[0.3], regularizations=[0.0])
    assert s.centers.shape == (18, 2)
    np.testing.assert_allclose(np.asarray(s.weights), np.asarray(ref.weights), rtol=1e-10, atol=1e-12)
    assert np.all(np.isfinite(np.asarray(jax.vmap(s)(x))))


def test_too_few_points_raise():
    x, y = _scattered(6)
    y[:3] = np.nan  # 3 finite points < d + 2 = 4
    with pytest.raises(ValueError, match="stabilization_time"):
        fit_rbf(x, y, name="stabilization_time")


def test_committed_rigid_sweep_latch_time():
    """The study's 5 x 5 rigid sweep (``docs/study/sweeps/rigid/indices.csv``, committed with the study):
    the latch-time surrogate's leave-one-out and training errors."""
    from jaxarray.design import design_to_x

    with open(SWEEP_CSV) as fh:
        rows = list(csv.DictReader(fh))
    x = design_to_x(np.array([float(r["stiffness [N m/rad]"]) for r in rows]),
                    np.array([float(r["residual_preload [rad]"]) for r in rows]))
    y = np.array([float(r["latch_time [s]"]) for r in rows])
    s = fit_rbf(x, y, name="latch_time")
    loo = np.abs(np.asarray(s.loo_errors)) / np.abs(y)
    # Measured (calibrated defaults, the study reruns at 2b1bf2f and 7b2ecb5): LOO median relative error 0.16 %
    # (max 1.7 %); chosen width 1.5, regularization 1e-8, so the fit smooths slightly: training-point relative
    # error 3.7e-4.
    assert np.median(loo) < 5e-3 and np.max(loo) < 5e-2
    assert np.max(relative_errors(s, x, y)) < 1.2e-3
