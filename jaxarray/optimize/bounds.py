"""Box bounds of an evosax strategy as one flat array (shared by ASA and NSGA-II)."""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

__all__ = ["flat_bound"]


def flat_bound(bound: Any, num_dims: int, dtype: Any) -> np.ndarray:
    """``bound`` (a scalar, a (D,) array, or a pytree shaped like the solution) as a flat concrete (D,) array
    of ``dtype``, in the solution's flattening order (so a strategy can also be built inside a traced
    function). A scalar or a single-entry bound is broadcast to every dimension."""
    leaves = jax.tree.leaves(bound)
    flat = np.concatenate([np.ravel(np.asarray(leaf, dtype=dtype)) for leaf in leaves]) if leaves else None
    if flat is not None and flat.size == 1 and num_dims != 1:
        flat = np.full((num_dims,), flat[0], dtype=dtype)
    if flat is None or flat.size != num_dims:
        raise ValueError(f"bound must be a scalar or have {num_dims} entries like the solution")
    return flat
