"""A/B of the step: the flexible clearance step at batch 25 (the 5 x 5 seed grid's K and theta_r on a diagonal,
0.3 s) of the working tree against another git revision, back to back on this machine, each in its own process.

    python benchmarks/step_ab.py HEAD~1                  # microseconds per design-step, compile, a few results
    python benchmarks/step_ab.py HEAD~1 --joints ideal

The revision is checked out into a temporary git worktree; both runs print their compile time, step time,
Newton iterations per design-step and two results, which must agree to round-off when the change is numerics-free.
Timings on a 2-core machine vary by ~+-15 % between runs: run it twice.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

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
jax.block_until_ready(c(d))
ts = []
for _ in range(2):
    t1 = time.perf_counter(); r = jax.block_until_ready(c(d)); ts.append(time.perf_counter() - t1)
print(f"{ja.__file__}: compile {tc:.1f} s, step {min(ts) / cfg.n_steps / 25 * 1e6:.2f} us/design-step, "
      f"Newton {float(jnp.mean(r.newton_iterations)):.4f}/step, F_max {float(jnp.max(r.contact_force_peak)):.9g} N, "
      f"theta {float(r.theta[0, -1, 0]):.12g} rad")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revision", help="git revision to compare with, e.g. HEAD~1")
    ap.add_argument("--system", default="flexible", choices=["flexible", "rigid"])
    ap.add_argument("--joints", default="clearance", choices=["clearance", "ideal"])
    ap.add_argument("--t-end", type=float, default=0.3, help="simulated horizon [s] (default 0.3)")
    args = ap.parse_args()
    case = [args.system, args.joints, str(args.t_end)]
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "other"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(other), args.revision], cwd=ROOT, check=True)
        try:
            for label, tree in ((args.revision, other), ("working tree", ROOT)):
                env = dict(os.environ, PYTHONPATH=str(tree))
                out = subprocess.run([sys.executable, "-c", _CHILD, *case], env=env, capture_output=True, text=True,
                                     check=True, cwd=tmp)
                print(f"{label:14s} {out.stdout.strip()}")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=ROOT, check=False)


if __name__ == "__main__":
    main()
