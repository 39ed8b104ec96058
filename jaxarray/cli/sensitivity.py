"""``jaxarray sensitivity``: derivatives of the smooth indices through one simulation."""

from __future__ import annotations

import argparse
import json
import math

from ..params import Design, validate_design
from ._options import (
    add_compile_cache,
    add_model_options,
    base_params,
    model_config,
    name_list,
    number,
    parse_set,
    preload,
    user_input,
)

_DEFAULT_DESIGN = Design()


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``sensitivity`` command to ``sub``."""
    sen = sub.add_parser(
        "sensitivity", help="derivatives of the smooth indices with respect to the design and any parameter",
        description="Differentiate the smooth evaluation indices (latch time from the interpolated crossing, "
                    "p-norm soft maxima of contact force and lock torque, smooth impulse window; "
                    "jaxarray.indices.smooth_indices) through one simulation, by forward- or reverse-mode "
                    "autodiff (the scan checkpointed). Where the gradients can be trusted: docs/sensitivity.md "
                    "(the latch time everywhere but with rigid panels and clearance joints; with ideal joints "
                    "the other indices are exact local derivatives, rough beyond design changes of ~1e-6; with "
                    "clearance joints the impacts after latching make them meaningless at realistic widths).",
        epilog="Exit codes: 0 ok, 2 invalid input. Example: jaxarray sensitivity --system rigid --joints ideal "
               "--t-end 4.5 --wrt stiffness,residual_preload,friction,latch_stiffness --json",
    )
    sen.add_argument("--stiffness", type=number("stiffness"), default=float(_DEFAULT_DESIGN.stiffness),
                     metavar="K", help="stiffness K of torsion spring 1 [N m/rad] (default: %(default)s)")
    sen.add_argument("--residual-preload", type=preload, default=float(_DEFAULT_DESIGN.residual_preload),
                     metavar="THETA_R", help="residual preload theta_r [rad] or a multiple of pi (default: 1pi)")
    add_model_options(sen)
    sen.add_argument("--wrt", type=name_list, default=("stiffness", "residual_preload"), metavar="A,B,...",
                     help="differentiate with respect to these: stiffness, residual_preload and any scalar field "
                          "of `jaxarray params` (default: stiffness,residual_preload)")
    sen.add_argument("--mode", choices=("auto", "forward", "reverse"), default="auto",
                     help="autodiff mode; reverse needs a fixed Newton count, --newton-iterations N (default: auto: "
                          "forward, or reverse for more than 5 parameters with a fixed count)")
    sen.add_argument("--json", action="store_true",
                     help="print one JSON object: index name -> {parameter name -> derivative} (null: undefined)")
    add_compile_cache(sen)


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray sensitivity``; returns the exit code."""
    from ..indices import INDEX_UNITS
    from ..sensitivity import sensitivity_report

    with user_input():
        params, _ = parse_set(args.overrides, base_params(args))
        config = model_config(args)
        design = Design(stiffness=args.stiffness, residual_preload=args.residual_preload)
        validate_design(design)
        report = sensitivity_report(params, design, config, wrt=tuple(args.wrt), mode=args.mode)
    if args.json:
        print(json.dumps(report["gradient"], allow_nan=False))
        return 0
    print(f"jaxarray sensitivity: K = {args.stiffness:g} N m/rad, theta_r = {args.residual_preload / math.pi:.4g}pi, "
          f"{config.system} panels, {config.joints} joints, t_end = {config.t_end:g} s ({report['mode']} mode)")
    for name, grads in report["gradient"].items():
        value = report["values"][name]
        print(f"  {name} = {'n/a' if value is None else f'{value:.6g}'} {INDEX_UNITS[name]}")
        for p, g in grads.items():
            print(f"    d/d{p:<18} {'n/a' if g is None else f'{g:+.6g}'} {report['units'][name][p]}")
    return 0
