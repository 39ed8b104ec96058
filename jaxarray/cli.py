"""Command line: ``jaxarray simulate``, ``sensitivity``, ``sweep``, ``plot``, ``optimize``, ``robust``,
``reproduce``, ``params``.

Exit codes: 0 success; 2 bad input (message ``error: ...`` on stderr, nothing compiled);
3 the run failed (diverged); 130 a sweep was interrupted (Ctrl-C; finished chunks are kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import __version__
from .config import Config
from .design import LATCH_RANGE, PRELOAD_RANGE, STIFFNESS_RANGE
from .indices import compute_indices
from .params import Design, InvalidParameterError, Params, validate_design, validate_params
from .params_file import load_params, params_toml
from .results import jsonable, run_meta, save_run
from .simulate import simulate

__all__ = ["main", "parse_angle", "parse_set", "PARAM_UNITS"]

_DEFAULT_CONFIG = Config()
_DEFAULT_DESIGN = Design()

#: Unit and short description of every :class:`~jaxarray.Params` field (from its docstring).
PARAM_UNITS: dict[str, tuple[str, str]] = {
    "hub_side": ("m", "hub square side"),
    "hub_mass": ("kg", "hub mass"),
    "hub_inertia": ("kg m^2", "hub moment of inertia about its centre"),
    "panel_length": ("m", "panel length L"),
    "panel_width": ("m", "panel width b (out of plane)"),
    "panel_thickness": ("m", "panel thickness h"),
    "panel_density": ("kg/m^3", "panel equivalent density rho"),
    "panel_modulus": ("Pa", "panel Young's modulus E"),
    "panel_damping": ("s", "Kelvin-Voigt retardation time eta"),
    "journal_radius": ("m", "journal radius R_J"),
    "bearing_radius": ("m", "bearing radius R_B (clearance R_B - R_J)"),
    "journal_modulus": ("Pa", "journal Young's modulus"),
    "journal_poisson": ("-", "journal Poisson ratio"),
    "bearing_modulus": ("Pa", "bearing Young's modulus"),
    "bearing_poisson": ("-", "bearing Poisson ratio"),
    "restitution": ("-", "restitution coefficient c_e"),
    "friction": ("-", "friction coefficient mu"),
    "friction_v0": ("m/s", "friction velocity tolerance v0"),
    "friction_v1": ("m/s", "friction velocity tolerance v1"),
    "spring_ratio": ("-", "torsion spring stiffness of each hinge / K"),
    "lock_angle": ("rad", "lock (deployment) angle of each hinge"),
    "ccl_stiffness": ("N m/rad", "cable loop stiffness K_c"),
    "ccl_damping": ("N m s/rad", "cable loop damping C_c"),
    "latch_stiffness": ("N m/rad", "latch stiffness K_Lk"),
    "latch_damping": ("N m s/rad", "latch damping C_Lk"),
    "latch_free_play": ("rad", "latch free play g_L"),
    "hook_stiffness_ratio": ("-", "latch hook stiffness / stop stiffness"),
    "hook_damping_ratio": ("-", "latch hook damping / stop damping"),
    "latch_damping_depth": ("rad", "depth over which the latch damping grows, x/(x+d)"),
    "latch_overtravel": ("rad", "overtravel past the lock angle for the pin to engage"),
    "latch_dwell": ("s", "time past that angle for the pin to engage"),
    "ccl_pulley_radius": ("m", "cable-loop pulley radius r_p (ccl=cables)"),
    "ccl_pretension": ("N", "pretension T_0 of each cable, < 0: slack (ccl=cables)"),
    "ccl_width": ("N m", "smoothing width of a cable's slack corner (ccl=cables)"),
    "attitude_kp": ("N m/rad", "hub attitude controller K_p"),
    "attitude_kd": ("N m s/rad", "hub attitude controller K_d"),
    "settle_tolerance": ("rad", "stabilization band"),
    "impulse_window": ("s", "impulse window after latching"),
    "settle_window": ("s", "sliding window of settle_measure=window"),
    "contact_width": ("m", "contact penetration-onset width"),
    "normal_epsilon": ("m", "eccentricity floor in the normal direction"),
    "friction_width": ("m/s", "friction ramp / sign smoothing width"),
    "latch_width": ("rad", "latch stop/hook corner width"),
    "impact_velocity_floor": ("m/s", "floor of the remembered impact speed"),
    "hysteresis_width": ("-", "smoothing width of the non-negative LN damping factor"),
}

_UNSIGNED = r"(?:\d+(?:\.\d*)?|\.\d+)(?:e[+-]?\d+)?"
_PI_FORM = re.compile(
    rf"^(?P<sign>[+-])?\s*(?P<coef>{_UNSIGNED})?\s*\*?\s*pi(?:\s*/\s*(?P<den>{_UNSIGNED}))?$")


class _Exit(Exception):
    def __init__(self, code: int):
        self.code = code


class _Parser(argparse.ArgumentParser):
    """argparse that reports ``error: <message>`` and never calls ``sys.exit`` itself."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise _Exit(2)

    def exit(self, status: int = 0, message: str | None = None):  # type: ignore[override]
        if message:
            print(message, file=sys.stderr, end="")
        raise _Exit(status)


def parse_angle(text: str, name: str = "angle") -> float:
    """An angle [rad] from ``"2.1"`` (radians) or a multiple of pi: ``"1.5pi"``, ``"pi"``,
    ``"0.5*pi"``, ``"1.5π"``, ``"pi/2"``, ``"-0.5 pi"``. Raises ValueError naming ``name``."""
    s = text.strip().lower().replace("π", "pi")
    m = _PI_FORM.match(s)
    if m:
        coef = float(m["coef"]) if m["coef"] else 1.0
        if m["sign"] == "-":
            coef = -coef
        den = float(m["den"]) if m["den"] else 1.0
        if den == 0.0:
            raise ValueError(f"{name} = {text!r}: division by zero")
        return coef * math.pi / den
    try:
        return float(s)
    except ValueError:
        raise ValueError(
            f"{name} = {text!r} is not an angle (give radians, e.g. 2.1, or a multiple of pi, "
            "e.g. 1.5pi, 0.5*pi, 1.5π)"
        ) from None


def _plain_number(text: str, name: str) -> float:
    """A number for a field that is not an angle (multiples of pi are refused there)."""
    try:
        return float(text)
    except ValueError:
        hint = " (multiples of pi are for angle fields only)" if "pi" in text.lower() or "π" in text else ""
        raise ValueError(f"{name} = {text.strip()!r} is not a number{hint}") from None


def _finite(name: str, value: float, positive: bool = True) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value!r} is not finite")
    if positive and value <= 0:
        raise ValueError(f"{name} = {value!r} must be > 0")
    return value


def _number(name: str, positive: bool = True):
    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} is not a number") from None
        try:
            return _finite(name, value, positive)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return convert


def _preload(text: str) -> float:
    try:
        value = parse_angle(text, "residual_preload")
        if not math.isfinite(value):
            raise ValueError(f"residual_preload = {text!r} is not finite")
        return value
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def parse_set(items: Sequence[str], params: Params | None = None) -> tuple[Params, dict[str, Any]]:
    """Apply ``NAME=VALUE`` overrides to ``params`` (default: :class:`Params()`).

    NAME must be a Params field. VALUE is a number (angles may be multiples of pi, e.g. 0.5pi);
    vector fields (``spring_ratio``, ``lock_angle``) take comma-separated values, one per hinge.
    Returns the new params and the overrides. Raises ValueError naming the field and value.
    """
    params = Params() if params is None else params
    names = {f.name for f in dataclasses.fields(Params)}
    changes: dict[str, Any] = {}
    for item in items:
        name, sep, raw = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not name:
            raise ValueError(f"--set {item!r} must have the form NAME=VALUE")
        if name not in names:
            raise ValueError(f"--set {name} = {raw!r}: unknown parameter (see `jaxarray params`)")
        if name in changes:
            raise ValueError(f"--set {name} is given twice (= {changes[name]!r} and = {raw!r}); give it once")
        default = getattr(params, name)
        parts = [p for p in raw.split(",") if p.strip()]
        if not parts:
            raise ValueError(f"{name} = {raw!r}: no value given")
        if PARAM_UNITS.get(name, ("",))[0] == "rad":
            values = [parse_angle(p, name) for p in parts]
        else:
            values = [_plain_number(p, name) for p in parts]
        if isinstance(default, (tuple, list)):
            if len(values) != len(default):
                raise ValueError(f"{name} = {raw!r} needs {len(default)} comma-separated values")
            changes[name] = tuple(values)
        else:
            if len(values) != 1:
                raise ValueError(f"{name} = {raw!r} takes a single value")
            changes[name] = values[0]
    return params.replace(**changes), changes


def _add_model_options(p: argparse.ArgumentParser) -> None:
    """Options of the model and the run shared by ``simulate`` and ``sweep``."""
    c = _DEFAULT_CONFIG
    p.add_argument("--system", choices=("flexible", "rigid"), default=c.system,
                   help="panel model: 'flexible' = ANCF beams (5 elements each), 'rigid' = rigid "
                        "bodies of the same mass and inertia (default: %(default)s)")
    p.add_argument("--joints", choices=("clearance", "ideal"), default=c.joints,
                   help="joint model: 'clearance' = journal-bearing contact, 'ideal' = pinned "
                        "revolute joints (default: %(default)s)")
    p.add_argument("--t-end", type=_number("t_end"), default=c.t_end, metavar="S",
                   help="simulated time [s], > 0 (default: %(default)s)")
    p.add_argument("--dt", type=_number("dt"), default=c.dt, metavar="S",
                   help="fixed integration time step [s], > 0 and <= output interval "
                        "(default: %(default)s)")
    p.add_argument("--output-interval", type=_number("output_interval"), default=c.output_interval,
                   metavar="S",
                   help="sampling interval of the outputs [s], a whole number of steps, <= t_end "
                        "(default: %(default)s)")
    p.add_argument("--ccl", choices=("linear", "cables"), default=c.ccl,
                   help="cable-loop form: 'linear' spring-damper on the synchronization mismatch, or 'cables': "
                        "two tension-only cables with pretension (MODEL.md §7; default: %(default)s)")
    p.add_argument("--settle-angle", choices=("chord", "hinge", "absolute"), default=c.settle_angle,
                   help="angle the stabilization time watches (default: %(default)s)")
    p.add_argument("--settle-measure", choices=("lock", "final", "window"), default=c.settle_measure,
                   help="its 'angle change': deviation from the lock angle, from the final value, or the range "
                        "over a sliding window of settle_window (default: %(default)s)")
    _add_params_options(p)


def _add_params_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE.toml|PRESET", default=None,
                   help="start from a parameter file (TOML, as `jaxarray params --toml` writes) or a shipped "
                        "preset: 'calibrated' (the defaults) or 'model' (MODEL.md §2 before the calibration); "
                        "--set overrides it")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="overrides",
                   help="override a physical parameter (repeatable), e.g. --set friction=0.2 "
                        "--set lock_angle=0.5pi,pi; NAME is a field listed by `jaxarray params`, "
                        "VALUE in its SI unit")


def _add_allow_large(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-large", action="store_true",
                   help=f"run even beyond {MAX_DESIGN_STEPS:.0e} design-steps or {MAX_OUTPUT_BYTES // 2**30} GiB of "
                        "outputs (refused otherwise, with the estimate)")


def _base_params(args: argparse.Namespace) -> Params:
    """The Params of ``--params`` (a preset or a TOML file), or the defaults."""
    if getattr(args, "params", None) is None:
        return Params()
    return load_params(args.params)[0]


def _build_parser() -> _Parser:
    parser = _Parser(
        prog="jaxarray",
        description="Simulate the deployment of a two-panel solar array with clearance joints "
                    "(JAX; SI units throughout).",
        epilog="Exit codes: 0 ok, 2 invalid input or an unusable file (a one-line 'error: ...' naming the "
               "parameter or file), 3 the simulation failed (diverged), 130 a sweep was interrupted (rerun it "
               "with --resume). A Python traceback is never expected: it is a bug, please report it. "
               "Run `jaxarray COMMAND --help` for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser,
                                help="'simulate' (one run), 'sensitivity' (gradients of the indices), "
                                     "'sweep' (many designs), 'plot' (a sweep's figures), "
                                     "'optimize' (surrogates + ASA + NSGA-II on a sweep), 'robust' (optimum under "
                                     "parameter uncertainty), 'reproduce' (the seed's whole study, one report) or "
                                     "'params' (the defaults)")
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
    sim.add_argument("--stiffness", type=_number("stiffness"), default=float(_DEFAULT_DESIGN.stiffness),
                     metavar="K",
                     help="stiffness K of torsion spring 1 [N m/rad], > 0; spring 2 has K/2 "
                          "(seed range 0.1-0.5; default: %(default)s)")
    sim.add_argument("--residual-preload", type=_preload, default=float(_DEFAULT_DESIGN.residual_preload),
                     metavar="THETA_R",
                     help="residual preload angle theta_r left after latching [rad], >= 0; radians "
                          "(2.1) or a multiple of pi (1.5pi, pi, 0.5*pi, 1.5π, pi/2); seed range "
                          "0.5pi-2.5pi (default: 1pi)")
    _add_model_options(sim)
    sim.add_argument("--json", action="store_true",
                     help="print one JSON object (indices, status, design, config, params) instead "
                          "of the text summary; NaN is written as null")
    sim.add_argument("--save", metavar="RUN.npz",
                     help="also save the time series and metadata to this .npz file")
    sim.add_argument("--plot", metavar="FIG.png",
                     help="also plot the run to this file (format from the extension: png, pdf, svg...)")
    sim.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    _add_allow_large(sim)

    _add_sensitivity_parser(sub)
    _add_sweep_parser(sub)
    _add_plot_parser(sub)
    _add_optimize_parser(sub)
    _add_robust_parser(sub)
    _add_reproduce_parser(sub)

    prm = sub.add_parser(
        "params", help="list the default physical parameters",
        description="List every default parameter (MODEL.md §2) with its value and SI unit.",
    )
    prm.add_argument("--json", action="store_true", help="print one JSON object: name -> value")
    prm.add_argument("--toml", action="store_true",
                     help="print the values as a parameter file (TOML) for --params")
    _add_params_options(prm)
    return parser


def _range(name: str, angle: bool = False):
    def convert(text: str) -> float:
        try:
            value = parse_angle(text, name) if angle else float(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        if not math.isfinite(value) or value < 0 or (not angle and value == 0):
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be finite and {'>= 0' if angle else '> 0'}")
        return value

    return convert


def _grid(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m or int(m[1]) < 1 or int(m[2]) < 1:
        raise argparse.ArgumentTypeError(f"grid = {text!r} must be N_KxN_THETA with sizes >= 1, e.g. 5x5")
    return int(m[1]), int(m[2])


def _add_sweep_parser(sub) -> None:
    sw = sub.add_parser(
        "sweep", help="simulate a grid of spring designs (vmapped, sharded, resumable)",
        description="Simulate every design of a uniform grid over spring stiffness K and residual preload "
                    "theta_r (seed: 5x5 over K in [0.1, 0.5] N m/rad, theta_r in [0.5, 2.5]pi), optionally "
                    "crossed with values of one more parameter (--vary). Designs run in vmapped chunks "
                    "sharded over every JAX device; each finished chunk is saved to OUT/chunks at once, so "
                    "an interrupted sweep (Ctrl-C) continues with --resume. At the end OUT holds "
                    "results.npz (designs, indices, status, parameters, config, version) and indices.csv. "
                    "Several CPU devices: XLA_FLAGS=--xla_force_host_platform_device_count=N.",
        epilog="Exit codes: 0 done (designs that failed are listed, not fatal), 2 invalid input, "
               "130 interrupted (finished chunks kept). Example: jaxarray sweep --system rigid --grid 5x5 "
               "--out sweeps/rigid; then jaxarray plot sweeps/rigid",
    )
    sw.add_argument("--grid", type=_grid, default=(5, 5), metavar="NKxNT",
                    help="grid size: N_K stiffness values x N_THETA preload values (default: 5x5)")
    sw.add_argument("--stiffness-range", type=_range("stiffness"), nargs=2, default=STIFFNESS_RANGE,
                    metavar=("LO", "HI"), help="stiffness K range [N m/rad], > 0 (default: 0.1 0.5)")
    sw.add_argument("--preload-range", type=_range("residual_preload", angle=True), nargs=2,
                    default=PRELOAD_RANGE, metavar=("LO", "HI"),
                    help="residual preload theta_r range [rad], >= 0, radians or multiples of pi "
                         "(default: 0.5pi 2.5pi)")
    sw.add_argument("--vary", metavar="NAME=V1,V2,...",
                    help="also cross every design with these values of one parameter (a field of "
                         "`jaxarray params`, SI unit), e.g. --vary friction=0,0.1,0.2 (no surface plots then)")
    _add_model_options(sw)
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
    _add_allow_large(sw)


def _add_plot_parser(sub) -> None:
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


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .design import design_grid
    from .sweeps import SweepMismatchError, describe_progress, expand, sweep

    try:
        config = _config(args)
        params, overrides = parse_set(args.overrides, _base_params(args))
        designs = design_grid(tuple(args.stiffness_range), tuple(args.preload_range), args.grid)
        grid_shape = tuple(args.grid)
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
            values = [parse_angle(v, name) for v in raw.split(",") if v.strip()]
            if not values:
                raise ValueError(f"--vary {name} = {raw!r}: no values given")
            designs, params = expand(designs, params, name, values)
            vary, grid_shape = (name, values), None
        keep_series = args.series if args.series is not None else designs.stiffness.shape[0] <= 100
        check_work(config, int(designs.stiffness.shape[0]), keep_series, args.allow_large)
        check_writable(args.out, "--out", folder=True)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    start = time.perf_counter()
    try:  # sweep() validates every value (and the chunk size) before it compiles or writes anything
        result = sweep(params, designs, config, out=args.out, resume=args.resume, chunk_size=args.chunk_size,
                       series=keep_series, progress=not args.quiet, grid_shape=grid_shape)
    except (InvalidParameterError, SweepMismatchError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"error: cannot write {e.filename or args.out}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        try:
            p = describe_progress(args.out)
            kept = f"{p['done']} of {p['total']} chunks are saved in {args.out}"
        except OSError:
            kept = "nothing was saved"
        print(f"\ninterrupted: {kept}; rerun the same command with --resume to finish", file=sys.stderr)
        return 130
    wall = time.perf_counter() - start
    _print_sweep_summary(result, args, vary, wall)
    return 0


def _print_sweep_summary(result, args, vary, wall: float) -> None:
    from .results import INDEX_NAMES, INDEX_UNITS

    n = len(result)
    failed = int(result.failed.sum())
    print(f"jaxarray sweep: {result.config.system} panels, {result.config.joints} joints, {n} designs "
          f"({'x'.join(map(str, args.grid))} grid" + (f" x {len(vary[1])} values of {vary[0]}" if vary else "")
          + f"), t_end = {result.config.t_end:g} s; wall time {wall:.1f} s (incl. any compile)")
    for name in INDEX_NAMES:
        v = result.indices[name]
        ok = np.isfinite(v)
        rng = f"{np.min(v[ok]):.4g} .. {np.max(v[ok]):.4g} {INDEX_UNITS[name]}" if ok.any() else "none"
        print(f"  {name:<20} {rng}  ({int(ok.sum())} of {n} designs)")
    print(f"  failed (diverged): {failed}" + (" — " + ", ".join(
        f"design {i} (K = {result.designs['stiffness'][i]:g}, θ_r = "
        f"{result.designs['residual_preload'][i] / math.pi:.3g}π) at t = {result.failure_time[i]:.4g} s"
        for i in np.flatnonzero(result.failed)[:10]) if failed else ""))
    print(f"saved {args.out}/results.npz and {args.out}/indices.csv")


def _cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .plots import plot_response_surfaces, plot_series_by_preload, plot_system_comparison, supported_formats
    from .results import load_sweep

    fmt = args.format.lower().lstrip(".")
    if fmt not in supported_formats():
        print(f"error: --format {args.format!r}: unknown figure format (use one of "
              f"{', '.join(sorted(supported_formats()))})", file=sys.stderr)
        return 2
    results = {}
    for d in args.dirs:
        try:
            results[d] = load_sweep(d)
        except (OSError, ValueError, KeyError) as e:
            print(f"error: {d} is not a finished sweep folder ({e}); run `jaxarray sweep --out {d}` "
                  "(with --resume if it was interrupted)", file=sys.stderr)
            return 2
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


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _numbers(name: str):
    def convert(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be comma-separated numbers") from None
        if not values or not all(math.isfinite(v) and v >= 0 for v in values):
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be finite numbers >= 0")
        return values

    return convert


def _count(name: str, minimum: int = 1):
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} = {value} must be >= {minimum}")
        return value

    return convert


def _add_optimize_parser(sub) -> None:
    from .optimize.hierarchical import OBJECTIVES, HierarchicalSettings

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
    op.add_argument("--latch-range", type=_range("latch time"), nargs=2, default=d.latch_range,
                    metavar=("LO", "HI"), help="expected latch time [s] defining the feasible region "
                    "(default: %(default)s; see README for why)")
    op.add_argument("--objectives", type=_names, default=OBJECTIVES, metavar="A,B,C",
                    help="layer-2 indices, all minimized (default: " + ",".join(OBJECTIVES) + ")")
    op.add_argument("--weights", type=_numbers("weights"), default=d.weights, metavar="W1,W2,W3",
                    help="weights of the objectives in the weighted choice, each objective min-max normalized "
                         "over the front (default: equal)")
    op.add_argument("--ts-weight-factors", type=_numbers("ts-weight-factors"), default=d.ts_weight_factors,
                    metavar="F1,F2,...", help="multipliers of the stabilization-time weight for the redesign "
                    "table (default: 1,2,4,8)")
    op.add_argument("--population", type=_count("population", 2), default=d.population_size, metavar="N",
                    help="NSGA-II population size, even (default: %(default)s)")
    op.add_argument("--generations", type=_count("generations", 0), default=d.generations, metavar="G",
                    help="NSGA-II generations (default: %(default)s)")
    op.add_argument("--asa-chains", type=_count("asa-chains"), default=d.asa_chains, metavar="C",
                    help="layer-1 ASA chains (default: %(default)s)")
    op.add_argument("--asa-evaluations", type=_count("asa-evaluations", 2), default=d.asa_evaluations,
                    metavar="E", help="surrogate evaluations per ASA chain (default: %(default)s)")
    op.add_argument("--verify", type=_count("verify", 0), default=d.n_verify, metavar="N",
                    help="Pareto designs re-simulated besides the chosen ones (default: %(default)s)")
    op.add_argument("--no-verify", action="store_true", help="skip the full-model verification (one round)")
    op.add_argument("--tolerance", type=_number("tolerance"), default=d.tolerance, metavar="TOL",
                    help="largest accepted surrogate error at the verified designs (default: %(default)s)")
    op.add_argument("--max-rounds", type=_count("max-rounds"), default=d.max_rounds, metavar="R",
                    help="refinement rounds at most (default: %(default)s)")
    op.add_argument("--seed", type=_count("seed", 0), default=d.seed, help="PRNG seed (default: %(default)s)")
    op.add_argument("--compare-with", metavar="DIR", default=None,
                    help="another system's `jaxarray optimize` folder: the redesign table and figure show the "
                         "distance to its optimum (seed Table 4)")
    op.add_argument("--format", default="png", metavar="EXT", help="figure format (default: %(default)s)")
    op.add_argument("--quiet", action="store_true", help="no progress bar or stage messages")


def _cmd_optimize(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .optimize.hierarchical import HierarchicalSettings, optimize_design
    from .plots import plot_optimization, supported_formats
    from .results import load_sweep, save_optimization
    from .sweeps import SweepMismatchError

    fmt = args.format.lower().lstrip(".")
    try:
        if fmt not in supported_formats():
            raise ValueError(f"--format {args.format!r}: unknown figure format")
        settings = HierarchicalSettings(
            latch_range=tuple(args.latch_range), objectives=tuple(args.objectives), weights=tuple(args.weights),
            ts_weight_factors=tuple(args.ts_weight_factors), asa_chains=args.asa_chains,
            asa_evaluations=args.asa_evaluations, population_size=args.population, generations=args.generations,
            n_verify=args.verify, tolerance=args.tolerance, max_rounds=1 if args.no_verify else args.max_rounds,
            seed=args.seed)
        check_writable(args.out, "--out", folder=True)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        result = load_sweep(args.sweep)
    except (OSError, ValueError, KeyError) as e:
        print(f"error: --sweep {args.sweep} is not a finished sweep folder ({e})", file=sys.stderr)
        return 2
    if args.system is not None and args.system != result.config.system:
        print(f"error: --system {args.system}, but the sweep in {args.sweep} is of the {result.config.system} "
              "system", file=sys.stderr)
        return 2
    reference = None
    if args.compare_with:
        try:
            reference = json.loads((Path(args.compare_with) / "optimization.json").read_text())
        except (OSError, ValueError) as e:
            print(f"error: --compare-with {args.compare_with}: no readable optimization.json ({e})", file=sys.stderr)
            return 2
    out = Path(args.out)
    log = None if args.quiet else (lambda line: print(f"jaxarray optimize: {line}", file=sys.stderr))
    start = time.perf_counter()
    try:
        opt = optimize_design(result, settings, simulate=not args.no_verify, verify_dir=out / "verify",
                              progress=not args.quiet, log=log)
    except SweepMismatchError as e:
        print(f"error: {out / 'verify'} holds verification runs of other settings ({e}); use another --out",
              file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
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
    from .results import INDEX_NAMES, INDEX_UNITS, _simulated_at

    c = opt.choice
    v = opt.final.verification
    print(f"jaxarray optimize: {opt.system} panels, {opt.joints} joints; {len(opt.rounds)} round(s), "
          f"{len(opt.final.front.x)} Pareto design(s); wall time {wall:.1f} s")
    print(f"  optimum K = {c.x[0]:.4g} N m/rad, theta_r = {c.x[1]:.4g}pi")
    sim = _simulated_at(opt.final, c.x)
    for k in INDEX_NAMES:
        line = f"  {k:<20} surrogate {c.predicted[k]:.5g} {INDEX_UNITS[k]}"
        if sim is not None:
            line += f", simulation {sim[k]:.5g} {INDEX_UNITS[k]}"
        print(line)
    if v is not None:
        print(f"  verification: largest scaled error {v.max_error:.1%} (tolerance {opt.settings.tolerance:.0%}); "
              f"{'converged' if opt.converged else 'NOT converged'}")


def _add_sensitivity_parser(sub) -> None:
    sen = sub.add_parser(
        "sensitivity", help="derivatives of the smooth indices with respect to the design and any parameter",
        description="Differentiate the smooth evaluation indices (latch time from the interpolated crossing, "
                    "p-norm soft maxima of contact force and lock torque, smooth impulse window; "
                    "jaxarray.indices.smooth_indices) through one simulation, by forward- or reverse-mode "
                    "autodiff (the scan checkpointed). Where the gradients can be trusted: docs/sensitivity.md "
                    "(ideal joints everywhere; with clearance joints only latch time, F_max and lock torque of "
                    "the flexible system; chaotic impacts make the others meaningless at realistic widths).",
        epilog="Exit codes: 0 ok, 2 invalid input. Example: jaxarray sensitivity --system rigid --joints ideal "
               "--t-end 4.5 --wrt stiffness,residual_preload,friction,latch_stiffness --json",
    )
    sen.add_argument("--stiffness", type=_number("stiffness"), default=float(_DEFAULT_DESIGN.stiffness),
                     metavar="K", help="stiffness K of torsion spring 1 [N m/rad] (default: %(default)s)")
    sen.add_argument("--residual-preload", type=_preload, default=float(_DEFAULT_DESIGN.residual_preload),
                     metavar="THETA_R", help="residual preload theta_r [rad] or a multiple of pi (default: 1pi)")
    _add_model_options(sen)
    sen.add_argument("--wrt", type=_names, default=("stiffness", "residual_preload"), metavar="A,B,...",
                     help="differentiate with respect to these: stiffness, residual_preload and any scalar field "
                          "of `jaxarray params` (default: stiffness,residual_preload)")
    sen.add_argument("--mode", choices=("auto", "forward", "reverse"), default="auto",
                     help="autodiff mode; reverse needs a fixed Newton count (default: auto)")
    sen.add_argument("--json", action="store_true",
                     help="print one JSON object: index name -> {parameter name -> derivative} (null: undefined)")


def _cmd_sensitivity(args: argparse.Namespace) -> int:
    from .results import INDEX_UNITS
    from .sensitivity import sensitivity_report

    try:
        params, _ = parse_set(args.overrides, _base_params(args))
        config = _config(args)
        design = Design(stiffness=args.stiffness, residual_preload=args.residual_preload)
        validate_design(design)
        report = sensitivity_report(params, design, config, wrt=tuple(args.wrt), mode=args.mode)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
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


def _add_robust_parser(sub) -> None:
    rb = sub.add_parser(
        "robust", help="robust spring design under parameter uncertainty (QMC samples + RBF + NSGA-II)",
        description="Simulate a grid of spring designs crossed with quasi-Monte Carlo samples of the uncertain "
                    "parameters of a TOML spec (distributions over any Params field, or 'clearance'), fit RBF "
                    "surrogates of each index's mean + kappa std (or quantile) and of P(latch time in range), "
                    "run NSGA-II with P >= p-min, and compare the robust optimum with the nominal one by "
                    "re-simulating both with fresh samples; also the statistics' convergence and a first-order "
                    "Sobol ranking of the uncertain parameters. Spec format: experiments/uncertainty_example.toml "
                    "and jaxarray/uncertainty.py. OUT receives comparison.md/.csv, convergence.*, "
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
    rb.add_argument("--grid", type=_count("grid", 2), nargs=2, default=(5, 5), metavar=("N_K", "N_THETA"),
                    help="training designs over the seed box (default: 5 5)")
    rb.add_argument("--n-samples", type=_count("n-samples", 2), default=None, metavar="N",
                    help="uncertainty samples per design (default: the spec's [sampling] n_samples)")
    rb.add_argument("--n-fresh", type=_count("n-fresh", 2), default=32, metavar="N",
                    help="fresh samples to re-evaluate both optima (default: %(default)s)")
    rb.add_argument("--t-end", type=_number("t_end"), default=None, metavar="SECONDS",
                    help="simulated time [s] (default: the Config default)")
    rb.add_argument("--measure", choices=("mean_std", "quantile"), default="mean_std",
                    help="robust objective: mean + kappa std, or the quantile (default: %(default)s)")
    rb.add_argument("--kappa", type=_number("kappa", positive=False), default=1.0,
                    help="std multiplier of mean_std (default: %(default)s)")
    rb.add_argument("--p-min", type=_number("p-min"), default=0.9,
                    help="least probability that the latch time is in range (default: %(default)s)")
    rb.add_argument("--chance", choices=("normal", "empirical"), default="normal",
                    help="model of P(latch time in range) between designs (default: %(default)s)")
    rb.add_argument("--latch-range", type=_range("latch time"), nargs=2, default=LATCH_RANGE, metavar=("LO", "HI"),
                    help="expected latch time [s] (default: 1.5 3.5)")
    rb.add_argument("--chunk-size", type=_count("chunk-size"), default=None, metavar="N",
                    help="designs per compiled call (default 25 per device)")
    rb.add_argument("--quiet", action="store_true", help="no progress bar or stage messages")


def _cmd_robust(args: argparse.Namespace) -> int:
    from .robust import RobustSettings, run_robust
    from .sweeps import SweepMismatchError
    from .uncertainty import load_spec

    try:
        spec = load_spec(args.uncertainty)
        if args.n_samples:
            spec = dataclasses.replace(spec, n_samples=args.n_samples)
        settings = RobustSettings(grid_shape=tuple(args.grid), n_fresh=args.n_fresh, measure=args.measure,
                                  kappa=args.kappa, p_min=args.p_min, chance=args.chance,
                                  latch_range=tuple(args.latch_range),
                                  convergence_sizes=tuple(n for n in (4, 8, 16, 32, 64, 128) if n <= args.n_fresh))
        check_writable(args.out, "--out", folder=True)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        run_robust(spec, args.system, args.out, settings=settings, joints=args.joints, t_end=args.t_end,
                   chunk_size=args.chunk_size, progress=not args.quiet,
                   log=None if args.quiet else (lambda line: print(f"jaxarray robust: {line}", file=sys.stderr)))
    except (ValueError, SweepMismatchError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are kept in {args.out}/sweeps; rerun the same command to resume",
              file=sys.stderr)
        return 130
    print(f"wrote {args.out}/comparison.md, convergence, sensitivity, summary.json and figures/")
    return 0


def _fmt(value: float | None, unit: str, spec: str = ".6g") -> str:
    return "—" if value is None else f"{value:{spec}} {unit}".rstrip()


def _add_reproduce_parser(sub) -> None:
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
    rp.add_argument("--grid", type=_grid, default=None, metavar="NKxNT",
                    help="sweep grid (default: 5x5, or 3x3 with --quick)")
    rp.add_argument("--t-end", type=_number("t_end"), default=None, metavar="S",
                    help="simulated time per design [s] (default: 8, or 5 with --quick)")
    rp.add_argument("--fresh", type=_count("--fresh", 0), default=None, metavar="N",
                    help="held-out Sobol designs per system for the surrogate errors (default: 16, 0 with --quick)")
    rp.add_argument("--chunk-size", type=_count("--chunk-size"), default=None, metavar="N",
                    help="designs per compiled sweep call; each finished chunk is stored, so smaller chunks resume "
                         "more finely but run slower per design (default: 25, the whole 5x5 grid; 9 with "
                         "--quick)")
    rp.add_argument("--seed", type=_count("--seed", 0), default=None, help="PRNG seed of ASA and NSGA-II (default: 0)")
    _add_params_options(rp)
    rp.add_argument("--compile-cache", default=None, metavar="DIR",
                    help="JAX persistent compilation cache, reused across runs (default: "
                         "$XDG_CACHE_HOME/jaxarray/xla or ~/.cache/jaxarray/xla; 'off' disables)")
    rp.add_argument("--quiet", action="store_true", help="no progress bars or stage lines")


def _compile_cache(choice: str | None) -> None:
    import os
    from pathlib import Path

    import jax

    if choice == "off" or jax.config.jax_compilation_cache_dir:
        return
    if choice is None:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        choice = str(root / "jaxarray" / "xla")
    jax.config.update("jax_compilation_cache_dir", choice)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import ReproduceMismatchError, Study, StudySettings
    from .sweeps import SweepMismatchError

    try:
        params, _ = parse_set(args.overrides, _base_params(args))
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
    except (ValueError, InvalidParameterError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    _compile_cache(args.compile_cache)
    from tqdm.auto import tqdm

    log = None if args.quiet else (lambda line: tqdm.write(f"jaxarray reproduce: {line}", file=sys.stderr))
    start = time.perf_counter()
    try:
        study = Study(args.out, settings, params, progress=not args.quiet, log=log)
        report = study.run()
    except (ReproduceMismatchError, SweepMismatchError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished stages and sweep chunks are kept in {args.out}; rerun the same command to "
              "continue", file=sys.stderr)
        return 130
    print(f"jaxarray reproduce: report written to {report} ({time.perf_counter() - start:.0f} s)")
    for item in study.findings():
        print(f"  finding {item['finding']}: {'holds' if item['holds'] else 'does not hold'}")
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    try:
        params, _ = parse_set(args.overrides, _base_params(args))
        validate_params(params)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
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


def _progress(enabled: bool):
    from tqdm import tqdm

    return tqdm(total=4, desc="validated", file=sys.stderr, disable=not enabled, leave=False,
                bar_format="jaxarray: {desc} ({n_fmt}/{total_fmt}) [{elapsed}]")


def _config(args: argparse.Namespace) -> Config:
    """The Config of the model options shared by ``simulate`` and ``sweep``."""
    return Config(system=args.system, joints=args.joints, t_end=args.t_end, dt=args.dt,
                  output_interval=args.output_interval, ccl=args.ccl, settle_angle=args.settle_angle,
                  settle_measure=args.settle_measure)


#: Largest run the CLI starts without --allow-large: design-steps (about 11 h at 20 us per design-step)
#: and bytes of output held in memory.
MAX_DESIGN_STEPS = 2 * 10**9
MAX_OUTPUT_BYTES = 8 * 2**30


def _output_floats_per_sample(config: Config, series: bool) -> int:
    """Upper estimate of the float64 values one design keeps per output sample."""
    n_q = 6 + config.n_panels * (4 * (config.n_elements + 1) if config.system == "flexible" else 6)
    return 3 * n_q + 16 * config.n_panels + 8 if series else 0


def check_work(config: Config, n_designs: int, series: bool, allow_large: bool = False) -> None:
    """Refuse (InvalidParameterError with the estimate) a run beyond :data:`MAX_DESIGN_STEPS` or
    :data:`MAX_OUTPUT_BYTES` unless ``allow_large``."""
    steps = n_designs * config.n_steps
    nbytes = 8 * n_designs * (config.n_outputs + 1) * _output_floats_per_sample(config, series)
    if allow_large:
        return
    if steps > MAX_DESIGN_STEPS:
        raise InvalidParameterError(
            f"{n_designs} design(s) x {config.n_steps} steps = {steps:.3g} design-steps, more than "
            f"{MAX_DESIGN_STEPS:.0e} (about {steps * 20e-6 / 3600:.3g} h of CPU); pass --allow-large to run it")
    if nbytes > MAX_OUTPUT_BYTES:
        raise InvalidParameterError(
            f"the outputs would take about {nbytes / 2**30:.3g} GiB in memory (more than "
            f"{MAX_OUTPUT_BYTES / 2**30:g} GiB); raise --output-interval, or pass --allow-large")


def check_writable(path: str, what: str, folder: bool = False) -> None:
    """Refuse, before any work, a ``path`` we could not write: an existing path of the wrong kind, or a
    place where neither it nor its nearest existing parent folder is writable."""
    import os
    from pathlib import Path

    p = Path(path)
    if p.exists():
        if folder != p.is_dir():
            raise InvalidParameterError(f"{what} {path!r} is {'a file' if folder else 'a folder'}; it must be "
                                        f"{'a folder' if folder else 'a file name'}")
        target = p if folder else p.parent
    else:
        target = p.parent
        while not target.exists() and target != target.parent:
            target = target.parent
        if not target.is_dir():
            raise InvalidParameterError(f"{what} {path!r}: {target} is a file, not a folder")
    if not os.access(target, os.W_OK | os.X_OK):
        raise InvalidParameterError(f"{what} {path!r}: {target} is not writable")


def _cmd_simulate(args: argparse.Namespace) -> int:
    # Everything is validated before the first compile.
    try:
        config = _config(args)
        params, overrides = parse_set(args.overrides, _base_params(args))
        design = Design(stiffness=args.stiffness, residual_preload=args.residual_preload)
        validate_params(params, n_hinges=config.n_panels)
        validate_design(design)
        check_work(config, 1, True, args.allow_large)
        if args.save:
            check_writable(args.save, "--save")
        if args.plot:
            check_writable(args.plot, "--plot")
            from .plots import supported_formats

            ext = args.plot.rsplit(".", 1)[-1].lower() if "." in args.plot else ""
            if ext not in supported_formats():
                raise ValueError(f"--plot {args.plot!r}: unknown figure format {ext!r} "
                                 f"(use one of {', '.join(sorted(supported_formats()))})")
    except ValueError as e:  # InvalidParameterError is a ValueError
        print(f"error: {e}", file=sys.stderr)
        return 2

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
                from .plots import plot_run

                bar.set_description_str(f"plotting {args.plot}")
                title = (f"{config.system} panels, {config.joints} joints, K = {args.stiffness:g} N·m/rad, "
                         f"θ_r = {args.residual_preload / math.pi:.3g}π rad")
                plot_run(result, args.plot, lock_angle=tuple(params.as_dict()["lock_angle"]), title=title)
        except OSError as e:
            bar.close()
            print(f"error: cannot write {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
            return 2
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
        _print_summary(indices, config, design, overrides, failed, failure_time, hinge_latch, wall,
                       args)
    return 3 if failed else 0


def _print_summary(indices, config, design, overrides, failed, failure_time, hinge_latch, wall, args):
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxarray`` console script; returns the exit code."""
    parser = _build_parser()
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    except _Exit as e:
        return e.code
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    warnings.formatwarning = _one_line_warning
    try:
        return _dispatch(args)
    except BrokenPipeError:  # e.g. `jaxarray params | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except _expected_errors() as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return 2


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    if isinstance(e, OSError) and e.filename is not None and str(e.filename) not in text:
        text = f"{e.filename}: {text}"
    return text


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"warning: {' '.join(str(message).split())}\n"


def _expected_errors() -> tuple[type[BaseException], ...]:
    """The errors that mean bad input or an unusable file (exit 2, one line); anything else is a bug and
    keeps its traceback."""
    from .optimize.archive import ArchiveError
    from .reproduce import ReproduceMismatchError
    from .sweeps import SweepMismatchError

    return (InvalidParameterError, SweepMismatchError, ReproduceMismatchError, ArchiveError, OSError)


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "params":
        return _cmd_params(args)
    if args.command == "sweep":
        return _cmd_sweep(args)
    if args.command == "plot":
        return _cmd_plot(args)
    if args.command == "optimize":
        return _cmd_optimize(args)
    if args.command == "robust":
        return _cmd_robust(args)
    if args.command == "sensitivity":
        return _cmd_sensitivity(args)
    if args.command == "reproduce":
        return _cmd_reproduce(args)
    return _cmd_simulate(args)


if __name__ == "__main__":
    raise SystemExit(main())
