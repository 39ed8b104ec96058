"""Radial-basis-function surrogates of the evaluation indices over the (K, theta_r) design space.

One :class:`RBFSurrogate` per index (seed section 3.2, MODEL.md section 5): a Gaussian RBF network
with a linear polynomial tail, fitted in closed form to a design sweep's results,

    s(x) = mean + std * (sum_j w_j exp(-|u - c_j|^2 / eps^2) + b_0 + b . u),   u = (x - lower) / (upper - lower),

where the weights w and tail b solve the regularized saddle-point system

    [K + lambda I   P] [w]   [(y - mean) / std]
    [P^T            0] [b] = [0               ],   K_ij = exp(-|c_i - c_j|^2 / eps^2),  P = [1, c].

The width eps (in normalized units) and lambda are chosen from small grids by leave-one-out error,
computed for every grid point at once with Rippa's closed form e_i = z_i / (A^-1)_ii (S. Rippa,
"An algorithm for selecting a good value for the parameter c in radial basis function
interpolation", Adv. Comput. Math. 11, 193-210, 1999; G. Fasshauer, "Meshfree Approximation
Methods with MATLAB", 2007, ch. 17), where z = A^-1 f is the solution of the augmented system.

Kernel choice: the Gaussian is strictly positive definite, so K + lambda I is positive definite for
every lambda >= 0 and the saddle-point system is nonsingular whenever P has full column rank (the
training designs are not all on one line). The multiquadric is only conditionally (negative)
definite, and adding lambda I to it can make the system singular at some lambda. The Gaussian is
also smooth everywhere (no square root at the centers), so ``jax.grad`` is well defined at the
training designs; far from the data it falls back to the linear tail.
"""

from __future__ import annotations

from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .design import design_to_x
from .indices import INDEX_NAMES
from .results import SweepResult

__all__ = ["RBFSurrogate", "fit_rbf", "fit_indices", "relative_errors", "loo_residuals", "design_inputs",
           "DEFAULT_WIDTHS", "DEFAULT_REGULARIZATIONS"]

#: Kernel widths eps tried by :func:`fit_rbf`, in normalized units (the training box is [0, 1]^d).
DEFAULT_WIDTHS = tuple(float(w) for w in np.geomspace(0.1, 1.5, 10))
#: Regularizations lambda tried by :func:`fit_rbf` (relative to the kernel's unit diagonal; targets standardized).
DEFAULT_REGULARIZATIONS = (0.0, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2)


class RBFSurrogate(eqx.Module):
    """A Gaussian RBF interpolant with a linear tail, for ONE design ``x`` (d,) -> scalar.

    centers (n, d): the training designs in normalized units; weights (n,); tail (d + 1,): constant
    then linear coefficients; width: eps in normalized units; lower, upper (d,): the box that maps to
    [0, 1]^d; y_mean, y_std: output normalization (index units); regularization: the lambda used;
    loo_errors (n,): leave-one-out residuals y_i - s^(-i)(x_i) [index units]. ``jax.vmap`` over
    designs and ``jax.grad`` both work.
    """

    centers: Float[Array, "n d"]
    weights: Float[Array, " n"]
    tail: Float[Array, " d1"]
    width: Float[Array, ""]
    lower: Float[Array, " d"]
    upper: Float[Array, " d"]
    y_mean: Float[Array, ""]
    y_std: Float[Array, ""]
    regularization: Float[Array, ""]
    loo_errors: Float[Array, " n"]

    def normalize(self, x: ArrayLike) -> Float[Array, "... d"]:
        """``x`` mapped so that the box [lower, upper] becomes [0, 1]^d."""
        return (jnp.asarray(x) - self.lower) / _span(self.lower, self.upper)

    def __call__(self, x: Float[ArrayLike, " d"]) -> Float[Array, ""]:
        u = self.normalize(x)
        k = jnp.exp(-jnp.sum((self.centers - u) ** 2, axis=-1) / self.width**2)
        s = k @ self.weights + self.tail[0] + u @ self.tail[1:]
        return self.y_mean + self.y_std * s


def _span(lower: Array, upper: Array) -> Array:
    span = upper - lower
    return jnp.where(span > 0, span, 1.0)


def _system(u: np.ndarray, width, reg) -> np.ndarray:
    """The augmented (n + d + 1) square matrices [[K + reg I, P], [P^T, 0]] at normalized centers ``u``
    (n, d), for scalar or (g,) ``width``/``reg`` (then (g, n + d + 1, n + d + 1))."""
    xp = np
    n, d = u.shape
    width, reg = xp.asarray(width)[..., None, None], xp.asarray(reg)[..., None, None]
    r2 = xp.sum((u[:, None, :] - u[None, :, :]) ** 2, axis=-1)
    k = xp.exp(-r2 / width**2) + reg * xp.eye(n)
    p = xp.broadcast_to(xp.concatenate([xp.ones((n, 1)), u], axis=1), k.shape[:-2] + (n, d + 1))
    top = xp.concatenate([k, p], axis=-1)
    bottom = xp.concatenate([xp.swapaxes(p, -1, -2), xp.zeros(k.shape[:-2] + (d + 1, d + 1))], axis=-1)
    return xp.concatenate([top, bottom], axis=-2)


def _rhs(f: np.ndarray, d: int) -> np.ndarray:
    return np.concatenate([f, np.zeros(d + 1)])


def _loo(u: np.ndarray, f: np.ndarray, width, reg) -> np.ndarray:
    """Rippa's leave-one-out residuals of normalized targets ``f`` (n,), for scalar or (g,) width/reg
    ((n,) or (g, n)). NumPy: the small dense inverses need no compilation."""
    n, d = u.shape
    with np.errstate(all="ignore"):
        a_inv = np.linalg.inv(_system(u, width, reg))
        z = a_inv @ _rhs(f, d)
        return z[..., :n] / np.diagonal(a_inv, axis1=-2, axis2=-1)[..., :n]


def _loo_or_nan(u: np.ndarray, f: np.ndarray, width: float, reg: float) -> np.ndarray:
    try:
        return _loo(u, f, width, reg)
    except np.linalg.LinAlgError:
        return np.full(u.shape[0], np.nan)


def loo_residuals(x: Float[ArrayLike, "n d"], y: Float[ArrayLike, " n"], width: float, regularization: float = 0.0,
                  *, lower: ArrayLike | None = None, upper: ArrayLike | None = None) -> np.ndarray:
    """Leave-one-out residuals y_i - s^(-i)(x_i) (n,) [units of y] by Rippa's formula, for a fixed
    width (normalized units) and regularization; ``x``, ``y`` finite. Same normalization as :func:`fit_rbf`."""
    x, y, lo, hi = _prepare(x, y, lower, upper)
    mean, std = _moments(y)
    u = (x - lo) / _span(lo, hi)
    e = _loo(np.asarray(u), np.asarray((y - mean) / std), float(width), float(regularization))
    return np.asarray(e * float(std))


def _prepare(x: ArrayLike, y: ArrayLike, lower: ArrayLike | None, upper: ArrayLike | None):
    x = jnp.asarray(x, float)
    y = jnp.asarray(y, float)
    if x.ndim != 2 or y.shape != x.shape[:1]:
        raise ValueError(f"need x (n, d) and y (n,); got {x.shape} and {y.shape}")
    lo = jnp.min(x, axis=0) if lower is None else jnp.broadcast_to(jnp.asarray(lower, float), x.shape[1:])
    hi = jnp.max(x, axis=0) if upper is None else jnp.broadcast_to(jnp.asarray(upper, float), x.shape[1:])
    return x, y, lo, hi


def _moments(y: Array) -> tuple[Array, Array]:
    mean = jnp.mean(y)
    std = jnp.std(y)
    return mean, jnp.where(std > 0, std, 1.0)


def fit_rbf(x: Float[ArrayLike, "n d"], y: Float[ArrayLike, " n"], *, lower: ArrayLike | None = None,
            upper: ArrayLike | None = None, widths: Sequence[float] | None = None,
            regularizations: Sequence[float] | None = None, name: str = "y") -> RBFSurrogate:
    """Fit an :class:`RBFSurrogate` to designs ``x`` (n, d) and targets ``y`` (n,).

    Rows with a NaN (or infinite) target are dropped first (an index that does not exist for that
    design). ``lower``/``upper`` (d,) default to the min/max of the finite designs. Every pair of
    ``widths`` (normalized units; default :data:`DEFAULT_WIDTHS`) and ``regularizations`` (default
    :data:`DEFAULT_REGULARIZATIONS`) is scored by the mean squared leave-one-out residual (Rippa's
    formula, vmapped over the grid) and the best is refitted with ``jnp.linalg.solve``.
    Raises ValueError (naming ``name``) with fewer than d + 2 finite points.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 2 or y.shape != x.shape[:1]:
        raise ValueError(f"{name}: need x (n, d) and y (n,); got {x.shape} and {y.shape}")
    keep = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
    n, d = int(keep.sum()), x.shape[1]
    if n < d + 2:
        raise ValueError(f"{name}: only {n} finite points, need at least d + 2 = {d + 2} to fit an RBF surrogate")
    xs, ys, lo, hi = _prepare(x[keep], y[keep], lower, upper)
    mean, std = _moments(ys)
    u = (xs - lo) / _span(lo, hi)
    f = (ys - mean) / std

    widths = DEFAULT_WIDTHS if widths is None else widths
    regs = DEFAULT_REGULARIZATIONS if regularizations is None else regularizations
    ww, rr = np.meshgrid(np.asarray(widths, float), np.asarray(regs, float), indexing="ij")
    ww, rr = ww.ravel(), rr.ravel()
    try:
        e = _loo(np.asarray(u), np.asarray(f), ww, rr)
    except np.linalg.LinAlgError:  # a singular member makes the batched inverse raise: score one by one
        e = np.stack([_loo_or_nan(np.asarray(u), np.asarray(f), w, r) for w, r in zip(ww, rr, strict=True)])
    score = np.mean(e**2, axis=1)
    score = np.where(np.isfinite(score), score, np.inf)
    best = int(np.argmin(score))
    width, reg = jnp.asarray(ww[best]), jnp.asarray(rr[best])
    e = jnp.asarray(e)

    z = jnp.asarray(np.linalg.solve(_system(np.asarray(u), ww[best], rr[best]), _rhs(np.asarray(f), d)))
    return RBFSurrogate(centers=u, weights=z[:n], tail=z[n:], width=width, lower=lo, upper=hi, y_mean=mean,
                        y_std=std, regularization=reg, loo_errors=e[best] * std)


def design_inputs(result: SweepResult) -> np.ndarray:
    """The surrogate inputs of a sweep, (N, 2): stiffness [N m/rad] and residual_preload / pi [-]."""
    return design_to_x(result.designs["stiffness"], result.designs["residual_preload"])


def fit_indices(result: SweepResult, names: Sequence[str] = INDEX_NAMES, **kwargs) -> dict[str, RBFSurrogate]:
    """One surrogate per index in ``names``, over x = (stiffness [N m/rad], residual_preload / pi), with
    lower/upper the sweep's min/max. ``kwargs`` go to :func:`fit_rbf`. Designs where an index does not
    exist (NaN) are left out of that index's fit."""
    x = design_inputs(result)
    lower, upper = x.min(axis=0), x.max(axis=0)
    return {name: fit_rbf(x, np.asarray(result.indices[name], float), lower=lower, upper=upper, name=name, **kwargs)
            for name in names}


def relative_errors(surrogate: RBFSurrogate, x: Float[ArrayLike, "m d"], y: Float[ArrayLike, " m"]) -> np.ndarray:
    """|s(x_i) - y_i| / |y_i| (m,) for designs ``x`` (m, d) (NaN where y is NaN; inf where y is 0)."""
    s = np.asarray(jax.vmap(surrogate)(jnp.asarray(x, float)))
    y = np.asarray(y, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(s - y) / np.abs(y)
