"""Latch-time sensitivity of the flexible system: forward-mode AD against central differences.

The case of docs/sensitivity.md ("The flexible system with ideal joints"): lock angles 0.1 pi, 0.2 pi,
K = 0.3 N m/rad, theta_r = 1.5 pi, 1.2 s; AD of the smooth latch time
(:func:`jaxarray.sensitivity.sensitivity`) against central differences of the same smooth index and of
the plain one (``compute_indices``) at relative steps 1e-3 and 1e-4; optionally with more Newton
iterations per step. ~10 min on one core per joint model.

    python benchmarks/latch_time_ad_vs_fd.py --joints ideal --out benchmarks/results/latch_time_ad_vs_fd.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jaxarray as ja
from jaxarray.results import write_json
from jaxarray.sensitivity import sensitivity

PARAMS = ja.Params(lock_angle=(0.1 * math.pi, 0.2 * math.pi))
K0, THETA_R = 0.3, 1.5 * math.pi


def run(joints: str, newton_iterations: int) -> dict:
    config = ja.Config(system="flexible", joints=joints, t_end=1.2, newton_iterations=newton_iterations)
    start = time.perf_counter()
    s = sensitivity(PARAMS, ja.Design(K0, THETA_R), config, wrt=("stiffness",))
    out = {"joints": joints, "newton_iterations": newton_iterations, "latch_time_s": float(s.values[0]),
           "ad": float(s.jacobian[0, 0]), "fd": {}}
    for h in (1e-3, 1e-4):
        smooth, plain = [], []
        for sign in (1, -1):
            d = ja.Design(K0 * (1 + sign * h), THETA_R)
            smooth.append(float(sensitivity(PARAMS, d, config, wrt=("stiffness",)).values[0]))
            plain.append(float(ja.compute_indices(ja.simulate(PARAMS, d, config), PARAMS).latch_time))
        out["fd"][f"{h:g}"] = {"smooth": (smooth[0] - smooth[1]) / (2 * K0 * h),
                               "plain": (plain[0] - plain[1]) / (2 * K0 * h)}
    out["wall_s"] = time.perf_counter() - start
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--joints", default="ideal", choices=("ideal", "clearance"))
    ap.add_argument("--newton-iterations", type=int, nargs="+", default=[3])
    ap.add_argument("--out", default="benchmarks/results/latch_time_ad_vs_fd.json")
    args = ap.parse_args()
    path = Path(args.out)
    results = json.loads(path.read_text()) if path.exists() else {}
    for n in args.newton_iterations:
        r = run(args.joints, n)
        results[f"{args.joints}_newton{n}"] = r
        print(json.dumps(r), flush=True)
        write_json(path, results)


if __name__ == "__main__":
    main()
