"""The design space of the spring (seed §3.4): the (K, theta_r) box, grids and Sobol designs over it,
and the optimizers' coordinates x = (K [N m/rad], theta_r / pi [-]) with their box-normalized distance.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .params import Design, InvalidParameterError

__all__ = ["STIFFNESS_RANGE", "PRELOAD_RANGE", "PRELOAD_RANGE_PI", "LATCH_RANGE", "design_grid", "sobol_designs",
           "design_to_x", "x_to_design", "distance_between", "ENSEMBLE_PERTURBATIONS", "ensemble_designs",
           "ensemble_median", "nan_median"]

#: The seed's stiffness range of torsion spring 1 [N m/rad].
STIFFNESS_RANGE: tuple[float, float] = (0.1, 0.5)
#: The seed's residual preload range [rad], and in units of pi.
PRELOAD_RANGE_PI: tuple[float, float] = (0.5, 2.5)
PRELOAD_RANGE: tuple[float, float] = (PRELOAD_RANGE_PI[0] * math.pi, PRELOAD_RANGE_PI[1] * math.pi)
#: Expected latch-time range [s] of the optimization's feasible region (README, Optimization).
LATCH_RANGE: tuple[float, float] = (1.5, 3.5)


def design_grid(stiffness: tuple[float, float] = STIFFNESS_RANGE,
                residual_preload: tuple[float, float] = PRELOAD_RANGE,
                shape: tuple[int, int] = (5, 5)) -> Design:
    """A uniform ``shape = (n_K, n_theta)`` grid over ``stiffness`` [N m/rad] x ``residual_preload``
    [rad] (seed §3.4: 5 x 5 over [0.1, 0.5] x [0.5, 2.5] pi), flattened K-major: design
    ``i * n_theta + j`` has the i-th stiffness and the j-th preload."""
    if len(shape) != 2 or not all(isinstance(s, numbers.Integral) and not isinstance(s, bool) for s in shape):
        raise InvalidParameterError(f"grid shape = {shape!r} must be two integers (n_K, n_theta)")
    nk, nt = (int(s) for s in shape)
    if nk < 1 or nt < 1:
        raise InvalidParameterError(f"grid shape = {shape!r} must have both sizes >= 1")
    k = np.linspace(*stiffness, nk) if nk > 1 else np.array([stiffness[0]], float)
    t = np.linspace(*residual_preload, nt) if nt > 1 else np.array([residual_preload[0]], float)
    kk, tt = np.meshgrid(k, t, indexing="ij")
    return Design(stiffness=kk.ravel(), residual_preload=tt.ravel())


def sobol_designs(n: int, stiffness: tuple[float, float] = STIFFNESS_RANGE,
                  residual_preload: tuple[float, float] = PRELOAD_RANGE, seed: int = 2022) -> Design:
    """``n`` scrambled-Sobol designs (``scipy.stats.qmc.Sobol``, Owen scrambling) inside the box."""
    from scipy.stats import qmc

    u = qmc.Sobol(2, scramble=True, seed=seed).random(n)
    (k0, k1), (t0, t1) = stiffness, residual_preload
    return Design(stiffness=k0 + (k1 - k0) * u[:, 0], residual_preload=t0 + (t1 - t0) * u[:, 1])


def design_to_x(stiffness: np.ndarray, residual_preload: np.ndarray) -> np.ndarray:
    """The optimizers' coordinates (N, 2): K [N m/rad] and theta_r / pi [-]."""
    return np.stack([np.asarray(stiffness, float), np.asarray(residual_preload, float) / math.pi], axis=1)


def x_to_design(x: np.ndarray) -> Design:
    """A :class:`Design` batch from coordinates x (N, 2) = (K, theta_r / pi)."""
    x = np.asarray(x, float)
    return Design(stiffness=x[:, 0].copy(), residual_preload=x[:, 1] * math.pi)


def distance_between(a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Distance of designs ``a`` and ``b`` (K, theta_r/pi) in the box normalized to [0, 1]^2."""
    return float(np.linalg.norm((np.asarray(a) - np.asarray(b)) / (np.asarray(upper) - np.asarray(lower))))


#: Members of a round-off ensemble: relative perturbations of K per design [-]. The rigid system's impact peaks
#: are chaotic (a 1e-14 change of K moves F_max by 1e-4, a 1e-12 change by up to 8 %), so finding 3 and, where
#: asked (``HierarchicalSettings.verify_members``), the optimization's verification judge the median over these.
ENSEMBLE_PERTURBATIONS = (0.0, -2e-6, -1e-6, 1e-6, 2e-6)


def ensemble_designs(stiffness: np.ndarray, residual_preload: np.ndarray,
                     perturbations: tuple[float, ...] = ENSEMBLE_PERTURBATIONS) -> tuple[np.ndarray, np.ndarray]:
    """Each design repeated once per member, its K scaled by ``1 + eps`` (design-major)."""
    k = np.asarray(stiffness, float)[:, None] * (1.0 + np.asarray(perturbations, float))[None, :]
    t = np.repeat(np.asarray(residual_preload, float)[:, None], len(perturbations), axis=1)
    return k.ravel(), t.ravel()


def nan_median(x: np.ndarray) -> float:
    """``np.nanmedian`` without its all-NaN warning: NaN when every entry is NaN."""
    x = np.asarray(x, float)
    x = x[~np.isnan(x)]
    return float(np.median(x)) if x.size else float("nan")


def ensemble_median(values: np.ndarray, n_members: int) -> np.ndarray:
    """:func:`nan_median` over each design's ensemble members of a design-major array."""
    return np.array([nan_median(row) for row in np.asarray(values, float).reshape(-1, n_members)])
