"""A small dense solve written with elementwise operations only.

Under ``vmap`` XLA's CPU LU runs as a while loop of gathers and scatters per column, which costs
far more than the arithmetic of the r x r Woodbury systems here. Those matrices are
``I + W H`` with W a projected inverse of the (positive definite) iteration matrix and H the
mechanism stiffness and damping, whose symmetric part is positive semi-definite up to the
friction terms (mu = 0.1 of the normal ones), so elimination without pivoting is stable;
unrolled over the static size it fuses into a few kernels per column.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float


def solve_unpivoted(a: Float[Array, "n n"], b: Float[Array, "n k"]) -> Float[Array, "n k"]:
    """Solve ``a x = b`` by Gauss-Jordan elimination without pivoting (static n, unrolled)."""
    n = a.shape[0]
    m = jnp.concatenate([a, b], axis=1)
    rows = jnp.arange(n)[:, None]
    for k in range(n):
        pivot_row = m[k] / m[k, k]
        m = jnp.where(rows == k, pivot_row[None, :], m - m[:, k:k + 1] * pivot_row[None, :])
    return m[:, n:]
