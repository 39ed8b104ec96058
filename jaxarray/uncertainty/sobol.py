"""Variance-based (Sobol) sensitivity indices of a scalar output to independent uncertain inputs.

:func:`first_order_indices`: the given-data correlation-ratio estimator of the
first-order Sobol index S_i = Var(E[Y | X_i]) / Var(Y) (Pearson's correlation ratio; Plischke,
Borgonovo & Smith, "Global sensitivity measures from given data", Eur. J. Oper. Res. 226, 2013),
from equal-count bins of X_i (raw for Sobol samples, with Kelley's epsilon-squared bias correction for
LHS; see the function), so it reuses the QMC samples the statistics already simulated: no extra runs,
where a Saltelli design would need n (d + 2) runs per design. :func:`saltelli_indices` gives the
Saltelli (2010) first-order and Jansen (1999) total-effect estimators from a Saltelli design
(n (d + 2) runs) for checks and functions that are cheap to evaluate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from .spec import Normal, Uniform, unit_samples

__all__ = ["first_order_indices", "saltelli_indices"]


def first_order_indices(x: np.ndarray, y: np.ndarray, bins: int | None = None, *,
                        bias_correction: bool = False) -> np.ndarray:
    """First-order Sobol indices S_i (d,) of output ``y`` (n,) on inputs ``x`` (n, d) from given data:
    the correlation ratio SS_between / SS_total of y over ``bins`` equal-count bins of x_i (default the
    power of 2 nearest sqrt(n), at least 2). ``bias_correction`` applies Kelley's epsilon^2,
    (SS_b - (M - 1) SS_w / (n - M)) / SS_t, which removes the (M - 1)/(n - 1) bias of the ratio for
    independent (random or Latin hypercube) samples; with scrambled Sobol samples the points inside a
    dyadic bin are stratified in the other inputs, the raw ratio has almost no bias and the correction
    over-corrects (Ishigami, 20 seeds, n = 256: raw Sobol bias <= 0.017, corrected Sobol 0.06; LHS raw
    0.056, corrected 0.009), so the default is off: use it for LHS. NaN rows of y are dropped; an input
    with no spread gets 0; NaN if y has no spread or fewer than 4 rows remain."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 2 or y.shape != x.shape[:1]:
        raise ValueError(f"need x (n, d) and y (n,); got {x.shape} and {y.shape}")
    keep = np.isfinite(y)
    x, y = x[keep], y[keep]
    n, d = x.shape
    out = np.full(d, np.nan)
    if n < 4:
        return out
    ss_t = float(np.sum((y - y.mean()) ** 2))
    if not ss_t > 0:
        return out
    m = int(bins) if bins is not None else 2 ** max(1, round(0.5 * math.log2(n)))
    m = min(max(m, 2), n // 2)
    for i in range(d):
        if np.ptp(x[:, i]) == 0:
            out[i] = 0.0
            continue
        order = np.argsort(x[:, i], kind="stable")
        label = np.empty(n, int)
        label[order] = (np.arange(n) * m) // n
        counts = np.bincount(label, minlength=m)
        means = np.bincount(label, weights=y, minlength=m) / counts
        ss_b = float(np.sum(counts * (means - y.mean()) ** 2))
        out[i] = (ss_b - (m - 1) * (ss_t - ss_b) / (n - m)) / ss_t if bias_correction else ss_b / ss_t
    return out


def saltelli_indices(func: Callable[[np.ndarray], np.ndarray], distributions: Mapping[str, Uniform | Normal],
                     n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """First-order (Saltelli et al. 2010, eq. (b) of Table 2: S_i = mean(f(B) (f(A_B^i) - f(A))) / V) and
    total-effect (Jansen 1999: T_i = mean((f(A) - f(A_B^i))^2) / (2 V)) Sobol indices of ``func`` ((m, d)
    -> (m,)) from a Saltelli design of 2n scrambled-Sobol points (A, B) and d hybrids: n (d + 2) calls.
    Returns {"first": (d,), "total": (d,)} (A. Saltelli et al., Comput. Phys. Commun. 181, 259-270, 2010)."""
    dists = list(distributions.values())
    d = len(dists)
    u = unit_samples(2 * d, n, seed, "sobol")
    to_x = lambda w: np.stack([dist.ppf(w[:, j]) for j, dist in enumerate(dists)], axis=1)  # noqa: E731
    a, b = to_x(u[:, :d]), to_x(u[:, d:])
    fa, fb = np.asarray(func(a), float), np.asarray(func(b), float)
    var = np.var(np.concatenate([fa, fb]))
    first, total = np.zeros(d), np.zeros(d)
    for i in range(d):
        ab = a.copy()
        ab[:, i] = b[:, i]
        fab = np.asarray(func(ab), float)
        first[i] = np.mean(fb * (fab - fa)) / var
        total[i] = 0.5 * np.mean((fa - fab) ** 2) / var
    return {"first": first, "total": total}
