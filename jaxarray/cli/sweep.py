"""``jaxarray sweep``: a grid of spring designs, vmapped, sharded over the devices and resumable."""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from ..design import PRELOAD_RANGE, STIFFNESS_RANGE
from ._options import (
    PARAM_UNITS,
    add_allow_large,
    add_compile_cache,
    add_cpu_devices,
    add_model_options,
    base_params,
    check_work,
    check_writable,
    count,
    grid_shape,
    host_port,
    model_config,
    parse_set,
    parse_value,
    use_cpu_devices,
    user_input,
    value_range,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` command to ``sub``."""
    sw = sub.add_parser(
        "sweep", help="simulate a grid of spring designs (vmapped, sharded, resumable)",
        description="Simulate every design of a uniform grid over spring stiffness K and residual preload "
                    "theta_r (seed: 5x5 over K in [0.1, 0.5] N m/rad, theta_r in [0.5, 2.5]pi), optionally "
                    "crossed with values of one more parameter (--vary). Designs run in vmapped chunks "
                    "sharded over every JAX device; each finished chunk is saved to OUT/chunks at once, so "
                    "an interrupted sweep (Ctrl-C) continues with --resume. At the end OUT holds "
                    "results.npz (designs, indices, status, parameters, config, version) and indices.csv. "
                    "Several CPU devices: XLA_FLAGS=--xla_force_host_platform_device_count=N. Several "
                    "processes or machines (jax.distributed): start one copy per process with --coordinator, "
                    "--num-processes and --process-id, or --distributed under SLURM (see "
                    "experiments/slurm_sweep.sh); process 0 writes OUT and prints the summary.",
        epilog="Exit codes: 0 done (designs that failed are listed, not fatal), 2 invalid input, "
               "130 interrupted (finished chunks kept). Example: jaxarray sweep --system rigid --grid 5x5 "
               "--out sweeps/rigid; then jaxarray plot sweeps/rigid",
    )
    sw.add_argument("--grid", type=grid_shape, default=(5, 5), metavar="NKxNT",
                    help="grid size: N_K stiffness values x N_THETA preload values (default: 5x5)")
    sw.add_argument("--stiffness-range", type=value_range("stiffness"), nargs=2, default=STIFFNESS_RANGE,
                    metavar=("LO", "HI"), help="stiffness K range [N m/rad], > 0 (default: 0.1 0.5)")
    sw.add_argument("--preload-range", type=value_range("residual_preload", angle=True), nargs=2,
                    default=PRELOAD_RANGE, metavar=("LO", "HI"),
                    help="residual preload theta_r range [rad], >= 0, radians or multiples of pi "
                         "(default: 0.5pi 2.5pi)")
    sw.add_argument("--vary", metavar="NAME=V1,V2,...",
                    help="also cross every design with these values of one parameter (a field of "
                         "`jaxarray params`, SI unit), e.g. --vary friction=0,0.1,0.2 (no surface plots then)")
    add_model_options(sw)
    sw.add_argument("--out", required=True, metavar="DIR", help="output folder (created; must not hold "
                    "another sweep unless --resume is given)")
    sw.add_argument("--resume", action="store_true",
                    help="continue the sweep stored in DIR: finished chunks are loaded, not recomputed "
                         "(the options must be the same as the first time)")
    sw.add_argument("--chunk-size", type=int, default=None, metavar="N",
                    help="designs per compiled call (rounded up to a multiple of the device count; "
                         "default 25 per device); bounds memory, sets the checkpoint granularity")
    series = sw.add_mutually_exclusive_group()
    series.add_argument("--series", dest="series", action="store_const", const=True, default=None,
                        help="keep every design's time series (for the series figures; ~0.5 MB per design "
                             "for 8 s); default: kept when there are at most 100 designs")
    series.add_argument("--no-series", dest="series", action="store_const", const=False,
                        help="keep only the indices")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    add_cpu_devices(sw, "the flexible 5x5 sweep takes ~79 s on 2 devices of a 2-core machine against ~135 s on one")
    add_allow_large(sw)
    dist = sw.add_argument_group(
        "several processes (jax.distributed)",
        "Run one copy of the same command per process, each on its own devices (its local CPU devices, "
        "XLA_FLAGS per process; one GPU per process under SLURM); the chunks are split over every process's "
        "devices. Only process 0 reads and writes OUT, shows the progress and prints the summary; the others "
        "print nothing on success. An error on any process stops them all (same message, same exit code).")
    dist.add_argument("--coordinator", type=host_port("--coordinator"), metavar="HOST:PORT",
                      help="address of process 0 and a free port there, the same for every process "
                           "(with --num-processes and --process-id)")
    dist.add_argument("--num-processes", type=count("--num-processes"), metavar="N",
                      help="number of processes, >= 1")
    dist.add_argument("--process-id", type=count("--process-id", minimum=0), metavar="I",
                      help="this process's id, 0 .. N-1 (0 writes OUT)")
    dist.add_argument("--distributed", action="store_true",
                      help="take what is not given from the cluster environment jax.distributed detects "
                           "(SLURM, Open MPI, ...), e.g. `srun jaxarray sweep --distributed ...`; never implied, so "
                           "an ordinary run inside an allocation stays one process")
    add_compile_cache(sw)


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray sweep``; returns the exit code."""
    from ..design import design_grid
    from ..sweeps import describe_progress, expand, sweep

    with user_input():
        config = model_config(args)
        params, overrides = parse_set(args.overrides, base_params(args))
        designs = design_grid(tuple(args.stiffness_range), tuple(args.preload_range), args.grid)
        shape = tuple(args.grid)
        vary = None
        if args.vary:
            name, sep, raw = args.vary.partition("=")
            name = name.strip().replace("-", "_")
            if not sep:
                raise ValueError(f"--vary {args.vary!r} must have the form NAME=V1,V2,...")
            if name in ("stiffness", "residual_preload"):
                raise ValueError(f"--vary {name}: use --grid and the range options for the design variables")
            if name not in PARAM_UNITS:
                raise ValueError(f"--vary {name} = {raw!r}: unknown parameter (see `jaxarray params`)")
            if isinstance(getattr(params, name), tuple):
                raise ValueError(f"--vary {name}: vector parameters cannot be varied from the command line")
            values = [parse_value(v, name) for v in raw.split(",") if v.strip()]  # pi only for angle fields
            if not values:
                raise ValueError(f"--vary {name} = {raw!r}: no values given")
            designs, params = expand(designs, params, name, values)
            vary, shape = (name, values), None
        keep_series = args.series if args.series is not None else designs.stiffness.shape[0] <= 100
        check_work(config, int(designs.stiffness.shape[0]), keep_series, args.allow_large)
        multi = _check_processes(args)
        if not multi:
            check_writable(args.out, "--out", folder=True)
    from ..multihost import initialize, is_process_zero, on_process_zero

    use_cpu_devices(args, default=not multi)  # several processes keep one device each unless told
    if multi:  # before any JAX computation: nothing above starts a backend
        initialize(args.coordinator, args.num_processes, args.process_id, detect=args.distributed)
        on_process_zero(lambda: check_writable(args.out, "--out", folder=True))  # only process 0 writes
    first = is_process_zero()
    start = time.perf_counter()
    try:  # sweep() validates every value (and the chunk size) before it compiles or writes anything
        result = sweep(params, designs, config, out=args.out, resume=args.resume, chunk_size=args.chunk_size,
                       series=keep_series, progress=not args.quiet, grid_shape=shape)
    except OSError as e:
        raise OSError(f"cannot write {e.filename or args.out}: {e.strerror or e}") from e
    except KeyboardInterrupt:
        if not first:
            return 130
        try:
            p = describe_progress(args.out)
            kept = f"{p['done']} of {p['total']} chunks are saved in {args.out}"
        except OSError:
            kept = "nothing was saved"
        print(f"\ninterrupted: {kept}; rerun the same command with --resume to finish", file=sys.stderr)
        return 130
    wall = time.perf_counter() - start
    if first:
        _print_summary(result, args, vary, wall)
    return 0


def _check_processes(args: argparse.Namespace) -> bool:
    """Whether this is one of several processes; refuses an incomplete or inconsistent set of the options."""
    given = {"--coordinator": args.coordinator, "--num-processes": args.num_processes,
             "--process-id": args.process_id}
    missing = [name for name, v in given.items() if v is None]
    if not args.distributed and 0 < len(missing) < 3:
        raise ValueError(f"{', '.join(missing)} missing: give --coordinator, --num-processes and --process-id "
                         "together, or add --distributed to take the rest from the cluster (SLURM, ...)")
    if args.num_processes is not None and args.process_id is not None and args.process_id >= args.num_processes:
        raise ValueError(f"--process-id = {args.process_id} must be in 0 .. {args.num_processes - 1} "
                         f"(--num-processes = {args.num_processes})")
    return args.distributed or not missing


def _devices(result) -> str:
    nd, npr = result.meta.get("n_devices", 1), result.meta.get("n_processes", 1)
    return f"{nd} device{'s' if nd != 1 else ''}" + (f" in {npr} processes" if npr > 1 else "")


def _print_summary(result, args: argparse.Namespace, vary, wall: float) -> None:
    from ..indices import ENERGY_RISE_TOLERANCE, ENERGY_ROSE, INDEX_NAMES, INDEX_UNITS

    n = len(result)
    failed = int(result.failed.sum())
    print(f"jaxarray sweep: {result.config.system} panels, {result.config.joints} joints, {n} designs "
          f"({'x'.join(map(str, args.grid))} grid" + (f" x {len(vary[1])} values of {vary[0]}" if vary else "")
          + f"), t_end = {result.config.t_end:g} s, {_devices(result)}; wall time {wall:.1f} s (incl. any compile)")
    for name in INDEX_NAMES:
        v = result.indices[name]
        ok = np.isfinite(v)
        rng = f"{np.min(v[ok]):.4g} .. {np.max(v[ok]):.4g} {INDEX_UNITS[name]}" if ok.any() else "none"
        print(f"  {name:<20} {rng}  ({int(ok.sum())} of {n} designs)")
    print(f"  failed (diverged): {failed}" + (" — " + ", ".join(
        f"design {i} (K = {result.designs['stiffness'][i]:g}, θ_r = "
        f"{result.designs['residual_preload'][i] / math.pi:.3g}π) at t = {result.failure_time[i]:.4g} s"
        for i in np.flatnonzero(result.failed)[:10]) if failed else ""))
    rose = np.flatnonzero((result.status & ENERGY_ROSE) != 0)
    if rose.size:
        print(f"  warning: the energy rose by more than {ENERGY_RISE_TOLERANCE:.0%} in {rose.size} design(s) "
              f"(status bit {ENERGY_ROSE}; numerical: rerun them with a smaller --dt): "
              + ", ".join(str(i) for i in rose[:10]) + (" ..." if rose.size > 10 else ""))
    print(f"saved {args.out}/results.npz and {args.out}/indices.csv")
