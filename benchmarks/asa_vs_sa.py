"""Adaptive simulated annealing (`jaxarray.optimize.asa`) against evosax's `SimulatedAnnealing` at equal budgets.

Problems: Rastrigin on [-5.12, 5.12]^d, Ackley on [-32.768, 32.768]^d and Rosenbrock on [-5, 10]^d, each in d = 2
and d = 10 (all have global minimum f = 0). Every algorithm gets the same number of cost evaluations per run and the
same uniformly random start point per seed; the seeds are vmapped into one compiled call per (problem, algorithm).

Algorithms:
  * ASA: `asa_minimize` with Ingber's default options, population_size 1 (serial ASA, the initial point counted).
  * ASA (batch 10): the same with 10 candidates per generation (ASA_PARALLEL-style block acceptance).
  * SA: evosax `SimulatedAnnealing`, population 10, its default params and default std 1 (out of the box).
  * SA (std 0.1 range): the same with the proposal std set to a tenth of the box width.
  evosax SA is unbounded: its proposals are clipped into the box before they are evaluated and told.

Reported per cell: median and best final best-so-far cost over the seeds, the number of seeds reaching f <= 1e-3,
and the wall time of the vmapped call including compilation.

    python benchmarks/asa_vs_sa.py                          # 10 seeds, budgets 5000 (d = 2) and 20000 (d = 10)
    python benchmarks/asa_vs_sa.py --seeds 3 --budget-2d 1000 --budget-10d 2000   # smoke test
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from evosax.algorithms import SimulatedAnnealing
from machine import machine_info

import jaxarray  # noqa: F401  (float64)
from jaxarray.optimize.asa import asa_minimize

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "asa_vs_sa.json"
SUCCESS_TOL = 1e-3


def rastrigin(x: jax.Array) -> jax.Array:
    return 10.0 * x.size + jnp.sum(x**2 - 10.0 * jnp.cos(2.0 * jnp.pi * x))


def ackley(x: jax.Array) -> jax.Array:
    d = x.size
    return (
        -20.0 * jnp.exp(-0.2 * jnp.sqrt(jnp.sum(x**2) / d))
        - jnp.exp(jnp.sum(jnp.cos(2.0 * jnp.pi * x)) / d)
        + 20.0
        + jnp.e
    )


def rosenbrock(x: jax.Array) -> jax.Array:
    return jnp.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2)


PROBLEMS: dict[str, tuple[Callable[[jax.Array], jax.Array], float, float]] = {
    "rastrigin": (rastrigin, -5.12, 5.12),
    "ackley": (ackley, -32.768, 32.768),
    "rosenbrock": (rosenbrock, -5.0, 10.0),
}


def run_asa(f, lower, upper, keys, starts, budget: int, population_size: int) -> np.ndarray:
    def one(key, x0):
        return asa_minimize(f, lower, upper, key=key, x0=x0, max_evaluations=budget, population_size=population_size).f

    return np.asarray(jax.jit(jax.vmap(one))(keys, starts))


def run_sa(f, lower, upper, keys, starts, budget: int, population_size: int, std: float | None) -> np.ndarray:
    solution = jnp.zeros_like(lower)
    schedule = optax.constant_schedule(1.0 if std is None else std)
    sa = SimulatedAnnealing(population_size, solution, std_schedule=schedule)
    params = sa.default_params
    num_generations = budget // population_size
    batched_f = jax.vmap(f)

    def one(key, x0):
        state = sa.init(key, x0, params)

        def generation(state, key):
            key_ask, key_tell = jax.random.split(key)
            pop, state = sa.ask(key_ask, state, params)
            pop = jnp.clip(pop, lower, upper)
            state, _ = sa.tell(key_tell, pop, batched_f(pop), state, params)
            return state, None

        state, _ = jax.lax.scan(generation, state, jax.random.split(key, num_generations))
        return state.best_fitness

    return np.asarray(jax.jit(jax.vmap(one))(keys, starts))


ALGORITHMS = {
    "ASA": lambda f, lo, hi, k, x0, b: run_asa(f, lo, hi, k, x0, b, 1),
    "ASA (batch 10)": lambda f, lo, hi, k, x0, b: run_asa(f, lo, hi, k, x0, b, 10),
    "SA": lambda f, lo, hi, k, x0, b: run_sa(f, lo, hi, k, x0, b, 10, None),
    "SA (std 0.1 range)": lambda f, lo, hi, k, x0, b: run_sa(f, lo, hi, k, x0, b, 10, 0.1 * float(hi[0] - lo[0])),
}


def markdown_table(rows: list[dict]) -> str:
    lines = [
        "| problem | d | budget | algorithm | median f | best f | seeds f <= 1e-3 | time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['problem']} | {r['d']} | {r['budget']} | {r['algorithm']} | {r['median']:.3g} | {r['best']:.3g} "
            f"| {r['successes']}/{r['seeds']} | {r['seconds']:.1f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--budget-2d", type=int, default=5000)
    parser.add_argument("--budget-10d", type=int, default=20_000)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()

    rows: list[dict] = []
    report = {
        "machine": machine_info(),
        "settings": {
            "seeds": args.seeds,
            "budgets": {"2": args.budget_2d, "10": args.budget_10d},
            "success_tol": SUCCESS_TOL,
            "algorithms": list(ALGORITHMS),
            "note": "equal cost-evaluation budgets; same random start per seed; f is the best cost found",
        },
        "results": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for name, (f, lo, hi) in PROBLEMS.items():
        for d, budget in ((2, args.budget_2d), (10, args.budget_10d)):
            lower, upper = jnp.full(d, lo), jnp.full(d, hi)
            key_start, key_run = jax.random.split(jax.random.PRNGKey(2024 + d))
            starts = jax.random.uniform(key_start, (args.seeds, d), minval=lower, maxval=upper)
            keys = jax.random.split(key_run, args.seeds)
            for algorithm, runner in ALGORITHMS.items():
                t = time.perf_counter()
                values = runner(f, lower, upper, keys, starts, budget)
                seconds = time.perf_counter() - t
                row = {
                    "problem": name,
                    "d": d,
                    "budget": budget,
                    "algorithm": algorithm,
                    "median": float(np.median(values)),
                    "best": float(np.min(values)),
                    "worst": float(np.max(values)),
                    "successes": int(np.sum(values <= SUCCESS_TOL)),
                    "seeds": args.seeds,
                    "seconds": seconds,
                    "values": [float(v) for v in values],
                }
                rows.append(row)
                print(
                    f"{name:10s} d={d:2d} {algorithm:20s} median {row['median']:.3g}  best {row['best']:.3g}  "
                    f"({seconds:.1f} s)",
                    flush=True,
                )
                args.out.write_text(json.dumps(report, indent=2) + "\n")
    print()
    print(markdown_table(rows))
    print(f"\nwrote {args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}")


if __name__ == "__main__":
    main()
