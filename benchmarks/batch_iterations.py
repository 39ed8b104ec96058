"""Newton iterations a vmapped batch executes per step against those its designs need: under ``vmap`` the
adaptive Newton ``while_loop`` runs until its slowest member has converged, so every step costs the batch's
largest count. Records each design's count at every step (a host callback with the whole batch after each step,
so this is slower than a plain run and not a timing), over a whole run of the seed's box.

    python benchmarks/batch_iterations.py --out benchmarks/results/batch_iterations.json
    python benchmarks/batch_iterations.py --t-end 1 --batch 8
    python benchmarks/batch_iterations.py --newton-stop contraction \
        --out benchmarks/results/batch_iterations_contraction.json
    python benchmarks/batch_iterations.py --t-end 2 --newton-start previous \
        --out benchmarks/results/batch_iterations_start_previous.json

Writes, per time window: the mean iterations per design-step, the mean per step of the batch's largest count
(what the batch executes), their ratio, and the histogram of the largest count.
"""

from __future__ import annotations

import argparse
import collections
import math

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.integrators import GeneralizedAlpha
from jaxarray.results import write_json
from jaxarray.simulate import simulate_unchecked


def record_counts(config: ja.Config, params: ja.Params, ks, ths) -> np.ndarray:
    """(steps, designs) Newton iterations of every step of every design."""
    rows: list[np.ndarray] = []
    plain = GeneralizedAlpha.step

    def keep(taken):
        rows.append(np.array(taken).reshape(-1))
        return np.zeros(np.shape(taken), np.int32)

    def step(self, problem, state, matrix, active=True):
        state, dq, taken = plain(self, problem, state, matrix, active)
        # one call per step with the whole batch (expand_dims); its zero is added so the call stays in the program
        zero = jax.pure_callback(keep, jax.ShapeDtypeStruct((), jnp.int32), taken, vmap_method="expand_dims")
        return state, dq, taken + zero

    GeneralizedAlpha.step = step
    try:
        run = jax.jit(jax.vmap(lambda k, th: simulate_unchecked(params, ja.Design(k, th), config)))
        jax.block_until_ready(run(ks, ths))
    finally:
        GeneralizedAlpha.step = plain
    return np.stack(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--system", choices=["flexible", "rigid"], default="flexible")
    ap.add_argument("--joints", choices=["clearance", "ideal"], default="clearance")
    ap.add_argument("--batch", type=int, default=25, help="designs, spread over the seed's box (default 25)")
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated horizon [s] (default 8)")
    ap.add_argument("--windows", type=float, nargs="+", default=[0.0, 0.06, 0.5, 1.0, 2.0, 4.0, 8.0],
                    help="edges of the time windows reported [s]")
    ap.add_argument("--newton-stop", choices=["correction", "contraction"], default=ja.Config().newton_stop,
                    help="Config.newton_stop: the stopping rule measured (default: the package default)")
    ap.add_argument("--newton-start", choices=["extrapolated", "previous"], default=ja.Config().newton_start,
                    help="Config.newton_start: where each step's Newton iteration starts (default: the package's)")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    machine = machine_info()
    config = ja.Config(system=args.system, joints=args.joints, t_end=args.t_end, newton_stop=args.newton_stop,
                       newton_start=args.newton_start)
    side = math.isqrt(args.batch)
    if side * side == args.batch:  # a square grid over the box (K 0.1-0.5 N m/rad, theta_r 0.5-2.5 pi)
        kk, tt = np.meshgrid(np.linspace(0.1, 0.5, side), np.linspace(0.5, 2.5, side) * math.pi, indexing="ij")
        ks, ths = kk.ravel(), tt.ravel()
    else:
        ks, ths = np.linspace(0.1, 0.5, args.batch), np.linspace(0.5, 2.5, args.batch) * math.pi
    counts = record_counts(config, ja.Params(), jnp.asarray(ks), jnp.asarray(ths))
    t = (np.arange(config.n_steps) + 1) * config.dt
    largest = counts.max(axis=1)
    edges = [e for e in args.windows if e < args.t_end] + [args.t_end]
    windows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (t > lo) & (t <= hi + 0.5 * config.dt)
        per_design, executed = float(counts[sel].mean()), float(largest[sel].mean())
        windows.append(dict(t_from=lo, t_to=hi, steps=int(sel.sum()), per_design=per_design, executed=executed,
                            ratio=executed / per_design,
                            largest_histogram={int(k): int(v) for k, v in
                                               sorted(collections.Counter(largest[sel].tolist()).items())}))
        print(f"{lo:5.2f}-{hi:5.2f} s: per design {per_design:.4f}, executed {executed:.4f} "
              f"({executed / per_design:.3f}x)")
    total = dict(per_design=float(counts.mean()), executed=float(largest.mean()),
                 ratio=float(largest.mean() / counts.mean()))
    print(f"whole run: per design {total['per_design']:.4f}, executed {total['executed']:.4f} ({total['ratio']:.3f}x)")
    if args.out:
        designs = [[float(k), float(th)] for k, th in zip(ks, ths, strict=True)]
        write_json(args.out, dict(machine=machine, system=args.system, joints=args.joints, dt=config.dt,
                                  newton_stop=args.newton_stop, newton_start=args.newton_start,
                                  newton_stop_tol=config.newton_stop_tol,
                                  t_end=args.t_end, designs=designs, whole_run=total, windows=windows))


if __name__ == "__main__":
    main()
