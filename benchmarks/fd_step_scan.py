"""AD against central differences over a scan of the difference step: where the differences converge to the
derivative and where the indices are rough.

``gradient_vs_fd.py`` (whose batched difference function this script reuses) compares AD with differences at
h = 1e-6 and 1e-4 only; after latching some indices are piecewise smooth at design scales of ~1e-6, so a gap there
may be the differences'. This script takes the forward-mode derivative d(index)/dK of each smooth index and central
differences at relative steps 1e-9 ... 1e-5, for a few (system, joints, design) cases over 4.5 s (latching and the
impulse window), with three fixed Newton iterations per step so that the simulated map is smooth in K (the
adaptive stop adds noise at the stop tolerance's size, which small steps would amplify).

    python benchmarks/fd_step_scan.py --out benchmarks/results/fd_step_scan.json
    python benchmarks/fd_step_scan.py --case rigid-ideal --ladder latch_width 1e-5 1e-4 1e-3 \
        --out benchmarks/results/fd_step_scan_latch_width.json

``--ladder NAME V1 V2 ...``: the scan once per value of the scalar model parameter NAME (the rest at the
defaults), to find which smoothing width sets the design scale at which an index turns rough.
"""

from __future__ import annotations

import argparse
import math
import time

import jax.numpy as jnp
import numpy as np
from gradient_vs_fd import fd_function
from machine import machine_info

import jaxarray as ja
from jaxarray.results import write_json
from jaxarray.sensitivity import INDEX_NAMES, derivative_config, sensitivity

STEPS = (1e-9, 1e-8, 1e-7, 1e-6, 1e-5)
CASES = (("rigid", "ideal", 0.2, 1.0), ("flexible", "ideal", 0.2, 1.0), ("flexible", "clearance", 0.4, 2.0))


def scan(system: str, joints: str, k: float, th_pi: float, t_end: float, params: ja.Params | None = None) -> dict:
    params = ja.Params() if params is None else params
    th = th_pi * math.pi
    cfg = derivative_config(ja.Config(system=system, joints=joints, t_end=t_end, newton_iterations=3,
                                      newton_max_iterations=3))  # AD's refresh for the FD too
    t0 = time.perf_counter()
    ad = np.asarray(sensitivity(params, ja.Design(k, th), cfg, wrt=("stiffness",), mode="forward").jacobian)[:, 0]

    xs = jnp.array([(k * (1 + s * h), th) for h in STEPS for s in (1, -1)])
    ys, latch, _ = (np.asarray(a) for a in fd_function(cfg)(params, xs))
    rows = []
    for i, h in enumerate(STEPS):
        fd = (ys[2 * i] - ys[2 * i + 1]) / (2 * h * k)
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.abs(fd - ad) / np.abs(ad)
        rows.append(dict(step=h, fd=dict(zip(INDEX_NAMES, fd.tolist(), strict=True)),
                         relative_error=dict(zip(INDEX_NAMES, err.tolist(), strict=True)),
                         latch_step_moved=bool(np.any(latch[2 * i] != latch[2 * i + 1]))))
        print(f"{system:8s} {joints:9s} h={h:g} " + "  ".join(f"{n} {e:.1e}" for n, e in zip(INDEX_NAMES, err,
                                                                                          strict=True)), flush=True)
    return dict(system=system, joints=joints, design=dict(stiffness=k, residual_preload=th), t_end=t_end,
                ad=dict(zip(INDEX_NAMES, ad.tolist(), strict=True)), rows=rows, wall_s=time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=4.5, help="simulated horizon [s] (default 4.5)")
    ap.add_argument("--case", nargs="+", choices=[f"{c[0]}-{c[1]}" for c in CASES], default=None,
                    help="only these (system-joints) cases (default: all)")
    ap.add_argument("--ladder", nargs="+", metavar=("NAME", "VALUE"), default=None,
                    help="scan once per value of the scalar parameter NAME")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    cases = [c for c in CASES if args.case is None or f"{c[0]}-{c[1]}" in args.case]
    if args.ladder is not None and len(args.ladder) < 2:
        ap.error("--ladder needs a parameter name and at least one value")
    name, values = (args.ladder[0], [float(v) for v in args.ladder[1:]]) if args.ladder else (None, [None])
    machine = machine_info()
    rows = []
    for value in values:
        params = ja.Params() if name is None else ja.Params().replace(**{name: value})
        if name is not None:
            print(f"{name} = {value:g}", flush=True)
        rows += [dict(scan(*c, args.t_end, params), **({name: value} if name else {})) for c in cases]
    if args.out:
        write_json(args.out, dict(machine=machine, steps_relative=list(STEPS), newton_iterations=3,
                                  ladder=name, cases=rows))


if __name__ == "__main__":
    main()
