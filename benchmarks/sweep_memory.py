"""Memory of a sweep chunk's compiled program with and without the time series among its outputs.

``jaxarray.sweep`` compiles one program per configuration that returns the indices and the sampled series, and
drops the series on the host when ``series=False`` (one compile serves both settings). This measures what returning
them costs: XLA's arguments, outputs and temporaries of the chunk program, per design, for the indices alone and
for the indices with the series (``SERIES_NAMES``), compiled, not run.

    python benchmarks/sweep_memory.py --out benchmarks/results/sweep_memory.json
"""

from __future__ import annotations

import argparse
import math

import jax
import jax.numpy as jnp
from machine import machine_info

import jaxarray as ja
from jaxarray.indices import INDEX_NAMES, compute_indices
from jaxarray.results import SERIES_NAMES, write_json
from jaxarray.simulate import simulate_unchecked


def program_memory(config: ja.Config, chunk: int, series: bool) -> dict:
    """XLA's memory analysis of the vmapped chunk program [MiB per design]."""
    params = ja.Params()

    def one(design: ja.Design) -> dict:
        r = simulate_unchecked(params, design, config)
        ind = compute_indices(r, params, config)
        out = {name: getattr(ind, name) for name in INDEX_NAMES}
        if series:
            out.update({name: getattr(r, name) for name in SERIES_NAMES if name != "t"})
        return out

    designs = ja.Design(jnp.linspace(0.1, 0.5, chunk), jnp.full(chunk, 1.5 * math.pi))
    m = jax.jit(jax.vmap(one)).lower(designs).compile().memory_analysis()
    mib = 2.0**20 * chunk
    return {"arguments": m.argument_size_in_bytes / mib, "outputs": m.output_size_in_bytes / mib,
            "temporaries": m.temp_size_in_bytes / mib,
            "total": (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes) / mib}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated horizon [s] (default 8)")
    ap.add_argument("--chunk", type=int, default=25, help="designs per chunk (default 25)")
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    rows = []
    for system in ("flexible", "rigid"):
        config = ja.Config(system=system, t_end=args.t_end)
        row = {"system": system, "joints": config.joints, "dt": config.dt,
               "indices_only_mib_per_design": program_memory(config, args.chunk, False),
               "with_series_mib_per_design": program_memory(config, args.chunk, True)}
        print(system, {k: round(v["total"], 3) for k, v in row.items() if isinstance(v, dict)}, flush=True)
        rows.append(row)
    if args.out:
        write_json(args.out, {"machine": machine_info(), "t_end": args.t_end, "chunk": args.chunk, "rows": rows})


if __name__ == "__main__":
    main()
