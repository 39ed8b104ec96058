"""Uncertain parameters: distributions over scalar :class:`~jaxarray.Params` fields, quasi-Monte Carlo
sampling and a TOML spec format.

Distributions (frozen dataclasses, all in the parameter's own SI unit):

- :class:`Uniform` ``(low, high)``, ``low < high``;
- :class:`Normal` ``(mean, std, low=-inf, high=inf)``, optionally truncated to ``[low, high]``;
  ``std = 0`` is a point mass at ``mean`` (a zero-width tolerance);
- :class:`Relative` ``(fraction, kind, center)``: ``kind="uniform"``: uniform on
  ``center (1 -/+ fraction)``; ``kind="normal"``: normal with mean ``center`` and std
  ``fraction |center|``; ``center`` defaults to the parameter's value in the nominal Params.

Every distribution is bound to the parameter's physical range (:data:`PHYSICAL_RANGE`, the checks of
:func:`jaxarray.params.validate_params`). A normal whose probability outside that range is at most
:data:`OUTSIDE_TOLERANCE` (beyond ~4.75 sigma) is truncated there silently (its moments change by
< 1e-5 sigma); a larger probability is an error unless ``truncate=True`` (truncate on purpose at the
range) or explicit ``low``/``high`` inside the range are given. A uniform must lie inside the range.

Parameters are any scalar Params field, plus ``clearance`` (c = R_B - R_J [m]), which sets
``bearing_radius = journal_radius + c``.

Sampling (:func:`sample`): a scrambled Sobol sequence (Owen scrambling; ``scipy.stats.qmc.Sobol``)
or a Latin hypercube (``scipy.stats.qmc.LatinHypercube``) in [0, 1)^d, one dimension per parameter,
mapped through each distribution's inverse CDF. The first 2^k points of a Sobol sequence are
themselves a balanced design, so statistics over prefixes of sizes 8, 16, 32, ... converge in the
QMC sense (Owen 1997; scipy docs).

TOML spec (:func:`load_spec`, :func:`parse_spec`)::

    [sampling]
    n_samples = 32        # integer >= 1 (powers of 2 for Sobol)
    method = "sobol"      # or "lhs"
    seed = 0
    [parameters.clearance]
    distribution = "uniform"
    low = 2.5e-5
    high = 7.5e-5
    [parameters.friction]
    distribution = "normal"
    mean = 0.1
    std = 0.02
    # optional: low / high (truncation bounds), truncate = true (truncate at the physical range)
    [parameters.panel_modulus]
    distribution = "uniform"
    relative = "5%"       # or 0.05 or "±5 %": +-5 % of center (default: the nominal value)
    # center = 4.0e9
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import warnings
from collections.abc import Mapping
from os import PathLike
from typing import Any, Literal

import numpy as np

from ..params import InvalidParameterError, Params

__all__ = ["Uniform", "Normal", "Relative", "Distribution", "UncertaintySpec", "SpecError", "MAX_SAMPLES",
           "PHYSICAL_RANGE", "OUTSIDE_TOLERANCE", "UNCERTAIN_NAMES", "bind", "sample", "unit_samples",
           "apply_samples", "load_spec", "parse_spec", "nominal_value"]

#: Probability outside the physical range up to which a normal is truncated silently.
OUTSIDE_TOLERANCE = 1.0e-6
_U_EPS = 1.0e-12  # unit samples are kept in [eps, 1 - eps] so no inverse CDF returns a bound or inf

#: Most uncertainty samples a spec may ask for.
MAX_SAMPLES = 65536


class SpecError(InvalidParameterError):
    """An uncertainty specification is invalid; the message names the parameter and the key."""


def _scalar_fields() -> list[str]:
    return [f.name for f in dataclasses.fields(Params) if np.ndim(f.default) == 0]


#: Names that may be uncertain: every scalar Params field, plus the derived ``clearance``.
UNCERTAIN_NAMES: tuple[str, ...] = tuple(sorted(_scalar_fields() + ["clearance"]))

_POS = (0.0, math.inf, False, True)  # (low, high, low_included, high_included)
_NONNEG = (0.0, math.inf, True, True)
#: Physical range of each uncertain parameter: (low, high, low included, high included).
PHYSICAL_RANGE: dict[str, tuple[float, float, bool, bool]] = {name: (-math.inf, math.inf, True, True)
                                                              for name in UNCERTAIN_NAMES}
PHYSICAL_RANGE.update({name: _POS for name in (
    "hub_side", "hub_mass", "hub_inertia", "panel_length", "panel_width", "panel_thickness", "panel_density",
    "panel_modulus", "journal_radius", "bearing_radius", "journal_modulus", "bearing_modulus", "friction_v1",
    "settle_tolerance", "impulse_window", "contact_width", "normal_epsilon", "friction_width", "latch_width",
    "impact_velocity_floor", "hysteresis_width", "clearance")})
PHYSICAL_RANGE.update({name: _NONNEG for name in (
    "panel_damping", "friction", "friction_v0", "ccl_stiffness", "ccl_damping", "latch_stiffness",
    "latch_damping", "latch_free_play", "attitude_kp", "attitude_kd")})
PHYSICAL_RANGE.update({"journal_poisson": (0.0, 0.5, True, False), "bearing_poisson": (0.0, 0.5, True, False),
                       "restitution": (0.0, 1.0, False, True)})


def _ndtr(x: np.ndarray) -> np.ndarray:
    from scipy.special import ndtr

    return ndtr(x)


def _ndtri(p: np.ndarray) -> np.ndarray:
    from scipy.special import ndtri

    return ndtri(p)


@dataclasses.dataclass(frozen=True)
class Uniform:
    """Uniform on [low, high] (parameter units); low < high."""

    low: float
    high: float

    def __post_init__(self) -> None:
        _finite(self, "low", "high")
        if not self.low < self.high:
            raise SpecError(f"uniform: low = {self.low:g} must be < high = {self.high:g}")

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF at u in (0, 1)."""
        return self.low + np.asarray(u, float) * (self.high - self.low)

    @property
    def mean(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def std(self) -> float:
        return (self.high - self.low) / math.sqrt(12.0)

    @property
    def support(self) -> tuple[float, float]:
        return (self.low, self.high)


@dataclasses.dataclass(frozen=True)
class Normal:
    """Normal(mean, std) (parameter units), truncated to [low, high] (default untruncated); std = 0 is a
    point mass at mean. ``truncate=True`` also truncates it at the parameter's physical range."""

    mean: float
    std: float
    low: float = -math.inf
    high: float = math.inf
    truncate: bool = False

    def __post_init__(self) -> None:
        _finite(self, "mean", "std")
        if not self.std >= 0:
            raise SpecError(f"normal: std = {self.std:g} must be >= 0")
        if math.isnan(self.low) or math.isnan(self.high) or not self.low < self.high:
            raise SpecError(f"normal: truncation bounds low = {self.low:g} must be < high = {self.high:g}")
        if self.std == 0 and not self.low <= self.mean <= self.high:
            raise SpecError(f"normal: mean = {self.mean:g} with std 0 lies outside [{self.low:g}, {self.high:g}]")
        if self.std > 0 and self._mass() < 1e-12:
            raise SpecError(f"normal(mean={self.mean:g}, std={self.std:g}) has no probability in "
                            f"[{self.low:g}, {self.high:g}]")

    def _cdf_bounds(self) -> tuple[float, float]:
        a = float(_ndtr(np.asarray((self.low - self.mean) / self.std)))
        b = float(_ndtr(np.asarray((self.high - self.mean) / self.std)))
        return a, b

    def _mass(self) -> float:
        a, b = self._cdf_bounds()
        return b - a

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF of the truncated normal at u in (0, 1): mean + std Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))."""
        u = np.asarray(u, float)
        if self.std == 0:
            return np.full_like(u, self.mean)
        a, b = self._cdf_bounds()
        x = self.mean + self.std * _ndtri(a + u * (b - a))
        return np.clip(x, self.low, self.high)

    @property
    def support(self) -> tuple[float, float]:
        return (self.mean, self.mean) if self.std == 0 else (self.low, self.high)

    @property
    def truncated(self) -> bool:
        return math.isfinite(self.low) or math.isfinite(self.high)


@dataclasses.dataclass(frozen=True)
class Relative:
    """A tolerance relative to ``center``: ``kind="uniform"``: uniform on center (1 -/+ fraction);
    ``kind="normal"``: normal(center, fraction |center|). center None: the nominal parameter value.
    fraction 0 is a point mass at center."""

    fraction: float
    kind: Literal["uniform", "normal"] = "uniform"
    center: float | None = None
    truncate: bool = False

    def __post_init__(self) -> None:
        _finite(self, "fraction")
        if not self.fraction >= 0:
            raise SpecError(f"relative: fraction = {self.fraction:g} must be >= 0")
        if self.kind not in ("uniform", "normal"):
            raise SpecError(f"relative: kind = {self.kind!r} must be 'uniform' or 'normal'")
        if self.center is not None:
            _finite(self, "center")

    def resolve(self, center: float) -> Uniform | Normal:
        """The absolute distribution for a center value (used when ``self.center`` is None)."""
        c = float(center if self.center is None else self.center)
        half = self.fraction * abs(c)
        if half == 0:
            return Normal(c, 0.0)
        if self.kind == "uniform":
            return Uniform(c - half, c + half)
        return Normal(c, half, truncate=self.truncate)


Distribution = Uniform | Normal | Relative


def _finite(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SpecError(f"{type(obj).__name__.lower()}: {name} = {v!r} must be a finite number")


def nominal_value(params: Params, name: str) -> float:
    """The nominal value of an uncertain parameter in ``params`` (``clearance``: R_B - R_J [m])."""
    _check_name(name)
    if name == "clearance":
        return float(np.asarray(params.bearing_radius) - np.asarray(params.journal_radius))
    return float(np.asarray(getattr(params, name)))


def _check_name(name: str) -> None:
    if name not in UNCERTAIN_NAMES:
        fields = {f.name for f in dataclasses.fields(Params)}
        why = "is a per-hinge vector field; only scalar fields can be uncertain" if name in fields else \
            "is not a parameter"
        raise SpecError(f"{name!r} {why}. Allowed: {', '.join(UNCERTAIN_NAMES)}")


def _in_range(x: float, rng: tuple[float, float, bool, bool]) -> bool:
    lo, hi, lo_in, hi_in = rng
    return (x > lo or (lo_in and x == lo)) and (x < hi or (hi_in and x == hi))


def _describe_range(name: str, rng: tuple[float, float, bool, bool]) -> str:
    lo, hi, lo_in, hi_in = rng
    parts = []
    if math.isfinite(lo):
        parts.append(f"{'>=' if lo_in else '>'} {lo:g}")
    if math.isfinite(hi):
        parts.append(f"{'<=' if hi_in else '<'} {hi:g}")
    return f"{name} must be " + " and ".join(parts)


def bind(name: str, dist: Distribution, params: Params) -> Uniform | Normal:
    """The distribution of parameter ``name`` resolved (relative forms) and checked against its physical
    range (module doc); raises :class:`SpecError` with the parameter's name."""
    _check_name(name)
    if isinstance(dist, Relative):
        dist = dist.resolve(nominal_value(params, name))
    rng = PHYSICAL_RANGE[name]
    lo, hi = rng[0], rng[1]
    if isinstance(dist, Uniform):
        if not (_in_range(dist.low, rng) and _in_range(dist.high, rng)):
            raise SpecError(f"{name}: uniform [{dist.low:g}, {dist.high:g}] leaves the physical range "
                            f"({_describe_range(name, rng)})")
        return dist
    if not isinstance(dist, Normal):
        raise SpecError(f"{name}: {dist!r} is not a distribution (Uniform, Normal or Relative)")
    if dist.std == 0:
        if not _in_range(dist.mean, rng):
            raise SpecError(f"{name}: mean = {dist.mean:g} is outside the physical range "
                            f"({_describe_range(name, rng)})")
        return dist
    t_lo, t_hi = max(dist.low, lo), min(dist.high, hi)
    if dist.truncate:
        if not t_lo < t_hi:
            raise SpecError(f"{name}: truncation [{dist.low:g}, {dist.high:g}] leaves no room in the physical "
                            f"range ({_describe_range(name, rng)})")
        return dataclasses.replace(dist, low=t_lo, high=t_hi)
    a, b = dist._cdf_bounds()
    inside = float(_ndtr(np.asarray((t_hi - dist.mean) / dist.std)) - _ndtr(np.asarray((t_lo - dist.mean) / dist.std)))
    outside = 1.0 - inside / (b - a) if b > a else 1.0
    if outside > OUTSIDE_TOLERANCE:
        raise SpecError(
            f"{name}: normal(mean={dist.mean:g}, std={dist.std:g}) gives invalid values "
            f"({_describe_range(name, rng)}) with probability {outside:.3g}; set truncate = true (truncate at "
            f"the physical range) or give low/high truncation bounds inside it")
    if t_lo > dist.low or t_hi < dist.high:
        return dataclasses.replace(dist, low=t_lo, high=t_hi)
    return dist


@dataclasses.dataclass(frozen=True)
class UncertaintySpec:
    """Uncertain parameters (name -> distribution, in order) and the sampling settings: n_samples, method
    ("sobol" scrambled Sobol or "lhs" Latin hypercube) and seed."""

    parameters: Mapping[str, Distribution]
    n_samples: int = 32
    method: Literal["sobol", "lhs"] = "sobol"
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.parameters:
            raise SpecError("the uncertainty spec has no parameters")
        for name in self.parameters:
            _check_name(name)
        if "clearance" in self.parameters and "bearing_radius" in self.parameters:
            raise SpecError("clearance and bearing_radius cannot both be uncertain (clearance sets bearing_radius)")
        if isinstance(self.n_samples, bool) or not isinstance(self.n_samples, int) or self.n_samples < 1:
            raise SpecError(f"sampling.n_samples = {self.n_samples!r} must be an integer >= 1")
        if self.n_samples > MAX_SAMPLES:
            raise SpecError(f"sampling.n_samples = {self.n_samples!r} is more than {MAX_SAMPLES} (each sample is "
                            "a full simulation per design)")
        if self.method not in ("sobol", "lhs"):
            raise SpecError(f"sampling.method = {self.method!r} must be 'sobol' or 'lhs'")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SpecError(f"sampling.seed = {self.seed!r} must be an integer >= 0")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.parameters)

    def bound(self, params: Params | None = None) -> dict[str, Uniform | Normal]:
        """Every distribution resolved and checked against ``params`` (default: the nominal Params)."""
        params = Params() if params is None else params
        return {name: bind(name, d, params) for name, d in self.parameters.items()}

    def replace(self, **changes: Any) -> UncertaintySpec:
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return {"sampling": {"n_samples": self.n_samples, "method": self.method, "seed": self.seed},
                "parameters": {k: {"distribution": type(d).__name__.lower(), **dataclasses.asdict(d)}
                               for k, d in self.parameters.items()}}


def unit_samples(d: int, n: int, seed: int, method: str = "sobol") -> np.ndarray:
    """(n, d) points in (0, 1)^d: scrambled Sobol (scipy.stats.qmc.Sobol, Owen scrambling) or Latin
    hypercube (scipy.stats.qmc.LatinHypercube), seeded."""
    from scipy.stats import qmc

    if method == "sobol":
        engine = qmc.Sobol(d, scramble=True, seed=seed)
        with warnings.catch_warnings():  # balance properties need n = 2^k; other n are still valid QMC points
            warnings.simplefilter("ignore", UserWarning)
            u = engine.random(n)
    elif method == "lhs":
        u = qmc.LatinHypercube(d, seed=seed).random(n)
    else:
        raise SpecError(f"method = {method!r} must be 'sobol' or 'lhs'")
    return np.clip(u, _U_EPS, 1.0 - _U_EPS)


def sample(spec: UncertaintySpec | Mapping[str, Distribution], n: int | None = None, seed: int | None = None,
           *, method: str | None = None, params: Params | None = None) -> dict[str, np.ndarray]:
    """``{name: (n,) values}`` [parameter units] drawn by QMC (module doc). ``spec`` an UncertaintySpec
    (its n_samples / seed / method are the defaults) or a mapping name -> distribution; ``params``: the
    nominal values for relative distributions (default Params())."""
    if not isinstance(spec, UncertaintySpec):
        spec = UncertaintySpec(dict(spec))
    n = spec.n_samples if n is None else int(n)
    seed = spec.seed if seed is None else int(seed)
    method = spec.method if method is None else method
    dists = spec.bound(params)
    u = unit_samples(len(dists), n, seed, method)
    return {name: d.ppf(u[:, j]) for j, (name, d) in enumerate(dists.items())}


def apply_samples(params: Params, samples: Mapping[str, np.ndarray]) -> Params:
    """``params`` with per-sample fields (leading axis n) set from ``samples``; ``clearance`` sets
    ``bearing_radius = journal_radius + c`` (with the sampled journal radius, if it is sampled too)."""
    changes: dict[str, np.ndarray] = {}
    for name, v in samples.items():
        _check_name(name)
        if name != "clearance":
            changes[name] = np.asarray(v, float)
    if "clearance" in samples:
        rj = changes.get("journal_radius", np.asarray(params.journal_radius, float))
        changes["bearing_radius"] = rj + np.asarray(samples["clearance"], float)
    return params.replace(**changes)


# ---------------------------------------------------------------------------------------------------------
# TOML spec
# ---------------------------------------------------------------------------------------------------------

_KEYS = {"uniform": {"low", "high"}, "normal": {"mean", "std"}}
_OPTIONAL = {"uniform": set(), "normal": {"low", "high", "truncate"}}
_RELATIVE_OPTIONAL = {"center", "truncate"}
_PERCENT = re.compile(r"^\s*(?:±|\+/-|\+-)?\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(%?)\s*$")


def _fraction(where: str, value: Any) -> float:
    if isinstance(value, bool):
        raise SpecError(f"{where}: relative = {value!r} must be a number or a percentage like '5%'")
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        m = _PERCENT.match(value)
        if m:
            return float(m.group(1)) / (100.0 if m.group(2) else 1.0)
    raise SpecError(f"{where}: relative = {value!r} must be a number (0.05) or a percentage ('5%', '±5 %')")


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{where}: {key} = {value!r} must be a number")
    return float(value)


def _parse_distribution(name: str, table: Any) -> Distribution:
    where = f"parameters.{name}"
    if not isinstance(table, dict):
        raise SpecError(f"{where} must be a table with a 'distribution' key")
    if "distribution" not in table:
        raise SpecError(f"{where}: missing key 'distribution' (one of: uniform, normal)")
    kind = table["distribution"]
    if kind not in _KEYS:
        raise SpecError(f"{where}: unknown distribution {kind!r} (one of: uniform, normal)")
    keys = set(table) - {"distribution"}
    if "relative" in keys:
        unknown = keys - {"relative"} - _RELATIVE_OPTIONAL
        if unknown:
            raise SpecError(f"{where}: unknown key(s) {sorted(unknown)} for a relative {kind} (allowed: relative, "
                            f"{', '.join(sorted(_RELATIVE_OPTIONAL))})")
        frac = _fraction(where, table["relative"])
        if frac < 0:
            raise SpecError(f"{where}: relative = {table['relative']!r} must be >= 0")
        center = table.get("center")
        return Relative(frac, kind, None if center is None else _number(where, "center", center),
                        truncate=bool(table.get("truncate", False)))
    missing = _KEYS[kind] - keys
    if missing:
        raise SpecError(f"{where}: missing key(s) {sorted(missing)} for a {kind} distribution "
                        f"(required: {', '.join(sorted(_KEYS[kind]))}, or 'relative')")
    unknown = keys - _KEYS[kind] - _OPTIONAL[kind]
    if unknown:
        raise SpecError(f"{where}: unknown key(s) {sorted(unknown)} for a {kind} distribution (allowed: "
                        f"{', '.join(sorted(_KEYS[kind] | _OPTIONAL[kind] | {'relative'}))})")
    vals = {k: _number(where, k, v) for k, v in table.items() if k not in ("distribution", "truncate")}
    try:
        if kind == "uniform":
            if vals["high"] - vals["low"] <= 0:
                raise SpecError(f"low = {vals['low']:g} must be < high = {vals['high']:g} (the width is "
                                f"{vals['high'] - vals['low']:g})")
            return Uniform(vals["low"], vals["high"])
        if vals["std"] < 0:
            raise SpecError(f"std = {vals['std']:g} must be >= 0")
        return Normal(vals["mean"], vals["std"], vals.get("low", -math.inf), vals.get("high", math.inf),
                      truncate=bool(table.get("truncate", False)))
    except SpecError as e:
        raise SpecError(f"{where}: {e}") from None


def parse_spec(data: Mapping[str, Any], params: Params | None = None) -> UncertaintySpec:
    """An :class:`UncertaintySpec` from the parsed TOML tables (module doc), validated against ``params``
    (default Params()); raises :class:`SpecError` naming the offending table and key."""
    unknown = set(data) - {"sampling", "parameters"}
    if unknown:
        raise SpecError(f"unknown top-level table(s) {sorted(unknown)} (allowed: sampling, parameters)")
    sampling = data.get("sampling", {})
    if not isinstance(sampling, dict):
        raise SpecError("[sampling] must be a table")
    bad = set(sampling) - {"n_samples", "method", "seed"}
    if bad:
        raise SpecError(f"sampling: unknown key(s) {sorted(bad)} (allowed: n_samples, method, seed)")
    if "parameters" not in data or not isinstance(data["parameters"], dict) or not data["parameters"]:
        raise SpecError("missing [parameters.<name>] tables: give at least one uncertain parameter")
    dists = {}
    for name, table in data["parameters"].items():
        try:
            _check_name(name)
        except SpecError as e:
            raise SpecError(f"parameters.{e}") from None
        dists[name] = _parse_distribution(name, table)
    spec = UncertaintySpec(dists, n_samples=sampling.get("n_samples", 32), method=sampling.get("method", "sobol"),
                           seed=sampling.get("seed", 0))
    spec.bound(params)
    return spec


def load_spec(path: str | PathLike, params: Params | None = None) -> UncertaintySpec:
    """Read and validate a TOML uncertainty spec (module doc; Python's ``tomllib``)."""
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise SpecError(f"{path}: not valid TOML: {e}") from None
    try:
        return parse_spec(data, params)
    except SpecError as e:
        raise SpecError(f"{path}: {e}") from None
