"""Numbers as the reports, tables and figures print them (one place for every text formatter)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["fmt", "pct", "signed_pct", "pi_text", "MISSING"]

#: What a missing or non-finite value prints as.
MISSING = "–"


def _finite(v: Any) -> bool:
    try:
        return v is not None and math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def fmt(v: Any, digits: int = 4) -> str:
    """``v`` to ``digits`` significant digits; integers as they are; None or non-finite as :data:`MISSING`."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v):.{digits}g}" if _finite(v) else MISSING


def pct(fraction: Any, digits: int = 1) -> str:
    """A fraction as a percentage, ``0.123 -> "12.3 %"``; None or non-finite as :data:`MISSING`."""
    return f"{100 * float(fraction):.{digits}f} %" if _finite(fraction) else MISSING


def signed_pct(a: Any, b: Any) -> str:
    """The relative change ``a / b - 1`` with its sign, ``"+4.2%"``; :data:`MISSING` if undefined."""
    if not (_finite(a) and _finite(b)) or float(b) == 0:
        return MISSING
    return f"{float(a) / float(b) - 1:+.1%}"


def pi_text(x: float) -> str:
    """An angle given in multiples of pi as text, e.g. ``1.5π``."""
    return f"{x:.3g}π"
