"""Latch-time sensitivity: forward-mode AD against central differences.

The cases of docs/sensitivity.md ("Latch-time AD against differences"). ``--case short``: lock angles
0.1 pi, 0.2 pi, K = 0.3 N m/rad, theta_r = 1.5 pi, 1.2 s; ``--case issue``: the default lock angles,
K = 0.2 N m/rad, theta_r = pi, 8 s (issue 12's case). AD of the smooth latch time
(:func:`jaxarray.sensitivity.sensitivity`) against central differences of the same smooth index at
relative steps 1e-3, 1e-4 and 1e-6 (a step this small moves no latch event across a time step, so it
differentiates the same piece of the discrete map as AD) and of the plain index (``compute_indices``)
at 1e-3 and 1e-4; optionally over several time steps, Newton iteration counts, systems and presets.
~10 min on one core per short flexible case.

    python benchmarks/latch_time_ad_vs_fd.py --joints ideal --out benchmarks/results/latch_time_ad_vs_fd.json
    python benchmarks/latch_time_ad_vs_fd.py --case issue --params model calibrated
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from pathlib import Path

import jaxarray as ja
from jaxarray.results import write_json
from jaxarray.sensitivity import derivative_config, sensitivity

#: case -> (lock angles or None for the preset's, K [N m/rad], theta_r [rad], t_end [s])
CASES = {"short": ((0.1 * math.pi, 0.2 * math.pi), 0.3, 1.5 * math.pi, 1.2), "issue": (None, 0.2, math.pi, 8.0)}


def run(case: str, system: str, joints: str, newton_iterations: int, dt: float | None, preset: str) -> dict:
    """AD and central differences of the smooth (and plain) latch time for one setting."""
    lock, k0, theta_r, t_end = CASES[case]
    params = ja.load_params(preset)[0]
    if lock is not None:
        params = params.replace(lock_angle=lock)
    config = derivative_config(ja.Config(system=system, joints=joints, t_end=t_end, dt=dt,
                                         newton_iterations=newton_iterations))  # AD's refresh for the FD too
    start = time.perf_counter()
    s = sensitivity(params, ja.Design(k0, theta_r), config, wrt=("stiffness",))
    out = {"case": case, "system": system, "joints": joints, "params": preset, "dt": config.dt,
           "newton_iterations": newton_iterations, "latch_time_s": float(s.values[0]),
           "ad": float(s.jacobian[0, 0]), "fd": {}}
    for h in (1e-3, 1e-4, 1e-6):
        smooth, plain = [], []
        for sign in (1, -1):
            d = ja.Design(k0 * (1 + sign * h), theta_r)
            smooth.append(float(sensitivity(params, d, config, wrt=("stiffness",)).values[0]))
            if h >= 1e-4:
                plain.append(float(ja.compute_indices(ja.simulate(params, d, config), params).latch_time))
        out["fd"][f"{h:g}"] = {"smooth": (smooth[0] - smooth[1]) / (2 * k0 * h)}
        if plain:
            out["fd"][f"{h:g}"]["plain"] = (plain[0] - plain[1]) / (2 * k0 * h)
    out["wall_s"] = time.perf_counter() - start
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="short", choices=tuple(CASES))
    ap.add_argument("--system", nargs="+", default=["flexible"], choices=("flexible", "rigid"))
    ap.add_argument("--joints", nargs="+", default=["ideal"], choices=("ideal", "clearance"))
    ap.add_argument("--newton-iterations", type=int, nargs="+", default=[3])
    ap.add_argument("--dt", type=float, nargs="+", default=[2e-5], help="time steps [s] (default 2e-5)")
    ap.add_argument("--params", nargs="+", default=["calibrated"], help="presets or TOML files")
    ap.add_argument("--out", default="benchmarks/results/latch_time_ad_vs_fd.json")
    args = ap.parse_args()
    path = Path(args.out)
    results = json.loads(path.read_text()) if path.exists() else {}
    for system, joints, n, dt, preset in itertools.product(args.system, args.joints, args.newton_iterations,
                                                           args.dt, args.params):
        r = run(args.case, system, joints, n, dt, preset)
        results[f"{args.case}_{system}_{joints}_{preset}_dt{dt:g}_newton{n}"] = r
        print(json.dumps(r), flush=True)
        write_json(path, results)


if __name__ == "__main__":
    main()
