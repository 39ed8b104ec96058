"""A/B of the step: the flexible clearance step at batch 25 (the 5 x 5 seed grid's K and theta_r on a diagonal,
0.3 s) of the working tree against another git revision, back to back on this machine, each in its own process.

    python benchmarks/step_ab.py HEAD~1                  # microseconds per design-step, compile, a few results
    python benchmarks/step_ab.py HEAD~1 --joints ideal

The revision is checked out into a temporary git worktree; both sides print their compile time, Newton
iterations per design-step and two results, which must agree to round-off when the change is numerics-free; then
their timed runs alternate (A, B, A, B, ...), so that both see the same machine load (on a shared 2-core machine
single runs vary by up to 2x, mostly time stolen by other virtual machines, which CPU time does not count), and
each side's best run is its step time, in wall and in CPU time of the process.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
from pathlib import Path

from interleave import interleaved

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import math, sys, time
import jax, jax.numpy as jnp
import jaxarray as ja
from jaxarray.simulate import simulate_unchecked
cfg = ja.Config(system=sys.argv[1], joints=sys.argv[2], t_end=float(sys.argv[3]))
p = ja.Params()
d = ja.Design(stiffness=jnp.linspace(0.1, 0.5, 25), residual_preload=jnp.linspace(0.5, 2.5, 25) * math.pi)
fn = jax.jit(jax.vmap(lambda dd: simulate_unchecked(p, dd, cfg)))
t0 = time.perf_counter(); c = fn.lower(d).compile(); tc = time.perf_counter() - t0
r = jax.block_until_ready(c(d))
print(f"{ja.__file__}: compile {tc:.1f} s, "
      f"Newton {float(jnp.mean(r.newton_iterations)):.4f}/step, F_max {float(jnp.max(r.contact_force_peak)):.9g} N, "
      f"theta {float(r.theta[0, -1, 0]):.12g} rad", flush=True)
for line in sys.stdin:  # one timed run per request, so that the parent can interleave the two programs
    t1, c1 = time.perf_counter(), time.process_time(); jax.block_until_ready(c(d))
    scale = 1e6 / cfg.n_steps / 25
    print(f"{(time.perf_counter() - t1) * scale:.3f} {(time.process_time() - c1) * scale:.3f}", flush=True)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revision", help="git revision to compare with, e.g. HEAD~1")
    ap.add_argument("--system", default="flexible", choices=["flexible", "rigid"])
    ap.add_argument("--joints", default="clearance", choices=["clearance", "ideal"])
    ap.add_argument("--t-end", type=float, default=0.3, help="simulated horizon [s] (default 0.3)")
    ap.add_argument("--rounds", type=int, default=5, help="timed runs of each side, interleaved (default 5)")
    args = ap.parse_args()
    case = [args.system, args.joints, str(args.t_end)]
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "other"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(other), args.revision], cwd=ROOT, check=True)
        children = {label: (["-c", _CHILD, *case], dict(os.environ, PYTHONPATH=str(tree)))
                    for label, tree in ((args.revision, other), ("working tree", ROOT))}
        try:
            _, runs = interleaved(children, args.rounds, cwd=tmp,
                                  on_ready=lambda label, line: print(f"{label:14s} {line}", flush=True))
            for label, lines in runs.items():
                wall, cpu = zip(*(tuple(map(float, line.split())) for line in lines), strict=True)
                print(f"{label:14s} step {min(wall):.2f} us/design-step wall, {min(cpu):.2f} CPU "
                      f"(best of {len(lines)}; wall {list(wall)})")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=ROOT, check=False)


if __name__ == "__main__":
    main()
