"""Forward-mode AD against central differences on flexible panels with ideal joints, the iteration matrix refreshed
every 1 ms output and every 2 ms: why :func:`jaxarray.sensitivity.derivative_config` keeps the refresh at every
output for derivatives with ideal joints while simulations refresh every 2 ms (``config.DEFAULT_REFRESH_INTERVAL``).

The case of ``gradient_vs_fd.py --defaults-only`` (design (0.2, pi), 4.5 s, the package defaults), AD and the
differences at h = 1e-6 of the design (relative) run at the same Config, once per refresh interval.

    python benchmarks/derivative_refresh.py --out benchmarks/results/derivative_refresh.json   # ~3 min on 2 cores
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from gradient_vs_fd import WRT, central_differences, fd_function
from machine import machine_info

import jaxarray as ja
from jaxarray.results import write_json
from jaxarray.sensitivity import INDEX_NAMES, sensitivity

ROOT = Path(__file__).resolve().parents[1]
DESIGN = (0.2, math.pi)
STEP = 1e-6


def one(refresh: float, t_end: float) -> dict:
    """Relative |AD - FD| / |FD| per index and parameter at ``refresh`` [s]."""
    config = ja.Config(system="flexible", joints="ideal", t_end=t_end, refresh_interval=refresh)
    params = ja.Params()
    jac = np.asarray(sensitivity(params, ja.Design(*DESIGN), config, wrt=WRT, mode="forward").jacobian)
    (fd,), (moved,), failed = central_differences(fd_function(config), params, np.array(DESIGN), (STEP,))
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.abs(jac - fd) / np.abs(fd)
    return {"refresh_interval_s": refresh, "any_failed": failed, "latch_step_moved": any(moved),
            "ad": {n: dict(zip(WRT, jac[i].tolist(), strict=True)) for i, n in enumerate(INDEX_NAMES)},
            "relative_error": {n: dict(zip(WRT, err[i].tolist(), strict=True)) for i, n in enumerate(INDEX_NAMES)}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "derivative_refresh.json")
    ap.add_argument("--t-end", type=float, default=4.5, help="simulated horizon [s] (default 4.5)")
    args = ap.parse_args()
    rows = []
    for refresh in (1e-3, 2e-3):
        row = one(refresh, args.t_end)
        print(refresh, {n: {p: f"{v:.2g}" for p, v in r.items()} for n, r in row["relative_error"].items()}, flush=True)
        rows.append(row)
    write_json(args.out, {"benchmark": "derivative_refresh", "machine": machine_info(), "t_end": args.t_end,
                          "design": {"stiffness": DESIGN[0], "residual_preload": DESIGN[1]}, "fd_step_relative": STEP,
                          "rows": rows})
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
