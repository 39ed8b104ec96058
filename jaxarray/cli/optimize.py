"""``jaxarray optimize``: the hierarchical optimization of the spring design on a finished sweep."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable

from ..params import InvalidParameterError
from ._options import add_compile_cache, check_writable, count, name_list, number, user_input, value_range


def _numbers(name: str) -> Callable[[str], tuple[float, ...]]:
    def convert(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be comma-separated numbers") from None
        if not values or not all(math.isfinite(v) and v >= 0 for v in values):
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be finite numbers >= 0")
        return values

    return convert


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``optimize`` command to ``sub``."""
    from ..optimize import HierarchicalSettings

    d = HierarchicalSettings()
    op = sub.add_parser(
        "optimize", help="hierarchical optimization of the spring design from a sweep (RBF + ASA + NSGA-II)",
        description="Fit an RBF surrogate per index to a finished sweep, reject gross-error designs, find the "
                    "feasible region of latch time with adaptive simulated annealing (layer 1), minimize the "
                    "objectives inside it with NSGA-II (layer 2), pick a design by weights (also with the "
                    "stabilization-time weight raised: the redesign), then re-simulate the chosen and Pareto "
                    "designs with the full model and refine the surrogates until they agree (seed section "
                    "4.4). OUT receives tables.md, optimum.csv, redesign.csv, pareto_front.csv, "
                    "verification.csv, feasible_samples.csv, optimization.json and the figures; the "
                    "verification runs go to OUT/verify and are resumed when the same command is rerun.",
        epilog="Exit codes: 0 ok, 2 invalid input, 130 interrupted (rerun to resume the verification runs). "
               "Example: jaxarray optimize --system flexible --sweep sweeps/flexible --out opt/flexible; then "
               "jaxarray optimize --system rigid --sweep sweeps/rigid --out opt/rigid --compare-with opt/flexible",
    )
    op.add_argument("--sweep", required=True, metavar="DIR", help="a finished sweep folder (`jaxarray sweep`) over "
                    "(K, theta_r); its model (params, config, horizon) is used for the verification runs")
    op.add_argument("--system", choices=("flexible", "rigid"), default=None,
                    help="the panel model; must match the sweep's (default: the sweep's)")
    op.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    op.add_argument("--latch-range", type=value_range("latch time"), nargs=2, default=d.latch_range,
                    metavar=("LO", "HI"), help="expected latch time [s] defining the feasible region "
                    "(default: %(default)s; see README for why)")
    op.add_argument("--objectives", type=name_list, default=d.objectives, metavar="A,B,C",
                    help="layer-2 indices, all minimized (default: " + ",".join(d.objectives) + ")")
    op.add_argument("--weights", type=_numbers("weights"), default=d.weights, metavar="W1,W2,W3",
                    help="weights of the objectives in the weighted choice, each objective min-max normalized "
                         "over the front (default: equal)")
    op.add_argument("--ts-weight-factors", type=_numbers("ts-weight-factors"), default=d.ts_weight_factors,
                    metavar="F1,F2,...", help="multipliers of the stabilization-time weight for the redesign "
                    "table (default: 1,2,4,8)")
    op.add_argument("--population", type=count("population", 2), default=d.population_size, metavar="N",
                    help="NSGA-II population size, even (default: %(default)s)")
    op.add_argument("--generations", type=count("generations", 0), default=d.generations, metavar="G",
                    help="NSGA-II generations (default: %(default)s)")
    op.add_argument("--asa-chains", type=count("asa-chains"), default=d.asa_chains, metavar="C",
                    help="layer-1 ASA chains (default: %(default)s)")
    op.add_argument("--asa-evaluations", type=count("asa-evaluations", 2), default=d.asa_evaluations,
                    metavar="E", help="surrogate evaluations per ASA chain (default: %(default)s)")
    op.add_argument("--verify", type=count("verify", 0), default=d.n_verify, metavar="N",
                    help="Pareto designs re-simulated besides the chosen ones (default: %(default)s)")
    op.add_argument("--verify-members", type=count("verify-members"), default=d.verify_members, metavar="M",
                    help="runs per verified design, K scaled by 1 + (0, -2e-6, -1e-6, 1e-6, 2e-6) for the first M, "
                         "judged and refined on each index's median: for the rigid system's chaotic impact peaks "
                         "(1-5; default: %(default)s, the design alone)")
    op.add_argument("--no-verify", action="store_true", help="skip the full-model verification (one round)")
    op.add_argument("--tolerance", type=number("tolerance"), default=d.tolerance, metavar="TOL",
                    help="largest accepted surrogate error at the verified designs (default: %(default)s)")
    op.add_argument("--max-rounds", type=count("max-rounds"), default=d.max_rounds, metavar="R",
                    help="refinement rounds at most (default: %(default)s)")
    op.add_argument("--seed", type=count("seed", 0), default=d.seed, help="PRNG seed (default: %(default)s)")
    op.add_argument("--compare-with", metavar="DIR", default=None,
                    help="another system's `jaxarray optimize` folder: the redesign table and figure show the "
                         "distance to its optimum (seed Table 4)")
    op.add_argument("--format", default="png", metavar="EXT", help="figure format (default: %(default)s)")
    op.add_argument("--quiet", action="store_true", help="no progress bar or stage messages")
    add_compile_cache(op)


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray optimize``; returns the exit code."""
    from pathlib import Path

    from ..optimize import HierarchicalSettings, optimize_design
    from ..optimize.report import save_optimization
    from ..plots import plot_optimization, supported_formats
    from ..results import load_sweep
    from ..sweeps import SweepMismatchError

    fmt = args.format.lower().lstrip(".")
    with user_input():
        if fmt not in supported_formats():
            raise ValueError(f"--format {args.format!r}: unknown figure format")
        settings = HierarchicalSettings(
            latch_range=tuple(args.latch_range), objectives=tuple(args.objectives), weights=tuple(args.weights),
            ts_weight_factors=tuple(args.ts_weight_factors), asa_chains=args.asa_chains,
            asa_evaluations=args.asa_evaluations, population_size=args.population, generations=args.generations,
            n_verify=args.verify, tolerance=args.tolerance, max_rounds=1 if args.no_verify else args.max_rounds,
            seed=args.seed, verify_members=args.verify_members)
        check_writable(args.out, "--out", folder=True)
    try:
        result = load_sweep(args.sweep)
    except (OSError, ValueError, KeyError) as e:
        raise InvalidParameterError(f"--sweep {args.sweep} is not a finished sweep folder ({e})") from e
    if args.system is not None and args.system != result.config.system:
        raise InvalidParameterError(f"--system {args.system}, but the sweep in {args.sweep} is of the "
                                    f"{result.config.system} system")
    reference = None
    if args.compare_with:
        try:
            reference = json.loads((Path(args.compare_with) / "optimization.json").read_text())
        except (OSError, ValueError) as e:
            raise InvalidParameterError(f"--compare-with {args.compare_with}: no readable optimization.json "
                                        f"({e})") from e
    out = Path(args.out)
    log = None if args.quiet else (lambda line: print(f"jaxarray optimize: {line}", file=sys.stderr))
    start = time.perf_counter()
    try:
        with user_input():
            opt = optimize_design(result, settings, simulate=not args.no_verify, verify_dir=out / "verify",
                                  progress=not args.quiet, log=log)
    except SweepMismatchError as e:
        raise SweepMismatchError(f"{out / 'verify'} holds verification runs of other settings ({e}); use another "
                                 "--out") from e
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished verification runs are kept in {out / 'verify'}; rerun the same command "
              "to resume", file=sys.stderr)
        return 130
    files = save_optimization(out, opt, reference)
    ref = None if reference is None else (f"{reference['system']} optimum", reference["optimum"]["x"])
    figures = plot_optimization(opt, out, reference=ref, formats=(fmt,))
    _print_optimum(opt, time.perf_counter() - start)
    for path in list(files.values()) + figures:
        print(path)
    return 0


def _print_optimum(opt, wall: float) -> None:
    from ..indices import INDEX_NAMES, INDEX_UNITS
    from ..optimize.report import simulated_at

    c = opt.choice
    v = opt.final.verification
    print(f"jaxarray optimize: {opt.system} panels, {opt.joints} joints; {len(opt.rounds)} round(s), "
          f"{len(opt.final.front.x)} Pareto design(s); wall time {wall:.1f} s")
    print(f"  optimum K = {c.x[0]:.4g} N m/rad, theta_r = {c.x[1]:.4g}pi")
    sim = simulated_at(opt.final, c.x)
    for k in INDEX_NAMES:
        line = f"  {k:<20} surrogate {c.predicted[k]:.5g} {INDEX_UNITS[k]}"
        if sim is not None:
            line += f", simulation {sim[k]:.5g} {INDEX_UNITS[k]}"
        print(line)
    if v is not None:
        print(f"  verification: largest scaled error {v.max_error:.1%} (tolerance {opt.settings.tolerance:.0%}); "
              f"{'converged' if opt.converged else 'NOT converged'}")
