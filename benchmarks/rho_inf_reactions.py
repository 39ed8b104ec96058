"""Ideal-joint reaction forces against the generalized-alpha spectral radius rho_inf: with rho_inf -> 1 the
algorithmic Lagrange multipliers of the index-3 constraints lose their numerical damping and grow from
round-off, while the motion (latch time) is unaffected. The reason ``Config`` warns for ideal joints with
rho_inf > 0.95.

    python benchmarks/rho_inf_reactions.py --out benchmarks/results/rho_inf_reactions.json

Default design (K 0.2 N m/rad, theta_r pi), calibrated defaults, 4 s (both hinges latch near 2.49 s / 2.59 s),
each rho_inf at each dt; per run F_max (the largest joint reaction over every step) and when it occurred, the
reaction at 4 s and the latch time.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.results import write_json

CASES = {"rigid": (1e-4, 2.5e-5), "flexible": (5e-5, 1e-5)}
RHO = (0.8, 0.9, 0.95, 0.99, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "rho_inf_reactions.json")
    ap.add_argument("--t-end", type=float, default=4.0)
    args = ap.parse_args()
    params, design = ja.Params(), ja.Design()
    rows = []
    for system, dts in CASES.items():
        for dt in dts:
            for rho in RHO:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the warning this script backs
                    config = ja.Config(system=system, joints="ideal", t_end=args.t_end, dt=dt, rho_inf=rho)
                r = ja.simulate(params, design, config)
                ind = ja.compute_indices(r, params, config)
                peak = np.asarray(r.contact_force_peak).max(axis=1)
                row = dict(system=system, dt=dt, rho_inf=rho, max_contact_force=float(ind.max_contact_force),
                           t_of_max=float(r.t[int(np.argmax(peak))]), reaction_at_end=float(peak[-1]),
                           latch_time=float(ind.latch_time), failed=bool(r.failed),
                           newton_iterations=float(r.newton_iterations))
                rows.append(row)
                print(f"{system:8s} dt {dt:.1e} rho_inf {rho:4.2f}: F_max {row['max_contact_force']:13.3f} N at "
                      f"{row['t_of_max']:.4f} s, reaction at {args.t_end:g} s {row['reaction_at_end']:13.3f} N, "
                      f"T_l {row['latch_time']:.5f} s", flush=True)
    write_json(args.out, dict(machine=machine_info(), t_end=args.t_end, design=dict(stiffness=design.stiffness,
               residual_preload=design.residual_preload), rows=rows))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
