"""The batch-25 flexible clearance step on one CPU device against the machine's cores as ``jaxarray sweep`` uses
them (one CPU device per core, the chunk split over them by ``shard_map``), back to back on this machine.

    python benchmarks/step_devices.py --out benchmarks/results/step_devices.json
    python benchmarks/step_devices.py --t-end 0.5 --out benchmarks/results/step_devices_0.5s.json

Each side runs in its own process (the device count is fixed when JAX starts): the public :func:`jaxarray.sweep` of
the 25 designs of ``benchmarks/step_ab.py`` (K and theta_r on a diagonal of the seed's box), no series, nothing
written, so a run is what a user's in-memory sweep costs once compiled (indices and the host copies included; on
two devices the chunk is padded to 26 designs, 13 per device, and the padded design is counted as work not done).
Both compile first, then their timed runs alternate (A, B, A, B, ...), so that both see the same machine load;
each side's best run is its figure, in microseconds per design-step of wall time and of the process's CPU time
(all its threads). Issue 14 asks for <= 6 us per design-step at batch 25 on the 2-core machine; the one-device
figure is what one core gives (the other idle), the other what the machine gives.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from interleave import interleaved
from machine import machine_info

from jaxarray.results import write_json

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import math, sys, time
from jaxarray.multihost import split_cpu
split_cpu(int(sys.argv[1]))
import jax, jax.numpy as jnp, numpy as np
import jaxarray as ja
cfg = ja.Config(system="flexible", joints="clearance", t_end=float(sys.argv[2]))
p = ja.Params()
d = ja.Design(stiffness=np.linspace(0.1, 0.5, 25), residual_preload=np.linspace(0.5, 2.5, 25) * math.pi)
run = lambda: ja.sweep(p, d, cfg, progress=False)
t0 = time.perf_counter(); r = run(); tc = time.perf_counter() - t0
print(f"{len(jax.devices())} {tc:.2f} {float(np.max(r.indices['max_contact_force'])):.12g} "
      f"{float(np.mean(r.newton_iterations)):.12g}", flush=True)
for line in sys.stdin:
    t1, c1 = time.perf_counter(), time.process_time(); run()
    scale = 1e6 / cfg.n_steps / 25
    print(f"{(time.perf_counter() - t1) * scale:.4f} {(time.process_time() - c1) * scale:.4f}", flush=True)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.3, help="simulated horizon [s] (default 0.3)")
    ap.add_argument("--devices", type=int, nargs="+", default=[1, os.cpu_count() or 1],
                    help="CPU device counts to compare (default: 1 and the machine's core count)")
    ap.add_argument("--rounds", type=int, default=5, help="timed runs of each side, interleaved (default 5)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "step_devices.json")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    children = {n: (["-c", _CHILD, str(n), str(args.t_end)], env) for n in args.devices}
    ready, runs = interleaved(children, args.rounds, on_ready=lambda n, line: print(n, line, flush=True))
    first = {}
    for n, line in ready.items():
        have, compile_s, f_max, newton = line.split()
        first[n] = dict(devices=int(have), first_call_s=float(compile_s), max_f_max=float(f_max),
                        newton_iterations=float(newton))
    rows = []
    for n, lines in runs.items():
        wall, cpu = zip(*(tuple(map(float, line.split())) for line in lines), strict=True)
        best = wall.index(min(wall))
        rows.append(first[n] | dict(us_per_design_step_wall=wall[best], us_per_design_step_cpu=cpu[best],
                                    wall_runs=list(wall)))
        print(f"{n} device(s): {min(wall):.2f} us per design-step wall (best of {len(lines)}: {list(wall)})",
              flush=True)
    write_json(args.out, dict(benchmark="step_devices", machine=machine_info(), system="flexible",
                              joints="clearance", batch=25, t_end=args.t_end, rounds=args.rounds, rows=rows))
    print("->", args.out)


if __name__ == "__main__":
    main()
