"""Dense linear algebra of the integrator: a small unrolled solve, and LAPACK calls that batch as loops.

Under ``vmap`` XLA's CPU LU runs as a while loop of gathers and scatters per column, which costs
far more than the arithmetic of the r x r Woodbury systems here. Those matrices are
``I + W H`` with W a projected inverse of the (positive definite) iteration matrix and H the
mechanism stiffness and damping, whose symmetric part is positive semi-definite up to the
friction terms (mu = 0.1 of the normal ones), so elimination without pivoting is stable;
unrolled over the static size it fuses into a few kernels per column.

The large iteration matrix (pivoting needed: its constraint block is zero) is factored by LAPACK.
A batched LAPACK call on XLA's CPU backend fans its batch out into the intra-op thread pool it
already runs on and waits for it; with several (forced host) devices running at once, every
worker can be left waiting and the program deadlocks (observed: jaxlib 0.10.2, 2 cores,
2 devices). :func:`inv` therefore runs its batch as a sequential loop under
``vmap`` (``jax.custom_batching.sequential_vmap``); the factorization happens once per refresh
interval (``Config.refresh_interval``), so the loop costs little. A linear solve is done as
``inv(a) @ b`` for the same reason.
"""

from __future__ import annotations

import jax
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


@jax.custom_batching.sequential_vmap
def _inv_looped(a):
    return jnp.linalg.inv(a)


@jax.custom_jvp
def inv(a: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """``jnp.linalg.inv``, looped (not batched) under ``vmap``; differentiable in both modes
    (d(A^-1) = -A^-1 dA A^-1, written with products only so that it transposes)."""
    return _inv_looped(a)


@inv.defjvp
def _inv_jvp(primals, tangents):
    (a,), (da,) = primals, tangents
    x = inv(a)
    return x, -x @ da @ x
