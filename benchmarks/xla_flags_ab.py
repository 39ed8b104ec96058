"""A/B of :mod:`jaxarray.xla_flags`: the step with XLA's CPU options that jaxarray sets on import against XLA's
defaults (``JAXARRAY_XLA_FLAGS=0``), each in its own process, timed runs interleaved (A, B, A, B, ...) so that both
see the same machine load; per case and batch size the compile time, the best of the timed runs in microseconds
per design-step, the Newton iterations and two results (which must agree to round-off).

    python benchmarks/xla_flags_ab.py --out benchmarks/results/xla_flags_ab.json
    python benchmarks/xla_flags_ab.py --only flexible-clearance --batch 1 8 25 --rounds 3
    XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python benchmarks/xla_flags_ab.py \
        --against=--xla_backend_optimization_level=2 --only flexible-clearance flexible-ideal --batch 25 \
        --out benchmarks/results/xla_flags_ab_o2.json        # the options against the options at LLVM -O2

Batch 0 means one design, unbatched (``simulate`` jitted alone); the others vmap over a diagonal of the seed's box.
Any ``XLA_FLAGS`` of the caller's environment (e.g. ``--xla_cpu_use_fusion_emitters=false``) reaches both sides.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

#: The caller's XLA_FLAGS, read before importing jaxarray (which adds its options to them): what both sides start from.
CALLER_XLA_FLAGS = os.environ.get("XLA_FLAGS", "")

from interleave import interleaved  # noqa: E402
from machine import machine_info  # noqa: E402

from jaxarray.results import write_json  # noqa: E402

CASES = ["flexible-clearance", "flexible-ideal", "rigid-clearance", "rigid-ideal"]

_CHILD = """
import math, sys, time
import jax, jax.numpy as jnp
import jaxarray as ja
from jaxarray.simulate import simulate_unchecked
system, joints = sys.argv[1].split("-")
batch, t_end = int(sys.argv[2]), float(sys.argv[3])
cfg = ja.Config(system=system, joints=joints, t_end=t_end)
p = ja.Params()
if batch == 0:
    d = ja.Design(0.3, 1.5 * math.pi)
    fn, n = jax.jit(lambda dd: simulate_unchecked(p, dd, cfg)), 1
else:
    d = ja.Design(stiffness=jnp.linspace(0.1, 0.5, batch), residual_preload=jnp.linspace(0.5, 2.5, batch) * math.pi)
    fn, n = jax.jit(jax.vmap(lambda dd: simulate_unchecked(p, dd, cfg))), batch
t0 = time.perf_counter(); c = fn.lower(d).compile(); tc = time.perf_counter() - t0
r = jax.block_until_ready(c(d))
print(tc, c.as_text().count("xla_cpu_small_call"), float(jnp.mean(r.newton_iterations)),
      float(jnp.max(r.contact_force_peak)), float(jnp.ravel(r.theta[..., -1, 0])[0]), flush=True)
for line in sys.stdin:
    t1 = time.perf_counter(); jax.block_until_ready(c(d))
    print((time.perf_counter() - t1) * 1e6 / cfg.n_steps / n, flush=True)
"""

SIDES = {"jaxarray": {}, "xla defaults": {"JAXARRAY_XLA_FLAGS": "0"}}


def ab(case: str, batch: int, t_end: float, rounds: int, sides: dict[str, dict[str, str]] = SIDES) -> dict:
    """Both sides of one case and batch size: compile, results, interleaved timed runs. ``sides``: name ->
    environment changes (an ``XLA_FLAGS`` there is added to the caller's)."""
    row = {"case": case, "batch": batch, "t_end": t_end}
    children = {side: (["-c", _CHILD, case, str(batch), str(t_end)],
                       {**os.environ, **env, "XLA_FLAGS": f"{CALLER_XLA_FLAGS} {env.get('XLA_FLAGS', '')}".strip()})
                for side, env in sides.items()}
    ready, runs = interleaved(children, rounds)
    for side, line in ready.items():
        tc, calls, iters, fmax, theta = line.split()
        row[side] = dict(compile_s=float(tc), small_calls=int(calls), newton_iterations=float(iters),
                         f_max=float(fmax), theta_end=float(theta), step_us=[float(x) for x in runs[side]])
    for side in sides:
        row[side]["best_step_us"] = min(row[side]["step_us"])
    first, second = sides
    row["speedup"] = row[second]["best_step_us"] / row[first]["best_step_us"]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", choices=CASES, nargs="+", default=CASES)
    ap.add_argument("--batch", type=int, nargs="+", default=[0, 8, 25], help="0: one unbatched design")
    ap.add_argument("--t-end", type=float, default=0.3, help="simulated horizon [s] (default 0.3)")
    ap.add_argument("--rounds", type=int, default=5, help="timed runs per side, interleaved (default 5)")
    ap.add_argument("--out", default=None, help="write the figures as JSON")
    ap.add_argument("--against", metavar="FLAGS", default=None,
                    help="compare jaxarray's options with the options plus these XLA flags (e.g. "
                         "--xla_backend_optimization_level=2) instead of with XLA's defaults")
    args = ap.parse_args()
    sides = SIDES if args.against is None else {"jaxarray": {}, args.against: {"XLA_FLAGS": args.against}}
    second = list(sides)[1]
    machine = machine_info(caller_xla_flags=CALLER_XLA_FLAGS)
    rows = []
    for case in args.only:
        for batch in args.batch:
            r = ab(case, batch, args.t_end, args.rounds, sides)
            rows.append(r)
            on, off = r["jaxarray"], r[second]
            print(f"{case:20s} batch {batch:3d}: {off['best_step_us']:7.2f} -> {on['best_step_us']:7.2f} us/design-step"
                  f" ({r['speedup']:.2f}x), compile {off['compile_s']:.1f} -> {on['compile_s']:.1f} s, "
                  f"theta {off['theta_end']:.12g} / {on['theta_end']:.12g}", flush=True)
    if args.out:
        machine["load_average_at_end"] = list(os.getloadavg())
        write_json(Path(args.out), {"machine": machine, "t_end": args.t_end, "rounds": args.rounds,
                                    "sides": list(sides), "rows": rows})


if __name__ == "__main__":
    main()
