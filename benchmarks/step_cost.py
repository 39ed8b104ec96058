"""Cost of the hot path: compile time, time per step for one design, and per design in a vmapped
batch, for both systems and both joint types on the defaults (no timed unit tests: this script).

    python benchmarks/step_cost.py                 # 0.5 s horizons, times extrapolated to t_end = 8 s
    python benchmarks/step_cost.py --t-end 8       # the full deployment
    python benchmarks/step_cost.py --only flexible-clearance --batch 25

Also reports XLA's flop count of one step (cost analysis of the compiled single step) and the
achieved rate, to say how far a step is from the arithmetic it really needs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import jax
import jax.numpy as jnp

import jaxarray as ja
from jaxarray.integrators import GeneralizedAlpha
from jaxarray.simulate import simulate_unchecked, step_problem
from jaxarray.system import ArraySystem

CASES = ["flexible-clearance", "flexible-ideal", "rigid-clearance", "rigid-ideal"]


def _step_flops(config: ja.Config) -> float:
    """XLA's flop estimate for one generalized-alpha step (single design)."""
    params, design = ja.Params(), ja.Design()
    system = ArraySystem(config)
    integ = GeneralizedAlpha(h=config.dt, rho_inf=config.rho_inf, iterations=config.newton_iterations,
                             max_iterations=config.newton_max_iterations, tol=config.newton_tol)
    mech = system.initial_mechanism_state(params)
    prob = step_problem(system, params, design, mech)
    q0 = system.initial_coords(params)
    state = integ.init(prob, q0, 0 * q0)
    matrix = integ.iteration_matrix(prob, state)
    compiled = jax.jit(lambda s, m: integ.step(prob, s, m)).lower(state, matrix).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return float(cost.get("flops", float("nan")))


def bench(case: str, t_end: float, batch: int, full_t_end: float) -> dict:
    system, joints = case.split("-")
    config = ja.Config(system=system, joints=joints, t_end=t_end)
    params = ja.Params()
    single = jax.jit(lambda k, th: simulate_unchecked(params, ja.Design(k, th), config))
    t0 = time.perf_counter()
    compiled = single.lower(0.2, math.pi).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(0.2, math.pi))
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(0.25, 1.2 * math.pi))
    run_s = time.perf_counter() - t0
    step_us = run_s / config.n_steps * 1e6

    ks = jnp.linspace(0.1, 0.5, batch)
    ths = jnp.linspace(0.5, 2.5, batch) * math.pi
    batched = jax.jit(jax.vmap(lambda k, th: simulate_unchecked(params, ja.Design(k, th), config)))
    t0 = time.perf_counter()
    bcompiled = batched.lower(ks, ths).compile()
    bcompile_s = time.perf_counter() - t0
    jax.block_until_ready(bcompiled(ks, ths))
    t0 = time.perf_counter()
    jax.block_until_ready(bcompiled(ks * 1.01, ths))
    brun_s = time.perf_counter() - t0
    per_design_step_us = brun_s / config.n_steps / batch * 1e6
    full_steps = round(full_t_end / config.dt)
    flops = _step_flops(config)
    return dict(
        case=case, dt=config.dt, steps_measured=config.n_steps, newton_iterations=config.newton_iterations,
        compile_s=compile_s, step_us=step_us, batch=batch, batch_compile_s=bcompile_s,
        batch_per_design_step_us=per_design_step_us, batch_speedup=step_us / per_design_step_us,
        full_t_end=full_t_end, full_steps=full_steps,
        single_run_full_s=step_us * full_steps * 1e-6,
        batch_run_full_s=per_design_step_us * batch * full_steps * 1e-6,
        step_flops=flops, achieved_gflops_single=flops / (step_us * 1e-6) / 1e9,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.5, help="simulated horizon measured [s] (default 0.5)")
    ap.add_argument("--full-t-end", type=float, default=8.0, help="horizon the times are scaled to [s]")
    ap.add_argument("--batch", type=int, default=25, help="designs in the vmapped batch (default 25)")
    ap.add_argument("--only", choices=CASES, nargs="+", default=CASES)
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    print(f"jax {jax.__version__}, devices {jax.devices()}, cores {os.cpu_count()}", flush=True)
    rows = []
    for case in args.only:
        r = bench(case, args.t_end, args.batch, args.full_t_end)
        rows.append(r)
        print(f"{case:20s} dt={r['dt']:.0e} compile {r['compile_s']:5.1f} s | one design {r['step_us']:7.1f} us/step"
              f" | batch {r['batch']}: {r['batch_per_design_step_us']:6.1f} us/design-step"
              f" ({r['batch_speedup']:.1f}x), compile {r['batch_compile_s']:5.1f} s"
              f" | {r['full_t_end']:g} s run: one {r['single_run_full_s']:7.1f} s, batch {r['batch_run_full_s']:7.1f} s"
              f" | {r['step_flops'] / 1e3:.0f} kflop/step = {r['achieved_gflops_single']:.2f} GFLOP/s", flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
