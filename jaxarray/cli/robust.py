"""``jaxarray robust``: the robust spring design under parameter uncertainty."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from ..config import Config
from ..design import LATCH_RANGE
from ._options import (
    add_allow_large,
    add_compile_cache,
    add_cpu_devices,
    check_work,
    check_writable,
    count,
    number,
    use_cpu_devices,
    user_input,
    value_range,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``robust`` command to ``sub``."""
    rb = sub.add_parser(
        "robust", help="robust spring design under parameter uncertainty (QMC samples + RBF + NSGA-II)",
        description="Simulate a grid of spring designs crossed with quasi-Monte Carlo samples of the uncertain "
                    "parameters of a TOML spec (distributions over any Params field, or 'clearance'), fit RBF "
                    "surrogates of each index's mean + kappa std (or quantile) and of P(latch time in range), "
                    "run NSGA-II with P >= p-min, and compare the robust optimum with the nominal one by "
                    "re-simulating both with fresh samples; also the statistics' convergence and a first-order "
                    "Sobol ranking of the uncertain parameters. Spec format: experiments/uncertainty_example.toml "
                    "and jaxarray/uncertainty/spec.py. OUT receives comparison.md/.csv, convergence.*, "
                    "sensitivity.*, grid_statistics.csv, summary.json and figures/; the runs go to OUT/sweeps "
                    "and are resumed when the same command is rerun.",
        epilog="Exit codes: 0 ok, 2 invalid input (bad spec: the message names the table and key), 130 "
               "interrupted. Example: jaxarray robust --system rigid --uncertainty "
               "experiments/uncertainty_example.toml --grid 4 4 --out robust/rigid",
    )
    rb.add_argument("--system", choices=("flexible", "rigid"), default="flexible",
                    help="panel model (default: %(default)s)")
    rb.add_argument("--joints", choices=("clearance", "ideal"), default="clearance",
                    help="joint model (default: %(default)s)")
    rb.add_argument("--uncertainty", required=True, metavar="SPEC.toml", help="the uncertainty spec (TOML)")
    rb.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    rb.add_argument("--grid", type=count("grid", 2), nargs=2, default=(5, 5), metavar=("N_K", "N_THETA"),
                    help="training designs over the seed box (default: 5 5)")
    rb.add_argument("--n-samples", type=count("n-samples", 2), default=None, metavar="N",
                    help="uncertainty samples per design (default: the spec's [sampling] n_samples)")
    rb.add_argument("--n-fresh", type=count("n-fresh", 2), default=32, metavar="N",
                    help="fresh samples to re-evaluate both optima (default: %(default)s)")
    rb.add_argument("--t-end", type=number("t_end"), default=None, metavar="SECONDS",
                    help="simulated time [s] (default: the Config default)")
    rb.add_argument("--measure", choices=("mean_std", "quantile"), default="mean_std",
                    help="robust objective: mean + kappa std, or the quantile (default: %(default)s)")
    rb.add_argument("--kappa", type=number("kappa", positive=False), default=1.0,
                    help="std multiplier of mean_std (default: %(default)s)")
    rb.add_argument("--p-min", type=number("p-min"), default=0.9,
                    help="least probability that the latch time is in range (default: %(default)s)")
    rb.add_argument("--chance", choices=("normal", "empirical"), default="normal",
                    help="model of P(latch time in range) between designs (default: %(default)s)")
    rb.add_argument("--latch-range", type=value_range("latch time"), nargs=2, default=LATCH_RANGE,
                    metavar=("LO", "HI"), help="expected latch time [s] (default: 1.5 3.5)")
    rb.add_argument("--chunk-size", type=count("chunk-size"), default=None, metavar="N",
                    help="designs per compiled call (default 25 per device)")
    rb.add_argument("--quiet", action="store_true", help="no progress bar or stage messages")
    add_allow_large(rb)
    add_compile_cache(rb)
    add_cpu_devices(rb, "its grid-times-samples sweeps are sharded as jaxarray sweep's are")


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray robust``; returns the exit code."""
    use_cpu_devices(args)  # before the imports below, which start JAX's backend
    from ..uncertainty import RobustSettings, load_spec, run_robust

    with user_input():
        spec = load_spec(args.uncertainty)
        if args.n_samples:
            spec = dataclasses.replace(spec, n_samples=args.n_samples)
        settings = RobustSettings(grid_shape=tuple(args.grid), n_fresh=args.n_fresh, measure=args.measure,
                                  kappa=args.kappa, p_min=args.p_min, chance=args.chance,
                                  latch_range=tuple(args.latch_range),
                                  convergence_sizes=tuple(n for n in (4, 8, 16, 32, 64, 128) if n <= args.n_fresh))
        config = Config(system=args.system, joints=args.joints,
                        **({} if args.t_end is None else {"t_end": float(args.t_end)}))
        n_grid = settings.grid_shape[0] * settings.grid_shape[1]
        check_work(config, n_grid * (spec.n_samples + 1) + 2 * (args.n_fresh + 1), False, args.allow_large)
        check_writable(args.out, "--out", folder=True)
    try:
        with user_input():
            run_robust(spec, args.system, args.out, settings=settings, joints=args.joints, t_end=args.t_end,
                       chunk_size=args.chunk_size, progress=not args.quiet,
                       log=None if args.quiet else (lambda line: print(f"jaxarray robust: {line}", file=sys.stderr)))
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are kept in {args.out}/sweeps; rerun the same command to resume",
              file=sys.stderr)
        return 130
    print(f"wrote {args.out}/comparison.md, convergence, sensitivity, summary.json and figures/")
    return 0
