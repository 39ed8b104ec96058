"""Where a step's Newton iteration starts (``Config.newton_start``), timed: the flexible clearance-joint batch of 25
designs (step_cost.py's diagonal of the box, K 1 % up), 2 s (impacts and latching included), each start compiled
first, then run alternately; wall and CPU seconds, per design-step, and each design's mean Newton iterations.

    python benchmarks/newton_start_ab.py --out benchmarks/results/newton_start_ab.json
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
from machine import cpu_jiffies, machine_info, stolen_share

import jaxarray as ja
from jaxarray.results import write_json
from jaxarray.simulate import simulate_unchecked

STARTS = ("previous", "extrapolated")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=2.0, help="simulated horizon [s] (default 2)")
    ap.add_argument("--repeats", type=int, default=3, help="alternating runs of each start (default 3)")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    machine = machine_info()
    params = ja.Params()
    ks = jnp.linspace(0.1, 0.5, 25) * 1.01
    ths = jnp.linspace(0.5, 2.5, 25) * math.pi
    programs = {}
    for start in STARTS:
        config = ja.Config(t_end=args.t_end, newton_start=start)
        fn = jax.jit(jax.vmap(lambda k, th, c=config: simulate_unchecked(params, ja.Design(k, th), c)))
        programs[start] = (config, fn.lower(ks, ths).compile())
    runs = []
    for rep in range(args.repeats):
        for start, (config, fn) in programs.items():
            jiffies = cpu_jiffies()
            cpu0, wall0 = time.process_time(), time.perf_counter()
            r = jax.block_until_ready(fn(ks, ths))
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
            design_steps = len(ks) * config.n_steps
            row = dict(start=start, repeat=rep, wall_s=wall, cpu_s=cpu,
                       wall_us_per_design_step=wall / design_steps * 1e6,
                       cpu_us_per_design_step=cpu / design_steps * 1e6,
                       mean_iterations_per_design=float(np.mean(r.newton_iterations)),
                       stolen_share=stolen_share(jiffies), failed=int(np.sum(r.failed)))
            print(row, flush=True)
            runs.append(row)
    if args.out:
        write_json(args.out, dict(machine=machine, t_end=args.t_end, batch=len(ks), runs=runs))


if __name__ == "__main__":
    main()
