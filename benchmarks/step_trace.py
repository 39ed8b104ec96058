"""XLA's per-kernel trace of the flexible clearance step in a vmapped batch: how many kernels a Newton iteration
and a step run, what they cost, and how many Newton iterations the batch executes per step.

    python benchmarks/step_trace.py --out benchmarks/results/step_trace.json

Runs a short sweep (default 25 designs, 0.05 s) under ``jax.profiler.trace`` with XLA's per-kernel trace events
(``--xla_cpu_enable_xprof_traceme``, set here before JAX starts). A kernel's event count tells the loop it sits
in: the largest count shared by many kernels is the Newton body (iterations the batch executes), the next
largest the step body (steps), a small one the refresh (output intervals). The
trace keeps a bounded number of events, so it covers part of the run; the counts are relative to that part, and
tracing slows each kernel, so the times are for proportions, not for speed (``step_cost.py`` is). Also the traced
time's share per kernel kind (the kernel's name without its number: fusions named after their ops, ``dot``,
``copy``, YNNPACK's ``ynn_fusion`` dots) and the 15 costliest kernels.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import math
import os
import tempfile

os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_enable_xprof_traceme=true").strip()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from machine import machine_info  # noqa: E402

import jaxarray as ja  # noqa: E402
from jaxarray.results import write_json  # noqa: E402
from jaxarray.simulate import simulate_unchecked  # noqa: E402

WRAPPERS = ("Thunk", "while", "$")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=25)
    ap.add_argument("--t-end", type=float, default=0.05, help="simulated horizon [s] (default 0.05)")
    ap.add_argument("--out", default=None, help="write the summary as JSON")
    args = ap.parse_args()
    machine = machine_info()
    config = ja.Config(t_end=args.t_end)
    params = ja.Params()
    ks = jnp.linspace(0.1, 0.5, args.batch)
    ths = jnp.linspace(0.5, 2.5, args.batch) * math.pi
    run = jax.jit(jax.vmap(lambda k, th: simulate_unchecked(params, ja.Design(k, th), config)))
    compiled = run.lower(ks, ths).compile()
    per_design = float(jax.block_until_ready(compiled(ks, ths)).newton_iterations.mean())
    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            jax.block_until_ready(compiled(ks * 1.01, ths))
        path = sorted(glob.glob(f"{tmp}/**/*.trace.json.gz", recursive=True))[-1]
        with gzip.open(path) as fh:
            events = json.load(fh)["traceEvents"]
    time_us, count = collections.Counter(), collections.Counter()
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(WRAPPERS):
            time_us[e["name"]] += e["dur"]
            count[e["name"]] += 1
    by_count = collections.Counter(count.values())
    loops = [c for c in by_count if c > 1 and by_count[c] >= 20]  # counts that many distinct kernels share
    iteration_calls = max(loops)
    step_calls = max(c for c in loops if c < 0.9 * iteration_calls)
    in_iteration = [k for k in count if abs(count[k] - iteration_calls) <= 2]
    in_step = [k for k in count if abs(count[k] - step_calls) <= 2]
    total = sum(time_us.values())
    kinds = collections.Counter()
    for name, t in time_us.items():
        kinds[name.split(".")[0]] += t  # "copy_bitcast_fusion.2" -> "copy_bitcast_fusion"
    summary = dict(
        batch=args.batch, t_end=args.t_end, dt=config.dt,
        newton_iterations_per_design_step=per_design,
        newton_iterations_executed_per_step=iteration_calls / step_calls,
        kernels_per_newton_iteration=len(in_iteration),
        kernels_per_step_outside_newton=len(in_step),
        traced_kernel_time_share_newton=sum(time_us[k] for k in in_iteration) / total,
        traced_kernel_time_share_step_outside_newton=sum(time_us[k] for k in in_step) / total,
        mean_traced_kernel_us_in_newton=sum(time_us[k] for k in in_iteration) / (len(in_iteration) * iteration_calls),
        steps_traced=step_calls,
        time_share_by_kind={k: t / total for k, t in kinds.most_common(15)},
        top_kernels=[dict(name=k, time_share=t / total, calls=count[k], mean_us=t / count[k])
                     for k, t in time_us.most_common(15)],
    )
    for key, value in summary.items():
        if isinstance(value, (dict, list)):
            continue
        print(f"{key:46s} {value:.4g}" if isinstance(value, float) else f"{key:46s} {value}")
    print("time share by kernel kind:", ", ".join(f"{k} {v:.3f}" for k, v in summary["time_share_by_kind"].items()))
    if args.out:
        write_json(args.out, dict(machine=machine, **summary))


if __name__ == "__main__":
    main()
