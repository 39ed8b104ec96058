"""What one Newton iteration of the default step costs, piece by piece: each stage of the iteration timed on its
own, vmapped over a batch of designs (default 25) inside a 2000-iteration ``lax.scan``, in microseconds per design.

    python benchmarks/step_pieces.py --out benchmarks/results/step_pieces.json
    python benchmarks/step_pieces.py --pieces refresh tangent --iterations 200 \
        --out benchmarks/results/refresh_cost_clearance.json        # (and --joints ideal)

Stages (``jaxarray.integrators.generalized_alpha.GeneralizedAlpha.step``): the interface coordinates and their
transpose (``s = s(q)``, ``s_dot``, ``ds/dq^T f``); the fast mechanism Jacobians (clearance joints and hinge
torques); the bodies' internal (elastic and damping) forces; the constraint transpose; the linear solve (the
refreshed inverse's product and the Woodbury correction with its r x r solve, r = 8 for the seed). Each is fed a
carry that changes every iteration, so XLA cannot hoist it out of the loop. The sum is what an iteration's
arithmetic costs; the rest of a measured design-step (``step_cost.py``) is the per-step bookkeeping, the refresh
and the loop overhead. Not in the default set (``--pieces``): the refresh of the iteration matrix
(``GeneralizedAlpha.iteration_matrix``, once per ``Config.refresh_interval``) and, of it, the bodies' tangent
stiffness and damping (``internal_jacobians``).
"""

from __future__ import annotations

import argparse
import math
import time

import equinox as eqx
import jax
import jax.numpy as jnp
from machine import machine_info

import jaxarray as ja
from jaxarray.integrators import GeneralizedAlpha
from jaxarray.results import write_json
from jaxarray.simulate import step_problem
from jaxarray.system import ArraySystem

PIECES = ("interface", "fast_jacobians", "internal_force", "constraints", "linear_solve")
REFRESH_PIECES = ("refresh", "tangent")


def _piece(name: str, system: ArraySystem, params: ja.Params, config: ja.Config):
    integ = GeneralizedAlpha(h=config.dt, rho_inf=config.rho_inf)

    def run(k, q, v):
        design = ja.Design(k, math.pi)
        prob = step_problem(system, params, design, system.initial_mechanism_state(params))
        q0 = system.initial_coords(params)
        rest = integ.init(prob, q0, 0 * q0)
        if name == "refresh":
            state = eqx.tree_at(lambda st: (st.q, st.v), rest, (q, v))
            return 0 * q + sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(integ.iteration_matrix(prob, state)))
        if name == "tangent":
            k_mat, c_mat = prob.internal_jacobians(q, v)
            return 0 * q + jnp.sum(k_mat) + jnp.sum(c_mat)
        matrix = integ.iteration_matrix(prob, rest)  # at rest, for the linear-solve piece
        if name == "interface":
            s, s_dot = jax.jvp(prob.interface, (q,), (v,))
            return jax.vjp(prob.interface, q)[1](s + s_dot)[0]
        if name == "fast_jacobians":
            s, s_dot = jax.jvp(prob.interface, (q,), (v,))
            f, fs, fsd = prob.fast_jacobians(s, s_dot)
            return 0 * q + jnp.sum(f) + jnp.sum(fs) + jnp.sum(fsd)
        if name == "internal_force":
            return prob.internal_force(q, v)
        if name == "constraints":
            phi, vjp = jax.vjp(prob.constraints, q)
            return vjp(phi + 1.0)[0]
        rhs = jnp.concatenate([q, jnp.zeros(matrix.y.shape[0] - q.shape[0])])
        return matrix.solve(rhs, jnp.eye(prob.fast) * v[0])[:q.shape[0]]

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--system", default="flexible", choices=["flexible", "rigid"])
    ap.add_argument("--joints", default="clearance", choices=["clearance", "ideal"])
    ap.add_argument("--batch", type=int, default=25, help="designs per vmapped batch (default 25)")
    ap.add_argument("--iterations", type=int, default=2000, help="scan length timed (default 2000)")
    ap.add_argument("--pieces", nargs="+", choices=PIECES + REFRESH_PIECES, default=list(PIECES),
                    help="what to time (default: the five pieces of a Newton iteration)")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    machine = machine_info()
    config = ja.Config(system=args.system, joints=args.joints)
    params = ja.Params()
    system = ArraySystem(config)
    ks = jnp.linspace(0.1, 0.5, args.batch)
    q0 = system.initial_coords(params)
    qs = jnp.broadcast_to(q0, (args.batch,) + q0.shape)
    vs = 1e-3 * jnp.ones_like(qs)
    rows = []
    for name in args.pieces:
        fn = jax.vmap(_piece(name, system, params, config))

        def loop(k, q, v, fn=fn):
            body = lambda c, _: (c + 1e-12 * fn(k, q + c, v), None)  # noqa: E731
            return jax.lax.scan(body, jnp.zeros_like(q), None, length=args.iterations)[0]

        compiled = jax.jit(loop).lower(ks, qs, vs).compile()
        jax.block_until_ready(compiled(ks, qs, vs))
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(ks, qs, vs))
            best = min(best, time.perf_counter() - t0)
        us = best / args.iterations / args.batch * 1e6
        rows.append(dict(piece=name, us_per_design=us))
        print(f"{name:16s} {us:6.2f} us per design and call (best of 3)", flush=True)
    total = None  # the refresh contains the tangent: a sum means something for the iteration's pieces only
    if set(args.pieces) <= set(PIECES):
        total = sum(r["us_per_design"] for r in rows)
        print(f"{'sum':16s} {total:6.2f}")
    if args.out:
        write_json(args.out, dict(machine=machine, system=args.system, joints=args.joints, dt=config.dt,
                                  batch=args.batch, iterations=args.iterations, pieces=rows, sum_us=total))


if __name__ == "__main__":
    main()
