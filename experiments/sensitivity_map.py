"""Sensitivity map of the smooth indices over (K, theta_r), and simulated vs surrogate gradients.

    python experiments/sensitivity_map.py [--system rigid] [--grid 3] [--t-end 8]
        [--sweep experiments/output/findings/main_rigid] [--out experiments/output/sensitivity]

Writes DIR/sensitivity_map.png, DIR/sensitivity_map.json and, with a sweep folder (a stored 5x5
sweep of the same system and horizon), DIR/surrogate_vs_simulated.json (rows of
:func:`jaxarray.sensitivity.compare_with_surrogate`).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import jaxarray as ja
from jaxarray.plots import plot_sensitivity_map
from jaxarray.sensitivity import INDEX_NAMES, compare_with_surrogate, sensitivity_map


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--system", default="rigid", choices=("rigid", "flexible"))
    ap.add_argument("--grid", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--sweep", default="experiments/output/findings/main_rigid")
    ap.add_argument("--surrogate-designs", type=int, default=4, help="designs to compare (<= 4)")
    ap.add_argument("--out", default="experiments/output/sensitivity")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params, config = ja.Params(), ja.Config(system=args.system, t_end=args.t_end)
    ks = np.linspace(0.1, 0.5, args.grid)
    ths = np.linspace(0.5, 2.5, args.grid) * math.pi
    t0 = time.perf_counter()
    smap = sensitivity_map(params, config, ks, ths, mode="forward")
    wall = time.perf_counter() - t0
    plot_sensitivity_map(smap, out / "sensitivity_map.png",
                         title=f"{args.system}, clearance joints, {args.t_end:g} s: smooth indices and gradients")
    (out / "sensitivity_map.json").write_text(json.dumps({
        "system": args.system, "t_end": args.t_end, "wall_s": wall, "wrt": list(smap.wrt),
        "stiffness": ks.tolist(), "residual_preload": ths.tolist(), "index_names": list(INDEX_NAMES),
        "values": np.asarray(smap.values).tolist(), "jacobian": np.asarray(smap.jacobian).tolist()}, indent=1))
    print(f"map {args.grid}x{args.grid} in {wall:.0f} s -> {out}")
    if args.sweep and Path(args.sweep, "results.npz").exists():
        sweep = ja.load_sweep(args.sweep)
        k_all, t_all = sweep.designs["stiffness"], sweep.designs["residual_preload"]
        fr = (1 / 3, 2 / 3)
        designs = [(k_all.min() + a * np.ptp(k_all), t_all.min() + b * np.ptp(t_all)) for a in fr for b in fr]
        rows = compare_with_surrogate(sweep, designs[: args.surrogate_designs], config=sweep.config)
        (out / "surrogate_vs_simulated.json").write_text(json.dumps(rows, indent=1))
        for r in rows:
            print(f"K={r['stiffness']:.3f} th={r['residual_preload'] / math.pi:.2f}pi {r['index']:20s} "
                  f"dK sim {r['d_dK_sim']} sur {r['d_dK_surrogate']}  dth sim {r['d_dtheta_r_sim']} "
                  f"sur {r['d_dtheta_r_surrogate']}")


if __name__ == "__main__":
    main()
