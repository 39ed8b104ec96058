"""``jaxarray plot``: the response surfaces, time series and system comparisons of sweep folders."""

from __future__ import annotations

import argparse
import sys

from ..params import InvalidParameterError


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``plot`` command to ``sub``."""
    pl = sub.add_parser(
        "plot", help="draw a sweep's response surfaces and time series",
        description="Draw the figures of one or more sweep folders: response surfaces of latch time, "
                    "stabilization time, peak contact force, impulse sum and peak lock torque over "
                    "(K, theta_r) (seed Figs 10, 14, 16 analogs) and, where the sweep kept time series, "
                    "contact force, lock torque and cable-loop torque for the grid's preloads at K = 0.1 "
                    "and 0.2 (Figs 12, 13, 15 analogs). Two or more folders over the same grid also get "
                    "comparison figures (one line per K, one style per system).",
    )
    pl.add_argument("dirs", nargs="+", metavar="DIR", help="sweep folder(s) written by `jaxarray sweep`")
    pl.add_argument("--out", metavar="FIGDIR", default=None,
                    help="folder for the figures (default: DIR/figures for each sweep; comparison "
                         "figures go to the first DIR's figures folder)")
    pl.add_argument("--format", default="png", metavar="EXT",
                    help="figure format: png, pdf, svg, ... (default: %(default)s)")
    pl.add_argument("--stiffness", type=float, nargs="+", default=[0.1, 0.2], metavar="K",
                    help="stiffness values for the series figures (nearest grid values; default: 0.1 0.2)")


def run(args: argparse.Namespace) -> int:
    """Run ``jaxarray plot``; returns the exit code."""
    from pathlib import Path

    from ..plots import plot_response_surfaces, plot_series_by_preload, plot_system_comparison, supported_formats
    from ..results import load_sweep

    fmt = args.format.lower().lstrip(".")
    if fmt not in supported_formats():
        raise InvalidParameterError(f"--format {args.format!r}: unknown figure format (use one of "
                                    f"{', '.join(sorted(supported_formats()))})")
    results = {}
    for d in args.dirs:
        try:
            results[d] = load_sweep(d)
        except (OSError, ValueError, KeyError) as e:
            raise InvalidParameterError(f"{d} is not a finished sweep folder ({e}); run `jaxarray sweep --out {d}` "
                                        "(with --resume if it was interrupted)") from e
    written = []
    for d, r in results.items():
        fig_dir = Path(args.out) if args.out else Path(d) / "figures"
        if r.grid_shape is not None:
            written += plot_response_surfaces(r, fig_dir, formats=(fmt,))
        else:
            print(f"note: {d} is not a (K, theta_r) grid; no response surfaces", file=sys.stderr)
        if r.series is not None:
            written += plot_series_by_preload(r, fig_dir, stiffness=tuple(args.stiffness), formats=(fmt,))
    if len(results) > 1:
        fig_dir = Path(args.out) if args.out else Path(args.dirs[0]) / "figures"
        labels = {}
        for d, r in results.items():
            label = f"{r.config.system}/{r.config.joints}"
            labels[label if label not in labels else d] = r
        shapes = {r.grid_shape for r in results.values()}
        if len(shapes) == 1 and None not in shapes:
            written += plot_system_comparison(labels, fig_dir, formats=(fmt,))
        else:
            print("note: the sweeps are not over the same grid; no comparison figures", file=sys.stderr)
    for path in written:
        print(path)
    return 0
