"""``jaxarray simulate``: one deployment and its evaluation indices.

(Not named ``simulate.py``: ``jaxarray.cli.simulate`` is the simulator the command calls.)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from typing import Any

from .._version import __version__
from ..indices import compute_indices
from ..params import Design, validate_design, validate_params
from ..results import jsonable, run_meta, save_run
from ._options import (
    add_allow_large,
    add_compile_cache,
    add_model_options,
    base_params,
    check_work,
    check_writable,
    model_config,
    number,
    parse_set,
    preload,
    user_input,
)

_DEFAULT_DESIGN = Design()


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command to ``sub``."""
    sim = sub.add_parser(
        "simulate", help="run one deployment and print its evaluation indices",
        description="Run one deployment and print its evaluation indices: latch time [s], "
                    "stabilization time [s], peak contact force [N], impulse sum [N s], peak lock "
                    "torque [N m]. The first run of a configuration compiles (tens of seconds); "
                    "progress goes to stderr.",
        epilog="Exit codes: 0 ok, 2 invalid input (nothing is compiled), 3 the run failed. "
               "Example: jaxarray simulate --system rigid --stiffness 0.3 --residual-preload 1.5pi "
               "--t-end 6 --json",
    )
    sim.add_argument("--stiffness", type=number("stiffness"), default=float(_DEFAULT_DESIGN.stiffness),
                     metavar="K",
                     help="stiffness K of torsion spring 1 [N m/rad], > 0; spring 2 has K/2 "
                          "(seed range 0.1-0.5; default: %(default)s)")
    sim.add_argument("--residual-preload", type=preload, default=float(_DEFAULT_DESIGN.residual_preload),
                     metavar="THETA_R",
                     help="residual preload angle theta_r left after latching [rad], >= 0; radians "
                          "(2.1) or a multiple of pi (1.5pi, pi, 0.5*pi, 1.5π, pi/2); seed range "
                          "0.5pi-2.5pi (default: 1pi)")
    add_model_options(sim)
    sim.add_argument("--json", action="store_true",
                     help="print one JSON object (indices, status, design, config, params) instead "
                          "of the text summary; NaN is written as null")
    sim.add_argument("--save", metavar="RUN.npz",
                     help="also save the time series and metadata to this .npz file")
    sim.add_argument("--plot", metavar="FIG.png",
                     help="also plot the run to this file (format from the extension: png, pdf, svg...)")
    sim.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    add_allow_large(sim)
    add_compile_cache(sim)


def run(args: argparse.Namespace, simulate: Callable[..., Any]) -> int:
    """Run ``jaxarray simulate`` with ``simulate(params, design, config)``; returns the exit code."""
    with user_input():  # everything is validated before the first compile
        config = model_config(args)
        params, overrides = parse_set(args.overrides, base_params(args))
        design = Design(stiffness=args.stiffness, residual_preload=args.residual_preload)
        validate_params(params, n_hinges=config.n_panels)
        validate_design(design)
        check_work(config, 1, True, args.allow_large)
        if args.save:
            check_writable(args.save, "--save")
        if args.plot:
            check_writable(args.plot, "--plot")
            from ..plots import supported_formats

            ext = args.plot.rsplit(".", 1)[-1].lower() if "." in args.plot else ""
            if ext not in supported_formats():
                raise ValueError(f"--plot {args.plot!r}: unknown figure format {ext!r} "
                                 f"(use one of {', '.join(sorted(supported_formats()))})")

    bar = _progress(not args.quiet)
    try:
        bar.set_description_str(f"compiling + simulating {config.system}/{config.joints}, "
                                f"{config.n_steps} steps (a new configuration compiles first)…")
        bar.refresh()
        start = time.perf_counter()
        result = simulate(params, design, config)
        failed = bool(result.failed)  # blocks until the run is done
        wall = time.perf_counter() - start
        bar.update(2)
        bar.set_description_str("computing indices")
        indices = compute_indices(result, params, config).as_dict()
        bar.update(1)
        if failed:
            for key in ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum",
                        "max_lock_torque"):
                indices[key] = None
        try:
            if args.save:
                bar.set_description_str(f"saving {args.save}")
                save_run(args.save, result, indices, params, design, config)
            if args.plot:
                from ..plots import plot_run

                bar.set_description_str(f"plotting {args.plot}")
                title = (f"{config.system} panels, {config.joints} joints, K = {args.stiffness:g} N·m/rad, "
                         f"θ_r = {args.residual_preload / math.pi:.3g}π rad")
                plot_run(result, args.plot, lock_angle=tuple(params.as_dict()["lock_angle"]), title=title)
        except OSError as e:
            raise OSError(f"cannot write {e.filename or ''}: {e.strerror or e}") from e
        bar.update(1)
    finally:
        bar.close()

    failure_time = float(result.failure_time) if failed else None
    hinge_latch = jsonable(result.latch_time)
    meta = run_meta(params, design, config, indices)
    if args.json:
        out = dict(indices)
        out.update(failed=failed, failure_time=failure_time, hinge_latch_times=hinge_latch,
                   design=meta["design"], config=meta["config"], params=meta["params"],
                   params_overrides=jsonable(overrides), version=__version__, wall_time_s=wall,
                   samples=int(result.t.shape[0]), saved=args.save, plot=args.plot)
        print(json.dumps(jsonable(out), allow_nan=False))
    else:
        _print_summary(indices, config, design, overrides, failed, failure_time, hinge_latch, wall, args)
    return 3 if failed else 0


def _progress(enabled: bool):
    from tqdm import tqdm

    return tqdm(total=4, desc="validated", file=sys.stderr, disable=not enabled, leave=False,
                bar_format="jaxarray: {desc} ({n_fmt}/{total_fmt}) [{elapsed}]")


def _fmt(value: float | None, unit: str, spec: str = ".6g") -> str:
    return "—" if value is None else f"{value:{spec}} {unit}".rstrip()


def _print_summary(indices, config, design, overrides, failed, failure_time, hinge_latch, wall, args) -> None:
    k, tr = float(design.stiffness), float(design.residual_preload)
    print(f"jaxarray simulate: {config.system} panels, {config.joints} joints")
    print(f"  design: stiffness K = {k:g} N·m/rad, residual preload θ_r = {tr:.6g} rad "
          f"({tr / math.pi:.4g}π)")
    print(f"  run:    t_end = {config.t_end:g} s, dt = {config.dt:g} s, output interval = "
          f"{config.output_interval:g} s; wall time {wall:.2f} s (incl. any compile)")
    if overrides:
        print("  parameter overrides: " + ", ".join(f"{n} = {v}" for n, v in overrides.items()))
    if failed:
        print(f"FAILED: the simulation diverged at t = {failure_time:.6g} s "
              "(no indices; try a smaller --dt)")
        return
    rows = (
        ("latch time T_l", _fmt(indices["latch_time"], "s")),
        ("stabilization time T_s", _fmt(indices["stabilization_time"], "s")),
        ("max contact force F_max", _fmt(indices["max_contact_force"], "N")),
        ("impulse sum", _fmt(indices["impulse_sum"], "N·s")),
        ("max lock torque", _fmt(indices["max_lock_torque"], "N·m")),
    )
    for label, text in rows:
        print(f"  {label:<25} {text}")
    latch = ", ".join(f"hinge {i + 1}: " + ("not engaged" if v is None else f"{v:.6g} s")
                      for i, v in enumerate(hinge_latch))
    print(f"  {'latch engaged at':<25} {latch}")
    status = indices["status_text"]
    print("status: " + ("ok" if not status else "; ".join(status)) + f" (code {indices['status']})")
    if args.save:
        print(f"saved run to {args.save}")
    if args.plot:
        print(f"saved figure to {args.plot}")
