"""NSGA-II (Deb et al., 2002) as an evosax strategy, and a jit-compiled driver :func:`nsga2_minimize`.

The strategy follows evosax's own layout (``State``/``Params`` dataclasses, ``_default_params``,
``_init``/``_ask``/``_tell`` behind the jitted public ``init``/``ask``/``tell``) and subclasses evosax's
:class:`~evosax.algorithms.population_based.base.PopulationBasedAlgorithm`. Every operator is vectorized
with static shapes, so a whole run is one ``lax.scan`` under ``jax.jit``:

- fast non-dominated sort (:func:`non_dominated_rank`): an (N, N) domination matrix and front peeling in a
  bounded ``lax.while_loop`` (Deb et al., 2002, Sec. III-A);
- crowding distance (:func:`crowding_distance`), computed within every front at once (Sec. III-B);
- binary tournament selection by rank, then crowding distance (the crowded-comparison operator, Sec. III-B);
- simulated binary crossover (:func:`sbx_crossover`, Deb & Agrawal, 1995) and polynomial mutation
  (:func:`polynomial_mutation`), both in Deb's bounded form as in the NSGA-II reference code;
- elitist (mu + lambda) environmental selection by rank and crowding distance (Sec. III-C);
- constraint domination (:func:`constraint_domination_matrix`, Deb, 2000; Deb et al., 2002, Sec. VI):
  a feasible solution dominates an infeasible one, of two infeasible ones the one with the smaller total
  violation ``sum(max(0, g))`` dominates, and of two feasible ones Pareto dominance decides.

All objectives are minimized; constraints follow pymoo's convention (feasible where every ``g <= 0``).

References:
    [1] K. Deb, A. Pratap, S. Agarwal, T. Meyarivan, "A fast and elitist multiobjective genetic algorithm:
        NSGA-II", IEEE Trans. Evol. Comput. 6(2), 182-197, 2002. https://doi.org/10.1109/4235.996017
    [2] K. Deb, R. B. Agrawal, "Simulated binary crossover for continuous search space", Complex Systems
        9(2), 115-148, 1995.
    [3] K. Deb, "An efficient constraint handling method for genetic algorithms", Comput. Methods Appl.
        Mech. Eng. 186(2-4), 311-338, 2000. https://doi.org/10.1016/S0045-7825(99)00389-8
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from evosax.algorithms.population_based.base import Params as BaseParams
from evosax.algorithms.population_based.base import PopulationBasedAlgorithm
from evosax.algorithms.population_based.base import State as BaseState
from evosax.types import Fitness, Metrics, Population, Solution
from flax import struct
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .bounds import flat_bound

__all__ = [
    "NSGA2",
    "NSGA2Params",
    "NSGA2Result",
    "NSGA2State",
    "constraint_domination_matrix",
    "constraint_violation",
    "crowding_distance",
    "non_dominated_rank",
    "nsga2_metrics_fn",
    "nsga2_minimize",
    "polynomial_mutation",
    "sbx_crossover",
    "tournament_selection",
]


# ---------------------------------------------------------------------------------------------------------
# Ranking: constraint domination, fast non-dominated sort, crowding distance
# ---------------------------------------------------------------------------------------------------------


def constraint_violation(constraints: Float[ArrayLike, "n k"] | None, n: int | None = None) -> Float[Array, " n"]:
    """Total constraint violation ``sum(max(0, g))`` per row (Deb, 2000); zeros when ``constraints`` is None.

    Args:
        constraints: (n, k) constraint values, feasible where all are ``<= 0`` (pymoo's convention), or None.
        n: number of rows, needed only when ``constraints`` is None.

    Returns:
        (n,) total violation, 0 for feasible rows; NaN constraint values count as an infinite violation.
    """
    if constraints is None:
        if n is None:
            raise ValueError("n is required when constraints is None")
        return jnp.zeros((n,))
    g = jnp.asarray(constraints)
    g = g.reshape(g.shape[0], -1)
    g = jnp.where(jnp.isnan(g), jnp.inf, g)
    return jnp.sum(jnp.maximum(g, 0.0), axis=1)


def constraint_domination_matrix(
    objectives: Float[ArrayLike, "n m"], violation: Float[ArrayLike, " n"] | None = None
) -> Bool[Array, "n n"]:
    """Deb's constraint-domination relation, ``D[i, j]`` = "solution i constraint-dominates solution j".

    Deb (2000); Deb et al. (2002), Sec. VI-A: i dominates j if (a) i is feasible and j is not, (b) both are
    infeasible and i has the smaller total violation, or (c) both are feasible and i Pareto-dominates j
    (no worse in every objective, strictly better in at least one; all objectives minimized).

    Args:
        objectives: (n, m) objective values.
        violation: (n,) total constraint violation (``<= 0`` means feasible); None: all feasible.

    Returns:
        (n, n) boolean domination matrix (a strict partial order: irreflexive and acyclic).
    """
    f = jnp.asarray(objectives)
    leq = jnp.all(f[:, None, :] <= f[None, :, :], axis=-1)
    lt = jnp.any(f[:, None, :] < f[None, :, :], axis=-1)
    pareto = leq & lt
    if violation is None:
        return pareto
    cv = jnp.asarray(violation)
    feas = cv <= 0.0
    fi, fj = feas[:, None], feas[None, :]
    return (fi & ~fj) | (~fi & ~fj & (cv[:, None] < cv[None, :])) | (fi & fj & pareto)


def non_dominated_rank(
    objectives: Float[ArrayLike, "n m"], violation: Float[ArrayLike, " n"] | None = None
) -> Int[Array, " n"]:
    """Fast non-dominated sort (Deb et al., 2002, Sec. III-A), vectorized and jittable with static shapes.

    Builds the (n, n) constraint-domination matrix once, then peels the fronts in a ``lax.while_loop``
    (at most n iterations): the current front is every unranked solution no unranked solution dominates;
    the domination counts of the rest are then reduced by a matrix-vector product.

    Args:
        objectives: (n, m) objective values, minimized.
        violation: (n,) total constraint violation, or None (unconstrained).

    Returns:
        (n,) int32 front index: 0 for the non-dominated set, 1 for the next front, and so on.
    """
    dom = constraint_domination_matrix(objectives, violation)
    n = dom.shape[0]
    dom_i = dom.astype(jnp.int32)

    def cond(carry: tuple) -> Array:
        k, _, _, remaining = carry
        return (k < n) & jnp.any(remaining)

    def body(carry: tuple) -> tuple:
        k, rank, count, remaining = carry
        front = remaining & (count == 0)
        rank = jnp.where(front, k, rank)
        count = count - front.astype(jnp.int32) @ dom_i
        return k + 1, rank, count, remaining & ~front

    init = (jnp.int32(0), jnp.full((n,), n - 1, jnp.int32), jnp.sum(dom_i, axis=0), jnp.ones((n,), bool))
    _, rank, _, _ = lax.while_loop(cond, body, init)
    return rank


def crowding_distance(objectives: Float[ArrayLike, "n m"], rank: Int[ArrayLike, " n"]) -> Float[Array, " n"]:
    """Crowding distance within each front (Deb et al., 2002, Sec. III-B), all fronts at once.

    For every objective the points are sorted by (front, objective value); a point's contribution is the
    gap between its two neighbours in its own front divided by that front's objective range. The two
    boundary points of a front in any objective get an infinite distance (so fronts of one or two points are
    all infinite). An objective whose range within a front is zero contributes nothing to interior points.

    Args:
        objectives: (n, m) objective values.
        rank: (n,) front index of every point (from :func:`non_dominated_rank`), in ``[0, n)``.

    Returns:
        (n,) crowding distance (sum over objectives, not averaged; larger means less crowded).
    """
    f = jnp.asarray(objectives)
    rank = jnp.asarray(rank)
    n = f.shape[0]

    def one_objective(fm: Array) -> Array:
        order = jnp.lexsort((fm, rank))
        r_s, f_s = rank[order], fm[order]
        new = r_s[1:] != r_s[:-1]
        first = jnp.concatenate([jnp.ones((1,), bool), new])
        last = jnp.concatenate([new, jnp.ones((1,), bool)])
        span = (jax.ops.segment_max(fm, rank, n) - jax.ops.segment_min(fm, rank, n))[r_s]
        prev = jnp.concatenate([f_s[:1], f_s[:-1]])
        nxt = jnp.concatenate([f_s[1:], f_s[-1:]])
        gap = jnp.where(span > 0, (nxt - prev) / jnp.where(span > 0, span, 1.0), 0.0)
        gap = jnp.where(jnp.isnan(gap), 0.0, gap)
        d = jnp.where(first | last, jnp.inf, gap)
        return jnp.zeros((n,)).at[order].set(d)

    return jnp.sum(jax.vmap(one_objective, in_axes=1, out_axes=1)(f), axis=1)


# ---------------------------------------------------------------------------------------------------------
# Variation: tournament selection, SBX, polynomial mutation
# ---------------------------------------------------------------------------------------------------------


def tournament_selection(
    key: jax.Array, rank: Int[ArrayLike, " n"], crowding: Float[ArrayLike, " n"], num_selected: int
) -> Int[Array, " num_selected"]:
    """Binary tournament with the crowded-comparison operator (Deb et al., 2002, Sec. III-B).

    Contestants are drawn as consecutive pairs from concatenated random permutations of the population
    (every individual takes part in the same number of tournaments, up to one). The lower rank wins; at
    equal rank the larger crowding distance wins; remaining ties are broken at random. With ranks from
    :func:`non_dominated_rank` this is also Deb's (2000) constrained tournament: feasible beats infeasible
    and, among infeasible, the smaller violation wins.

    Args:
        key: PRNG key.
        rank: (n,) front index.
        crowding: (n,) crowding distance.
        num_selected: number of winners (static).

    Returns:
        (num_selected,) indices of the selected parents.
    """
    rank = jnp.asarray(rank)
    crowding = jnp.asarray(crowding)
    n = rank.shape[0]
    num_perm = -(-2 * num_selected // n)
    key_perm, key_tie = jax.random.split(key)
    perms = jax.vmap(lambda k: jax.random.permutation(k, n))(jax.random.split(key_perm, num_perm))
    pairs = perms.reshape(-1)[: 2 * num_selected].reshape(num_selected, 2)
    a, b = pairs[:, 0], pairs[:, 1]
    coin = jax.random.bernoulli(key_tie, 0.5, (num_selected,))
    ra, rb, ca, cb = rank[a], rank[b], crowding[a], crowding[b]
    a_wins = (ra < rb) | ((ra == rb) & ((ca > cb) | ((ca == cb) & coin)))
    return jnp.where(a_wins, a, b)


def sbx_crossover(
    key: jax.Array,
    parent_1: Float[ArrayLike, " d"],
    parent_2: Float[ArrayLike, " d"],
    lower: Float[ArrayLike, " d"],
    upper: Float[ArrayLike, " d"],
    eta: float | Array = 10.0,
    prob: float | Array = 0.9,
    var_prob: float | Array = 0.5,
    eps: float = 1.0e-14,
) -> tuple[Float[Array, " d"], Float[Array, " d"]]:
    """Bounded simulated binary crossover (SBX; Deb & Agrawal, 1995), as in Deb's NSGA-II reference code.

    With probability ``prob`` the pair is recombined; then every variable, with probability ``var_prob``
    and where the parents differ by more than ``eps``, gets two children ``c1,2 = (y1 + y2 -/+ betaq
    (y2 - y1)) / 2`` (``y1 <= y2`` the parents' values), where the spread factor ``betaq`` is drawn from the
    polynomial distribution of index ``eta`` truncated so that both children stay within
    ``[lower, upper]`` (Deb's bounded version: ``beta = 1 + 2 (y1 - lower) / (y2 - y1)`` resp.
    ``1 + 2 (upper - y2) / (y2 - y1)``, ``alpha = 2 - beta^-(eta + 1)``). The two children are swapped
    between the offspring with probability 1/2 per variable. Other variables are copied.

    Args:
        key: PRNG key.
        parent_1, parent_2: (d,) parents within the bounds.
        lower, upper: (d,) finite bounds.
        eta: distribution index (larger: children closer to the parents).
        prob: probability that the pair is recombined at all.
        var_prob: per-variable probability of recombination.
        eps: parents closer than this in a variable are not recombined there.

    Returns:
        The two (d,) children, within ``[lower, upper]``.
    """
    p1, p2 = jnp.asarray(parent_1), jnp.asarray(parent_2)
    lower = jnp.broadcast_to(jnp.asarray(lower, p1.dtype), p1.shape)
    upper = jnp.broadcast_to(jnp.asarray(upper, p1.dtype), p1.shape)
    k_pair, k_var, k_u, k_swap = jax.random.split(key, 4)
    shape = p1.shape
    do_pair = jax.random.uniform(k_pair) <= prob
    do_var = jax.random.uniform(k_var, shape) <= var_prob
    mask = do_pair & do_var & (jnp.abs(p1 - p2) > eps) & (upper > lower)

    y1, y2 = jnp.minimum(p1, p2), jnp.maximum(p1, p2)
    delta = jnp.where(mask, y2 - y1, 1.0)
    u = jax.random.uniform(k_u, shape)
    expo = 1.0 / (eta + 1.0)

    def betaq(beta: Array) -> Array:
        alpha = 2.0 - beta ** (-(eta + 1.0))
        return jnp.where(u <= 1.0 / alpha, (u * alpha) ** expo, (1.0 / (2.0 - u * alpha)) ** expo)

    c1 = 0.5 * ((y1 + y2) - betaq(1.0 + 2.0 * (y1 - lower) / delta) * delta)
    c2 = 0.5 * ((y1 + y2) + betaq(1.0 + 2.0 * (upper - y2) / delta) * delta)
    c1 = jnp.clip(c1, lower, upper)
    c2 = jnp.clip(c2, lower, upper)
    swap = jax.random.bernoulli(k_swap, 0.5, shape)
    child_1 = jnp.where(mask, jnp.where(swap, c2, c1), p1)
    child_2 = jnp.where(mask, jnp.where(swap, c1, c2), p2)
    return child_1, child_2


def polynomial_mutation(
    key: jax.Array,
    x: Float[ArrayLike, " d"],
    lower: Float[ArrayLike, " d"],
    upper: Float[ArrayLike, " d"],
    eta: float | Array = 20.0,
    prob: float | Array = 0.1,
) -> Float[Array, " d"]:
    """Bounded polynomial mutation (Deb's revised form, as in the NSGA-II reference code and pymoo).

    Each variable mutates with probability ``prob``: with ``delta1 = (x - lower) / (upper - lower)``,
    ``delta2 = (upper - x) / (upper - lower)`` and ``u ~ U[0, 1)``, the normalized step is
    ``(2u + (1 - 2u)(1 - delta1)^(eta+1))^(1/(eta+1)) - 1`` for ``u <= 1/2`` and
    ``1 - (2(1 - u) + 2(u - 1/2)(1 - delta2)^(eta+1))^(1/(eta+1))`` otherwise, which keeps the result within
    the bounds (a final clip only guards against rounding).

    Args:
        key: PRNG key.
        x: (d,) design within the bounds.
        lower, upper: (d,) finite bounds.
        eta: distribution index (larger: smaller steps).
        prob: per-variable mutation probability (NSGA-II's default is 1/d).

    Returns:
        The (d,) mutated design.
    """
    x = jnp.asarray(x)
    lower = jnp.broadcast_to(jnp.asarray(lower, x.dtype), x.shape)
    upper = jnp.broadcast_to(jnp.asarray(upper, x.dtype), x.shape)
    k_mask, k_u = jax.random.split(key)
    mask = (jax.random.uniform(k_mask, x.shape) <= prob) & (upper > lower)
    span = jnp.where(upper > lower, upper - lower, 1.0)
    delta1 = jnp.clip((x - lower) / span, 0.0, 1.0)
    delta2 = jnp.clip((upper - x) / span, 0.0, 1.0)
    u = jax.random.uniform(k_u, x.shape)
    expo = 1.0 / (eta + 1.0)
    step_lo = (2.0 * u + (1.0 - 2.0 * u) * (1.0 - delta1) ** (eta + 1.0)) ** expo - 1.0
    step_hi = 1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - delta2) ** (eta + 1.0)) ** expo
    y = jnp.clip(x + jnp.where(u <= 0.5, step_lo, step_hi) * span, lower, upper)
    return jnp.where(mask, y, x)


# ---------------------------------------------------------------------------------------------------------
# evosax strategy
# ---------------------------------------------------------------------------------------------------------


@struct.dataclass
class State(BaseState):
    """NSGA-II state: the current parent population with its ranking.

    ``fitness`` is the (N, M) objective array (NaN objectives replaced by ``inf``), ``violation`` the (N,)
    total constraint violation, ``rank``/``crowding`` come from the environmental selection that produced
    the population, and ``front`` marks the current non-dominated feasible set. The base fields
    ``best_solution`` (N, D) and ``best_fitness`` (N, M) hold that set, NaN-padded where ``front`` is
    False (evosax's scalar argmin bookkeeping does not apply to several objectives).
    """

    population: Population
    fitness: Fitness
    violation: jax.Array
    rank: jax.Array
    crowding: jax.Array
    front: jax.Array


@struct.dataclass
class Params(BaseParams):
    """NSGA-II parameters (defaults: Deb et al., 2002; mutation probability 1/d).

    ``lower``/``upper`` are the (D,) box bounds of the flattened solution; ``crossover_var_prob`` is the
    per-variable SBX probability of Deb's reference code (pymoo's ``prob_var``).
    """

    crossover_prob: float
    eta_c: float
    eta_m: float
    mutation_prob: float
    crossover_var_prob: float
    lower: jax.Array
    upper: jax.Array


NSGA2State = State
NSGA2Params = Params


def nsga2_metrics_fn(
    key: jax.Array,
    population: Population,
    fitness: Fitness,
    state: State,
    params: Params,
) -> Metrics:
    """Metrics of one NSGA-II generation (evaluated on the state after selection)."""
    feasible = state.violation <= 0.0
    ideal = jnp.min(jnp.where(feasible[:, None], state.fitness, jnp.inf), axis=0)
    return {
        "generation_counter": state.generation_counter,
        "num_front": jnp.sum(state.front),
        "num_feasible": jnp.sum(feasible),
        "min_violation": jnp.min(state.violation),
        "ideal_point": ideal,
    }


def _sanitize(fitness: Fitness, violation: jax.Array) -> tuple[jax.Array, jax.Array]:
    """NaN objectives become ``inf`` and make the design infinitely infeasible (a failed evaluation)."""
    fitness = jnp.asarray(fitness)
    fitness = fitness.reshape(fitness.shape[0], -1)
    bad = jnp.any(jnp.isnan(fitness), axis=1)
    return jnp.where(jnp.isnan(fitness), jnp.inf, fitness), jnp.where(bad, jnp.inf, violation)


class NSGA2(PopulationBasedAlgorithm):
    """Non-dominated Sorting Genetic Algorithm II (NSGA-II; Deb et al., 2002) with Deb's (2000) constraints.

    Usage, in evosax's ask/tell style (``fitness`` is (N, M), all minimized; optional ``constraints`` (N, k),
    feasible where all ``<= 0``)::

        strategy = NSGA2(population_size=60, solution=jnp.zeros(d), lower=lo, upper=hi)
        params = strategy.default_params
        x0 = strategy.initial_population(key_0, params)
        state = strategy.init(key_1, x0, f(x0), params, constraints=g(x0))
        for k in keys:
            x, state = strategy.ask(k, state, params)
            state, metrics = strategy.tell(k, x, f(x), state, params, constraints=g(x))
        x_front, f_front = strategy.get_pareto_front(state)

    ``ask`` returns ``population_size`` offspring (binary tournament, SBX, polynomial mutation); ``tell``
    merges them with the parents and keeps the best ``population_size`` by rank and crowding distance
    (elitist mu + lambda selection). Fitness shaping does not apply to several objectives and is not used.
    """

    def __init__(
        self,
        population_size: int,
        solution: Solution,
        lower: Any = 0.0,
        upper: Any = 1.0,
        metrics_fn: Callable = nsga2_metrics_fn,
    ):
        """Initialize NSGA-II.

        Args:
            population_size: N, parents and offspring per generation.
            solution: a template solution (array or pytree); it is flattened to D variables.
            lower, upper: finite box bounds: scalars, (D,) arrays or pytrees like ``solution``; they seed
                ``default_params`` (``params.replace(lower=..., upper=...)`` overrides them).
            metrics_fn: ``(key, population, fitness, state, params) -> dict`` reported by ``tell``.
        """
        super().__init__(population_size, solution, metrics_fn=metrics_fn)
        self._lower = jnp.asarray(flat_bound(lower, self.num_dims, self.solution_flat.dtype))
        self._upper = jnp.asarray(flat_bound(upper, self.num_dims, self.solution_flat.dtype))

    @property
    def _default_params(self) -> Params:
        return Params(
            crossover_prob=0.9,
            eta_c=10.0,
            eta_m=20.0,
            mutation_prob=1.0 / self.num_dims,
            crossover_var_prob=0.5,
            lower=self._lower,
            upper=self._upper,
        )

    def initial_population(self, key: jax.Array, params: Params) -> Population:
        """Uniform random (unravelled) population within ``[params.lower, params.upper]``."""
        u = jax.random.uniform(key, (self.population_size, self.num_dims))
        x = params.lower + u * (params.upper - params.lower)
        return jax.vmap(self._unravel_solution)(x)

    def _init(self, key: jax.Array, params: Params) -> State:
        n, d = self.population_size, self.num_dims
        return State(
            population=jnp.full((n, d), jnp.nan),
            fitness=jnp.full((n, 1), jnp.inf),
            violation=jnp.full((n,), jnp.inf),
            rank=jnp.zeros((n,), jnp.int32),
            crowding=jnp.zeros((n,)),
            front=jnp.zeros((n,), bool),
            best_solution=jnp.full((n, d), jnp.nan),
            best_fitness=jnp.full((n, 1), jnp.nan),
            generation_counter=0,
        )

    @staticmethod
    def _with_front(state: State) -> State:
        front = (state.rank == 0) & (state.violation <= 0.0)
        return state.replace(
            front=front,
            best_solution=jnp.where(front[:, None], state.population, jnp.nan),
            best_fitness=jnp.where(front[:, None], state.fitness, jnp.nan),
        )

    @partial(jax.jit, static_argnames=("self",))
    def init(
        self,
        key: jax.Array,
        population: Population,
        fitness: Fitness,
        params: Params,
        constraints: jax.Array | None = None,
    ) -> State:
        """Initialize NSGA-II from an evaluated population: (N, M) ``fitness``, optional (N, k) constraints."""
        state = self._init(key, params)
        population = jax.vmap(self._ravel_solution)(population)
        fitness, violation = _sanitize(fitness, constraint_violation(constraints, self.population_size))
        rank = non_dominated_rank(fitness, violation)
        state = state.replace(
            population=population,
            fitness=fitness,
            violation=violation,
            rank=rank,
            crowding=crowding_distance(fitness, rank),
        )
        return self._with_front(state)

    @partial(jax.jit, static_argnames=("self",))
    def tell(
        self,
        key: jax.Array,
        population: Population,
        fitness: Fitness,
        state: State,
        params: Params,
        constraints: jax.Array | None = None,
    ) -> tuple[State, Metrics]:
        """Environmental selection of the offspring (N, M) ``fitness`` (optional (N, k) ``constraints``).

        Overrides evosax's bookkeeping (argmin over a 1-D fitness): the state keeps the non-dominated
        feasible set instead (``state.front``, ``state.best_solution``, ``state.best_fitness``).
        """
        population = jax.vmap(self._ravel_solution)(population)
        fitness, violation = _sanitize(fitness, constraint_violation(constraints, population.shape[0]))
        state = self._tell(key, population, (fitness, violation), state, params)
        state = self._with_front(state.replace(generation_counter=state.generation_counter + 1))
        metrics = self.metrics_fn(key, population, fitness, state, params)
        return state, metrics

    def _ask(self, key: jax.Array, state: State, params: Params) -> tuple[Population, State]:
        n = self.population_size
        n_pairs = -(-n // 2)
        key_select, key_cross, key_mut = jax.random.split(key, 3)
        idx = tournament_selection(key_select, state.rank, state.crowding, 2 * n_pairs)
        parents = state.population[idx].reshape(n_pairs, 2, self.num_dims)
        c1, c2 = jax.vmap(sbx_crossover, in_axes=(0, 0, 0, None, None, None, None, None))(
            jax.random.split(key_cross, n_pairs),
            parents[:, 0],
            parents[:, 1],
            params.lower,
            params.upper,
            params.eta_c,
            params.crossover_prob,
            params.crossover_var_prob,
        )
        children = jnp.stack([c1, c2], axis=1).reshape(2 * n_pairs, self.num_dims)[:n]
        children = jax.vmap(polynomial_mutation, in_axes=(0, 0, None, None, None, None))(
            jax.random.split(key_mut, n), children, params.lower, params.upper, params.eta_m, params.mutation_prob
        )
        return children, state

    def _tell(
        self,
        key: jax.Array,
        population: Population,
        fitness: tuple[jax.Array, jax.Array],
        state: State,
        params: Params,
    ) -> State:
        objectives, violation = fitness
        x = jnp.concatenate([state.population, population])
        f = jnp.concatenate([state.fitness, objectives])
        cv = jnp.concatenate([state.violation, violation])
        rank = non_dominated_rank(f, cv)
        crowd = crowding_distance(f, rank)
        tie = jax.random.uniform(key, rank.shape)
        keep = jnp.lexsort((tie, -crowd, rank))[: self.population_size]
        return state.replace(
            population=x[keep], fitness=f[keep], violation=cv[keep], rank=rank[keep], crowding=crowd[keep]
        )

    def get_best_solution(self, state: State) -> Population:
        """The current non-dominated feasible designs, unravelled (NumPy; not jittable: variable size)."""
        return jax.tree.map(np.asarray, jax.vmap(self._unravel_solution)(state.population[np.asarray(state.front)]))

    def get_pareto_front(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(flat designs (K, D), objectives (K, M)) of the current non-dominated feasible set, as NumPy."""
        front = np.asarray(state.front)
        return np.asarray(state.population)[front], np.asarray(state.fitness)[front]


# ---------------------------------------------------------------------------------------------------------
# Jit-compiled driver
# ---------------------------------------------------------------------------------------------------------


class NSGA2Result(eqx.Module):
    """Final population of :func:`nsga2_minimize` (static shapes; N = population size).

    ``x`` (N, d) and ``f`` (N, m) are the whole final population and its objectives, ``violation`` (N,)
    its total constraint violation ``sum(max(0, g))``, ``rank``/``crowding`` its ranking, and ``front`` (N,)
    marks the non-dominated feasible designs. :attr:`pareto_x`/:attr:`pareto_f` (or
    :meth:`pareto_front`) return just those, filtered, as NumPy arrays. ``history`` holds the per-generation
    metrics of :func:`nsga2_metrics_fn` (leading axis: generations).
    """

    x: Float[Array, "n d"]
    f: Float[Array, "n m"]
    violation: Float[Array, " n"]
    rank: Int[Array, " n"]
    crowding: Float[Array, " n"]
    front: Bool[Array, " n"]
    history: dict[str, Array]

    @property
    def population(self) -> Float[Array, "n d"]:
        """The full final population (same as ``x``)."""
        return self.x

    @property
    def objectives(self) -> Float[Array, "n m"]:
        """Objectives of the full final population (same as ``f``)."""
        return self.f

    @property
    def feasible(self) -> Bool[Array, " n"]:
        """Feasibility of every design of the final population."""
        return self.violation <= 0.0

    @property
    def pareto_x(self) -> np.ndarray:
        """The final non-dominated feasible designs, (K, d) NumPy."""
        return np.asarray(self.x)[np.asarray(self.front)]

    @property
    def pareto_f(self) -> np.ndarray:
        """Objectives of :attr:`pareto_x`, (K, m) NumPy."""
        return np.asarray(self.f)[np.asarray(self.front)]

    def pareto_front(self) -> tuple[np.ndarray, np.ndarray]:
        """``(pareto_x, pareto_f)``."""
        return self.pareto_x, self.pareto_f


def _setup(f: Callable, constraints: Callable | None, population_size: int, lower: jax.Array, upper: jax.Array,
           crossover_prob: jax.Array, eta_c: jax.Array, eta_m: jax.Array, args: tuple):
    strategy = NSGA2(population_size, jnp.zeros(lower.shape, lower.dtype))
    params = strategy.default_params.replace(
        lower=lower, upper=upper, crossover_prob=crossover_prob, eta_c=eta_c, eta_m=eta_m
    )

    def evaluate(x: Array) -> tuple[Array, Array | None]:
        fx = jax.vmap(lambda xi: f(xi, *args))(x)
        return fx, (None if constraints is None else jax.vmap(lambda xi: constraints(xi, *args))(x))

    return strategy, params, evaluate


@eqx.filter_jit
def _start(f: Callable, constraints: Callable | None, population_size: int, key: jax.Array, lower: jax.Array,
           upper: jax.Array, crossover_prob: jax.Array, eta_c: jax.Array, eta_m: jax.Array,
           x0: jax.Array | None, args: tuple) -> State:
    strategy, params, evaluate = _setup(f, constraints, population_size, lower, upper, crossover_prob, eta_c, eta_m,
                                        args)
    key_pop, key_init = jax.random.split(key)
    x0 = strategy.initial_population(key_pop, params) if x0 is None else jnp.clip(x0, lower, upper)
    f0, g0 = evaluate(x0)
    return strategy.init(key_init, x0, f0, params, constraints=g0)


@eqx.filter_jit
def _advance(f: Callable, constraints: Callable | None, population_size: int, state: State, keys: jax.Array,
             lower: jax.Array, upper: jax.Array, crossover_prob: jax.Array, eta_c: jax.Array,
             eta_m: jax.Array, args: tuple) -> tuple[State, Metrics]:
    """``len(keys)`` generations from ``state`` (one ``lax.scan``)."""
    strategy, params, evaluate = _setup(f, constraints, population_size, lower, upper, crossover_prob, eta_c, eta_m,
                                        args)

    def generation(state: State, key: jax.Array) -> tuple[State, Metrics]:
        key_ask, key_tell = jax.random.split(key)
        x, state = strategy.ask(key_ask, state, params)
        fx, gx = evaluate(x)
        return strategy.tell(key_tell, x, fx, state, params, constraints=gx)

    return lax.scan(generation, state, keys)


def _result(state: State, history: Metrics) -> NSGA2Result:
    return NSGA2Result(
        x=state.population,
        f=state.fitness,
        violation=state.violation,
        rank=state.rank,
        crowding=state.crowding,
        front=state.front,
        history=history,
    )


def nsga2_minimize(
    f: Callable[[Array], Array],
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    key: jax.Array,
    population_size: int = 60,
    generations: int = 100,
    constraints: Callable[[Array], Array] | None = None,
    crossover_prob: float = 0.9,
    eta_c: float = 10.0,
    eta_m: float = 20.0,
    progress: Callable[[int], Any] | None = None,
    progress_every: int = 10,
    initial_population: ArrayLike | None = None,
    args: tuple = (),
) -> NSGA2Result:
    """Minimize the objectives ``f`` over the box ``[lower, upper]`` with NSGA-II (Deb et al., 2002).

    The whole run is one jit-compiled function: a random initial population, then a ``lax.scan`` over
    ``generations`` generations of ``ask`` (binary tournament, SBX of Deb & Agrawal (1995), polynomial
    mutation with probability 1/d), vmapped evaluation, and ``tell`` (elitist selection by constrained
    non-dominated rank (Deb, 2000) and crowding distance). It makes ``population_size * (generations + 1)``
    evaluations. The compiled run is cached per (``f``, ``constraints``, sizes): pass the same function
    objects to reuse it.

    Args:
        f: one design (d,) -> objectives (m,), all minimized; jax-traceable. NaN objectives mark a failed
            evaluation (treated as infinitely infeasible).
        lower, upper: (d,) finite bounds (scalars broadcast only if the other bound has shape (d,)).
        key: PRNG key.
        population_size: N (default 60).
        generations: number of offspring generations (default 100).
        constraints: one design (d,) -> (k,) constraint values, feasible where all ``<= 0``; None: no
            constraints.
        crossover_prob: probability that a pair of parents is recombined by SBX (default 0.9).
        eta_c: SBX distribution index (default 10).
        eta_m: polynomial-mutation distribution index (default 20).
        progress: None (default) runs all generations in one compiled scan; a callable (e.g. a tqdm bar's
            ``update``) runs them in blocks of ``progress_every`` and is called with the number of
            generations done after each block (same result: the key schedule does not depend on the blocks).
        initial_population: (population_size, d) designs to start from (clipped into the box); default
            uniform random in the box.
        args: extra arguments (a pytree of arrays) passed as ``f(x, *args)`` and ``constraints(x, *args)``;
            data passed here, rather than closed over, lets one compiled run serve new values of it.

    Returns:
        :class:`NSGA2Result`: the final population with its ``front`` mask; ``result.pareto_x`` and
        ``result.pareto_f`` give the non-dominated feasible designs and their objectives.
    """
    lower, upper = jnp.broadcast_arrays(jnp.asarray(lower, float), jnp.asarray(upper, float))
    if lower.ndim != 1:
        raise ValueError(f"lower/upper must be 1-D (d,), got shape {lower.shape}")
    if not isinstance(lower, jax.core.Tracer) and not isinstance(upper, jax.core.Tracer):
        lo, hi = np.asarray(lower), np.asarray(upper)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("lower and upper must be finite")
        if np.any(hi < lo):
            raise ValueError("upper must be >= lower")
    coeffs = (jnp.asarray(crossover_prob, float), jnp.asarray(eta_c, float), jnp.asarray(eta_m, float))
    n, generations = int(population_size), int(generations)
    key_start, key_run = jax.random.split(key)
    x0 = None
    if initial_population is not None:
        x0 = jnp.asarray(initial_population, lower.dtype)
        if x0.shape != (n, lower.shape[0]):
            raise ValueError(f"initial_population must have shape ({n}, {lower.shape[0]}), got {x0.shape}")
    args = tuple(args)
    state = _start(f, constraints, n, key_start, lower, upper, *coeffs, x0, args)
    keys = jax.random.split(key_run, generations)
    block = generations if progress is None else max(1, int(progress_every))
    histories = []
    for i in range(0, generations, block):
        state, history = _advance(f, constraints, n, state, keys[i:i + block], lower, upper, *coeffs, args)
        histories.append(history)
        if progress is not None:
            progress(min(block, generations - i))
    history = jax.tree.map(lambda *h: jnp.concatenate(h), *histories) if histories else {}
    return _result(state, history)
