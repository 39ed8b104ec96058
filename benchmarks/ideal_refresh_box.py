"""Flexible panels on ideal joints with the iteration matrix refreshed every 2 ms (the default,
``config.DEFAULT_REFRESH_INTERVAL``, with the Newton cap ``config.DEFAULT_NEWTON_MAX_ITERATIONS`` of 50) against
the refresh at every 1 ms output with a cap of 20 (the default before): the seed's whole flexible 5 x 5 box over 8 s
at the model's default dt (5e-5 s), one vmapped batch of 25, under each variant in turn. Per variant: compile and
run seconds, microseconds per design-step, Newton iterations per step, which designs failed; and how far the 2 ms
runs' indices and hinge angles are from the 1 ms run's.

At 2 ms with a cap of 20 Newton iterations one box design fails (``config.py``'s note on the refresh interval); the
failure is the cap, not a divergence: with 50 iterations allowed, that design runs through.

    python benchmarks/ideal_refresh_box.py --out benchmarks/results/ideal_refresh_box.json   # ~5 min on 2 cores
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.design import PRELOAD_RANGE, PRELOAD_RANGE_PI, STIFFNESS_RANGE, design_grid
from jaxarray.indices import INDEX_NAMES
from jaxarray.results import write_json
from jaxarray.simulate import simulate_unchecked

ROOT = Path(__file__).resolve().parents[1]
#: (label, Config changes): the reference first, the others compared with it; the last is the model's default.
VARIANTS = [("every 1 ms output, at most 20 iterations (the default before)",
             dict(refresh_interval=1e-3, newton_max_iterations=20)),
            ("2 ms, at most 20 iterations", dict(refresh_interval=2e-3, newton_max_iterations=20)),
            ("default: 2 ms, at most 50 iterations", {})]


def run(params: ja.Params, designs: ja.Design, config: ja.Config) -> dict:
    """One vmapped batch: timings, failures, iterations, indices and hinge angles."""

    def one(d):
        r = simulate_unchecked(params, d, config)
        return r.failed, r.failure_time, r.newton_iterations, r.theta, ja.compute_indices(r, params, config)

    t0 = time.perf_counter()
    fn = jax.jit(jax.vmap(one)).lower(designs).compile()
    compile_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    failed, failure_time, iterations, theta, ind = jax.block_until_ready(fn(designs))
    run_s = time.perf_counter() - t1
    n = int(np.size(failed))
    return dict(compile_s=compile_s, run_s=run_s, us_per_design_step=run_s * 1e6 / config.n_steps / n,
                newton_iterations=float(np.mean(iterations)), failed=int(np.sum(failed)),
                failure_times=[float(t) for t in np.asarray(failure_time)[np.asarray(failed)]],
                ran=~np.asarray(failed), theta=np.asarray(theta),
                indices={k: np.asarray(getattr(ind, k)) for k in INDEX_NAMES})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "ideal_refresh_box.json")
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated horizon [s] (default 8)")
    args = ap.parse_args()
    params = ja.Params()
    grid = design_grid(STIFFNESS_RANGE, PRELOAD_RANGE, (5, 5))
    designs = ja.Design(jnp.asarray(grid.stiffness), jnp.asarray(grid.residual_preload))
    rows, base = [], None
    for label, changes in VARIANTS:
        config = ja.Config(system="flexible", joints="ideal", t_end=args.t_end, **changes)
        r = run(params, designs, config)
        row = {"variant": label, "refresh_interval_s": config.outputs_per_refresh * config.output_interval,
               "newton_max_iterations": config.newton_max_iterations, "dt": config.dt,
               **{key: r[key] for key in ("compile_s", "run_s", "us_per_design_step", "newton_iterations", "failed",
                                          "failure_times")}}
        if base is None:
            base = r
        else:  # against the reference, over the designs that ran through in both
            ok = r["ran"] & base["ran"]
            row["max_abs_theta_change_rad"] = float(np.nanmax(np.abs(r["theta"][ok] - base["theta"][ok])))
            row["max_rel_change"] = {
                name: float(np.nanmax(np.abs(r["indices"][name][ok] / base["indices"][name][ok] - 1.0)))
                for name in INDEX_NAMES}
        print(row, flush=True)
        rows.append(row)
    write_json(args.out, {"benchmark": "ideal_refresh_box", "machine": machine_info(), "t_end": args.t_end,
                          "designs": f"5 x 5: K {STIFFNESS_RANGE} N m/rad, theta_r {PRELOAD_RANGE_PI} pi",
                          "rows": rows})
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
