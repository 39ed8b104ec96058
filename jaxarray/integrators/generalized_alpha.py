"""Generalized-alpha for ``M q_dd + Phi_q^T lambda = Q(q, q_d)``, ``Phi(q) = 0``.

Arnold & Bruls (2007), with Chung & Hulbert's (1993) coefficients from the spectral radius
rho_inf:  alpha_m = (2 rho - 1)/(rho + 1),  alpha_f = rho/(rho + 1),
gamma = 1/2 + alpha_f - alpha_m,  beta = (gamma + 1/2)^2 / 4.  Unknowns per step: the
acceleration a_{n+1} and the multipliers; ``q_{n+1} = q_n + h v_n + h^2 (1/2 - beta) abar_n
+ h^2 beta abar_{n+1}``, ``v_{n+1} = v_n + h (1 - gamma) abar_n + h gamma abar_{n+1}``,
``(1 - alpha_m) abar_{n+1} + alpha_m abar_n = (1 - alpha_f) a_{n+1} + alpha_f a_n``.

Newton (modified): the iteration matrix is
``J = [[M + (gamma' C + K)/beta', Phi_q^T], [Phi_q, 0]]`` with beta' = (1 - alpha_m) /
(h^2 beta (1 - alpha_f)) and gamma' = gamma / (h beta), the constraint rows scaled by beta'.
It is split into a slowly varying part J_s (mass, the bodies' internal stiffness and damping,
constraint gradients, and the hub controller's stiffness and damping), inverted once per refresh
(block by block where the caller names independent blocks; where only the bodies are independent and the
constraints couple them, by the Schur complement of the constraints), and the fast part ``G_f^T H G_f`` of
the clearance joints (contact and friction, r = 3 per joint: eccentricity and slip coordinate) and
the hinge torques (springs, latch stops and hooks, cable loop; 1 per hinge), re-evaluated at every
iteration (contact onsets and latch or cable switches inside a step need it) and applied by the
Woodbury identity with an r x r solve and one right-hand side (r = 8 for the seed). So a step costs
a few matrix-vector products, force evaluations and one small solve per iteration, and no
n x n factorization.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._dense import inv, solve_unpivoted


class AlphaState(eqx.Module):
    """q, v, a (acceleration), abar (algorithmic acceleration), lam (multipliers), eta: the Newton contraction
    factor theta / (1 - theta) last measured (the ``"contraction"`` stopping rule's estimate for a step's first
    iteration; 1 before any measurement); a_start, lam_start: where the next step's Newton iteration starts with the
    ``"extrapolated"`` start (a and lam extrapolated linearly from this step and the one before); None with the
    ``"previous"`` start, which starts from a and lam themselves."""

    q: Float[Array, " n"]
    v: Float[Array, " n"]
    a: Float[Array, " n"]
    abar: Float[Array, " n"]
    lam: Float[Array, " m"]
    eta: Float[Array, ""]
    a_start: Float[Array, " n"] | None = None
    lam_start: Float[Array, " m"] | None = None


Blocks = tuple[tuple[int, int, int], ...]
"""Independent blocks of J_s: ``(coordinates, constraints, count)`` per group of ``count`` identical blocks, taking
the coordinates and the constraints in order (a single ``((n, m, 1),)`` is the dense matrix)."""


def _block_indices(blocks: Blocks, n: int) -> list[np.ndarray]:
    """Per group, the KKT rows of each of its blocks, ``(count, coordinates + constraints)``."""
    out, c, m = [], 0, 0
    for nb, mb, count in blocks:
        out.append(np.stack([np.r_[c + j * nb:c + (j + 1) * nb, n + m + j * mb:n + m + (j + 1) * mb]
                             for j in range(count)]))
        c, m = c + count * nb, m + count * mb
    return out


def _apply_blocks(inverse: tuple[Array, ...], blocks: Blocks, b: Float[Array, " nm"]) -> Float[Array, " nm"]:
    """``J_s^{-1} b`` block by block: each group's slices of the coordinates and constraints, reshaped to
    ``(count, size)``, times its stacked inverses ``inverse``."""
    if len(blocks) == 1 and blocks[0][2] == 1:  # dense
        return inverse[0][0] @ b
    n = sum(nb * count for nb, _, count in blocks)
    coords, cons, c, m = [], [], 0, 0
    for (nb, mb, count), inv_g in zip(blocks, inverse, strict=True):
        part = jnp.concatenate([b[c:c + count * nb].reshape(count, nb),
                                b[n + m:n + m + count * mb].reshape(count, mb)], axis=1)
        x = jnp.einsum("kij,kj->ki", inv_g, part)
        coords.append(x[:, :nb].reshape(-1))
        cons.append(x[:, nb:].reshape(-1))
        c, m = c + count * nb, m + count * mb
    return jnp.concatenate(coords + cons)


CoordinateBlocks = tuple[tuple[int, int], ...]
"""Independent blocks of the bodies' part S of J_s (mass, internal and slow interface terms), ``(coordinates,
count)`` per group of ``count`` identical sizes, taking the coordinates in order; the constraints may couple them."""


def _schur_inverse(s: Float[Array, "n n"], gq: Float[Array, "m n"],
                   coordinate_blocks: CoordinateBlocks) -> Float[Array, "nm nm"]:
    """``[[S, G^T], [G, 0]]^{-1}`` for block-diagonal S: with ``R = S^{-1} G^T``, ``L = G S^{-1}`` and
    ``X = (G S^{-1} G^T)^{-1}`` it is ``[[S^{-1} - R X L, R X], [X L, -X]]`` (the block factorization of a
    saddle-point matrix; Benzi, Golub & Liesen 2005, Acta Numerica, sec. 3). S^{-1} costs one small inverse per
    body and the m x m Schur complement is eliminated without pivoting (its symmetric part is positive definite
    where S's is: the mass dominates the stiffness and damping terms, scaled by 1 / beta' ~ h^2), so the refresh
    avoids the (n + m)^3 factorization of the whole matrix."""
    inverses, c = [], 0
    for nb, count in coordinate_blocks:
        for _ in range(count):
            inverses.append(inv(s[c:c + nb, c:c + nb]))
            c += nb
    s_inv = jax.scipy.linalg.block_diag(*inverses)
    r, l_ = s_inv @ gq.T, gq @ s_inv
    x = solve_unpivoted(gq @ r, jnp.eye(gq.shape[0]))
    rx = r @ x
    return jnp.block([[s_inv - rx @ l_, rx], [x @ l_, -x]])


class IterationMatrix(eqx.Module):
    """The refreshed part of the iteration matrix: J_s^{-1} block by block (one stacked array per group of
    :data:`Blocks`), and for the fast interface coordinates G_f = ds_f/dq, Y = J_s^{-1} U, W = U^T Y with
    U = [G_f^T; 0]."""

    inverse: tuple[Float[Array, "count s s"], ...]
    y: Float[Array, "nm r"]
    w: Float[Array, "r r"]
    g: Float[Array, "r n"]
    blocks: Blocks = eqx.field(static=True)

    def apply_inverse(self, b: Float[Array, " nm"]) -> Float[Array, " nm"]:
        """``J_s^{-1} b`` (:func:`_apply_blocks`)."""
        return _apply_blocks(self.inverse, self.blocks, b)

    def solve(self, b: Float[Array, " nm"], hmat: Float[Array, "r r"] | None = None) -> Float[Array, " nm"]:
        """``J^{-1} b`` for ``J = J_s + U H U^T`` by the Woodbury identity: ``x0 - Y H u`` with
        ``x0 = J_s^{-1} b`` and ``(I + W H) u = G_f x0`` (an r x r solve, one right-hand side)."""
        x = self.apply_inverse(b)
        if hmat is None:
            return x
        r, n = self.g.shape
        u = solve_unpivoted(jnp.eye(r) + self.w @ hmat, (self.g @ x[:n])[:, None])[:, 0]
        return x - self.y @ (hmat @ u)


class StepProblem(eqx.Module):
    """Callables of one configuration at fixed parameters (closed over by the caller).

    The generalized force is ``Q = internal_force(q, v) + ds/dq^T interface_force(s, s_dot)``
    with ``s = interface(q)``. The first ``fast`` interface coordinates (clearance joints, hinge
    angles) have their block of the iteration matrix re-evaluated at every Newton iteration; the
    rest (the hub controller) is folded into the refreshed part.
    constraints(q) -> Phi; internal_jacobians(q, v) -> (K, C) of the internal force; mass_product(a) -> M a
    (default ``mass @ a``; a caller that knows M's block structure passes a cheaper product); blocks: the
    independent blocks of J_s (:data:`Blocks`; default one dense block), which the caller guarantees: no mass,
    internal, slow-interface or constraint term couples two blocks; coordinate_blocks: where ``blocks`` is None,
    independent blocks of the bodies' part only (:data:`CoordinateBlocks`; the constraints may couple them), inverted
    by :func:`_schur_inverse` (default: the dense inverse);
    interface_jacobians(s, s_dot) -> (f, df/ds, df/ds_dot); fast_jacobians(s, s_dot) -> the same
    with the Jacobians of the first ``fast`` coordinates only; mass: M.
    """

    mass: Float[Array, "n n"]
    internal_force: Callable
    constraints: Callable
    interface: Callable
    interface_force: Callable
    interface_jacobians: Callable
    fast_jacobians: Callable
    fast: int = eqx.field(static=True)
    internal_jacobians: Callable
    mass_product: Callable | None = None
    blocks: Blocks | None = eqx.field(static=True, default=None)
    coordinate_blocks: CoordinateBlocks | None = eqx.field(static=True, default=None)

    def mass_times(self, a):
        """M a."""
        return self.mass @ a if self.mass_product is None else self.mass_product(a)


#: Smallest contraction factor eta the ``"contraction"`` rule assumes for a step's first iteration (its estimate
#: comes from the previous steps' iterations): a first correction is accepted only up to ``tol / ETA_FLOOR``.
ETA_FLOOR = 1.0e-2


class GeneralizedAlpha(eqx.Module):
    """Fixed-step generalized-alpha with modified Newton iterations.

    Every step takes ``iterations`` Newton iterations, then continues (up to ``max_iterations`` in
    all) only while the error left exceeds ``tol``: with ``stop="correction"`` (the default) the last
    correction itself; with ``stop="contraction"`` the estimate ``eta |dq_k|`` of the distance to the solution,
    ``eta = theta / (1 - theta)`` with the contraction rate ``theta = |dq_k| / |dq_(k-1)|`` of linear convergence,
    for a step's first iteration the last measured eta, at least :data:`ETA_FLOOR` (Hairer & Wanner, Solving
    ODEs II, sec. IV.8, the stopping rule of implicit Runge-Kutta codes such as RADAU5).
    Newton starts from ``a_{n+1} = a_n`` (``start="previous"``, this class's default) or from the linear
    extrapolation ``2 a_n - a_(n-1)`` (``"extrapolated"``, and likewise lam), closer wherever the acceleration
    varies smoothly; either start is so close at small steps that one iteration usually meets a tight ``tol``;
    under ``vmap`` extra iterations run for the whole batch while any member needs them (converged members are
    held). With ``max_iterations == iterations`` the loop is a ``lax.scan``, so reverse-mode gradients through a
    step exist (a ``while_loop`` supports forward mode only).
    """

    h: float = eqx.field(static=True)
    rho_inf: float = eqx.field(static=True, default=0.8)
    iterations: int = eqx.field(static=True, default=3)
    max_iterations: int = eqx.field(static=True, default=8)
    tol: float = eqx.field(static=True, default=1e-6)
    stop: str = eqx.field(static=True, default="correction")
    start: str = eqx.field(static=True, default="previous")

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        r = self.rho_inf
        am = (2 * r - 1) / (r + 1)
        af = r / (r + 1)
        gamma = 0.5 + af - am
        beta = 0.25 * (gamma + 0.5) ** 2
        return am, af, gamma, beta

    @property
    def beta_prime(self) -> float:
        am, af, _, beta = self.coefficients
        return (1 - am) / (self.h**2 * beta * (1 - af))

    @property
    def gamma_prime(self) -> float:
        _, _, gamma, beta = self.coefficients
        return gamma / (self.h * beta)

    @staticmethod
    def force(problem: StepProblem, q, v):
        """Q(q, v) = internal force + ds/dq^T f(s, s_dot)."""
        s, s_dot = jax.jvp(problem.interface, (q,), (v,))
        _, vjp = jax.vjp(problem.interface, q)
        return problem.internal_force(q, v) + vjp(problem.interface_force(s, s_dot))[0]

    def init(self, problem: StepProblem, q, v) -> AlphaState:
        """Consistent initial acceleration and multipliers from the KKT system at rest or in motion."""
        n = q.shape[0]
        gq = jax.jacrev(problem.constraints)(q)
        m = gq.shape[0]
        hess_vv = jax.jvp(lambda x: jax.jvp(problem.constraints, (x,), (v,))[1], (q,), (v,))[1]
        kkt = jnp.block([[problem.mass, gq.T], [gq, jnp.zeros((m, m))]])
        sol = inv(kkt) @ jnp.concatenate([self.force(problem, q, v), -hess_vv])
        a = sol[:n]
        lam = sol[n:]
        start = (a, lam) if self.start == "extrapolated" else (None, None)
        return AlphaState(q=q, v=v, a=a, abar=a, lam=lam, eta=jnp.ones((), a.dtype), a_start=start[0],
                          lam_start=start[1])

    def iteration_matrix(self, problem: StepProblem, state: AlphaState) -> IterationMatrix:
        """Invert the slowly varying part of the iteration matrix at ``state``."""
        bp, gp = self.beta_prime, self.gamma_prime
        k, c = problem.internal_jacobians(state.q, state.v)
        s = problem.mass + (gp * c + k) / bp
        g = jax.jacrev(problem.interface)(state.q)
        nf = problem.fast
        s_, sd_ = jax.jvp(problem.interface, (state.q,), (state.v,))
        _, fs, fsd = problem.interface_jacobians(s_, sd_)
        h_slow = -(gp * fsd[nf:, nf:] + fs[nf:, nf:]) / bp
        s = s + g[nf:].T @ h_slow @ g[nf:]
        gq = jax.jacrev(problem.constraints)(state.q)
        m = gq.shape[0]
        blocks = problem.blocks or ((state.q.shape[0], m, 1),)
        if problem.blocks is None and problem.coordinate_blocks is not None:
            inverse = (_schur_inverse(s, gq, problem.coordinate_blocks)[None],)
        else:  # one LAPACK inverse per block (a batched LU on several host devices can deadlock XLA's CPU runtime)
            js = jnp.block([[s, gq.T], [gq, jnp.zeros((m, m))]])
            inverse = tuple(jnp.stack([inv(js if len(rows) == js.shape[0] else js[np.ix_(rows, rows)])
                                       for rows in idx]) for idx in _block_indices(blocks, state.q.shape[0]))
        g_fast = g[:nf]
        u = jnp.concatenate([g_fast.T, jnp.zeros((m, nf))])
        y = jax.vmap(lambda col: _apply_blocks(inverse, blocks, col), in_axes=1, out_axes=1)(u)
        return IterationMatrix(inverse=inverse, y=y, w=u.T @ y, g=g_fast, blocks=blocks)

    def step(self, problem: StepProblem, state: AlphaState, matrix: IterationMatrix, active=True):
        """One step. Returns (new state, max |last Newton correction of q|, Newton iterations taken).

        ``active = False`` (e.g. a run already failed and frozen) takes only the fixed iterations, so under
        ``vmap`` a frozen member does not hold the whole batch in the adaptive tail."""
        am, af, gamma, beta = self.coefficients
        h, bp, gp = self.h, self.beta_prime, self.gamma_prime
        n = state.q.shape[0]
        nf = problem.fast
        q_pred = state.q + h * state.v + h * h * (0.5 - beta) * state.abar
        v_pred = state.v + h * (1 - gamma) * state.abar
        abar_base = (af * state.a - am * state.abar) / (1 - am)
        c_ab = (1 - af) / (1 - am)

        def kinematics(a):
            abar = abar_base + c_ab * a
            return q_pred + h * h * beta * abar, v_pred + h * gamma * abar

        def newton(carry, _):
            a, lam, dq_prev, eta = carry
            q, v = kinematics(a)
            # Mechanism block at the current iterate: H = -(f_s + gamma' f_sdot) / beta'.
            s, s_dot = jax.jvp(problem.interface, (q,), (v,))
            _, s_vjp = jax.vjp(problem.interface, q)
            f, fs, fsd = problem.fast_jacobians(s, s_dot)
            force = problem.internal_force(q, v) + s_vjp(f)[0]
            phi, phi_vjp = jax.vjp(problem.constraints, q)
            res = problem.mass_times(a) + phi_vjp(lam)[0] - force
            rhs = -jnp.concatenate([res, bp * phi])
            x = matrix.solve(rhs, -(gp * fsd + fs) / bp if nf else None)
            dq = jnp.max(jnp.abs(x[:n])) / bp
            # A correction that did not shrink marks a 2-cycle across a friction stick-slip corner:
            # take half of it (Newton is otherwise undamped).
            x = jnp.where(dq > 0.9 * dq_prev, 0.5, 1.0) * x
            if self.stop == "contraction":  # theta / (1 - theta) from this and the last correction (first: kept)
                theta = dq / dq_prev
                eta = jnp.where(jnp.isinf(dq_prev), eta, jnp.where(theta < 1.0, theta / (1.0 - theta), jnp.inf))
            return (a + x[:n], lam + x[n:], dq, eta), None

        def more(c):
            k, inner = c
            return k + 1, newton(inner, None)[0]

        def needed(c):
            k, (_, _, dq, eta) = c
            left = eta * dq if self.stop == "contraction" else dq
            return (k < self.iterations) | (active & (k < self.max_iterations) & (left > self.tol))

        # Batched like the state and, under forward-mode AD, with a tangent like it (inf + 0 a is inf), and so is the
        # iteration count: the loop's batching and nonzero-tangent fixpoints then converge in one pass.
        inf = jnp.full_like(state.a[0], jnp.inf) + 0.0 * state.a[0]
        a0, lam0 = (state.a_start, state.lam_start) if self.start == "extrapolated" else (state.a, state.lam)
        start = (a0, lam0, inf, jnp.maximum(state.eta, ETA_FLOOR))
        if self.max_iterations > self.iterations:
            count = jnp.where(inf > 0, 0, 0)  # batched like inf too (zeros_like would not be)
            taken, carry = jax.lax.while_loop(needed, more, (count, start))
        else:  # a fixed count: a scan, which reverse-mode autodiff can differentiate
            carry, _ = jax.lax.scan(newton, start, None, length=self.iterations)
            taken = jnp.asarray(self.iterations)
        a, lam, dq, eta = carry
        abar = abar_base + c_ab * a
        q, v = kinematics(a)
        if self.start == "extrapolated":  # a and lam linear in time through this step and the last
            a_start, lam_start = 2.0 * a - state.a, 2.0 * lam - state.lam
        else:
            a_start, lam_start = None, None
        return AlphaState(q=q, v=v, a=a, abar=abar, lam=lam, eta=eta, a_start=a_start, lam_start=lam_start), dq, taken
