"""Cost of the hot path: compile time, time per step for one design, and per design in vmapped
batches (default 1, 25 and 100 designs), for both systems and both joint models on the defaults, each at
its default time step (no timed unit tests: this script).

    python benchmarks/step_cost.py                 # 0.5 s horizons, times extrapolated to t_end = 8 s
    python benchmarks/step_cost.py --t-end 8       # the full deployment
    python benchmarks/step_cost.py --only flexible-clearance --batch 25 100
    python benchmarks/step_cost.py --only flexible-clearance --batch 25 --t-end 2 --newton-stop contraction
    python benchmarks/step_cost.py --only flexible-clearance --batch 25 --t-end 2 --newton-start previous

Also reports XLA's flop count of a step and the achieved rate, to say how far a step is from the
arithmetic it really needs. XLA's cost analysis counts a while-loop body once, so the count is that of a
step with a single Newton iteration (every step takes at least 3): a lower bound, and so are the GFLOP/s.
Memory per design: the compiled batch program's arguments, outputs and temporaries over the batch size.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
from machine import cpu_jiffies, machine_info, stolen_share

import jaxarray as ja
from jaxarray.integrators import GeneralizedAlpha
from jaxarray.results import write_json
from jaxarray.simulate import simulate_unchecked, step_problem
from jaxarray.system import ArraySystem

CASES = ["flexible-clearance", "flexible-ideal", "rigid-clearance", "rigid-ideal"]


def _step_flops(config: ja.Config) -> float:
    """XLA's flop count of one generalized-alpha step with one Newton iteration (single design): a lower
    bound of a real step's flops."""
    params, design = ja.Params(), ja.Design()
    system = ArraySystem(config)
    integ = GeneralizedAlpha(h=config.dt, rho_inf=config.rho_inf, iterations=1, max_iterations=1,
                             tol=config.newton_tol)
    mech = system.initial_mechanism_state(params)
    prob = step_problem(system, params, design, mech)
    q0 = system.initial_coords(params)
    state = integ.init(prob, q0, 0 * q0)
    matrix = integ.iteration_matrix(prob, state)
    compiled = jax.jit(lambda s, m: integ.step(prob, s, m)).lower(state, matrix).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return float(cost.get("flops", float("nan")))


def _memory_bytes(compiled) -> float:
    m = compiled.memory_analysis()
    if m is None:
        return float("nan")
    return float(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)


def bench(case: str, t_end: float, batches: list[int], full_t_end: float, newton_stop: str | None = None,
          newton_start: str | None = None) -> dict:
    """Compile and run times of one case, for one design and for each batch size."""
    system, joints = case.split("-")
    config = ja.Config(system=system, joints=joints, t_end=t_end)
    config = config if newton_stop is None else config.replace(newton_stop=newton_stop)
    config = config if newton_start is None else config.replace(newton_start=newton_start)
    params = ja.Params()
    single = jax.jit(lambda k, th: simulate_unchecked(params, ja.Design(k, th), config))
    # the design of the batch of 1 below (K = 0.1, theta_r = 0.5 pi, timed at K 1 % higher), so the two compare
    t0 = time.perf_counter()
    compiled = single.lower(0.1, 0.5 * math.pi).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(0.1, 0.5 * math.pi))
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(0.101, 0.5 * math.pi))
    run_s = time.perf_counter() - t0
    step_us = run_s / config.n_steps * 1e6
    flops = _step_flops(config)
    full_steps = round(full_t_end / config.dt)
    rows = []
    for batch in batches:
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
        per = brun_s / config.n_steps / batch * 1e6
        rows.append(dict(batch=batch, compile_s=bcompile_s, per_design_step_us=per, speedup=step_us / per,
                         run_full_s=per * batch * full_steps * 1e-6,
                         achieved_gflops_lower_bound=flops / (per * 1e-6) / 1e9,
                         memory_per_design_mib=_memory_bytes(bcompiled) / batch / 2**20,
                         memory_per_design_note=f"measured at t_end = {t_end:g} s; the outputs grow with t_end"))
    return dict(
        case=case, dt=config.dt, steps_measured=config.n_steps, newton_iterations=config.newton_iterations,
        compile_s=compile_s, step_us=step_us, full_t_end=full_t_end, full_steps=full_steps,
        single_run_full_s=step_us * full_steps * 1e-6, step_flops_lower_bound=flops,
        achieved_gflops_single_lower_bound=flops / (step_us * 1e-6) / 1e9, batches=rows,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.5, help="simulated horizon measured [s] (default 0.5)")
    ap.add_argument("--full-t-end", type=float, default=8.0, help="horizon the times are scaled to [s]")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 25, 100],
                    help="designs per vmapped batch (default 1 25 100)")
    ap.add_argument("--only", choices=CASES, nargs="+", default=CASES)
    ap.add_argument("--newton-stop", choices=["correction", "contraction"], default=ja.Config().newton_stop,
                    help="Config.newton_stop (default: the package default)")
    ap.add_argument("--newton-start", choices=["extrapolated", "previous"], default=ja.Config().newton_start,
                    help="Config.newton_start (default: the package default)")
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    print(f"jax {jax.__version__}, devices {jax.devices()}, cores {os.cpu_count()}", flush=True)
    machine = machine_info()
    rows = []
    for case in args.only:
        start = cpu_jiffies()
        r = bench(case, args.t_end, args.batch, args.full_t_end, args.newton_stop, args.newton_start)
        r["stolen_share"] = stolen_share(start)
        rows.append(r)
        print(f"{case:20s} dt={r['dt']:.0e} compile {r['compile_s']:5.1f} s | one design {r['step_us']:7.1f} us/step"
              f" | >= {r['step_flops_lower_bound'] / 1e3:.0f} kflop/step | stolen {r['stolen_share'] or 0:.0%}",
              flush=True)
        for b in r["batches"]:
            print(f"    batch {b['batch']:4d}: {b['per_design_step_us']:6.1f} us/design-step ({b['speedup']:.1f}x),"
                  f" compile {b['compile_s']:5.1f} s, {r['full_t_end']:g} s run {b['run_full_s']:7.1f} s,"
                  f" >= {b['achieved_gflops_lower_bound']:.2f} GFLOP/s, {b['memory_per_design_mib']:.2f} MiB/design",
                  flush=True)
    if args.out:
        machine["load_average_at_end"] = list(os.getloadavg())
        write_json(Path(args.out), {"machine": machine, "t_end": args.t_end, "newton_stop": args.newton_stop,
                                    "newton_start": args.newton_start, "cases": rows})


if __name__ == "__main__":
    main()
