"""Adaptive simulated annealing (jaxarray.optimize.asa): global search, bounds, generating distribution, reannealing."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from evosax.algorithms.base import EvolutionaryAlgorithm
from scipy import stats

from jaxarray.optimize.asa import (
    ASA,
    asa_generating_cdf,
    asa_generating_quantile,
    asa_generating_sample,
    asa_minimize,
)


def rastrigin(x: jax.Array) -> jax.Array:
    return 10.0 * x.size + jnp.sum(x**2 - 10.0 * jnp.cos(2.0 * jnp.pi * x))


# Budget for the Rastrigin test: 3000 evaluations. At this budget 100 of 100 seeds (PRNGKey(123) split) reached
# the global minimum to f <= 1e-3; at 2000 evaluations 99 of 100 did.
RASTRIGIN_BUDGET = 3000


def test_rastrigin_2d_global_minimum_9_of_10_seeds():
    """ASA finds the 2-D Rastrigin global minimum x = 0, f = 0 within 1e-3 in f AND in max|x_i|, >= 9 of 10 seeds."""
    lower, upper = -5.12 * jnp.ones(2), 5.12 * jnp.ones(2)
    keys = jax.random.split(jax.random.PRNGKey(0), 10)
    res = jax.vmap(lambda k: asa_minimize(rastrigin, lower, upper, key=k, max_evaluations=RASTRIGIN_BUDGET))(keys)
    f, x = np.asarray(res.f), np.asarray(res.x)
    assert np.all(np.asarray(res.num_evaluations) <= RASTRIGIN_BUDGET)
    np.testing.assert_allclose(np.asarray(jax.vmap(rastrigin)(res.x)), f)  # .f is the cost of .x
    success = (f <= 1e-3) & (np.max(np.abs(x), axis=1) <= 1e-3)
    assert success.sum() >= 9, f"successes {success.sum()}/10, f = {f}"


def test_bounds_respected_by_every_evaluated_point():
    """Every candidate and re-annealing probe lies in the box, also when the optimum is outside it."""
    lower = jnp.array([-1.0, 0.5, -3.0])
    upper = jnp.array([2.0, 1.0, -2.0])
    target = jnp.array([3.0, -4.0, 0.0])  # outside the box: the constrained optimum is the corner (2, 0.5, -2)

    def cost(x):
        return jnp.sum((x - target) ** 2)

    asa = ASA(4, jnp.zeros(3), lower, upper)
    params = asa.default_params.replace(acceptance_frequency_modulus=10)

    def generation(state, key):
        k_ask, k_tell = jax.random.split(key)
        pop, state = asa.ask(k_ask, state, params)
        state, _ = asa.tell(k_tell, pop, jax.vmap(cost)(pop), state, params)
        return state, (pop.min(axis=0), pop.max(axis=0))

    @jax.jit
    def run(key):
        state = asa.init(key, jnp.array([10.0, -10.0, 0.0]), params)  # clipped into the box
        start = state.mean
        state, (lo, hi) = jax.lax.scan(generation, state, jax.random.split(key, 400))
        return start, state, lo.min(axis=0), hi.max(axis=0)

    start, state, lo, hi = run(jax.random.PRNGKey(1))
    np.testing.assert_array_equal(start, jnp.clip(jnp.array([10.0, -10.0, 0.0]), lower, upper))
    assert np.all(lo >= lower) and np.all(hi <= upper)
    assert int(state.num_reanneals) > 0  # probes were generated and checked too
    np.testing.assert_allclose(state.best_solution, jnp.array([2.0, 0.5, -2.0]), atol=1e-3)

    res = asa_minimize(
        cost, lower, upper, key=jax.random.PRNGKey(2), max_evaluations=2000, population_size=3, x0=jnp.full(3, 5.0)
    )
    assert np.all(res.x >= lower) and np.all(res.x <= upper)


def test_generating_formula_and_inverse():
    """The quantile is Ingber's y = sgn(u - 1/2) T [(1 + 1/T)^|2u - 1| - 1] and inverts the analytic CDF."""
    u = jnp.linspace(0.0, 1.0, 201)
    for t in [1.0, 0.1, 1e-3]:
        naive = jnp.sign(u - 0.5) * t * ((1.0 + 1.0 / t) ** jnp.abs(2.0 * u - 1.0) - 1.0)
        np.testing.assert_allclose(asa_generating_quantile(u, t), naive, rtol=1e-12, atol=1e-15)
    for t in [1.0, 1e-2, 1e-8, 1e-15]:
        y = np.asarray(asa_generating_quantile(u, t))
        assert np.all(np.abs(y) <= 1.0)
        np.testing.assert_allclose(y[[0, 100, -1]], [-1.0, 0.0, 1.0], atol=1e-12)
        np.testing.assert_allclose(asa_generating_cdf(y, t), u, atol=1e-10)


@pytest.mark.parametrize("temperature", [1.0, 1e-2, 1e-6])
def test_generating_samples_match_analytic_cdf(temperature):
    """Samples lie in [-1, 1] and pass a KS test against F(y) = 1/2 + sgn(y) ln(1 + |y|/T) / (2 ln(1 + 1/T))."""
    y = np.asarray(asa_generating_sample(jax.random.PRNGKey(3), temperature, (20_000,)))
    assert np.all(np.abs(y) <= 1.0)
    res = stats.kstest(y, lambda v: np.asarray(asa_generating_cdf(jnp.asarray(v), temperature)))
    assert res.pvalue > 1e-3, res


def test_generating_samples_concentrate_as_temperature_falls():
    """P(|y| < a) = ln(1 + a/T) / ln(1 + 1/T) grows towards 1 as T falls, and the samples follow it."""
    a = 1e-3
    key = jax.random.PRNGKey(4)
    fractions, analytic = [], []
    for t in [1.0, 1e-2, 1e-4, 1e-8, 1e-12]:
        y = np.asarray(asa_generating_sample(key, t, (20_000,)))
        fractions.append(np.mean(np.abs(y) < a))
        analytic.append(float(np.log1p(a / t) / np.log1p(1.0 / t)))
        assert abs(fractions[-1] - analytic[-1]) < 0.02
    assert np.all(np.diff(fractions) > 0) and np.all(np.diff(analytic) > 0)
    assert fractions[0] < 0.01 and fractions[-1] > 0.7


def test_truncated_generation_matches_conditioned_distribution():
    """Candidates near a bound follow the generating law conditioned on the box (ASA's redraw-until-inside)."""
    lower, upper = jnp.zeros(1), jnp.ones(1)
    x, t = 0.05, 0.1
    asa = ASA(20_000, jnp.zeros(1), lower, upper)
    params = asa.default_params
    state = asa.init(jax.random.PRNGKey(0), jnp.array([x]), params)
    state = state.replace(parameter_temperature=jnp.array([t]))
    pop, _ = asa.ask(jax.random.PRNGKey(5), state, params)
    y = np.asarray(pop[:, 0]) - x  # range is 1
    assert np.all(pop >= lower) and np.all(pop <= upper)
    f_lo, f_hi = asa_generating_cdf(-x, t), asa_generating_cdf(1.0 - x, t)
    conditional = (np.asarray(asa_generating_cdf(jnp.asarray(y), t)) - f_lo) / (f_hi - f_lo)
    assert stats.kstest(conditional, "uniform").pvalue > 1e-3


def test_temperature_schedules_and_reannealing():
    """T_i = T_0 exp(-c k_i^(1/D)); re-annealing rescales by s_max / s_i so insensitive parameters run hotter."""
    lower, upper = -jnp.ones(2), jnp.ones(2)

    def cost(x):  # sensitivity in x_0 is ~1000x that in x_1
        return 1000.0 * (x[0] - 0.3) ** 2 + (x[1] + 0.2) ** 2

    asa = ASA(1, jnp.zeros(2), lower, upper)
    assert isinstance(asa, EvolutionaryAlgorithm)
    params = asa.default_params
    c = -np.log(params.temperature_ratio_scale) * np.exp(-np.log(params.temperature_anneal_scale) / 2)
    state = asa.init(jax.random.PRNGKey(0), jnp.zeros(2), params)
    np.testing.assert_allclose(state.parameter_temperature, np.exp(-c))  # k_i = 1, T_0i = 1

    res = asa_minimize(cost, lower, upper, key=jax.random.PRNGKey(6), max_evaluations=1500)
    st = res.state
    assert int(st.num_reanneals) >= 2
    k, temp = np.asarray(st.parameter_annealing_time), np.asarray(st.parameter_temperature)
    np.testing.assert_allclose(temp, np.maximum(np.exp(-c * np.sqrt(k)), np.finfo(float).eps), rtol=1e-10)
    assert temp[1] > temp[0]  # the insensitive parameter is hotter
    np.testing.assert_allclose(res.x, [0.3, -0.2], atol=2e-2)
    # One-sided finite-difference sensitivities at the probed best point, step delta_x * range
    g = np.asarray(jax.grad(cost)(st.probe_base))
    step = np.asarray(st.probe_step)
    np.testing.assert_allclose(np.asarray(st.tangents), g + np.array([1000.0, 1.0]) * step, rtol=1e-6, atol=1e-9)


def test_pytree_solution_and_metrics():
    """evosax interface: pytree solutions and bounds, population of population_size, metrics from tell."""
    solution = {"a": jnp.zeros(2), "b": jnp.zeros(())}
    lower = {"a": jnp.array([-1.0, -2.0]), "b": jnp.array(0.0)}
    upper = {"a": jnp.array([1.0, 2.0]), "b": jnp.array(5.0)}
    asa = ASA(5, solution, lower, upper)
    params = asa.default_params
    state = asa.init(jax.random.PRNGKey(0), solution, params)
    pop, state = asa.ask(jax.random.PRNGKey(1), state, params)
    assert pop["a"].shape == (5, 2) and pop["b"].shape == (5,)
    fitness = jnp.sum(pop["a"] ** 2, axis=1) + (pop["b"] - 1.0) ** 2
    state, metrics = asa.tell(jax.random.PRNGKey(2), pop, fitness, state, params)
    assert float(metrics["best_fitness"]) == pytest.approx(float(fitness.min()))
    assert int(state.num_generated) == 5 and int(state.generation_counter) == 1
    assert np.isfinite(float(state.cost_temperature_init))  # estimated from the first population
