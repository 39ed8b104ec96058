"""How far autodiff gradients of the smooth indices can be trusted as the contact sharpens.

For several clearance-joint smoothing ladders (widest admissible -> the package defaults), a few
designs, the rigid and the flexible system, over horizons that include latching and the impulse
window: forward-mode gradients d(index)/d(K, theta_r) against central finite differences of the SAME
model at relative steps 1e-6 and 1e-4; then peak memory and wall time of a reverse-mode gradient
(checkpointed outer scan) against one forward simulation and forward mode.

    python benchmarks/gradient_vs_fd.py [--quick] [--out benchmarks/results/gradient_vs_fd.json]
    python benchmarks/gradient_vs_fd.py --defaults-only --out benchmarks/results/gradient_vs_fd_defaults.json

``--defaults-only``: the package default widths only (no ladder), both designs on every (system, joints) pair, no
resource runs: the trust map at the current numerics in a fraction of the full run's hour.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from machine import machine_info

import jaxarray as ja
from jaxarray.indices import smooth_indices
from jaxarray.results import write_json
from jaxarray.sensitivity import INDEX_NAMES, derivative_config, index_smoothing, jacobian_function, sensitivity
from jaxarray.simulate import simulate_unchecked

WRT = ("stiffness", "residual_preload")
FD_STEPS = (1e-6, 1e-4)
#: Widest admissible smoothing (contact width c/10; wider pushes a centred journal out), scaled down.
WIDEST = dict(contact_width=5e-6, normal_epsilon=1e-7, friction_width=1e-2, latch_width=1e-2, hysteresis_width=1e-1)
DEFAULTS = {k: float(getattr(ja.Params(), k)) for k in WIDEST}


def ladder(factor: float) -> dict:
    """Widths WIDEST * factor, none below the package default (factor -> 0 gives the defaults)."""
    return {k: max(v * factor, DEFAULTS[k]) for k, v in WIDEST.items()}


def fd_function(config: ja.Config):
    @jax.jit
    def f(params, xs):
        def one(x):
            r = simulate_unchecked(params, ja.Design(x[0], x[1]), config, softmax_temperature=1e-3)
            idx = smooth_indices(r, params)
            return jnp.stack([getattr(idx, n) for n in INDEX_NAMES]), r.latch_time, r.failed
        return jax.vmap(one)(xs)
    return f


def central_differences(f, params: ja.Params, x0: np.ndarray, steps: tuple[float, ...]) -> tuple[list, list, bool]:
    """Central differences of the indices that ``f`` (:func:`fd_function`) returns, in each design variable at each
    relative step of ``steps``, from one vmapped call over every +-h pair. Returns (per step the (indices,
    variables) array of differences, per step and variable whether the plain latch steps of the pair differ, any
    run failed)."""
    xs = []
    for rel in steps:
        for k in range(len(x0)):
            for sign in (1, -1):
                x = x0.copy()
                x[k] += sign * rel * abs(x0[k])
                xs.append(x)
    ys, latch_steps, failed = (np.asarray(a) for a in f(params, jnp.asarray(np.array(xs))))
    fds, moved = [], []
    for s, rel in enumerate(steps):
        rows = [2 * len(x0) * s + 2 * k for k in range(len(x0))]
        fds.append(np.stack([(ys[i] - ys[i + 1]) / (2 * rel * abs(x0[k])) for k, i in enumerate(rows)], axis=1))
        moved.append([bool(np.any(latch_steps[i] != latch_steps[i + 1])) for i in rows])
    return fds, moved, bool(failed.any())


def case(system: str, design: tuple[float, float], factor: float | None, t_end: float, fd_cache: dict) -> dict:
    joints = "ideal" if factor is None else "clearance"
    config = derivative_config(ja.Config(system=system, joints=joints, t_end=t_end))  # AD's refresh for the FD too
    params = ja.Params() if factor is None else ja.Params(**ladder(factor))
    d = ja.Design(*design)
    t0 = time.perf_counter()
    sens = sensitivity(params, d, config, wrt=WRT, mode="forward")
    jac = np.asarray(sens.jacobian)
    t_ad = time.perf_counter() - t0
    x0 = np.array(design)
    f = fd_cache.setdefault(config, fd_function(config))
    t0 = time.perf_counter()
    fds, moved, failed = central_differences(f, params, x0, FD_STEPS)
    t_fd = time.perf_counter() - t0
    out = {"system": system, "joints": joints, "design": {"stiffness": design[0], "residual_preload": design[1]},
           "widths": None if factor is None else ladder(factor), "width_factor": factor, "t_end": t_end,
           "values": dict(zip(INDEX_NAMES, np.asarray(sens.values).tolist(), strict=True)),
           "ad": {n: dict(zip(WRT, jac[i].tolist(), strict=True)) for i, n in enumerate(INDEX_NAMES)},
           "elasticity": {n: {p: float(jac[i, k] * x0[k] / abs(float(sens.values[i])))
                              for k, p in enumerate(WRT)} for i, n in enumerate(INDEX_NAMES)},
           "fd": {}, "relative_error": {}, "latch_step_changed": {}, "any_failed": failed,
           "wall_s": {"ad_forward_incl_compile": t_ad, "fd_batch": t_fd}}
    for rel, fd, changed in zip(FD_STEPS, fds, moved, strict=True):
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.abs(jac - fd) / np.abs(fd)
        key = f"{rel:g}"
        out["fd"][key] = {n: dict(zip(WRT, fd[i].tolist(), strict=True)) for i, n in enumerate(INDEX_NAMES)}
        out["relative_error"][key] = {n: dict(zip(WRT, err[i].tolist(), strict=True))
                                      for i, n in enumerate(INDEX_NAMES)}
        out["latch_step_changed"][key] = dict(zip(WRT, changed, strict=True))
    worst = {k: float(np.nanmax([v for row in out["relative_error"][k].values() for v in row.values()]))
             for k in out["relative_error"]}
    print(f"{system:9s} {joints:9s} K={design[0]:.2f} th={design[1] / math.pi:.2f}pi factor={factor} "
          f"worst rel err {worst}  AD {t_ad:.0f}s FD {t_fd:.0f}s", flush=True)
    out["worst_relative_error"] = worst
    return out


_CHILD = """
import json, resource, sys, time, jax, jax.numpy as jnp
import jaxarray as ja
from jaxarray.sensitivity import index_smoothing, jacobian_function
from jaxarray.simulate import simulate_unchecked
what, system, t_end = sys.argv[1], sys.argv[2], float(sys.argv[3])
widths = json.loads(sys.argv[4])
config = ja.Config(system=system, joints="clearance", t_end=t_end, newton_iterations=3, newton_max_iterations=3)
params, design = ja.Params(**widths), ja.Design(0.4, 2 * 3.141592653589793)
x = jnp.array([0.4, 2 * 3.141592653589793])
settings = index_smoothing(1e-3, 1e-4, 1e-3)
if what == "simulate":
    f = jax.jit(lambda p, d: simulate_unchecked(p, d, config).impulse)
    args = (params, design)
else:
    mode, ckpt = {"forward": ("forward", False), "reverse_ckpt": ("reverse", True)}[what]
    f = jax.jit(jacobian_function(config, ("stiffness", "residual_preload"), mode, ckpt))
    args = (params, design, x, settings)
t0 = time.perf_counter(); c = f.lower(*args).compile(); tc = time.perf_counter() - t0
m = c.memory_analysis()
t0 = time.perf_counter(); jax.block_until_ready(c(*args)); tr = time.perf_counter() - t0
print(json.dumps({"compile_s": tc, "run_s": tr, "maxrss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "temp_MiB": m.temp_size_in_bytes / 2**20 if m else None}))
"""


def compiled_memory(system: str, t_end: float, widths: dict, mode: str, checkpoint: bool) -> dict:
    """XLA's memory analysis of the compiled gradient program (compiled, not run)."""
    config = ja.Config(system=system, joints="clearance", t_end=t_end, newton_iterations=3, newton_max_iterations=3)
    f = jax.jit(jacobian_function(config, WRT, mode, checkpoint))
    args = (ja.Params(**widths), ja.Design(0.4, 2 * math.pi), jnp.array([0.4, 2 * math.pi]),
            index_smoothing(1e-3, 1e-4, 1e-3))
    t0 = time.perf_counter()
    m = f.lower(*args).compile().memory_analysis()
    return {"temp_MiB": m.temp_size_in_bytes / 2**20, "argument_MiB": m.argument_size_in_bytes / 2**20,
            "output_MiB": m.output_size_in_bytes / 2**20, "compile_s": time.perf_counter() - t0}


def resources(system: str, t_end: float, widths: dict) -> dict:
    """Wall time and peak RSS of one forward simulation, forward mode, reverse mode (checkpointed),
    each in a fresh subprocess; plus XLA's compiled temp memory of reverse mode without checkpointing."""
    out = {"system": system, "t_end": t_end, "design": {"stiffness": 0.4, "residual_preload": 2 * math.pi},
           "widths": widths, "newton_iterations": 3}
    for what in ("simulate", "forward", "reverse_ckpt"):
        res = subprocess.run([sys.executable, "-c", _CHILD, what, system, str(t_end), json.dumps(widths)],
                             capture_output=True, text=True, env=os.environ | {"PYTHONWARNINGS": "ignore"})
        line = [x for x in res.stdout.splitlines() if x.startswith("{")]
        out[what] = json.loads(line[-1]) if line else {"error": res.stderr[-2000:]}
        print(system, t_end, what, out[what], flush=True)
    for ckpt in (True, False):
        key = "compiled_reverse_" + ("ckpt" if ckpt else "no_ckpt")
        out[key] = compiled_memory(system, t_end, widths, "reverse", ckpt)
        print(system, t_end, key, out[key], flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="benchmarks/results/gradient_vs_fd.json")
    ap.add_argument("--quick", action="store_true", help="short horizons (smoke test)")
    ap.add_argument("--defaults-only", action="store_true",
                    help="only the package default widths, both designs everywhere, no resource runs")
    args = ap.parse_args()
    t_end = 0.3 if args.quick else 4.5
    designs = [(0.2, math.pi), (0.4, 2 * math.pi)]
    factors = [0.0] if args.defaults_only else [1.0, 0.1, 0.01, 0.0]  # 0: the package defaults
    machine = machine_info()
    t_start = time.perf_counter()
    cache: dict = {}
    cases = [case(system, d, None, t_end, cache) for system in ("rigid", "flexible") for d in designs]  # ideal
    cases += [case("rigid", d, f, t_end, cache) for f in factors for d in designs]
    flexible_designs = designs if args.defaults_only else designs[:1]
    cases += [case("flexible", d, f, t_end, cache) for f in (factors if args.defaults_only else (1.0, 0.0))
              for d in flexible_designs]
    res = [] if args.defaults_only else [resources("rigid", t_end, ladder(1.0))]
    if not (args.quick or args.defaults_only):
        res.append(resources("flexible", 1.0, ladder(1.0)))
    out = {"about": __doc__.strip().splitlines()[0], "fd_steps_relative": list(FD_STEPS), "wrt": list(WRT),
           "machine": machine | {"load_average_at_end": list(os.getloadavg())},
           "cases": cases, "resources": res, "total_wall_s": time.perf_counter() - t_start,
           "maxrss_MiB_this_process": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, out)  # NaN (an index undefined on a run) as null
    print("wrote", path, f"{out['total_wall_s']:.0f} s")


if __name__ == "__main__":
    main()
