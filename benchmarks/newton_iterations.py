"""Newton stopping rule behind ``Config.newton_iterations`` / ``newton_stop_tol``: the indices of five
designs with the default rule (one iteration, more while the last correction exceeds 1e-9, the iteration
matrix refreshed at the model's default interval, 2 ms with clearance joints) and with the rule of before
(three fixed iterations, more only above 1e-5), each against a converged reference (three iterations, then
on to 1e-10, the matrix refreshed at every 1 ms output), and the reference's own time-step error (the change
on halving dt). Each model at its default dt.

    python benchmarks/newton_iterations.py --out benchmarks/results/newton_iterations.json
    python benchmarks/newton_iterations.py --only flexible-clearance --t-end 2
    python benchmarks/newton_iterations.py --variants reference default "contraction stop" "reference at dt / 2" \
        --out benchmarks/results/newton_iterations_contraction.json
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
DESIGNS = [(0.2, 1.0), (0.1, 0.5), (0.5, 2.5), (0.3, 1.5), (0.4, 2.0)]  # (K [N m/rad], theta_r / pi)
INDICES = ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum", "max_lock_torque")
#: (label, newton_iterations, newton_stop_tol, dt factor, relative change of K, refresh_interval): the
#: references refresh the iteration matrix at every 1 ms output, the default at the model's default interval;
#: the last variant moves K by 1e-12 of itself, for the spread that round-off alone makes in a chaotic index
#: (clearance joints).
VARIANTS = [("reference", 3, 1e-10, 1.0, 0.0, 1e-3), ("default", 1, 1e-9, 1.0, 0.0, None),
            ("before (three fixed)", 3, 1e-5, 1.0, 0.0, 1e-3), ("reference at dt / 2", 3, 1e-10, 0.5, 0.0, 1e-3),
            ("reference, K (1 + 1e-12)", 3, 1e-10, 1.0, 1e-12, 1e-3),
            ("contraction stop", 1, 1e-9, 1.0, 0.0, None)]
#: The variants whose Newton loop stops on the estimated distance to the solution (Config.newton_stop).
CONTRACTION = {"contraction stop"}


def run_case(case: str, t_end: float, variants: list[str] | None = None) -> dict:
    system, joints = case.split("-")
    params = ja.Params()
    ks = jnp.array([d[0] for d in DESIGNS])
    ths = jnp.array([d[1] for d in DESIGNS]) * math.pi
    dt0 = ja.Config(system=system, joints=joints).dt
    rows = []
    for label, nit, tol, factor, dk, refresh in [v for v in VARIANTS if variants is None or v[0] in variants]:
        cfg = ja.Config(system=system, joints=joints, t_end=t_end, dt=dt0 * factor, newton_iterations=nit,
                        newton_stop_tol=tol, refresh_interval=refresh,
                        newton_stop="contraction" if label in CONTRACTION else "correction")

        def one(k, th, cfg=cfg):
            r = simulate_unchecked(params, ja.Design(k, th), cfg)
            return r.newton_iterations, ja.compute_indices(r, params, cfg)

        t0 = time.perf_counter()
        iters, ind = jax.block_until_ready(jax.jit(jax.vmap(one))(ks * (1.0 + dk), ths))
        wall = time.perf_counter() - t0
        row = dict(variant=label, newton_iterations=nit, newton_stop_tol=tol, newton_stop=cfg.newton_stop, dt=cfg.dt,
                   stiffness_change=dk,
                   refresh_interval=cfg.outputs_per_refresh * cfg.output_interval,
                   wall_s=wall, mean_iterations=np.asarray(iters).tolist(), status=np.asarray(ind.status).tolist())
        row.update({n: np.asarray(getattr(ind, n)).tolist() for n in INDICES})
        rows.append(row)
        print(f"{case:19s} {label:20s} {wall:6.1f} s, iterations/step {np.mean(iters):.3f}", flush=True)
    base = rows[0]
    changes = {}
    for row in rows[1:]:
        changes[row["variant"]] = {n: float(np.nanmax(np.abs(np.subtract(row[n], base[n]))
                                                      / np.abs(np.asarray(base[n], float))))
                                   for n in INDICES}
    for label, ch in changes.items():
        print(f"  largest relative change against the reference, {label:20s}: "
              + ", ".join(f"{n} {v:.2e}" for n, v in ch.items()), flush=True)
    return dict(case=case, t_end=t_end, designs=DESIGNS, rows=rows, largest_relative_change=changes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=CASES, nargs="+", default=CASES)
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated horizon [s] (default 8)")
    ap.add_argument("--variants", nargs="+", default=None, choices=[v[0] for v in VARIANTS],
                    help="run only these variants (the first one given is the reference of the changes)")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    machine = machine_info()
    cases = [run_case(c, args.t_end, args.variants) for c in args.only]
    if args.out:
        write_json(args.out, dict(machine=machine | dict(load_average_at_end=list(os.getloadavg())),
                                  cases=cases))


if __name__ == "__main__":
    main()
