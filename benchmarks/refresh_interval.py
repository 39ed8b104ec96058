"""How often to refresh the Newton iteration matrix (``Config.refresh_interval``): for each model, a batch of 25
designs (the 5 x 5 seed box's K and theta_r on a diagonal) with the matrix refreshed every 1, 2 and 4 ms
(outputs every 1 ms) under the default Newton rule, each at the model's default dt, against a converged reference
(a refresh at every output, at least two iterations per step, on to 1e-11): microseconds per design-step (wall
and CPU time of the process, best of two runs), Newton iterations per step, and how far each run is from the
reference (largest |Delta theta| over every sample and design, largest relative change of F_max and of the latch
time). The 1 ms row is the rule of before this round: its distance from the reference is the Newton rule's own
error, which a longer interval should not multiply. The matrix only steers Newton, so every row converges to
``newton_stop_tol``; a last row gives the round-off scale (1 ms with K scaled by 1 + 1e-12), which with
clearance joints the impacts amplify.

    python benchmarks/refresh_interval.py --out benchmarks/results/refresh_interval.json
    python benchmarks/refresh_interval.py --only flexible-clearance --t-end 0.5
"""

from __future__ import annotations

import argparse
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.results import write_json
from jaxarray.simulate import simulate_unchecked

CASES = ["flexible-clearance", "flexible-ideal", "rigid-clearance", "rigid-ideal"]
#: (label, refresh interval [s], relative change of K, Config changes of the Newton rule).
VARIANTS = [("reference", 1e-3, 0.0, dict(newton_iterations=2, newton_stop_tol=1e-11)),
            ("1 ms (before)", 1e-3, 0.0, {}), ("2 ms", 2e-3, 0.0, {}), ("4 ms", 4e-3, 0.0, {}),
            ("1 ms, K (1 + 1e-12)", 1e-3, 1e-12, {})]
COMPARED = ("latch_time", "max_contact_force")
BATCH = 25


def run_case(case: str, t_end: float) -> dict:
    system, joints = case.split("-")
    params = ja.Params()
    designs = ja.Design(stiffness=jnp.linspace(0.1, 0.5, BATCH),
                        residual_preload=jnp.linspace(0.5, 2.5, BATCH) * math.pi)
    rows, base = [], None
    for label, interval, dk, rule in VARIANTS:
        cfg = ja.Config(system=system, joints=joints, t_end=t_end, refresh_interval=interval, **rule)

        def one(d, cfg=cfg, dk=dk):
            r = simulate_unchecked(params, ja.Design(d.stiffness * (1.0 + dk), d.residual_preload), cfg)
            return r.newton_iterations, r.theta, ja.compute_indices(r, params, cfg)

        t0 = time.perf_counter()
        fn = jax.jit(jax.vmap(one)).lower(designs).compile()
        compile_s = time.perf_counter() - t0
        walls, cpus = [], []
        for _ in range(2):
            t1, c1 = time.perf_counter(), time.process_time()
            iters, theta, ind = jax.block_until_ready(fn(designs))
            walls.append(time.perf_counter() - t1)
            cpus.append(time.process_time() - c1)
        per = 1e6 / (cfg.n_steps * BATCH)
        row = dict(variant=label, refresh_interval=interval, stiffness_change=dk, dt=cfg.dt, compile_s=compile_s,
                   us_per_design_step_wall=min(walls) * per,
                   us_per_design_step_cpu=min(cpus) * per, newton_iterations=float(np.mean(iters)),
                   failed=int(np.sum(np.asarray(ind.status) & 1)))
        theta, values = np.asarray(theta), {n: np.asarray(getattr(ind, n)) for n in COMPARED}
        if base is None:
            base = theta, values
        else:
            row["max_abs_theta_change_rad"] = float(np.max(np.abs(theta - base[0])))
            row.update({f"max_rel_change_{n}": float(np.nanmax(np.abs(values[n] - base[1][n]) / np.abs(base[1][n])))
                        if np.isfinite(base[1][n]).any() else None for n in COMPARED})
        rows.append(row)
        print(f"{case:19s} {label:20s}: "
              f"{row['us_per_design_step_wall']:6.2f} us/design-step wall, "
              f"{row['us_per_design_step_cpu']:6.2f} CPU, Newton {row['newton_iterations']:.4f}/step, "
              f"|dtheta| {row.get('max_abs_theta_change_rad', 0.0):.2e} rad, "
              f"F_max {row.get('max_rel_change_max_contact_force') or 0.0:.2e}", flush=True)
    return dict(case=case, t_end=t_end, batch=BATCH, rows=rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=CASES, nargs="+", default=CASES)
    ap.add_argument("--t-end", type=float, default=1.3,
                    help="simulated horizon [s] (default 1.3: the stiffest designs latch near 1.1 s)")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    machine = machine_info()
    cases = [run_case(c, args.t_end) for c in args.only]
    if args.out:
        write_json(args.out, dict(machine=machine | dict(load_average_at_end=list(os.getloadavg())), cases=cases))


if __name__ == "__main__":
    main()
