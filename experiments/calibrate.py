"""Calibration of the assumed post-latch values (issue 8) with our ASA, on the findings' margins.

Searches only assumed values (MODEL.md §7 ranges), never a seed-tagged one. Each ASA generation's
candidate sets run as one vmapped batch of rigid deployments over a coarse (K, theta_r) grid; the cost
is minus the smallest margin of the rigid findings the candidates decide cheaply:

- finding 2: ``-max(rho_K, rho_theta)`` of the rigid stabilization time (tie-corrected Spearman);
- finding 7's rigid side: ``log(I_target / median rigid impulse sum)``; the flexible system's impulse
  sum is set by its panels' bending vibration after latching (probe study: ~40-55 N s over the box,
  little changed by the latch values), so an order of magnitude needs a rigid impulse of at most
  ``I_target`` = 8 N s (``--impulse-target``);
- every design latched, settled and not failed (a large penalty otherwise).

The flexible-system findings (6, 7) and the optimization (8) are checked on the winner with the full
5 x 5, 8 s sweeps of ``jaxarray reproduce``. Writes ``--out`` (JSON: every candidate, its margins,
the best set, the wall time). Usage::

    python experiments/calibrate.py --generations 4 --population 6 --grid 3x3 --out calibration.json
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

import jaxarray as ja
from jaxarray.findings import spearman
from jaxarray.optimize import ASA
from jaxarray.params_file import load_params

#: Searched values: (name, lower, upper, log-scale). Ranges: MODEL.md §7 (latch damping: damping ratio
#: 0.02-1 on the latched panel's inertia ~0.67 kg m^2 at 5e3 N m/rad -> C 2-120 N m s/rad).
SPACE = (
    ("latch_free_play", 0.0, 0.05, False),
    ("latch_damping_depth", 1e-3, 0.1, True),
    ("latch_damping", 2.0, 120.0, True),
    ("latch_stiffness", 1e3, 1e5, True),
    ("ccl_stiffness", 10.0, 500.0, True),
)


def to_values(u: np.ndarray) -> dict[str, np.ndarray]:
    """Unit-cube points (n, d) -> parameter values by name."""
    out = {}
    for j, (name, lo, hi, log) in enumerate(SPACE):
        x = u[:, j]
        out[name] = np.exp(np.log(lo) + x * (np.log(hi) - np.log(lo))) if log else lo + x * (hi - lo)
    return out


def margins(ts: np.ndarray, impulse: np.ndarray, k: np.ndarray, tr: np.ndarray, failed: np.ndarray,
            impulse_target: float) -> dict[str, float]:
    bad = int(np.sum(~np.isfinite(ts)) + np.sum(failed))
    rho_k, rho_t = spearman(k, ts), spearman(tr, ts)
    med = float(np.nanmedian(impulse)) if np.isfinite(impulse).any() else float("inf")
    return {"finding_2": -max(rho_k, rho_t) if np.isfinite(rho_k + rho_t) else -1.0,
            "finding_7_rigid": float(np.log(impulse_target / med)), "rigid_impulse_median_Ns": med,
            "unsettled_or_failed": bad}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--population", type=int, default=6)
    ap.add_argument("--grid", default="3x3")
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--impulse-target", type=float, default=8.0)
    ap.add_argument("--newton-tol", type=float, default=1e-6)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    grid = tuple(int(x) for x in args.grid.split("x"))
    designs = ja.design_grid(shape=grid)
    nd = len(designs.stiffness)
    k0, t0 = np.asarray(designs.stiffness), np.asarray(designs.residual_preload)
    # newton_tol 1e-6 as when docs/calibration/asa_rigid.json was made (the default is 1e-5 since).
    config = ja.Config(system="rigid", t_end=args.t_end, newton_tol=args.newton_tol)
    dims = len(SPACE)
    asa = ASA(args.population, np.zeros(dims), 0.0, 1.0)
    params_asa = asa.default_params
    key = jax.random.key(args.seed)
    # Start from the probe study's set: g_L 0.03, d 0.01, C 30, K_L 5e3, K_c 50.
    x0 = np.array([0.6, 0.5, np.log(30 / 2) / np.log(60), np.log(5) / np.log(100), np.log(5) / np.log(50)])
    state = asa.init(key, x0, params_asa)
    history = []
    start = time.perf_counter()

    def evaluate(u: np.ndarray) -> np.ndarray:
        vals = to_values(u)
        n = len(u)
        p = load_params("model")[0].replace(**{name: np.repeat(v, nd) for name, v in vals.items()})
        res = ja.sweep(p, ja.Design(stiffness=np.tile(k0, n), residual_preload=np.tile(t0, n)), config,
                       chunk_size=n * nd, progress=False)
        costs = []
        for c in range(n):
            sl = slice(c * nd, (c + 1) * nd)
            m = margins(res.indices["stabilization_time"][sl], res.indices["impulse_sum"][sl], k0, t0,
                        res.failed[sl], args.impulse_target)
            cost = -min(m["finding_2"], m["finding_7_rigid"]) + 10.0 * m["unsettled_or_failed"]
            costs.append(cost)
            history.append({"values": {name: float(v[c]) for name, v in vals.items()}, "margins": m, "cost": cost,
                            "ts": res.indices["stabilization_time"][sl].tolist(),
                            "impulse": res.indices["impulse_sum"][sl].tolist(),
                            "fmax": res.indices["max_contact_force"][sl].tolist()})
            print(json.dumps(history[-1]["values"]), json.dumps(m), f"cost {cost:.3f}", flush=True)
        return np.asarray(costs)

    for g in range(args.generations):
        key, k_ask, k_tell = jax.random.split(key, 3)
        pop, state = asa.ask(k_ask, state, params_asa)
        fit = evaluate(np.clip(np.asarray(pop), 0.0, 1.0))
        state, _ = asa.tell(k_tell, pop, fit, state, params_asa)
        print(f"generation {g + 1}: best cost {min(h['cost'] for h in history):.3f} "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
    best = min(history, key=lambda h: h["cost"])
    with open(args.out, "w") as f:
        json.dump({"space": [list(s) for s in SPACE], "grid": list(grid), "t_end": args.t_end,
                   "wall_s": time.perf_counter() - start, "best": best, "history": history}, f, indent=1)
    print("best", json.dumps(best["values"]), json.dumps(best["margins"]))


if __name__ == "__main__":
    main()
