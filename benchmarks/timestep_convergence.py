"""Time-step convergence study behind the default ``Config.dt``.

For a few seed designs, halve dt and compare latch time and F_max (criterion of the simulator
issue: halving dt changes latch time by <= 1 % and F_max by <= 10 %). Writes a JSON table.

    python benchmarks/timestep_convergence.py --system flexible --dts 4e-5 2e-5 1e-5
"""

from __future__ import annotations

import argparse
import json
import math
import time

import jax
import jax.numpy as jnp

import jaxarray as ja
from jaxarray.simulate import simulate_unchecked

DESIGNS = [(0.2, math.pi), (0.1, 0.5 * math.pi), (0.5, 2.5 * math.pi)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--system", default="flexible", choices=["flexible", "rigid"])
    ap.add_argument("--joints", default="clearance", choices=["clearance", "ideal"])
    ap.add_argument("--dts", type=float, nargs="+", default=[4e-5, 2e-5, 1e-5])
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--out", default=None, help="JSON file for the table")
    args = ap.parse_args()
    params = ja.Params()
    k = jnp.array([d[0] for d in DESIGNS])
    th = jnp.array([d[1] for d in DESIGNS])
    rows = []
    for dt in args.dts:
        cfg = ja.Config(system=args.system, joints=args.joints, t_end=args.t_end, dt=dt)
        run = jax.jit(jax.vmap(lambda a, b, c=cfg: ja.compute_indices(
            simulate_unchecked(params, ja.Design(a, b), c), params)))
        t0 = time.perf_counter()
        ind = jax.block_until_ready(run(k, th))
        wall = time.perf_counter() - t0
        for i, (kk, tt) in enumerate(DESIGNS):
            rows.append(dict(dt=dt, stiffness=kk, residual_preload_pi=tt / math.pi,
                             latch_time=float(ind.latch_time[i]), max_contact_force=float(ind.max_contact_force[i]),
                             stabilization_time=float(ind.stabilization_time[i]),
                             impulse_sum=float(ind.impulse_sum[i]), status=int(ind.status[i]), wall_s=wall))
        print(f"dt={dt:g}: {wall:.1f} s for {len(DESIGNS)} designs", flush=True)
    print(f"{'dt':>8} {'K':>5} {'th_r/pi':>7} {'T_l [s]':>9} {'dT_l %':>7} {'F_max [N]':>10} {'dF %':>7} "
          f"{'T_s [s]':>8} {'I [Ns]':>8}")
    for r in rows:
        prev = [p for p in rows if p["stiffness"] == r["stiffness"] and p["residual_preload_pi"] ==
                r["residual_preload_pi"] and p["dt"] == 2 * r["dt"]]
        dl = df = float("nan")
        if prev:
            dl = 100 * abs(r["latch_time"] - prev[0]["latch_time"]) / r["latch_time"]
            df = 100 * abs(r["max_contact_force"] - prev[0]["max_contact_force"]) / r["max_contact_force"]
            r["latch_change_pct"], r["fmax_change_pct"] = dl, df
        print(f"{r['dt']:8.1e} {r['stiffness']:5.2f} {r['residual_preload_pi']:7.2f} {r['latch_time']:9.4f} "
              f"{dl:7.3f} {r['max_contact_force']:10.2f} {df:7.2f} {r['stabilization_time']:8.3f} "
              f"{r['impulse_sum']:8.2f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(dict(system=args.system, joints=args.joints, rows=rows), f, indent=1)


if __name__ == "__main__":
    main()
