"""Clearance joints' dissipation against the generalized-alpha spectral radius rho_inf: with rigid panels and
rho_inf = 1 (no numerical damping) Newton stops converging and the run fails (flagged, with its time) where the
joints dissipate, by friction (its stick-slip transitions) or by the contact's hysteresis damping (restitution
< 1), while rho_inf 0.95, joints that dissipate nothing, and the flexible panels run through.

    python benchmarks/rho_inf_dissipation.py --out benchmarks/results/rho_inf_dissipation.json

Design (K 0.5 N m/rad, theta_r 2.5 pi), 2 s (both hinges latch near 1.07 s / 1.18 s). Per joint model of
dissipation (the calibrated defaults: friction 0.1, restitution 0.9; friction only: restitution 1; contact damping
only: friction 0; the same with the remembered approach speed of the Lankarani-Nikravesh damping floored at 1e-2
instead of 1e-3 m/s, which caps its coefficient K delta^1.5 0.75 (1 - c_e^2) / v_approach ten times lower; neither),
the other parameters at their defaults; per run whether it failed and when, the latch times and the largest final
Newton correction.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.results import write_json

#: (label, changes to the default Params) per model of the joints' dissipation.
DISSIPATION = (("defaults", {}), ("friction only", {"restitution": 1.0}), ("contact damping only", {"friction": 0.0}),
               ("contact damping only, approach-speed floor 1e-2 m/s",
                {"friction": 0.0, "impact_velocity_floor": 1e-2}),
               ("neither", {"friction": 0.0, "restitution": 1.0}))
#: (system, dt, dissipation labels run)
CASES = (("rigid", 2e-5, [d for d, _ in DISSIPATION]), ("rigid", 1e-5, [d for d, _ in DISSIPATION]),
         ("flexible", 2e-5, ["defaults"]))
RHO = (0.95, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "rho_inf_dissipation.json")
    ap.add_argument("--t-end", type=float, default=2.0)
    args = ap.parse_args()
    design = ja.Design(0.5, 2.5 * math.pi)
    changes = dict(DISSIPATION)
    rows = []
    for system, dt, labels in CASES:
        for rho in RHO:
            config = ja.Config(system=system, joints="clearance", t_end=args.t_end, dt=dt, rho_inf=rho)
            for label in labels:
                params = ja.Params().replace(**changes[label])
                r = ja.simulate(params, design, config)
                row = dict(system=system, dt=dt, rho_inf=rho, dissipation=label, friction=float(params.friction),
                           restitution=float(params.restitution),
                           impact_velocity_floor=float(params.impact_velocity_floor), failed=bool(r.failed),
                           failure_time=float(r.failure_time), latch_time=np.asarray(r.latch_time).tolist(),
                           newton_correction=float(r.newton_correction))
                rows.append(row)
                print(f"{system:8s} dt {dt:.1e} rho_inf {rho:4.2f} {label}: failed {row['failed']} at "
                      f"{row['failure_time']:.5f} s, latch {row['latch_time']}, "
                      f"Newton correction {row['newton_correction']:.2e}", flush=True)
    write_json(args.out, dict(machine=machine_info(), t_end=args.t_end,
                              design=dict(stiffness=design.stiffness, residual_preload=design.residual_preload),
                              rows=rows))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
