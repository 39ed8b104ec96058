"""How much the seed's indices hinge on the Lankarani-Nikravesh approach-speed floor (Params.impact_velocity_floor,
our departure from MODEL.md: the law divides by the remembered approach speed, which the floor keeps away from 0).

    python benchmarks/impact_floor.py --out benchmarks/results/impact_floor.json
    python benchmarks/impact_floor.py --system rigid --floors 1e-4 1e-3 1e-2
    python benchmarks/impact_floor.py --summarize      # the summaries again from the stored rows, no runs

The seed's 5 x 5 design box (K 0.1-0.5 N m/rad, theta_r 0.5-2.5 pi), the defaults otherwise (rho_inf 0.8, the
model's dt), 8 s, once per floor, in one compiled batch program per system (the floor is an argument, not part of
the program). Per design and floor the four indices and whether the run failed; per index the largest and the
median change from the default floor's value over the box (times absolute [s], the rest relative), beside the
same measures for the default floor with K scaled by 1 + 1e-12 in the same program (the round-off spread: rigid
panels on clearance joints are chaotic, so a change below it is not the floor's) and the time-step error of the
same indices (``benchmarks/results/timestep_*.json``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.design import design_grid
from jaxarray.results import write_json
from jaxarray.simulate import simulate_unchecked

INDICES = ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum")
#: Relative change of K of the round-off reference run.
ROUNDOFF = 1e-12


def summarize(rows: list[dict], default_label: str) -> dict:
    """Per run label other than ``default_label``, per index, the largest and the median change over the designs
    from the default floor's run of the same design (times absolute [s], the rest relative to the default's
    value); failed runs, and relative changes from zero, are left out."""
    base = {(r["stiffness"], r["residual_preload_pi"]): r for r in rows if r["label"] == default_label}
    out = {}
    for label in dict.fromkeys(r["label"] for r in rows):
        if label == default_label:
            continue
        per = {}
        for n in INDICES:
            diffs = []
            for r in rows:
                b = base.get((r["stiffness"], r["residual_preload_pi"]))
                if r["label"] != label or b is None or r["failed"] or b["failed"] or not math.isfinite(b[n]):
                    continue
                scale = 1.0 if n.endswith("_time") else abs(b[n])
                if scale > 0:  # a relative change of a zero value (e.g. no impulse yet in a short run) is undefined
                    diffs.append(abs(r[n] - b[n]) / scale)
            per[n] = dict(largest=max(diffs), median=float(np.median(diffs))) if diffs else None
        out[label] = per
    return out


def _print_summary(system: str, summary: dict, default_floor: float) -> None:
    for label, per in summary.items():
        print(f"{system} {label} against the default floor {default_floor:g}: largest (median) change "
              + ", ".join(f"{n} {v['largest']:.3g} ({v['median']:.3g})" for n, v in per.items() if v), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "impact_floor.json")
    ap.add_argument("--system", nargs="+", default=["flexible", "rigid"], choices=["flexible", "rigid"])
    ap.add_argument("--floors", type=float, nargs="+", default=[1e-4, 1e-3, 1e-2], help="floors [m/s]")
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated horizon [s] (default 8)")
    ap.add_argument("--summarize", action="store_true", help="recompute the summaries of the stored rows of --out")
    args = ap.parse_args()
    default_floor = float(ja.Params().impact_velocity_floor)
    if args.summarize:
        out = json.loads(args.out.read_text())
        for system, entry in out["systems"].items():
            entry["change_from_default"] = summarize(entry["rows"], f"{out['default_floor']:g}")
            entry.pop("largest_change_from_default", None)
            _print_summary(system, entry["change_from_default"], out["default_floor"])
        write_json(args.out, out)
        return
    grid = design_grid()  # the seed's 5 x 5 box
    k, th = np.asarray(grid.stiffness), np.asarray(grid.residual_preload)
    design = ja.Design(jnp.asarray(k), jnp.asarray(th))
    out = dict(machine=machine_info(), t_end=args.t_end, default_floor=default_floor, floors=args.floors, systems={})
    for system in args.system:
        config = ja.Config(system=system, joints="clearance", t_end=args.t_end)

        @jax.jit
        def run(floor, design, config=config):
            def one(one_design):
                params = ja.Params().replace(impact_velocity_floor=floor)
                r = simulate_unchecked(params, one_design, config)
                return ja.compute_indices(r, params, config), r.failed, r.failure_time
            return jax.vmap(one)(design)

        rows = []
        runs = [(f"{floor:g}", floor, design) for floor in args.floors]
        runs.append(("round-off", default_floor, ja.Design(design.stiffness * (1 + ROUNDOFF), design.residual_preload)))
        for label, floor, d in runs:
            start = time.perf_counter()
            idx, failed, failure_time = jax.block_until_ready(run(jnp.asarray(floor), d))
            print(f"{system} {label}: {time.perf_counter() - start:.1f} s, {int(np.sum(failed))} of {len(failed)} "
                  "failed", flush=True)
            for i in range(k.size):
                rows.append(dict(label=label, floor=floor, stiffness=float(k[i]),
                                 residual_preload_pi=float(th[i] / math.pi),
                                 failed=bool(failed[i]), failure_time=float(failure_time[i]),
                                 **{n: float(getattr(idx, n)[i]) for n in INDICES}))
        change = summarize(rows, f"{default_floor:g}")
        _print_summary(system, change, default_floor)
        out["systems"][system] = dict(dt=config.dt, rows=rows, change_from_default=change)
        write_json(args.out, out)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
