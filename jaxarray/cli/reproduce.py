"""``jaxarray reproduce``: the seed's whole study, resumable stage by stage, into one report."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from typing import Any

from ..params import validate_params
from ._options import (
    add_compile_cache,
    add_cpu_devices,
    add_params_options,
    base_params,
    check_writable,
    count,
    grid_shape,
    number,
    parse_set,
    use_cpu_devices,
    user_input,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``reproduce`` command to ``sub``."""
    rp = sub.add_parser(
        "reproduce", help="run the seed's whole study (sweeps, surrogates, optimization, figures) into one report",
        description="Reproduce the study of Li et al. (2022) on this model: the (K, theta_r) grid sweep of both "
                    "systems -> held-out Sobol designs -> RBF surrogates, ASA feasible region, NSGA-II front, "
                    "weighted choice and T_s-weight redesign, each optimum re-simulated -> surrogate error "
                    "analysis -> findings 1-8 of MODEL.md §6 checked -> every figure and table analog (Figs 8-19, "
                    "Tables 2-4) -> OUT/report.md. Each stage is stored in OUT as it finishes; rerunning the same "
                    "command reuses finished stages (and the finished chunks of an interrupted sweep).",
        epilog="Exit codes: 0 done, 2 invalid input or OUT holds a study with other settings, 130 interrupted "
               "(rerun the same command to continue). The full study takes about 15-25 min on 2 CPU cores (README); "
               "--quick a few minutes. Example: jaxarray reproduce --quick --out study-quick",
    )
    rp.add_argument("--out", required=True, metavar="DIR",
                    help="output folder: report.md, figures/, tables/, sweeps/, optimize/, reproduce.json")
    rp.add_argument("--quick", action="store_true",
                    help="coarse preview: 3x3 grid, 5 s horizon, latch range 1.5-2.5 s, no Sobol designs, small "
                         "ASA/NSGA-II budgets, T_s weight x1 and x4, 1 verified Pareto design, one round "
                         "(minutes, not the study's numbers)")
    rp.add_argument("--grid", type=grid_shape, default=None, metavar="NKxNT",
                    help="sweep grid (default: 5x5, or 3x3 with --quick)")
    rp.add_argument("--t-end", type=number("t_end"), default=None, metavar="S",
                    help="simulated time per design [s] (default: 8, or 5 with --quick)")
    rp.add_argument("--fresh", type=count("--fresh", 0), default=None, metavar="N",
                    help="held-out Sobol designs per system for the surrogate errors (default: 16, 0 with --quick)")
    rp.add_argument("--chunk-size", type=count("--chunk-size"), default=None, metavar="N",
                    help="designs per compiled sweep call; each finished chunk is stored, so smaller chunks resume "
                         "more finely but run slower per design (default: 25, the whole 5x5 grid; 9 with "
                         "--quick)")
    rp.add_argument("--seed", type=count("--seed", 0), default=None, help="PRNG seed of ASA and NSGA-II (default: 0)")
    add_params_options(rp)
    add_compile_cache(rp)
    add_cpu_devices(rp, "the quick preview's sweeps ran 1.3-1.6x faster on 2 devices of a 2-core machine")
    rp.add_argument("--quiet", action="store_true", help="no progress bars or stage lines")


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray reproduce``; returns the exit code."""
    use_cpu_devices(args)  # before the study's imports: evosax starts JAX's backend
    from ..study import Study, StudySettings

    with user_input():
        params, _ = parse_set(args.overrides, base_params(args))
        validate_params(params)
        base = StudySettings.quick_preview() if args.quick else StudySettings()
        changes: dict[str, Any] = {}
        if args.grid is not None:
            changes["grid"] = tuple(args.grid)
        if args.t_end is not None:
            changes["t_end"] = float(args.t_end)
        if args.fresh is not None:
            changes["n_fresh"] = int(args.fresh)
        if args.chunk_size is not None:
            changes["chunk_size"] = int(args.chunk_size)
        if args.seed is not None:
            changes["optimization"] = dataclasses.replace(base.optimization, seed=int(args.seed))
        settings = dataclasses.replace(base, **changes) if changes else base
        check_writable(args.out, "--out", folder=True)
    from tqdm.auto import tqdm

    log = None if args.quiet else (lambda line: tqdm.write(f"jaxarray reproduce: {line}", file=sys.stderr))
    start = time.perf_counter()
    try:  # a ReproduceMismatchError or SweepMismatchError (OUT holds other settings) reaches main's guard
        study = Study(args.out, settings, params, progress=not args.quiet, log=log)
        report = study.run()
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished stages and sweep chunks are kept in {args.out}; rerun the same command to "
              "continue", file=sys.stderr)
        return 130
    print(f"jaxarray reproduce: report written to {report} ({time.perf_counter() - start:.0f} s)")
    for item in study.findings():
        print(f"  finding {item['finding']}: {'holds' if item['holds'] else 'does not hold'}")
    return 0
