"""What the commands share: option groups, argument converters, the checks made before any work, and the
one guard for expected errors (bad input or an unusable file: exit 2 with one line ``error: ...``)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from ..config import DEFAULT_DT, DEFAULT_NEWTON_MAX_ITERATIONS, Config
from ..params import InvalidParameterError, Params
from ..params_file import load_params

__all__ = ["PARAM_UNITS", "MAX_DESIGN_STEPS", "MAX_OUTPUT_BYTES", "parse_angle", "parse_set", "number", "preload",
           "value_range", "grid_shape", "name_list", "count", "host_port", "add_model_options", "add_params_options",
           "add_allow_large", "add_compile_cache", "use_compile_cache", "add_cpu_devices", "default_cpu_devices",
           "use_cpu_devices", "base_params", "model_config", "check_work",
           "check_writable", "expected_errors", "one_line", "user_input"]

_DEFAULT_CONFIG = Config()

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

#: Largest run the CLI starts without --allow-large: design-steps (about 11 h at 20 us per design-step)
#: and bytes of output held in memory.
MAX_DESIGN_STEPS = 2 * 10**9
MAX_OUTPUT_BYTES = 8 * 2**30

_UNSIGNED = r"(?:\d+(?:\.\d*)?|\.\d+)(?:e[+-]?\d+)?"
_PI_FORM = re.compile(
    rf"^(?P<sign>[+-])?\s*(?P<coef>{_UNSIGNED})?\s*\*?\s*pi(?:\s*/\s*(?P<den>{_UNSIGNED}))?$")


# ---------------------------------------------------------------- the guard

def expected_errors() -> tuple[type[BaseException], ...]:
    """The errors that mean bad input or an unusable file (exit 2, one line); anything else is a bug and
    keeps its traceback. Subclasses count, e.g. ``ResultsFileError`` and ``SpecError`` (both
    InvalidParameterError). The error classes of the optimizer archive and the study count once their
    module is loaded (an error of theirs cannot exist before): looking them up never imports evosax,
    which takes seconds and starts a JAX backend."""
    from ..sweeps import SweepMismatchError

    found = [InvalidParameterError, SweepMismatchError, OSError]
    for module, name in (("jaxarray.optimize.archive", "ArchiveError"),
                         ("jaxarray.study.reproduce", "ReproduceMismatchError")):
        if (cls := getattr(sys.modules.get(module), name, None)) is not None:
            found.append(cls)
    return tuple(found)


def one_line(e: BaseException) -> str:
    """The message of ``e`` on one line, naming the file of an OSError."""
    text = " ".join(str(e).split()) or type(e).__name__
    if isinstance(e, OSError) and e.filename is not None and str(e.filename) not in text:
        text = f"{e.filename}: {text}"
    return text


@contextlib.contextmanager
def user_input() -> Iterator[None]:
    """Around the checks of a command's input: a ValueError raised inside is bad input and leaves as an
    :class:`~jaxarray.InvalidParameterError` with the same message (the errors of :func:`expected_errors`
    leave as they are), so that ``main`` reports it in one line with exit code 2."""
    try:
        yield
    except ValueError as e:
        if isinstance(e, expected_errors()):
            raise
        raise InvalidParameterError(str(e)) from e


# ---------------------------------------------------------------- converters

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


def parse_value(text: str, name: str) -> float:
    """A value of the Params field ``name`` from the command line: an angle field (unit rad) also takes multiples
    of pi (:func:`parse_angle`), any other field a plain number. Raises ValueError naming the field."""
    return parse_angle(text, name) if PARAM_UNITS.get(name, ("",))[0] == "rad" else _plain_number(text, name)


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
        values = [parse_value(p, name) for p in parts]
        if isinstance(default, (tuple, list)):
            if len(values) != len(default):
                raise ValueError(f"{name} = {raw!r} needs {len(default)} comma-separated values")
            changes[name] = tuple(values)
        else:
            if len(values) != 1:
                raise ValueError(f"{name} = {raw!r} takes a single value")
            changes[name] = values[0]
    return params.replace(**changes), changes


def _finite(name: str, value: float, positive: bool = True) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value!r} is not finite")
    if positive and value <= 0:
        raise ValueError(f"{name} = {value!r} must be > 0")
    return value


def number(name: str, positive: bool = True) -> Callable[[str], float]:
    """argparse type: a finite number (> 0 if ``positive``) naming ``name`` when refused."""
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


def preload(text: str) -> float:
    """argparse type: the residual preload angle, radians or a multiple of pi."""
    try:
        value = parse_angle(text, "residual_preload")
        if not math.isfinite(value):
            raise ValueError(f"residual_preload = {text!r} is not finite")
        return value
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def value_range(name: str, angle: bool = False) -> Callable[[str], float]:
    """argparse type: one end of a range, finite and > 0 (an ``angle``: >= 0, multiples of pi allowed)."""
    def convert(text: str) -> float:
        try:
            value = parse_angle(text, name) if angle else float(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        if not math.isfinite(value) or value < 0 or (not angle and value == 0):
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be finite and {'>= 0' if angle else '> 0'}")
        return value

    return convert


def grid_shape(text: str) -> tuple[int, int]:
    """argparse type: a grid size ``N_KxN_THETA``, e.g. ``5x5``."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m or int(m[1]) < 1 or int(m[2]) < 1:
        raise argparse.ArgumentTypeError(f"grid = {text!r} must be N_KxN_THETA with sizes >= 1, e.g. 5x5")
    return int(m[1]), int(m[2])


def name_list(text: str) -> tuple[str, ...]:
    """argparse type: comma-separated names."""
    return tuple(v.strip() for v in text.split(",") if v.strip())


def count(name: str, minimum: int = 1) -> Callable[[str], int]:
    """argparse type: an integer >= ``minimum``."""
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} = {value} must be >= {minimum}")
        return value

    return convert


def host_port(name: str) -> Callable[[str], str]:
    """argparse type: ``HOST:PORT`` (a host name, IPv4 address or ``[IPv6]`` address; port 1-65535)."""
    def convert(text: str) -> str:
        host, sep, port = text.strip().rpartition(":")
        if host.startswith("[") and host.endswith("]"):
            valid_host = len(host) > 2
        else:
            valid_host = bool(re.fullmatch(r"[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?", host))
        if not (sep and valid_host and port.isdigit() and 1 <= int(port) <= 65535):
            raise argparse.ArgumentTypeError(f"{name} = {text!r} must be HOST:PORT with a port in 1..65535, "
                                             "e.g. node001:12345 or 127.0.0.1:12345")
        return f"{host}:{int(port)}"

    return convert


# ---------------------------------------------------------------- option groups

def add_model_options(p: argparse.ArgumentParser) -> None:
    """Options of the model and the run shared by ``simulate``, ``sensitivity`` and ``sweep``."""
    c = _DEFAULT_CONFIG
    p.add_argument("--system", choices=("flexible", "rigid"), default=c.system,
                   help="panel model: 'flexible' = ANCF beams (5 elements each), 'rigid' = rigid "
                        "bodies of the same mass and inertia (default: %(default)s)")
    p.add_argument("--joints", choices=("clearance", "ideal"), default=c.joints,
                   help="joint model: 'clearance' = journal-bearing contact, 'ideal' = pinned "
                        "revolute joints (default: %(default)s)")
    p.add_argument("--t-end", type=number("t_end"), default=c.t_end, metavar="S",
                   help="simulated time [s], > 0 (default: %(default)s)")
    p.add_argument("--dt", type=number("dt"), default=None, metavar="S",
                   help="fixed integration time step [s], > 0 and <= output interval (default, from the "
                        f"time-step studies: {DEFAULT_DT['flexible', 'clearance']:g} with clearance joints; with "
                        f"ideal joints {DEFAULT_DT['flexible', 'ideal']:g} flexible, {DEFAULT_DT['rigid', 'ideal']:g} "
                        "rigid)")
    p.add_argument("--output-interval", type=number("output_interval"), default=c.output_interval,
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
    p.add_argument("--newton-stop", choices=("correction", "contraction"), default=c.newton_stop,
                   help="Newton stopping rule: stop when the last correction is below newton_stop_tol, or when the "
                        "distance to the solution estimated from the contraction rate is (fewer iterations per "
                        "step in a batch; default: %(default)s)")
    p.add_argument("--newton-iterations", type=count("newton_iterations"), default=None, metavar="N",
                   help="take exactly N (modified) Newton iterations every step, a fixed count (what --mode "
                        f"reverse of `jaxarray sensitivity` needs; e.g. 3); default: adaptive, {c.newton_iterations} "
                        f"to {DEFAULT_NEWTON_MAX_ITERATIONS['flexible', 'clearance']} "
                        f"({DEFAULT_NEWTON_MAX_ITERATIONS['flexible', 'ideal']} flexible on ideal joints) until the "
                        "last correction is below newton_stop_tol")
    add_params_options(p)


def add_params_options(p: argparse.ArgumentParser) -> None:
    """``--params FILE.toml|PRESET`` and the repeatable ``--set NAME=VALUE``."""
    p.add_argument("--params", metavar="FILE.toml|PRESET", default=None,
                   help="start from a parameter file (TOML, as `jaxarray params --toml` writes) or a shipped "
                        "preset: 'calibrated' (the defaults) or 'model' (MODEL.md §2 before the calibration); "
                        "--set overrides it")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="overrides",
                   help="override a physical parameter (repeatable), e.g. --set friction=0.2 "
                        "--set lock_angle=0.5pi,pi; NAME is a field listed by `jaxarray params`, "
                        "VALUE in its SI unit")


def add_allow_large(p: argparse.ArgumentParser) -> None:
    """``--allow-large``: lift the limits of :func:`check_work`."""
    p.add_argument("--allow-large", action="store_true",
                   help=f"run even beyond {MAX_DESIGN_STEPS:.0e} design-steps or {MAX_OUTPUT_BYTES // 2**30} GiB of "
                        "outputs (refused otherwise, with the estimate)")


#: Largest size of the compilation cache a command turns on itself [bytes]; JAX then evicts the least recently
#: used programs (a compiled flexible batch program takes ~0.2-2 MB).
COMPILE_CACHE_BYTES = 2**30


def add_compile_cache(p: argparse.ArgumentParser) -> None:
    """``--compile-cache DIR|off``: JAX's persistent compilation cache (:func:`use_compile_cache`)."""
    p.add_argument("--compile-cache", default=None, metavar="DIR",
                   help="JAX persistent compilation cache, so that a later run of the same configuration skips the "
                        "compile (default: $XDG_CACHE_HOME/jaxarray/xla or ~/.cache/jaxarray/xla, at most 1 GiB, "
                        "least recently used programs evicted; 'off' disables it; without the option a cache already "
                        "set, e.g. by JAX_COMPILATION_CACHE_DIR, is kept)")


def use_compile_cache(choice: str | None) -> None:
    """JAX's persistent compilation cache for this process, before its first compile: in folder ``choice``;
    "off": none; None: the one already set (JAX_COMPILATION_CACHE_DIR or ``jax.config``), else the default
    folder of :func:`add_compile_cache`. Programs that compiled in at least 1 s are stored."""
    import jax

    if choice == "off":
        jax.config.update("jax_enable_compilation_cache", False)
        return
    if choice is None:
        if jax.config.jax_compilation_cache_dir:
            return
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        choice = str(root / "jaxarray" / "xla")
    jax.config.update("jax_compilation_cache_dir", choice)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    if jax.config.jax_compilation_cache_max_size < 0:
        jax.config.update("jax_compilation_cache_max_size", COMPILE_CACHE_BYTES)


def add_cpu_devices(p: argparse.ArgumentParser, example: str) -> None:
    """``--cpu-devices N`` (:func:`use_cpu_devices`)."""
    p.add_argument("--cpu-devices", type=count("--cpu-devices"), metavar="N",
                   help="split this machine's CPU into N JAX devices and shard every sweep chunk over them "
                        f"({example}; README, Performance); resuming stored sweeps needs a count that divides their "
                        "chunk size. "
                        "Default: one per usable core when this is the process's own command (several processes of "
                        "one sweep, or main() called from Python: the devices JAX has), the most up to that which "
                        "divide the chunk size of every sweep already stored in --out, unless "
                        "XLA_FLAGS=--xla_force_host_platform_device_count=N sets them; 1: one device")


def default_cpu_devices(out: str | os.PathLike) -> int:
    """CPU devices when ``--cpu-devices`` is not given: one per usable core, or 1 when XLA_FLAGS forces a count;
    at most the largest count that divides the chunk size of every sweep stored under ``out`` (its ``sweep.json``
    manifests: sweeps started on another device count resume; unreadable ones are left to the run to report)."""
    from ..multihost import forced_cpu_devices

    if forced_cpu_devices() is not None:
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    chunks = []
    for manifest in Path(out).rglob("sweep.json") if Path(out).is_dir() else ():
        try:
            chunks.append(int(json.loads(manifest.read_text())["chunk_size"]))
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return max(d for d in range(1, cores + 1) if all(c % d == 0 for c in chunks if c >= 1))


def use_cpu_devices(args: argparse.Namespace, default: bool = True) -> None:
    """Before any JAX computation: ``args.cpu_devices`` CPU devices (refused when JAX runs with others), or
    when not given, ``default`` allows it and the command is its process's own (``args.own_process``),
    :func:`default_cpu_devices` of ``args.out`` (kept as they are when JAX has already started)."""
    from ..multihost import split_cpu

    if args.cpu_devices is not None:
        split_cpu(args.cpu_devices)
    elif default and getattr(args, "own_process", False) and (n := default_cpu_devices(args.out)) > 1:
        with contextlib.suppress(InvalidParameterError):  # JAX already started its backend: keep its devices
            split_cpu(n)


def base_params(args: argparse.Namespace) -> Params:
    """The Params of ``--params`` (a preset or a TOML file), or the defaults."""
    if getattr(args, "params", None) is None:
        return Params()
    return load_params(args.params)[0]


def model_config(args: argparse.Namespace) -> Config:
    """The Config of the model options (:func:`add_model_options`)."""
    fixed = {} if args.newton_iterations is None else dict(newton_iterations=args.newton_iterations,
                                                           newton_max_iterations=args.newton_iterations)
    return Config(system=args.system, joints=args.joints, t_end=args.t_end, dt=args.dt,
                  output_interval=args.output_interval, ccl=args.ccl, settle_angle=args.settle_angle,
                  settle_measure=args.settle_measure, newton_stop=args.newton_stop, **fixed)


# ---------------------------------------------------------------- checks before any work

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
