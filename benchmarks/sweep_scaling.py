"""Scaling of the design sweep (`jaxarray.sweeps.sweep`): per-design cost against the batch size, the
vmapped sweep against a Python loop of single jitted runs, and one against two forced host devices,
for both systems with clearance joints (no timed unit tests: this script).

    python benchmarks/sweep_scaling.py                         # 0.5 s horizons, times scaled to 8 s
    python benchmarks/sweep_scaling.py --systems rigid --batches 1,5 --skip-devices
    python benchmarks/sweep_scaling.py --t-end 0.02 --batches 1,5 --systems rigid   # smoke test

1. Batch scaling: one chunk of exactly B designs (`chunk_size=B`) for each B in --batches. The first
   call compiles (or loads the program from the persistent cache, see --no-cache) and runs; the
   second call, timed, reuses the sweep's cached kernel. "compile" is first call minus second call.
2. vmap vs loop: the same --n-designs designs (default the 5 x 5 seed grid) as one vmapped chunk,
   against a Python loop of a jitted `simulate` + `compute_indices` (one warm-up call excluded, each
   design blocked on before the next starts, as a plain loop would).
3. Devices: that sweep on 1 and on 2 forced host devices (`--xla_force_host_platform_device_count`),
   each in its own subprocess of this script (the flag must be set before jax is imported), with a
   timeout so that a hang is reported as one.

CPU utilization is (user + sys CPU time) / wall time of the timed call (at most the core count).
Times per design-step are scaled to the --full-t-end horizon (default 8 s, the study's). The JSON
is rewritten after every measurement, so an interrupted run keeps what it measured.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

from machine import machine_info

ROOT = Path(__file__).resolve().parent.parent
SYSTEMS = ("flexible", "rigid")
TARGET_LOOP_SPEEDUP = 3.0


def _setup_jax(n_devices: int | None, cache: bool) -> None:
    """Set the forced device count (before jax is imported) and the persistent compilation cache."""
    if n_devices is not None:
        flags = re.sub(r"--xla_force_host_platform_device_count=\S+", "", os.environ.get("XLA_FLAGS", ""))
        os.environ["XLA_FLAGS"] = f"{flags.strip()} --xla_force_host_platform_device_count={n_devices}".strip()
    import jax

    import jaxarray  # noqa: F401  (enables float64)

    if cache:
        jax.config.update("jax_compilation_cache_dir", str(ROOT / ".jax_cache"))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed(fn):
    """fn() -> (its value, wall time [s], CPU utilization = (user + sys) / wall)."""
    c0, t0 = _cpu_s(), time.perf_counter()
    value = fn()
    wall = time.perf_counter() - t0
    return value, wall, (_cpu_s() - c0) / wall


def _designs(n: int):
    """n designs over the seed's range: the sqrt(n) x sqrt(n) design_grid when n is a square (25: the
    seed's 5 x 5 grid), else n points on the diagonal K = 0.1 -> 0.5, theta_r = 0.5 pi -> 2.5 pi (n = 1:
    the centre, K = 0.3, theta_r = 1.5 pi)."""
    import numpy as np

    import jaxarray as ja
    from jaxarray.design import design_grid

    r = math.isqrt(n)
    if r * r == n and n > 1:
        return design_grid(shape=(r, r)), f"design_grid {r}x{r}"
    if n == 1:
        return ja.Design(stiffness=np.array([0.3]), residual_preload=np.array([1.5 * math.pi])), "centre"
    return (ja.Design(stiffness=np.linspace(0.1, 0.5, n), residual_preload=np.linspace(0.5, 2.5, n) * math.pi),
            "diagonal linspace")


def _config(system: str, t_end: float):
    import jaxarray as ja

    return ja.Config(system=system, joints="clearance", t_end=t_end)


def _scale(row: dict, config, n_designs: int, run_s: float, full_t_end: float) -> dict:
    """Add per-design-step time and the times scaled to full_t_end to a row."""
    step_us = run_s / config.n_steps / n_designs * 1e6
    full_steps = round(full_t_end / config.dt)
    row.update(per_design_step_us=step_us, full_t_end=full_t_end, full_steps=full_steps,
               per_design_full_s=step_us * full_steps * 1e-6,
               all_designs_full_s=step_us * n_designs * full_steps * 1e-6)
    return row


def bench_sweep(system: str, t_end: float, n: int, full_t_end: float, devices=None) -> dict:
    """One chunk of n designs: first call (compile + run), then the timed second call."""
    import jax
    import numpy as np

    import jaxarray as ja
    from jaxarray.sweeps import sweep

    config = _config(system, t_end)
    params = ja.Params()
    designs, how = _designs(n)
    devices = jax.devices()[:1] if devices is None else devices
    call = lambda: sweep(params, designs, config, chunk_size=n, devices=devices, progress=False)  # noqa: E731
    _, first_s, _ = _timed(call)
    res, run_s, util = _timed(call)
    row = dict(system=system, joints="clearance", t_end=t_end, dt=config.dt, steps_measured=config.n_steps,
               n_designs=n, designs=how, n_devices=len(devices), chunk_size=res.meta["chunk_size"],
               first_call_s=first_s, compile_s=max(first_s - run_s, 0.0), run_s=run_s,
               sweep_wall_s=res.meta["wall_time_s"], cpu_utilization=util,
               n_failed=int(np.sum(res.status & 1 != 0)))
    return _scale(row, config, n, run_s, full_t_end)


def bench_loop(system: str, t_end: float, n: int, full_t_end: float) -> dict:
    """A Python loop over the n designs of a jitted simulate + compute_indices, compile excluded."""
    import jax
    import numpy as np

    import jaxarray as ja

    config = _config(system, t_end)
    params = ja.Params()
    designs, how = _designs(n)
    one = jax.jit(lambda k, th: ja.compute_indices(ja.simulate(params, ja.Design(k, th), config), params))
    ks = np.asarray(designs.stiffness, float)
    ths = np.asarray(designs.residual_preload, float)
    _, compile_s, _ = _timed(lambda: jax.block_until_ready(one(ks[0], ths[0])))

    def loop():
        return [jax.block_until_ready(one(k, th)) for k, th in zip(ks, ths, strict=True)]

    _, run_s, util = _timed(loop)
    row = dict(system=system, joints="clearance", t_end=t_end, dt=config.dt, steps_measured=config.n_steps,
               n_designs=n, designs=how, first_call_s=compile_s, run_s=run_s, cpu_utilization=util)
    return _scale(row, config, n, run_s, full_t_end)


def worker_devices(args) -> None:
    """Subprocess body: the n-design sweep over args.n_devices forced host devices; one JSON line."""
    _setup_jax(args.n_devices, not args.no_cache)
    import jax

    devices = jax.devices()
    if len(devices) != args.n_devices:
        raise SystemExit(f"asked for {args.n_devices} devices, jax has {devices}")
    row = bench_sweep(args.system, args.t_end, args.n_designs, args.full_t_end, devices=devices)
    row.update(xla_flags=os.environ.get("XLA_FLAGS", ""), status="ok")
    print(json.dumps(row), flush=True)


def bench_devices(system: str, nd: int, args) -> dict:
    """Run worker_devices in a subprocess; a timeout or a crash is returned as the row's status."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "devices", "--n-devices", str(nd),
           "--system", system, "--t-end", repr(args.t_end), "--full-t-end", repr(args.full_t_end),
           "--n-designs", str(args.n_designs)] + (["--no-cache"] if args.no_cache else [])
    base = dict(system=system, joints="clearance", n_devices=nd, n_designs=args.n_designs, t_end=args.t_end)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return base | dict(status=f"timeout after {args.timeout:g} s (hang?)", process_s=time.perf_counter() - t0)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (p.stderr or p.stdout).strip().splitlines()[-5:]
        return base | dict(status=f"failed (exit {p.returncode}): " + " | ".join(tail),
                           process_s=time.perf_counter() - t0)
    return json.loads(lines[-1]) | dict(process_s=time.perf_counter() - t0)


def _f(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def markdown(report: dict) -> str:
    s = report["settings"]
    out = [f"Horizon measured {s['t_end']:g} s, scaled to {s['full_t_end']:g} s; clearance joints; "
           f"{report['machine']['cpus_usable']} cores, jax {report['machine']['jax']} "
           f"{report['machine']['backend']}, float64.", ""]
    if report["batch_scaling"]:
        out += ["| system | batch | compile | per design | CPU util. | "
                f"{s['full_t_end']:g} s run, per design | {s['full_t_end']:g} s run, whole batch |",
                "|---|---|---|---|---|---|---|"]
        for r in report["batch_scaling"]:
            out.append(f"| {r['system']} | {r['n_designs']} | {r['compile_s']:.1f} s | "
                       f"{r['per_design_step_us']:.1f} µs/step | {r['cpu_utilization']:.2f} | "
                       f"{r['per_design_full_s']:.0f} s | {r['all_designs_full_s']:.0f} s |")
        out.append("")
    if report["loop_vs_vmap"]:
        out += ["| system | designs | Python loop | vmapped sweep | speed-up (target ≥ 3×) |", "|---|---|---|---|---|"]
        for r in report["loop_vs_vmap"]:
            out.append(f"| {r['system']} | {r['n_designs']} | {r['loop_run_s']:.2f} s "
                       f"({r['loop_per_design_step_us']:.1f} µs/design-step) | {r['vmap_run_s']:.2f} s "
                       f"({r['vmap_per_design_step_us']:.1f} µs/design-step) | {r['speedup']:.1f}× |")
        out.append("")
    if report["devices"]:
        out += ["| system | devices | wall | per design | speed-up | CPU util. | "
                f"{s['full_t_end']:g} s sweep |", "|---|---|---|---|---|---|---|"]
        for r in report["devices"]:
            if r.get("status") != "ok":
                out.append(f"| {r['system']} | {r['n_devices']} | {r['status']} | | | | |")
                continue
            out.append(f"| {r['system']} | {r['n_devices']} | {r['run_s']:.2f} s | "
                       f"{r['per_design_step_us']:.1f} µs/step | {_f(r.get('speedup'), '.2f')}× | "
                       f"{r['cpu_utilization']:.2f} | {r['all_designs_full_s']:.0f} s |")
        out.append("")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.5, help="simulated horizon measured [s] (default 0.5)")
    ap.add_argument("--full-t-end", type=float, default=8.0, help="horizon the times are scaled to [s]")
    ap.add_argument("--systems", default="flexible,rigid", help="comma-separated (default flexible,rigid)")
    ap.add_argument("--batches", default="1,5,25,100", help="batch sizes (default 1,5,25,100)")
    ap.add_argument("--n-designs", type=int, default=25,
                    help="designs of the loop and device comparisons (default 25: the 5 x 5 seed grid)")
    ap.add_argument("--devices", default="1,2", help="forced host device counts to compare (default 1,2)")
    ap.add_argument("--skip-loop", action="store_true", help="skip the vmap vs Python loop comparison")
    ap.add_argument("--skip-devices", action="store_true", help="skip the device comparison")
    ap.add_argument("--timeout", type=float, default=900.0, help="limit per device subprocess [s] (default 900)")
    ap.add_argument("--no-cache", action="store_true",
                    help="do not use the persistent compilation cache (.jax_cache), so compile times are real")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sweep_scaling.json"),
                    help="JSON output (default benchmarks/results/sweep_scaling.json)")
    ap.add_argument("--worker", choices=["devices"], help=argparse.SUPPRESS)
    ap.add_argument("--n-devices", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--system", choices=SYSTEMS, default="flexible", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker == "devices":
        worker_devices(args)
        return

    systems = [s.strip() for s in args.systems.split(",") if s.strip()]
    if bad := [s for s in systems if s not in SYSTEMS]:
        ap.error(f"unknown system(s) {bad}; choose from {SYSTEMS}")
    batches = [int(b) for b in args.batches.split(",") if b.strip()]
    device_counts = [int(d) for d in args.devices.split(",") if d.strip()]
    _setup_jax(None, not args.no_cache)
    import jax

    report = dict(machine=machine_info(), settings=dict(
        t_end=args.t_end, full_t_end=args.full_t_end, systems=systems, batches=batches, n_designs=args.n_designs,
        device_counts=device_counts, joints="clearance", persistent_cache=not args.no_cache,
        command=" ".join(sys.argv)), batch_scaling=[], loop_vs_vmap=[], devices=[])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)

    def save():
        report["machine"]["load_average_at_end"] = list(os.getloadavg())
        out.write_text(json.dumps(report, indent=1))

    m = report["machine"]
    print(f"jax {m['jax']}, devices {jax.devices()}, cores {m['cpus_usable']}, load {m['load_average_at_start']}",
          flush=True)
    measured: dict[tuple[str, int], dict] = {}
    for system in systems:
        for b in batches:
            r = bench_sweep(system, args.t_end, b, args.full_t_end)
            measured[system, b] = r
            report["batch_scaling"].append(r)
            save()
            print(f"batch   {system:9s} B={b:4d} compile {r['compile_s']:6.1f} s | run {r['run_s']:7.2f} s"
                  f" = {r['per_design_step_us']:7.2f} us/design-step | CPU {r['cpu_utilization']:.2f}"
                  f" | {args.full_t_end:g} s: {r['per_design_full_s']:6.1f} s/design,"
                  f" {r['all_designs_full_s']:7.1f} s/batch", flush=True)

    if not args.skip_loop:
        n = args.n_designs
        for system in systems:
            v = measured.get((system, n)) or bench_sweep(system, args.t_end, n, args.full_t_end)
            lp = bench_loop(system, args.t_end, n, args.full_t_end)
            speedup = lp["run_s"] / v["run_s"]
            report["loop_vs_vmap"].append(dict(
                system=system, joints="clearance", n_designs=n, t_end=args.t_end, designs=v["designs"],
                loop_compile_s=lp["first_call_s"], loop_run_s=lp["run_s"],
                loop_per_design_step_us=lp["per_design_step_us"], loop_cpu_utilization=lp["cpu_utilization"],
                loop_full_s=lp["all_designs_full_s"], vmap_run_s=v["run_s"],
                vmap_per_design_step_us=v["per_design_step_us"], vmap_cpu_utilization=v["cpu_utilization"],
                vmap_full_s=v["all_designs_full_s"], speedup=speedup, target=TARGET_LOOP_SPEEDUP,
                meets_target=bool(speedup >= TARGET_LOOP_SPEEDUP)))
            save()
            print(f"loop    {system:9s} N={n:4d} loop {lp['run_s']:7.2f} s"
                  f" ({lp['per_design_step_us']:.2f} us/design-step, CPU {lp['cpu_utilization']:.2f})"
                  f" | vmap {v['run_s']:7.2f} s"
                  f" ({v['per_design_step_us']:.2f} us/design-step) | {speedup:.2f}x"
                  f" ({'meets' if speedup >= TARGET_LOOP_SPEEDUP else 'misses'} >= {TARGET_LOOP_SPEEDUP:g}x)",
                  flush=True)

    if not args.skip_devices:
        for system in systems:
            rows = [bench_devices(system, nd, args) for nd in device_counts]
            ref = next((r for r in rows if r.get("status") == "ok" and r["n_devices"] == 1), None)
            for r in rows:
                if r.get("status") == "ok":
                    r["speedup"] = ref["run_s"] / r["run_s"] if ref else float("nan")
                    print(f"devices {system:9s} D={r['n_devices']:4d} compile {r['compile_s']:6.1f} s"
                          f" | run {r['run_s']:7.2f} s = {r['per_design_step_us']:7.2f} us/design-step"
                          f" (chunk {r['chunk_size']}) | {_f(r['speedup'], '.2f')}x | CPU {r['cpu_utilization']:.2f}"
                          f" | {args.full_t_end:g} s sweep: {r['all_designs_full_s']:7.1f} s", flush=True)
                else:
                    print(f"devices {system:9s} D={r['n_devices']:4d} {r['status']}", flush=True)
                report["devices"].append(r)
            save()

    print(f"\nwrote {out}\n\n" + markdown(report), flush=True)


if __name__ == "__main__":
    main()
