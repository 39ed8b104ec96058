"""Test-only reference functions with known answers (pytest puts ``tests/`` on sys.path:
``from helpers import ishigami``).

The Ishigami function (T. Ishigami & T. Homma 1990) and its analytic Sobol indices (I. M. Sobol' &
Y. L. Levitan 1999; A. Saltelli et al., Global Sensitivity Analysis: The Primer, 2008, §4.6), the
reference for the estimators of :mod:`jaxarray.uncertainty.sobol`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ishigami", "ishigami_variances", "ISHIGAMI_FIRST_ORDER", "ISHIGAMI_TOTAL"]


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami function sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi) (Ishigami & Homma 1990)."""
    x = np.asarray(x, float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_variances(a: float = 7.0, b: float = 0.1) -> tuple[float, float, float, float]:
    """Analytic partial variances V_1, V_2, V_13 and V of :func:`ishigami` (Sobol' & Levitan 1999;
    Saltelli et al., Global Sensitivity Analysis: The Primer, 2008, §4.6)."""
    v1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
    return v1, v2, v13, v1 + v2 + v13


_V1, _V2, _V13, _V = ishigami_variances()
#: Analytic first-order Sobol indices of the Ishigami function with a = 7, b = 0.1.
ISHIGAMI_FIRST_ORDER: tuple[float, float, float] = (_V1 / _V, _V2 / _V, 0.0)
#: Analytic total-effect Sobol indices of the Ishigami function with a = 7, b = 0.1.
ISHIGAMI_TOTAL: tuple[float, float, float] = ((_V1 + _V13) / _V, _V2 / _V, _V13 / _V)
