"""Clearance joints with friction against the generalized-alpha spectral radius rho_inf: with rigid panels and
rho_inf = 1 (no numerical damping) the friction's stick-slip transitions stop Newton from converging and the run
fails (flagged, with its time), while rho_inf 0.95 and the flexible panels run through.

    python benchmarks/rho_inf_friction.py --out benchmarks/results/rho_inf_friction.json

Design (K 0.5 N m/rad, theta_r 2.5 pi), calibrated defaults (friction 0.1), 2 s (both hinges latch near
1.07 s / 1.18 s); per run whether it failed and when, the latch times and the largest final Newton correction.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.results import write_json

CASES = (("rigid", 2e-5), ("rigid", 1e-5), ("flexible", 2e-5))
RHO = (0.95, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "rho_inf_friction.json")
    ap.add_argument("--t-end", type=float, default=2.0)
    args = ap.parse_args()
    params, design = ja.Params(), ja.Design(0.5, 2.5 * math.pi)
    rows = []
    for system, dt in CASES:
        for rho in RHO:
            config = ja.Config(system=system, joints="clearance", t_end=args.t_end, dt=dt, rho_inf=rho)
            r = ja.simulate(params, design, config)
            row = dict(system=system, dt=dt, rho_inf=rho, failed=bool(r.failed), failure_time=float(r.failure_time),
                       latch_time=np.asarray(r.latch_time).tolist(), newton_correction=float(r.newton_correction))
            rows.append(row)
            print(f"{system:8s} dt {dt:.1e} rho_inf {rho:4.2f}: failed {row['failed']} at {row['failure_time']:.5f} s, "
                  f"latch {row['latch_time']}, Newton correction {row['newton_correction']:.2e}", flush=True)
    write_json(args.out, dict(machine=machine_info(), t_end=args.t_end, friction=float(params.friction),
               design=dict(stiffness=design.stiffness, residual_preload=design.residual_preload), rows=rows))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
