"""``jaxarray params``: the default physical parameters with their SI units."""

from __future__ import annotations

import argparse
import json

from .._version import __version__
from ..params import validate_params
from ..params_file import params_toml
from ..results import jsonable
from ._options import PARAM_UNITS, add_params_options, base_params, parse_set, user_input


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``params`` command to ``sub``."""
    prm = sub.add_parser(
        "params", help="list the default physical parameters",
        description="List every default parameter (MODEL.md §2) with its value and SI unit.",
    )
    prm.add_argument("--json", action="store_true", help="print one JSON object: name -> value")
    prm.add_argument("--toml", action="store_true",
                     help="print the values as a parameter file (TOML) for --params")
    add_params_options(prm)


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray params``; returns the exit code."""
    with user_input():
        params, _ = parse_set(args.overrides, base_params(args))
        validate_params(params)
    values = params.as_dict()
    if args.toml:
        print(params_toml(params, f"jaxarray {__version__} parameters (SI units); use with --params FILE"), end="")
        return 0
    if args.json:
        print(json.dumps(jsonable(values), allow_nan=False))
        return 0
    width = max(len(n) for n in values)
    print(f"{'name':<{width}}  {'value':<22}  {'unit':<10}  description")
    for name, value in values.items():
        unit, desc = PARAM_UNITS.get(name, ("?", ""))
        text = ", ".join(f"{v:.6g}" for v in value) if isinstance(value, list) else f"{value:.6g}"
        print(f"{name:<{width}}  {text:<22}  {unit:<10}  {desc}")
    return 0
