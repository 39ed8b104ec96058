"""One deployment of the seed's example design (K = 0.2 N m/rad, theta_r = pi; seed §4.1, Figs 8-9
analogs) for the rigid and the rigid-flexible system, with clearance and with ideal joints.

    python experiments/deployment.py --out out/deployment [--t-end 8] [--dt 2e-5]

Writes one .npz (arrays + JSON metadata) and one .png per case, and indices.json.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import jaxarray as ja
from jaxarray.plots import plot_run
from jaxarray.results import jsonable, save_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/deployment", help="output folder")
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated time [s]")
    ap.add_argument("--dt", type=float, default=ja.Config().dt, help="time step [s]")
    ap.add_argument("--stiffness", type=float, default=0.2, help="K [N m/rad]")
    ap.add_argument("--residual-preload", type=float, default=math.pi, help="theta_r [rad]")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params, design = ja.Params(), ja.Design(args.stiffness, args.residual_preload)
    table = {}
    for system in ("rigid", "flexible"):
        for joints in ("clearance", "ideal"):
            config = ja.Config(system=system, joints=joints, t_end=args.t_end, dt=args.dt)
            result = ja.simulate(params, design, config)
            indices = ja.compute_indices(result, params)
            name = f"{system}-{joints}"
            save_run(out / f"{name}.npz", result, indices, params, design, config)
            plot_run(result, out / f"{name}.png", title=f"{name}, K = {args.stiffness:g} N m/rad, "
                     f"theta_r = {args.residual_preload / math.pi:g} pi", lock_angle=tuple(params.lock_angle))
            table[name] = indices.as_dict()
            print(name, json.dumps(jsonable(table[name])), flush=True)
    (out / "indices.json").write_text(json.dumps(jsonable(table), indent=1))


if __name__ == "__main__":
    main()
