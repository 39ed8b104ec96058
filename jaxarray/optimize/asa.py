"""Adaptive simulated annealing (ASA, Ingber's very fast simulated re-annealing) as an evosax strategy.

ASA anneals a single Markov chain over a box ``lower <= x <= upper``:

* **Generating distribution.** A new state is ``x'_i = x_i + y_i (B_i - A_i)`` with ``y_i`` in ``[-1, 1]`` drawn
  from Ingber's distribution ``y_i = sgn(u - 1/2) T_i [(1 + 1/T_i)^|2u - 1| - 1]``, ``u ~ U[0, 1)`` (density
  ``g(y) = 1 / (2 (|y| + T) ln(1 + 1/T))``). Candidates outside the box are redrawn, as in ASA; here the redrawing
  is done exactly, in one draw, by inverse-CDF sampling of the distribution truncated to the feasible interval
  (``u ~ U[F(lo), F(hi)]``, ``y = F^{-1}(u)``), which gives the same law as ASA's rejection loop.
* **Parameter temperatures.** Each dimension has its own temperature ``T_i(k_i) = T_0i exp(-c_i k_i^(1/D))`` with
  ``c_i = m exp(-n / D)``, ``m = -ln(temperature_ratio_scale)``, ``n = ln(temperature_anneal_scale)`` and ``k_i`` the
  annealing time (number of generated states). ``T_0i = initial_parameter_temperature`` (1, as in ASA).
* **Cost (acceptance) temperature.** ``T_cost(k_cost) = T_0cost exp(-c_cost k_cost^(1/D))`` with
  ``c_cost = c cost_parameter_scale_ratio`` and ``k_cost`` the number of accepted states. ``T_0cost`` is the mean
  ``|cost|`` of the first population (ASA's ``Number_Cost_Samples`` estimate) unless given.
* **Acceptance.** Metropolis: accept ``x'`` with probability ``min(1, exp(-(C(x') - C(x)) / T_cost))``.
* **Re-annealing.** Every ``acceptance_frequency_modulus`` acceptances or ``generated_frequency_modulus`` generated
  states (or when the recent acceptance ratio falls below ``accepted_to_generated_ratio``) the sensitivities
  ``s_i = dC/dx_i`` at the best point are estimated by one-sided finite differences, each temperature is rescaled
  ``T_i' = T_i s_max / s_i`` (capped at ``T_0i``) and its annealing time reset to
  ``k_i' = (ln(T_0i / T_i') / c_i)^D``; the cost temperature is re-annealed as in ASA's ``Reanneal_Cost = 1``
  (``T_0cost`` lowered to the current cost scale, ``k_cost`` reset to keep ``T_cost`` consistent).

Population / batching (how ASA's single chain fits evosax's ask/tell interface): each ``ask`` generates
``population_size`` candidates, all from the current state with the current temperatures, like ASA's
``ASA_PARALLEL`` "generated block". ``tell`` sorts them by cost and runs the Metropolis test on them in that order
against the (possibly already updated) current state, again as in ``ASA_PARALLEL``; every candidate advances the
parameter annealing times ``k_i`` by one and every acceptance advances ``k_cost`` by one, so the schedules count
generated and accepted states exactly as serial ASA does and ``population_size=1`` *is* serial ASA. The
finite-difference probes of a re-annealing take the places of candidates in the next ``ask`` (``D`` probes, spread
over several generations when ``population_size < D``); probe rows are not Metropolis candidates and do not advance
the annealing times, but they are real evaluations and count towards ``best_solution`` and any evaluation budget.

Deviations from Ingber's C code (``asa.c``), all deliberate: finite-difference steps are ``delta_x (B_i - A_i)``
(ASA uses the relative step ``delta_x x_i``, which vanishes at ``x_i = 0``); annealing times are floats (ASA's
``MAXIMUM_REANNEAL_INDEX`` rescaling is unnecessary); temperatures are floored at machine epsilon instead of ending
the run (ASA's ``NO_PARAM_TEMP_TEST`` / ``NO_COST_TEMP_TEST``); there is no ``Maximum_Cost_Repeat`` exit (the run
length is the caller's budget); all parameters are real-valued. Acceptance, cost temperature and sensitivities are
computed from the fitness passed to ``tell`` after fitness shaping, so keep the default identity shaping.

References
----------
[1] L. Ingber, "Very fast simulated re-annealing", Mathematical and Computer Modelling 12(8):967-973, 1989.
    doi:10.1016/0895-7177(89)90202-1
[2] L. Ingber, "Simulated annealing: practice versus theory", Mathematical and Computer Modelling 18(11):29-57,
    1993. doi:10.1016/0895-7177(93)90204-C
[3] L. Ingber, "Adaptive simulated annealing (ASA): lessons learned", Control and Cybernetics 25(1):33-54, 1996.
[4] L. Ingber, ASA code and ASA-README (``asa.c``: ``generate_asa_state``, ``accept_new_state``, ``reanneal``,
    ``cost_derivatives``), https://www.ingber.com/#ASA
"""

from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from evosax.algorithms.base import update_best_solution_and_fitness
from evosax.algorithms.distribution_based.base import (
    DistributionBasedAlgorithm,
    metrics_fn,
)
from evosax.algorithms.distribution_based.base import (
    Params as BaseParams,
)
from evosax.algorithms.distribution_based.base import (
    State as BaseState,
)
from evosax.core.fitness_shaping import identity_fitness_shaping_fn
from evosax.types import Fitness, Population, Solution
from flax import struct

from .bounds import flat_bound

__all__ = [
    "ASA",
    "ASAResult",
    "Params",
    "State",
    "asa_generating_cdf",
    "asa_generating_quantile",
    "asa_generating_sample",
    "asa_minimize",
]

# ASA's fallback initial cost temperature when the sampled |cost| is too small (asa.c: 2.718).
_FALLBACK_COST_TEMPERATURE = 2.718


def _eps(dtype: Any) -> jax.Array:
    return jnp.asarray(jnp.finfo(dtype).eps, dtype)


# ---------------------------------------------------------------------------------------------------------------
# Generating distribution
# ---------------------------------------------------------------------------------------------------------------


def asa_generating_quantile(u: jax.Array, temperature: jax.Array | float) -> jax.Array:
    """Inverse CDF of ASA's generating distribution: ``y = sgn(u - 1/2) T [(1 + 1/T)^|2u - 1| - 1]``.

    Maps ``u`` in ``[0, 1]`` to ``y`` in ``[-1, 1]`` (Ingber 1989, the generating function for ``y_i``). Evaluated as
    ``T expm1(|2u - 1| ln(1 + 1/T))``, switching to ``exp(ln T + |2u - 1| ln(1 + 1/T)) - T`` for large exponents, so
    that it neither overflows nor loses small steps for tiny temperatures.

    Args:
        u: Uniform variates in ``[0, 1]``.
        temperature: Parameter temperature(s) ``T > 0``, broadcast against ``u``.

    Returns:
        Samples ``y`` with ``|y| <= 1``, same shape as the broadcast of ``u`` and ``temperature``.
    """
    u = jnp.asarray(u)
    t = jnp.asarray(temperature, dtype=jnp.result_type(u, float))
    s = 2.0 * u - 1.0
    a = jnp.abs(s) * jnp.log1p(1.0 / t)
    small = t * jnp.expm1(jnp.minimum(a, 1.0))
    large = jnp.exp(jnp.log(t) + jnp.maximum(a, 1.0)) - t
    return jnp.sign(s) * jnp.minimum(jnp.where(a < 1.0, small, large), 1.0)  # |y| <= 1 exactly, despite round-off


def asa_generating_cdf(y: jax.Array, temperature: jax.Array | float) -> jax.Array:
    """CDF of ASA's generating distribution on ``[-1, 1]``.

    ``F(y) = 1/2 + sgn(y) ln(1 + |y|/T) / (2 ln(1 + 1/T))``, the integral of Ingber's density
    ``g_T(y) = 1 / (2 (|y| + T) ln(1 + 1/T))``.

    Args:
        y: Points in ``[-1, 1]``.
        temperature: Temperature(s) ``T > 0``, broadcast against ``y``.

    Returns:
        ``F(y)`` in ``[0, 1]``.
    """
    y = jnp.asarray(y)
    t = jnp.asarray(temperature, dtype=jnp.result_type(y, float))
    return 0.5 + jnp.sign(y) * jnp.log1p(jnp.abs(y) / t) / (2.0 * jnp.log1p(1.0 / t))


def asa_generating_sample(key: jax.Array, temperature: jax.Array | float, shape: tuple[int, ...] = ()) -> jax.Array:
    """Draw ``y`` in ``[-1, 1]`` from ASA's generating distribution at ``temperature``.

    Args:
        key: PRNG key.
        temperature: Temperature(s) ``T > 0``, broadcast against ``shape``.
        shape: Sample shape.

    Returns:
        Samples ``y = sgn(u - 1/2) T [(1 + 1/T)^|2u - 1| - 1]`` with ``u ~ U[0, 1)``.
    """
    u = jax.random.uniform(key, shape, dtype=jnp.result_type(float))
    return asa_generating_quantile(u, temperature)


def _generate_within(
    u: jax.Array, x: jax.Array, lower: jax.Array, upper: jax.Array, temperature: jax.Array
) -> jax.Array:
    """``x + y (upper - lower)`` with ``y`` from the generating distribution conditioned on staying in the box.

    Equivalent in law to ASA's ``generate_new_state`` loop (redraw each coordinate until it lands in bounds), done
    in one draw by inverse-CDF sampling of the truncated distribution.
    """
    span = upper - lower
    live = span > 0
    span_safe = jnp.where(live, span, 1.0)
    lo = jnp.clip((lower - x) / span_safe, -1.0, 0.0)
    hi = jnp.clip((upper - x) / span_safe, 0.0, 1.0)
    f_lo = asa_generating_cdf(lo, temperature)
    f_hi = asa_generating_cdf(hi, temperature)
    y = asa_generating_quantile(f_lo + u * (f_hi - f_lo), temperature)
    y = jnp.clip(y, lo, hi)  # round-off guard
    return jnp.where(live, jnp.clip(x + y * span_safe, lower, upper), lower)


def _temperature_scale(params: "Params", num_dims: int) -> jax.Array:
    """``c = -ln(temperature_ratio_scale) exp(-ln(temperature_anneal_scale) / D)`` (asa.c ``temperature_scale``)."""
    m = -jnp.log(jnp.asarray(params.temperature_ratio_scale, dtype=float))
    n = jnp.log(jnp.asarray(params.temperature_anneal_scale, dtype=float))
    return m * jnp.exp(-n / num_dims)


def _schedule(t0: jax.Array, c: jax.Array, k: jax.Array, num_dims: int) -> jax.Array:
    """ASA's annealing schedule ``T(k) = T_0 exp(-c k^(1/D))``, floored at machine epsilon."""
    t = t0 * jnp.exp(-c * jnp.power(k, 1.0 / num_dims))
    return jnp.maximum(t, _eps(t.dtype))


# ---------------------------------------------------------------------------------------------------------------
# evosax strategy
# ---------------------------------------------------------------------------------------------------------------


@struct.dataclass
class State(BaseState):
    """ASA state. ``mean`` is the current ("last saved") point of the chain and ``fitness`` its cost."""

    mean: jax.Array
    fitness: jax.Array
    best_solution_shaped: jax.Array
    best_fitness_shaped: jax.Array
    parameter_temperature_init: jax.Array  # T_0i, (D,)
    parameter_temperature: jax.Array  # T_i, (D,)
    parameter_annealing_time: jax.Array  # k_i, (D,)
    cost_temperature_init: jax.Array  # T_0cost (NaN until the first tell when estimated)
    cost_temperature: jax.Array  # T_cost
    cost_annealing_time: jax.Array  # k_cost
    num_generated: jax.Array  # generated (Metropolis) candidates, probes excluded
    num_accepted: jax.Array
    recent_num_generated: jax.Array  # since the last new best (ASA's recent_number_generated)
    recent_num_accepted: jax.Array
    num_reanneals: jax.Array
    tangents: jax.Array  # last finite-difference sensitivities dC/dx_i, (D,)
    probe_index: jax.Array  # next coordinate to probe; -1 when no re-annealing is in progress
    probe_base: jax.Array  # point the sensitivities are taken at, (D,)
    probe_base_fitness: jax.Array
    probe_step: jax.Array  # signed finite-difference steps, (D,)


@struct.dataclass
class Params(BaseParams):
    """ASA options; names and defaults follow Ingber's ``asa_opt`` (ASA-README)."""

    initial_parameter_temperature: float  # T_0i (Initial_Parameter_Temperature)
    temperature_ratio_scale: float  # T_f / T_0 reached at k = temperature_anneal_scale (Temperature_Ratio_Scale)
    temperature_anneal_scale: float  # Temperature_Anneal_Scale
    cost_parameter_scale_ratio: float  # c_cost / c_i (Cost_Parameter_Scale_Ratio)
    initial_cost_temperature: float  # T_0cost; NaN: mean |cost| of the first population (User_Cost_Temperature)
    acceptance_frequency_modulus: int  # re-anneal every this many acceptances; 0 disables
    generated_frequency_modulus: int  # re-anneal every this many generated states; 0 disables
    accepted_to_generated_ratio: float  # re-anneal when recent acceptances / generated falls below this
    delta_x: float  # finite-difference step as a fraction of each range (Delta_X)
    reanneal_parameters: bool  # Reanneal_Parameters
    reanneal_cost: bool  # Reanneal_Cost (1 when True, 0 when False)


class ASA(DistributionBasedAlgorithm):
    """Adaptive simulated annealing (Ingber 1989, 1993) on a box, as an evosax distribution-based algorithm.

    Usage follows evosax: ``state = asa.init(key, x0, params)``, then repeatedly
    ``population, state = asa.ask(key, state, params)`` and
    ``state, metrics = asa.tell(key, population, fitness, state, params)`` (minimisation). ``x0`` is clipped into
    the box. See the module docstring for the algorithm and for how the population maps onto ASA's single chain.
    """

    def __init__(
        self,
        population_size: int,
        solution: Solution,
        lower: Solution | float,
        upper: Solution | float,
        fitness_shaping_fn: Callable = identity_fitness_shaping_fn,
        metrics_fn: Callable = metrics_fn,
    ):
        """Initialize ASA.

        Args:
            population_size: Candidates generated per ``ask`` (1 gives serial ASA).
            solution: Template solution (pytree), as in evosax.
            lower: Lower bounds: a scalar, or a pytree/array with the structure of ``solution``; concrete values
                (not traced), as they become compile-time constants.
            upper: Upper bounds, likewise; ``lower <= upper`` elementwise.
            fitness_shaping_fn: evosax fitness shaping; keep the identity (ASA anneals raw costs).
            metrics_fn: evosax metrics function.
        """
        super().__init__(population_size, solution, fitness_shaping_fn, metrics_fn)
        dtype = self.solution_flat.dtype if jnp.issubdtype(self.solution_flat.dtype, jnp.floating) else float
        self.lower = flat_bound(lower, self.num_dims, dtype)
        self.upper = flat_bound(upper, self.num_dims, dtype)
        if not np.all(np.asarray(self.lower) <= np.asarray(self.upper)):
            raise ValueError("ASA needs lower <= upper in every dimension")
        if not (np.all(np.isfinite(np.asarray(self.lower))) and np.all(np.isfinite(np.asarray(self.upper)))):
            raise ValueError("ASA needs finite bounds")

    @property
    def _default_params(self) -> Params:
        return Params(
            initial_parameter_temperature=1.0,
            temperature_ratio_scale=1e-5,
            temperature_anneal_scale=100.0,
            cost_parameter_scale_ratio=1.0,
            initial_cost_temperature=float("nan"),
            acceptance_frequency_modulus=100,
            generated_frequency_modulus=10_000,
            accepted_to_generated_ratio=1e-6,
            delta_x=1e-3,
            reanneal_parameters=True,
            reanneal_cost=True,
        )

    @partial(jax.jit, static_argnames=("self",))
    def init(self, key: jax.Array, mean: Solution, params: Params) -> State:
        """Initialize ASA at ``mean`` (clipped into the bounds)."""
        state = self._init(key, params)
        mean = jnp.clip(self._ravel_solution(mean).astype(self.lower.dtype), self.lower, self.upper)
        return state.replace(mean=mean)

    def _init(self, key: jax.Array, params: Params) -> State:
        d = self.num_dims
        dtype = self.lower.dtype
        c = _temperature_scale(params, d)
        t0 = jnp.full((d,), params.initial_parameter_temperature, dtype=dtype)
        k = jnp.ones((d,), dtype=dtype)  # asa.c starts index_parameter_generations at 1
        t0_cost = jnp.asarray(params.initial_cost_temperature, dtype=dtype)
        zero = jnp.zeros((), dtype=jnp.int32)
        return State(
            mean=jnp.full((d,), jnp.nan, dtype=dtype),
            fitness=jnp.asarray(jnp.inf, dtype=dtype),
            best_solution_shaped=jnp.full((d,), jnp.nan, dtype=dtype),
            best_fitness_shaped=jnp.asarray(jnp.inf, dtype=dtype),
            parameter_temperature_init=t0,
            parameter_temperature=_schedule(t0, c, k, d),
            parameter_annealing_time=k,
            cost_temperature_init=t0_cost,
            cost_temperature=t0_cost,
            cost_annealing_time=jnp.zeros((), dtype=dtype),
            num_generated=zero,
            num_accepted=zero,
            recent_num_generated=zero,
            recent_num_accepted=zero,
            num_reanneals=zero,
            tangents=jnp.zeros((d,), dtype=dtype),
            probe_index=jnp.asarray(-1, dtype=jnp.int32),
            probe_base=jnp.zeros((d,), dtype=dtype),
            probe_base_fitness=jnp.asarray(jnp.inf, dtype=dtype),
            probe_step=jnp.zeros((d,), dtype=dtype),
            best_solution=jnp.full((d,), jnp.nan, dtype=dtype),
            best_fitness=jnp.asarray(jnp.inf, dtype=dtype),
            generation_counter=zero,
        )

    def _probe_rows(self, state: State) -> tuple[jax.Array, jax.Array]:
        """Which population rows are finite-difference probes, and which coordinate each row probes."""
        coord = state.probe_index + jnp.arange(self.population_size, dtype=jnp.int32)
        is_probe = (state.probe_index >= 0) & (coord < self.num_dims)
        return is_probe, jnp.clip(coord, 0, self.num_dims - 1)

    def _ask(self, key: jax.Array, state: State, params: Params) -> tuple[Population, State]:
        u = jax.random.uniform(key, (self.population_size, self.num_dims), dtype=self.lower.dtype)
        population = _generate_within(u, state.mean, self.lower, self.upper, state.parameter_temperature)

        is_probe, coord = self._probe_rows(state)
        onehot = jax.nn.one_hot(coord, self.num_dims, dtype=population.dtype)
        probes = state.probe_base + onehot * state.probe_step[coord][:, None]
        population = jnp.where(is_probe[:, None], probes, population)
        return population, state

    def _tell(
        self,
        key: jax.Array,
        population: Population,
        fitness: Fitness,
        state: State,
        params: Params,
    ) -> State:
        d, p = self.num_dims, self.population_size
        dtype = self.lower.dtype
        eps = _eps(dtype)
        c = _temperature_scale(params, d)
        c_cost = c * params.cost_parameter_scale_ratio

        fitness = jnp.where(jnp.isnan(fitness), jnp.inf, fitness).astype(dtype)
        is_probe, coord = self._probe_rows(state)
        generated = ~is_probe
        gen_fitness = jnp.where(generated, fitness, jnp.inf)
        # Best point in shaped-fitness units (the base class keeps the raw one).
        best_x, best_f = update_best_solution_and_fitness(
            population, fitness, state.best_solution_shaped, state.best_fitness_shaped
        )
        t0_cost = jnp.where(jnp.isnan(state.cost_temperature_init), _initial_cost_temperature(fitness, generated, eps),
                            state.cost_temperature_init)
        t_cost = _schedule(t0_cost, c_cost, state.cost_annealing_time, d)
        mean, current_fitness, n_acc = _metropolis(key, population, fitness, generated, state.mean, state.fitness,
                                                   t_cost, eps)
        n_gen = jnp.sum(generated).astype(jnp.int32)

        k = state.parameter_annealing_time + n_gen  # every generated state advances every k_i
        k_cost = state.cost_annealing_time + n_acc  # every acceptance advances k_cost
        num_generated = state.num_generated + n_gen
        num_accepted = state.num_accepted + n_acc
        improved = jnp.min(gen_fitness) < state.best_fitness_shaped
        recent_gen = jnp.where(improved, 0, state.recent_num_generated + n_gen)
        recent_acc = jnp.where(improved, 0, state.recent_num_accepted + n_acc)

        tangents, probe_index, probing, probe_complete = _probe_sensitivities(state, fitness, is_probe, coord, p)
        trigger, low_ratio = _reanneal_trigger(params, state, num_accepted, num_generated, recent_acc, recent_gen,
                                               probing)
        recent_gen = jnp.where(trigger & low_ratio, 0, recent_gen)
        recent_acc = jnp.where(trigger & low_ratio, 0, recent_acc)

        # A trigger starts a finite-difference probe of the best point (or re-anneals at once without one).
        start_probe = trigger & params.reanneal_parameters
        fd_step = params.delta_x * (self.upper - self.lower)
        fd_step = jnp.where(best_x + fd_step > self.upper, -fd_step, fd_step)
        probe_index = jnp.where(start_probe, 0, probe_index)
        probe_base = jnp.where(start_probe, best_x, state.probe_base)
        probe_base_fitness = jnp.where(start_probe, best_f, state.probe_base_fitness)
        probe_step = jnp.where(start_probe, fd_step, state.probe_step)
        reanneal = probe_complete | (trigger & ~params.reanneal_parameters)

        t0 = state.parameter_temperature_init
        k = _reannealed_parameter_times(t0, c, k, d, tangents, probe_complete, eps)
        do_cost = reanneal & params.reanneal_cost & jnp.isfinite(best_f) & jnp.isfinite(current_fitness)
        t0_cost, k_cost = _reannealed_cost(t0_cost, c_cost, k_cost, d, best_f, current_fitness, do_cost, eps)

        return state.replace(
            mean=mean,
            fitness=current_fitness,
            best_solution_shaped=best_x,
            best_fitness_shaped=best_f,
            parameter_temperature=_schedule(t0, c, k, d),
            parameter_annealing_time=k,
            cost_temperature_init=t0_cost,
            cost_temperature=_schedule(t0_cost, c_cost, k_cost, d),
            cost_annealing_time=k_cost,
            num_generated=num_generated,
            num_accepted=num_accepted,
            recent_num_generated=recent_gen.astype(jnp.int32),
            recent_num_accepted=recent_acc.astype(jnp.int32),
            num_reanneals=state.num_reanneals + reanneal.astype(jnp.int32),
            tangents=tangents,
            probe_index=probe_index.astype(jnp.int32),
            probe_base=probe_base,
            probe_base_fitness=probe_base_fitness,
            probe_step=probe_step,
        )


# ---------------------------------------------------------------------------------------------------------------
# The operators of one tell (asa.c's sections, as functions)
# ---------------------------------------------------------------------------------------------------------------


def _initial_cost_temperature(fitness: jax.Array, generated: jax.Array, eps: jax.Array) -> jax.Array:
    """Mean |cost| of the first population's generated states (ASA's Number_Cost_Samples estimate)."""
    finite = generated & jnp.isfinite(fitness)
    num_finite = jnp.sum(finite)
    mean_abs = jnp.sum(jnp.where(finite, jnp.abs(fitness), 0.0)) / jnp.maximum(num_finite, 1)
    return jnp.where((num_finite > 0) & (mean_abs > eps), mean_abs, _FALLBACK_COST_TEMPERATURE)


def _metropolis(key: jax.Array, population: jax.Array, fitness: jax.Array, generated: jax.Array, x: jax.Array,
                fx: jax.Array, t_cost: jax.Array, eps: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Metropolis acceptance over the generated candidates, best first (ASA_PARALLEL order): the current
    state, its cost and the number accepted."""
    order = jnp.argsort(jnp.where(generated, fitness, jnp.inf))
    u = jax.random.uniform(key, fitness.shape, dtype=fitness.dtype)

    def step(carry: tuple[jax.Array, jax.Array, jax.Array], j: jax.Array):
        x, fx, n_acc = carry
        fj = fitness[j]
        prob = jnp.exp(-jnp.maximum((fj - fx) / (t_cost + eps), 0.0))
        accept = generated[j] & (fj < jnp.inf) & (u[j] <= prob)
        return (jnp.where(accept, population[j], x), jnp.where(accept, fj, fx), n_acc + accept.astype(jnp.int32)), None

    (x, fx, n_acc), _ = jax.lax.scan(step, (x, fx, jnp.zeros((), jnp.int32)), order)
    return x, fx, n_acc


def _probe_sensitivities(state: State, fitness: jax.Array, is_probe: jax.Array, coord: jax.Array, p: int
                         ) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Finite-difference cost sensitivities from this population's probe rows: (tangents, next probe index
    (-1: none), probing, probe complete)."""
    d = state.tangents.shape[0]
    step = state.probe_step[coord]
    slope = (fitness - state.probe_base_fitness) / jnp.where(step != 0, step, 1.0)
    slope = jnp.where(jnp.isfinite(slope), slope, 0.0)
    tangents = state.tangents.at[jnp.where(is_probe, coord, d)].set(slope, mode="drop")
    probing = state.probe_index >= 0
    complete = probing & (state.probe_index + p >= d)
    return tangents, jnp.where(probing & ~complete, state.probe_index + p, -1), probing, complete


def _reanneal_trigger(params: Params, state: State, num_accepted: jax.Array, num_generated: jax.Array,
                      recent_acc: jax.Array, recent_gen: jax.Array, probing: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Re-annealing triggers (asa.c periodic section), checked when no re-annealing is in progress:
    (trigger, whether the low acceptance ratio was among its causes)."""
    mod_a = jnp.asarray(params.acceptance_frequency_modulus, jnp.int32)
    mod_g = jnp.asarray(params.generated_frequency_modulus, jnp.int32)
    safe_a, safe_g = jnp.maximum(mod_a, 1), jnp.maximum(mod_g, 1)
    crossed_a = (mod_a > 0) & (num_accepted // safe_a > state.num_accepted // safe_a)
    crossed_g = (mod_g > 0) & (num_generated // safe_g > state.num_generated // safe_g)
    low_ratio = (recent_acc + 1) / (recent_gen + 1) < params.accepted_to_generated_ratio
    return (crossed_a | crossed_g | low_ratio) & ~probing, low_ratio


def _reannealed_parameter_times(t0: jax.Array, c: jax.Array, k: jax.Array, d: int, tangents: jax.Array,
                                complete: jax.Array, eps: jax.Array) -> jax.Array:
    """Re-annealed parameter annealing times after a complete probe: T_i' = T_i s_max / s_i,
    k_i' = (ln(T_0i / T_i') / c)^D (Ingber 1989); unchanged otherwise."""
    t_now = _schedule(t0, c, k, d)
    sens = jnp.abs(tangents)
    ok = complete & (sens >= eps)
    t_new = t_now * jnp.max(sens) / jnp.where(ok, sens, 1.0)
    log_ratio = jnp.abs(jnp.log((eps + t0) / (eps + t_new)))
    k_new = jnp.where(t_new < t0, jnp.floor(eps + jnp.power(log_ratio / c, d)), 1.0)
    return jnp.where(ok, k_new, k)


def _reannealed_cost(t0_cost: jax.Array, c_cost: jax.Array, k_cost: jax.Array, d: int, cost_best: jax.Array,
                     cost_last: jax.Array, do: jax.Array, eps: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Re-annealed cost temperature (asa.c reanneal(), Reanneal_Cost = 1): (T_0, k) of the cost schedule."""
    t_cost_now = _schedule(t0_cost, c_cost, k_cost, d)
    scale = jnp.maximum(jnp.maximum(jnp.abs(cost_last), jnp.abs(cost_best)), jnp.abs(cost_best - cost_last))
    t0_new = jnp.minimum(t0_cost, jnp.maximum(eps, scale))
    target = jnp.minimum(jnp.maximum(eps, jnp.maximum(jnp.abs(cost_last - cost_best), t_cost_now)), t0_new)
    k_new = jnp.where(
        t_cost_now > target,
        jnp.floor(eps + jnp.power(jnp.abs(jnp.log((eps + t0_new) / target)) / c_cost, d)),
        jnp.floor(eps + jnp.power(jnp.abs(jnp.log((eps + t0_new) / (eps + t_cost_now))) / c_cost, d)),
    )
    return jnp.where(do, t0_new, t0_cost), jnp.where(do, k_new, k_cost)


# ---------------------------------------------------------------------------------------------------------------
# Functional driver
# ---------------------------------------------------------------------------------------------------------------


class ASAResult(NamedTuple):
    """Result of :func:`asa_minimize` (a pytree, so it vmaps)."""

    x: jax.Array  # best design found, (d,)
    f: jax.Array  # its cost
    num_evaluations: int  # cost evaluations used (initial point, candidates and re-annealing probes)
    state: State  # final ASA state (temperatures, annealing times, counts)
    history: tuple[jax.Array, jax.Array] | None = None  # with record=True: every evaluated (x (G, P, d), f (G, P))


def asa_minimize(
    f: Callable[[jax.Array], jax.Array],
    lower: jax.Array,
    upper: jax.Array,
    *,
    key: jax.Array,
    max_evaluations: int = 20_000,
    x0: jax.Array | None = None,
    population_size: int = 1,
    params: Params | None = None,
    record: bool = False,
    args: tuple = (),
    **options: Any,
) -> ASAResult:
    """Minimise ``f`` over the box ``lower <= x <= upper`` with adaptive simulated annealing.

    The whole run is one jit-compiled ``lax.scan`` over ``ask``/evaluate/``tell`` generations, so it can itself be
    ``jax.vmap``-ed, e.g. over ``key``.

    Args:
        f: Cost of one design, ``(d,) -> ()``; it is ``jax.vmap``-ed over each population.
        lower: Lower bounds, shape ``(d,)`` (or scalar broadcast against ``upper``); concrete values, not traced
            (``asa_minimize`` may itself run under ``jit``/``vmap`` over ``key`` or ``x0``, with fixed bounds).
        upper: Upper bounds, shape ``(d,)``.
        key: PRNG key.
        max_evaluations: Budget of cost evaluations; the run uses ``1 + G * population_size <= max_evaluations`` of
            them (the initial point, then ``G`` generations including re-annealing probes).
        x0: Initial point (clipped into the box); default uniform random in the box.
        population_size: Candidates per generation (1: serial ASA; see the module docstring).
        params: ASA :class:`Params`; default ``ASA.default_params``.
        record: Also return every evaluated design and its cost (``result.history``), e.g. to map the region
            a run explored.
        args: Extra arguments of the cost, ``f(x, *args)`` (e.g. a surrogate model's arrays).
        **options: Overrides of individual :class:`Params` fields, e.g. ``acceptance_frequency_modulus=50``.

    Returns:
        :class:`ASAResult` with ``.x`` (best design) and ``.f`` (its cost).
    """
    dtype = jnp.result_type(float)
    lower_a, upper_a = np.broadcast_arrays(np.asarray(lower, dtype=dtype), np.asarray(upper, dtype=dtype))
    lower_a, upper_a = np.atleast_1d(lower_a), np.atleast_1d(upper_a)
    if lower_a.ndim != 1:
        raise ValueError("lower/upper must be 1-D")
    num_generations = (max_evaluations - 1) // population_size
    if num_generations < 1:
        raise ValueError("max_evaluations leaves no generation after the initial point")

    strategy = ASA(population_size, np.zeros_like(lower_a), lower_a, upper_a)
    params = strategy.default_params if params is None else params
    if options:
        params = params.replace(**options)
    batched_f = jax.vmap(lambda x: f(x, *args))

    @jax.jit
    def run(key: jax.Array, x0: jax.Array | None, params: Params) -> tuple[State, Any]:
        key_x0, key_init, key_loop = jax.random.split(key, 3)
        if x0 is None:
            start = jax.random.uniform(key_x0, lower_a.shape, minval=lower_a, maxval=upper_a)
        else:
            start = jnp.clip(jnp.asarray(x0, lower_a.dtype), lower_a, upper_a)
        state = strategy.init(key_init, start, params)
        f0 = jnp.asarray(f(state.mean, *args), lower_a.dtype)
        f0 = jnp.where(jnp.isnan(f0), jnp.inf, f0)
        state = state.replace(
            fitness=f0,
            best_solution=state.mean,
            best_fitness=f0,
            best_solution_shaped=state.mean,
            best_fitness_shaped=f0,
        )

        def generation(state: State, key: jax.Array) -> tuple[State, Any]:
            key_ask, key_tell = jax.random.split(key)
            population, state = strategy.ask(key_ask, state, params)
            fitness = batched_f(population)
            state, _ = strategy.tell(key_tell, population, fitness, state, params)
            return state, ((population, fitness) if record else None)

        state, history = jax.lax.scan(generation, state, jax.random.split(key_loop, num_generations))
        return state, history

    state, history = run(key, x0, params)
    return ASAResult(
        x=state.best_solution,
        f=state.best_fitness,
        num_evaluations=1 + num_generations * population_size,
        state=state,
        history=history,
    )
