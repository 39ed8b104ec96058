"""NSGA-II (jaxarray.optimize.nsga2): ranking against brute force, operators, pymoo parity, constraints."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxarray.optimize import (
    NSGA2,
    constraint_violation,
    crowding_distance,
    non_dominated_rank,
    nsga2_minimize,
    polynomial_mutation,
    sbx_crossover,
)

# ---------------------------------------------------------------------------------------------------------
# Brute-force NumPy references (Deb et al., 2002; Deb, 2000)
# ---------------------------------------------------------------------------------------------------------


def _dominates(fi, fj, cvi, cvj) -> bool:
    if cvi <= 0 and cvj > 0:
        return True
    if cvi > 0 and cvj > 0:
        return cvi < cvj
    if cvi > 0 and cvj <= 0:
        return False
    return bool(np.all(fi <= fj) and np.any(fi < fj))


def _ref_rank(f: np.ndarray, cv: np.ndarray) -> np.ndarray:
    n = len(f)
    rank = np.full(n, -1)
    remaining = set(range(n))
    k = 0
    while remaining:
        front = [j for j in remaining if not any(_dominates(f[i], f[j], cv[i], cv[j]) for i in remaining if i != j)]
        assert front, "domination must be acyclic"
        rank[front] = k
        remaining -= set(front)
        k += 1
    return rank


def _ref_crowding(f: np.ndarray, rank: np.ndarray) -> np.ndarray:
    d = np.zeros(len(f))
    for r in np.unique(rank):
        idx = np.flatnonzero(rank == r)
        for m in range(f.shape[1]):
            order = idx[np.argsort(f[idx, m])]
            d[order[0]] = d[order[-1]] = np.inf
            span = f[order[-1], m] - f[order[0], m]
            for a in range(1, len(order) - 1):
                if span > 0:
                    d[order[a]] += (f[order[a + 1], m] - f[order[a - 1], m]) / span
    return d


@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("constrained", [False, True])
def test_rank_and_crowding_match_brute_force(m, constrained):
    rng = np.random.default_rng(10 * m + constrained)
    for trial in range(3):
        n = 50
        f = rng.random((n, m))
        if trial == 2:  # coarse grid: ties and duplicates
            f = np.round(f * 4)
        cv = np.zeros(n)
        if constrained:
            cv = np.where(rng.random(n) < 0.4, np.round(rng.random(n) * 3, 1), 0.0)  # ties among infeasible
        rank = np.asarray(non_dominated_rank(jnp.asarray(f), jnp.asarray(cv)))
        np.testing.assert_array_equal(rank, _ref_rank(f, cv))
        if trial < 2:  # crowding is unambiguous only without ties
            cd = np.asarray(crowding_distance(jnp.asarray(f), jnp.asarray(rank)))
            ref = _ref_crowding(f, rank)
            np.testing.assert_array_equal(np.isinf(cd), np.isinf(ref))
            np.testing.assert_allclose(cd[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-12, atol=1e-12)
            for r in np.unique(rank):  # boundary points of every front (per objective) are infinite
                idx = np.flatnonzero(rank == r)
                assert np.all(np.isinf(cd[idx[np.argmin(f[idx], axis=0)]]))
                assert np.all(np.isinf(cd[idx[np.argmax(f[idx], axis=0)]]))


def test_rank_chain_and_feasibility_order():
    # a chain of n mutually dominating points needs n peeling iterations
    t = jnp.linspace(0.0, 1.0, 30)
    np.testing.assert_array_equal(np.asarray(non_dominated_rank(jnp.stack([t, t], 1))), np.arange(30))
    # feasible beats infeasible whatever the objectives; among infeasible the smaller violation wins
    f = jnp.array([[0.0, 0.0], [5.0, 5.0], [1.0, 1.0], [9.0, 9.0]])
    g = jnp.array([[0.5, 0.2], [-1.0, -2.0], [2.0, -1.0], [0.1, -3.0]])
    cv = constraint_violation(g)
    np.testing.assert_allclose(np.asarray(cv), [0.7, 0.0, 2.0, 0.1])
    np.testing.assert_array_equal(np.asarray(non_dominated_rank(f, cv)), [2, 0, 3, 1])


# ---------------------------------------------------------------------------------------------------------
# Variation operators
# ---------------------------------------------------------------------------------------------------------


def test_sbx_and_polynomial_mutation_stay_within_bounds():
    rng = np.random.default_rng(0)
    n, d = 2000, 7
    lower = jnp.asarray(rng.uniform(-5, 0, d))
    upper = lower + jnp.asarray(rng.uniform(0.1, 4, d))
    upper = upper.at[-1].set(lower[-1])  # a fixed variable
    u1, u2 = rng.random((2, n, d))
    p1 = lower + u1 * (upper - lower)
    p2 = lower + u2 * (upper - lower)
    p1 = p1.at[:100].set(lower).at[100:200].set(upper)  # parents on the bounds
    p2 = p2.at[200:300].set(p1[200:300])  # identical parents
    keys = jax.random.split(jax.random.key(0), n)
    sbx = jax.vmap(sbx_crossover, in_axes=(0, 0, 0, None, None, None, None))
    for eta in (2.0, 10.0, 30.0):
        c1, c2 = sbx(keys, p1, p2, lower, upper, eta, 1.0)
        for c in (c1, c2):
            assert bool(jnp.all(jnp.isfinite(c)))
            assert bool(jnp.all((c >= lower) & (c <= upper)))
        assert float(jnp.mean(c1 != p1)) > 0.2  # it does recombine
        np.testing.assert_array_equal(np.asarray(c1[200:300]), np.asarray(p1[200:300]))
        for x in (p1, c1):
            y = jax.vmap(polynomial_mutation, in_axes=(0, 0, None, None, None, None))(keys, x, lower, upper, eta, 1.0)
            assert bool(jnp.all(jnp.isfinite(y)))
            assert bool(jnp.all((y >= lower) & (y <= upper)))
            assert float(jnp.mean(y[:, :-1] != x[:, :-1])) > 0.9
    # probability 0: parents are copied
    c1, c2 = sbx(keys, p1, p2, lower, upper, 10.0, 0.0)
    np.testing.assert_array_equal(np.asarray(c1), np.asarray(p1))
    y = jax.vmap(polynomial_mutation, in_axes=(0, 0, None, None, None, None))(keys, p1, lower, upper, 20.0, 0.0)
    np.testing.assert_array_equal(np.asarray(y), np.asarray(p1))


# ---------------------------------------------------------------------------------------------------------
# evosax ask/tell interface
# ---------------------------------------------------------------------------------------------------------


def test_evosax_ask_tell_interface():
    def f(x):  # Schaffer-like, with failed (NaN) evaluations for x0 > 0.9
        f = jnp.stack([jnp.sum(x**2, -1), jnp.sum((x - 1.0) ** 2, -1)], -1)
        return f + jnp.where(x[..., :1] > 0.9, jnp.nan, 0.0)

    strategy = NSGA2(population_size=12, solution=jnp.zeros(3), lower=-1.0, upper=2.0)
    params = strategy.default_params
    assert params.crossover_prob == 0.9 and params.eta_c == 10.0 and params.eta_m == 20.0
    assert params.mutation_prob == pytest.approx(1 / 3)
    key = jax.random.key(1)
    x0 = strategy.initial_population(key, params)
    state = strategy.init(key, x0, f(x0), params)
    for k in jax.random.split(key, 4):
        x, state = strategy.ask(k, state, params)
        assert x.shape == (12, 3) and bool(jnp.all((x >= -1.0) & (x <= 2.0)))
        state, metrics = strategy.tell(k, x, f(x), state, params)
    assert int(state.generation_counter) == 4
    assert state.fitness.shape == (12, 2) and state.best_fitness.shape == (12, 2)
    assert set(metrics) >= {"num_front", "num_feasible", "ideal_point"}
    xf, ff = strategy.get_pareto_front(state)
    assert len(xf) == int(metrics["num_front"]) > 0
    assert np.all(np.isfinite(ff)) and np.all(xf[:, 0] <= 0.9)
    np.testing.assert_array_equal(np.isnan(np.asarray(state.best_fitness[:, 0])), ~np.asarray(state.front))


# ---------------------------------------------------------------------------------------------------------
# ZDT1-3 against their true fronts (hypervolume, reference point (1.1, 1.1))
# ---------------------------------------------------------------------------------------------------------


def _zdt_g(x):
    return 1.0 + 9.0 * jnp.sum(x[1:]) / (x.shape[0] - 1)


def zdt1(x):
    g = _zdt_g(x)
    return jnp.array([x[0], g * (1.0 - jnp.sqrt(x[0] / g))])


def zdt2(x):
    g = _zdt_g(x)
    return jnp.array([x[0], g * (1.0 - (x[0] / g) ** 2)])


def zdt3(x):
    g = _zdt_g(x)
    return jnp.array([x[0], g * (1.0 - jnp.sqrt(x[0] / g) - x[0] / g * jnp.sin(10.0 * jnp.pi * x[0]))])


POP, N_GEN, SEEDS = 200, 200, range(5)  # 40 000 evaluations each


@pytest.mark.parametrize("name,fn", [("zdt1", zdt1), ("zdt2", zdt2), ("zdt3", zdt3)])
def test_zdt_hypervolume_reaches_the_true_front(name, fn):
    """The hypervolume of our front against that of the true Pareto front (pymoo's ``pareto_front()``, the
    analytic front; no live pymoo run): the median over 5 seeds reaches >= 0.99 of it. A front of N points
    falls short of the continuous front's hypervolume by O(1/N): with 100 points ZDT2's concave front reached
    0.985-0.989 even after 400 generations; with 200 points: 0.9957, 0.9930, 0.9997 (ZDT1-3, measured)."""
    from pymoo.indicators.hv import HV
    from pymoo.problems import get_problem

    problem = get_problem(name)
    hv = HV(ref_point=np.array([1.1, 1.1]))
    true = hv(problem.pareto_front(n_pareto_points=2000) if name != "zdt3" else problem.pareto_front())
    ours = []
    for s in SEEDS:  # N_GEN - 1 offspring generations after the initial population, as pymoo counts n_gen
        res = nsga2_minimize(fn, np.zeros(30), np.ones(30), key=jax.random.key(s), population_size=POP,
                             generations=N_GEN - 1)
        x, f = res.pareto_front()
        np.testing.assert_allclose(problem.evaluate(x, return_values_of=["F"]), f, rtol=1e-10, atol=1e-12)
        ours.append(hv(f))
    ratio = np.median(ours) / true
    print(f"{name}: HV ours {np.round(ours, 4)}, true front {true:.4f}, median ratio {ratio:.4f}")
    assert 0.99 <= ratio <= 1.0 + 1e-9  # measured 0.9957 / 0.9930 / 0.9997


# ---------------------------------------------------------------------------------------------------------
# Constrained problems
# ---------------------------------------------------------------------------------------------------------


def constr_f(x):  # CONSTR (Deb et al., 2002, Table V)
    return jnp.array([x[0], (1.0 + x[1]) / x[0]])


def constr_g(x):
    return jnp.array([6.0 - (x[1] + 9.0 * x[0]), 1.0 + x[1] - 9.0 * x[0]])


def test_constrained_constr_front():
    res = nsga2_minimize(constr_f, [0.1, 0.0], [1.0, 5.0], key=jax.random.key(0), constraints=constr_g)
    x, f = res.pareto_front()
    assert len(x) >= 40
    g = np.stack([6.0 - (x[:, 1] + 9.0 * x[:, 0]), 1.0 + x[:, 1] - 9.0 * x[:, 0]], 1)
    assert np.all(g <= 0.0) and np.all(np.asarray(res.violation)[np.asarray(res.front)] == 0.0)
    # known front: f2 = (7 - 9 f1) / f1 on [7/18, 2/3] (g1 active), f2 = 1 / f1 on [2/3, 1]
    f2_star = np.where(f[:, 0] < 2 / 3, (7.0 - 9.0 * f[:, 0]) / f[:, 0], 1.0 / f[:, 0])
    err = (f[:, 1] - f2_star) / f2_star
    assert np.all(err >= -1e-9)  # nothing beyond the true front
    assert np.median(err) < 1.5e-2 and np.max(err) < 0.2  # pymoo's NSGA-II, same budget: 0.3-0.8 %, 5-9 %
    assert f[:, 0].min() < 7 / 18 + 0.02 and f[:, 0].max() > 0.98  # spread over the whole front


def bnh_f(x):
    return jnp.array([4.0 * x[0] ** 2 + 4.0 * x[1] ** 2, (x[0] - 5.0) ** 2 + (x[1] - 5.0) ** 2])


def bnh_g(x):
    g1 = ((x[0] - 5.0) ** 2 + x[1] ** 2 - 25.0) / 25.0
    g2 = -((x[0] - 8.0) ** 2 + (x[1] + 3.0) ** 2 - 7.7) / 7.7
    return jnp.array([g1, g2])


def test_constrained_bnh_front():
    from pymoo.problems import get_problem

    problem = get_problem("bnh")
    res = nsga2_minimize(bnh_f, problem.xl, problem.xu, key=jax.random.key(3), constraints=bnh_g)
    x, f = res.pareto_front()
    assert len(x) >= 40
    F, G = problem.evaluate(x, return_values_of=["F", "G"])
    np.testing.assert_allclose(F, f, rtol=1e-10)
    assert np.all(G <= 0.0)
    # known front: x1 = x2 in [0, 3], then x2 = 3, x1 in [3, 5]
    t = np.linspace(0.0, 5.0, 20001)
    front = np.asarray(jax.vmap(bnh_f)(jnp.stack([t, np.minimum(t, 3.0)], 1)))
    scale = front.max(0) - front.min(0)
    dist = np.min(np.linalg.norm((f[:, None, :] - front[None]) / scale, axis=-1), axis=1)
    assert np.median(dist) < 2e-3 and np.max(dist) < 0.04  # seeds 0-5: median <= 6e-4, max <= 0.018
    cover = np.min(np.linalg.norm((front[::200, None, :] - f[None]) / scale, axis=-1), axis=1)
    assert np.max(cover) < 0.08  # largest gap along the front; seeds 0-5: <= 0.047
