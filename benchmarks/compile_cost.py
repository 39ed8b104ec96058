"""Compile against run time of the programs the test suite compiles most, under XLA CPU settings: jaxarray's
options (:mod:`jaxarray.xla_flags`) or XLA's defaults (``JAXARRAY_XLA_FLAGS=0``), each with XLA's classic CPU code
generator (``--xla_cpu_use_fusion_emitters=false``, what ``tests/conftest.py`` sets) or its fusion emitters (the
default), and, on request (``--settings``), LLVM's optimization level under the options (XLA's default -O3). Each
program and setting runs in its own process: trace, compile, the first call and a second call.

    python benchmarks/compile_cost.py --out benchmarks/results/compile_cost.json     # ~10 min on 2 cores
    python benchmarks/compile_cost.py --settings "jaxarray options, classic emitter" \
        "jaxarray options, classic emitter, -O2" "jaxarray options, classic emitter, -O1" \
        "jaxarray options, classic emitter, -O0" --out benchmarks/results/compile_cost_opt_levels.json
    python benchmarks/compile_cost.py --settings "jaxarray options, classic emitter" \
        "jaxarray options, classic emitter, -O2" "jaxarray options, classic emitter, -O1" \
        --programs plain forward --rounds 3 --out benchmarks/results/compile_cost_opt_levels_rounds.json

Programs (the suite's own cases):
- ``plain``: ``simulate`` of the default system (flexible panels, clearance joints), 2 designs vmapped, 0.1 s
  (``tests/test_system.py``'s first-impacts pairs);
- ``forward``: forward-mode AD of the smooth latch time in K on it, 5 designs, 0.76 s
  (``sensitivity_map``, ``tests/test_sensitivity.py::test_flexible_latch_time_ad_against_central_differences``);
- ``reverse``: reverse-mode AD of the five smooth indices in three parameters, rigid panels, ideal joints, 0.3 s,
  three fixed Newton iterations (``tests/test_sensitivity.py::test_forward_and_reverse_modes_agree``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from machine import machine_info

from jaxarray.results import write_json

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, math, sys, time
import jax
times = {}
def listen(event, duration, **_):
    name = {"/jax/core/compile/jaxpr_trace_duration": "trace_s",
            "/jax/core/compile/backend_compile_duration": "compile_s"}.get(event)
    if name:
        times[name] = times.get(name, 0.0) + duration
jax.monitoring.register_event_duration_secs_listener(listen)
import jax.numpy as jnp
import jaxarray as ja
from jaxarray.params_file import load_params
from jaxarray.sensitivity import sensitivity, sensitivity_map
from jaxarray.simulate import simulate_unchecked
program = sys.argv[1]
if program == "plain":
    cfg = ja.Config(system="flexible", t_end=0.1)
    d = ja.Design(jnp.array([0.3, 0.4]), jnp.array([1.5, 2.0]) * math.pi)
    fn = jax.jit(jax.vmap(lambda dd: simulate_unchecked(ja.Params(), dd, cfg)))
    call = lambda: float(jnp.max(jax.block_until_ready(fn(d)).contact_force_peak))
elif program == "forward":
    p = ja.Params(lock_angle=(0.05 * math.pi, 0.1 * math.pi))
    cfg = ja.Config(system="flexible", t_end=0.76)
    ks = [0.3 * (1 + s) for s in (0.0, 1e-6, -1e-6, 1e-3, -1e-3)]
    call = lambda: float(sensitivity_map(p, cfg, ks, [1.5 * math.pi], wrt=("stiffness",)).jacobian[0, 0, 0, 0])
else:
    p = load_params("model")[0].replace(lock_angle=(0.01 * math.pi, 0.02 * math.pi), impulse_window=0.05,
                                        impact_velocity_floor=1e-4, settle_tolerance=6e-3)
    cfg = ja.Config(system="rigid", joints="ideal", t_end=0.3, newton_iterations=3, newton_max_iterations=3)
    call = lambda: float(sensitivity(p, ja.Design(0.5, 2.5 * math.pi), cfg,
                                     wrt=("stiffness", "residual_preload", "latch_stiffness"),
                                     mode="reverse").jacobian[0, 0])
t0 = time.perf_counter(); value = call(); t1 = time.perf_counter(); call(); t2 = time.perf_counter()
print(json.dumps({"first_call_s": t1 - t0, "second_call_s": t2 - t1, "value": value,
                  **{k: round(v, 3) for k, v in times.items()}}))
"""

CLASSIC = "--xla_cpu_use_fusion_emitters=false"
SETTINGS = {
    "jaxarray options, classic emitter": {"XLA_FLAGS": CLASSIC},
    "XLA defaults, classic emitter": {"XLA_FLAGS": CLASSIC, "JAXARRAY_XLA_FLAGS": "0"},
    "jaxarray options, fusion emitters": {"XLA_FLAGS": ""},
    "XLA defaults, fusion emitters": {"XLA_FLAGS": "", "JAXARRAY_XLA_FLAGS": "0"},
    # LLVM's optimization level (XLA's default 3): not in the default set (--settings)
    "jaxarray options, classic emitter, -O2": {"XLA_FLAGS": f"{CLASSIC} --xla_backend_optimization_level=2"},
    "jaxarray options, classic emitter, -O1": {"XLA_FLAGS": f"{CLASSIC} --xla_backend_optimization_level=1"},
    "jaxarray options, classic emitter, -O0": {"XLA_FLAGS": f"{CLASSIC} --xla_backend_optimization_level=0"},
}
DEFAULT_SETTINGS = tuple(SETTINGS)[:4]
PROGRAMS = ("plain", "forward", "reverse")


def measure(program: str, env_changes: dict[str, str], tree: Path = ROOT) -> dict:
    """One program under one setting, in a fresh process (no compile cache), from ``tree``'s jaxarray."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAXARRAY_XLA_FLAGS")} | env_changes
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    if tree != ROOT:
        env["PYTHONPATH"] = str(tree)
    proc = subprocess.run([sys.executable, "-c", _CHILD, program], cwd=tree, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{program} {env_changes}: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "compile_cost.json")
    ap.add_argument("--programs", nargs="+", choices=PROGRAMS, default=list(PROGRAMS))
    ap.add_argument("--rounds", type=int, default=1,
                    help="runs of each program and setting, the settings interleaved within each round (default 1)")
    ap.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=list(DEFAULT_SETTINGS),
                    help="XLA settings to time (default: the four of options / defaults x classic / fusion)")
    args = ap.parse_args()
    machine = machine_info()
    rows = []
    for program in args.programs:
        for k in range(args.rounds):
            for name in args.settings:  # settings inner: each program's runs minutes apart at most
                row = {"program": program, "setting": name, "round": k, **measure(program, SETTINGS[name])}
                print(json.dumps(row), flush=True)
                rows.append(row)
    machine["load_average_at_end"] = list(os.getloadavg())
    write_json(args.out, {"benchmark": "compile_cost", "machine": machine, "rows": rows})
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
