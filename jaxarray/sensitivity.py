"""Sensitivities of the smooth indices to the design and to any scalar parameter, by autodiff.

The indices are :func:`jaxarray.indices.smooth_indices` of :func:`jaxarray.simulate` (the same
model, differentiated through every time step and Newton iteration). Derivatives are of the
discrete model: the latch engages at the first step past the lock angle, so the trajectory after
latching is piecewise smooth in the parameters (see ``docs/sensitivity.md``); the smoothing widths
of the clearance joints (Params ``contact_width``, ``normal_epsilon``, ``friction_width``,
``latch_width``, ``impact_velocity_floor``, ``hysteresis_width``) set how well-conditioned the
derivatives through the impacts are.

Units: d(index)/d(parameter) in index units (latch_time, stabilization_time: s;
max_contact_force: N; impulse_sum: N s; max_lock_torque: N m) per parameter unit (stiffness:
N m/rad; residual_preload: rad; Params fields: see :class:`jaxarray.Params`).

Modes: forward (``jax.jacfwd``, one tangent per parameter; works with the Newton while-loop) or
reverse (``jax.jacrev`` over the five indices, with the outer scan checkpointed so memory is one
carry per refresh of the iteration matrix; needs ``newton_max_iterations == newton_iterations``, because a
``while_loop`` has no reverse-mode rule).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .config import Config, warn_undamped_contact
from .indices import INDEX_NAMES, INDEX_UNITS, smooth_indices
from .params import Design, InvalidParameterError, Params, validate_design, validate_params
from .simulate import simulate_unchecked

__all__ = ["INDEX_NAMES", "INDEX_UNITS", "DESIGN_NAMES", "IndexSmoothing", "Sensitivity", "SensitivityMap",
           "allowed_parameters", "derivative_config", "index_smoothing", "jacobian_function", "sensitivity",
           "gradient_dict", "sensitivity_report", "sensitivity_map", "compare_with_surrogate"]

DESIGN_NAMES = ("stiffness", "residual_preload")
Mode = Literal["auto", "forward", "reverse"]


def allowed_parameters() -> tuple[str, ...]:
    """Names ``wrt`` accepts: the Design fields, then every scalar field of :class:`Params`."""
    defaults = Params()
    scalars = tuple(f.name for f in dataclasses.fields(Params) if np.ndim(getattr(defaults, f.name)) == 0)
    return DESIGN_NAMES + scalars


def _check_wrt(wrt: Sequence[str] | str, params: Params) -> tuple[str, ...]:
    names = (wrt,) if isinstance(wrt, str) else tuple(wrt)
    allowed = allowed_parameters()
    if not names:
        raise InvalidParameterError(f"wrt is empty; allowed names: {', '.join(allowed)}")
    for name in names:
        if name not in allowed:
            vector = name in {f.name for f in dataclasses.fields(Params)}
            why = "is a per-hinge (vector) field" if vector else "is not a Design or Params field"
            raise InvalidParameterError(f"wrt: {name!r} {why}; allowed names: {', '.join(allowed)}")
        if name not in DESIGN_NAMES and np.ndim(getattr(params, name)) != 0:
            shape = np.shape(getattr(params, name))
            raise InvalidParameterError(f"wrt: params.{name} must be a scalar, has shape {shape}")
    if len(set(names)) != len(names):
        raise InvalidParameterError(f"wrt: {names} names a parameter twice")
    return names


def _resolve_mode(mode: Mode, n_wrt: int, config: Config) -> str:
    fixed = config.newton_max_iterations == config.newton_iterations
    if mode == "auto":
        return "reverse" if (n_wrt > len(INDEX_NAMES) and fixed) else "forward"
    if mode == "reverse" and not fixed:
        raise InvalidParameterError(
            f"mode='reverse' needs newton_max_iterations == newton_iterations (have "
            f"{config.newton_max_iterations} and {config.newton_iterations}): the adaptive Newton loop is a "
            "while_loop, which has no reverse-mode derivative; use mode='forward' or fix the iteration count")
    if mode not in ("forward", "reverse"):
        raise InvalidParameterError(f"mode = {mode!r} must be 'auto', 'forward' or 'reverse'")
    return mode


def _apply(params: Params, design: Design, wrt: tuple[str, ...], x: Array) -> tuple[Params, Design]:
    d_changes = {n: x[i] for i, n in enumerate(wrt) if n in DESIGN_NAMES}
    p_changes = {n: x[i] for i, n in enumerate(wrt) if n not in DESIGN_NAMES}
    return params.replace(**p_changes), dataclasses.replace(design, **d_changes)


def _current(params: Params, design: Design, wrt: tuple[str, ...]) -> Array:
    return jnp.stack([jnp.asarray(getattr(design if n in DESIGN_NAMES else params, n), float) for n in wrt])


class IndexSmoothing(eqx.Module):
    """The smoothing of the indices (:func:`jaxarray.indices.smooth_indices`), as traced values so that a change
    does not recompile: softmax_temperature [-], latch_temperature [s], window_width [s]."""

    softmax_temperature: Float[Array, ""]
    latch_temperature: Float[Array, ""]
    window_width: Float[Array, ""]


@functools.lru_cache(maxsize=32)
def jacobian_function(config: Config, wrt: tuple[str, ...], mode: str, checkpoint: bool) -> Callable:
    """(params, design, x, settings) -> (values (5,), jacobian (5, len(wrt))), not jitted: the smooth indices
    and their Jacobian with respect to the values ``x`` of ``wrt``; settings: :class:`IndexSmoothing`;
    mode "forward" or "reverse"."""

    def indices(x, params, design, settings):
        p, d = _apply(params, design, wrt, x)
        r = simulate_unchecked(p, d, config, checkpoint=checkpoint, softmax_temperature=settings.softmax_temperature)
        idx = smooth_indices(r, p, settings.latch_temperature, settings.window_width, config=config)
        y = jnp.stack([getattr(idx, n) for n in INDEX_NAMES])
        return y, y

    jac = jax.jacfwd if mode == "forward" else jax.jacrev

    def values_and_jacobian(params, design, x, settings):
        j, y = jac(indices, has_aux=True)(x, params, design, settings)
        return y, jnp.where(jnp.isnan(y)[:, None], jnp.nan, j)

    return values_and_jacobian


@functools.lru_cache(maxsize=32)
def _jitted(config: Config, wrt: tuple[str, ...], mode: str, checkpoint: bool, batched: bool) -> Callable:
    f = jacobian_function(config, wrt, mode, checkpoint)
    if batched:
        f = jax.vmap(f, in_axes=(None, 0, 0, None))
    return jax.jit(f)


class Sensitivity(eqx.Module):
    """values (5,): the smooth indices (order :data:`INDEX_NAMES`); jacobian (5, len(wrt)):
    d index / d parameter (units in the module docstring); wrt: the parameter names; mode used."""

    values: Float[Array, " 5"]
    jacobian: Float[Array, "5 p"]
    wrt: tuple[str, ...] = eqx.field(static=True)
    mode: str = eqx.field(static=True)


def derivative_config(config: Config) -> Config:
    """The Config derivatives run with: ``config``, but with ideal joints refreshed at every output unless the caller
    chose an interval. Forward mode propagates the tangents through the same modified-Newton iterations as the
    states, and the stopping rule watches the states only; an older iteration matrix converges the tangents less.
    Measured (flexible, ideal, (K, theta_r) = (0.2, pi), 4.5 s, AD against central differences at h = 1e-6,
    ``benchmarks/results/derivative_refresh.json``): refreshed every 2 ms (the simulation default), dF_max and
    dlock-torque off by 4.0e-3-8.5e-3; every 1 ms output, 1.3e-5-9.1e-4, as with rigid panels. Clearance joints keep
    their 2 ms: their derivatives were measured at it (``gradient_vs_fd_defaults.json``). The values differ from the
    simulation default's by the refresh only (hinge angles <= 1.35e-6 rad, ``ideal_refresh_box.json``)."""
    if config.joints == "ideal" and config.refresh_interval is None:
        return config.replace(refresh_interval=config.output_interval)
    return config


def sensitivity(params: Params, design: Design, config: Config, *, wrt: Sequence[str] = DESIGN_NAMES,
                mode: Mode = "auto", checkpoint: bool = True, softmax_temperature: float = 1.0e-3,
                latch_temperature: float = 1.0e-4, window_width: float = 1.0e-3) -> Sensitivity:
    """Gradients of the five smooth indices with respect to ``wrt`` (Design and scalar Params names).

    mode: "forward" (jacfwd), "reverse" (jacrev; checkpointed outer scan unless checkpoint=False),
    or "auto" (reverse only for more parameters than indices and a fixed Newton count).
    softmax_temperature [-], latch_temperature [s], window_width [s]: the smoothing of the indices
    (:func:`jaxarray.indices.smooth_indices`). Names and values are checked before compiling. Runs at
    :func:`derivative_config` of ``config``.
    """
    config = derivative_config(config)
    names = _check_wrt(wrt, params)
    resolved = _resolve_mode(mode, len(names), config)
    validate_params(params, n_hinges=config.n_panels)
    warn_undamped_contact(config, params)
    validate_design(design)
    settings = index_smoothing(softmax_temperature, latch_temperature, window_width)
    f = _jitted(config, names, resolved, bool(checkpoint) and resolved == "reverse", False)
    values, jac = f(params, design, _current(params, design, names), settings)
    return Sensitivity(values=values, jacobian=jac, wrt=names, mode=resolved)


def index_smoothing(softmax_temperature: float, latch_temperature: float, window_width: float) -> IndexSmoothing:
    """:class:`IndexSmoothing` of the three widths, each checked to be a finite number > 0."""
    for name, v in (("softmax_temperature", softmax_temperature), ("latch_temperature", latch_temperature),
                    ("window_width", window_width)):
        if not (math.isfinite(float(v)) and float(v) > 0):
            raise InvalidParameterError(f"{name} = {v!r} must be a finite number > 0")
    return IndexSmoothing(*(jnp.asarray(float(v)) for v in (softmax_temperature, latch_temperature, window_width)))


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def gradient_dict(sens: Sensitivity) -> dict[str, dict[str, float | None]]:
    """``{index_name: {param_name: derivative}}`` as plain floats (None where the index does not exist)."""
    jac = np.asarray(sens.jacobian, float)
    return {name: {p: _num(jac[i, k]) for k, p in enumerate(sens.wrt)} for i, name in enumerate(INDEX_NAMES)}


def sensitivity_report(params: Params, design: Design, config: Config,
                       wrt: Sequence[str] = DESIGN_NAMES, **kwargs) -> dict:
    """JSON-ready report: ``gradient`` {index: {param: derivative}}, the smooth index ``values``,
    their ``units``, the design, ``wrt`` and ``mode``. ``kwargs`` go to :func:`sensitivity`."""
    sens = sensitivity(params, design, config, wrt=wrt, **kwargs)
    values = np.asarray(sens.values, float)
    return {
        "design": {"stiffness": float(design.stiffness), "residual_preload": float(design.residual_preload)},
        "wrt": list(sens.wrt),
        "mode": sens.mode,
        "values": {name: _num(values[i]) for i, name in enumerate(INDEX_NAMES)},
        "gradient": gradient_dict(sens),
        "units": {name: {p: f"{INDEX_UNITS[name]} per {_unit(p)}" for p in sens.wrt} for name in INDEX_NAMES},
    }


_PARAM_UNITS = {"stiffness": "N m/rad", "residual_preload": "rad"}


def _unit(name: str) -> str:
    """Unit of a wrt parameter (from the Params docstring's conventions; SI)."""
    if name in _PARAM_UNITS:
        return _PARAM_UNITS[name]
    table = {"m": ("hub_side", "panel_length", "panel_width", "panel_thickness", "journal_radius",
                   "bearing_radius", "contact_width", "normal_epsilon"),
             "kg": ("hub_mass",), "kg m^2": ("hub_inertia",), "kg/m^3": ("panel_density",),
             "Pa": ("panel_modulus", "journal_modulus", "bearing_modulus"), "s": ("panel_damping", "impulse_window"),
             "m/s": ("friction_v0", "friction_v1", "friction_width", "impact_velocity_floor"),
             "N m/rad": ("ccl_stiffness", "latch_stiffness", "attitude_kp"),
             "N m s/rad": ("ccl_damping", "latch_damping", "attitude_kd"),
             "rad": ("latch_free_play", "settle_tolerance", "latch_width")}
    for unit, names in table.items():
        if name in names:
            return unit
    return "1"


class SensitivityMap(eqx.Module):
    """Smooth indices and gradients over a (K, theta_r) grid: stiffness (nK,) [N m/rad],
    residual_preload (nT,) [rad], values (nK, nT, 5), jacobian (nK, nT, 5, len(wrt)); wrt names."""

    stiffness: Float[Array, " nk"]
    residual_preload: Float[Array, " nt"]
    values: Float[Array, "nk nt 5"]
    jacobian: Float[Array, "nk nt 5 p"]
    wrt: tuple[str, ...] = eqx.field(static=True)


def sensitivity_map(params: Params, config: Config, stiffness: Sequence[float], residual_preload: Sequence[float], *,
                    wrt: Sequence[str] = DESIGN_NAMES, mode: Mode = "forward", checkpoint: bool = True,
                    chunk_size: int | None = None, softmax_temperature: float = 1.0e-3,
                    latch_temperature: float = 1.0e-4, window_width: float = 1.0e-3) -> SensitivityMap:
    """Gradients of the smooth indices at every design of the grid stiffness x residual_preload
    (vmapped over the designs, ``chunk_size`` at a time; default all at once), at :func:`derivative_config` of
    ``config``."""
    config = derivative_config(config)
    names = _check_wrt(wrt, params)
    resolved = _resolve_mode(mode, len(names), config)
    ks = np.asarray(stiffness, float)
    ts = np.asarray(residual_preload, float)
    kk, tt = np.meshgrid(ks, ts, indexing="ij")
    designs = Design(stiffness=jnp.asarray(kk.ravel()), residual_preload=jnp.asarray(tt.ravel()))
    validate_params(params, n_hinges=config.n_panels)
    warn_undamped_contact(config, params)
    validate_design(designs)
    settings = index_smoothing(softmax_temperature, latch_temperature, window_width)
    x = jax.vmap(lambda d: _current(params, d, names))(designs)
    f = _jitted(config, names, resolved, bool(checkpoint) and resolved == "reverse", True)
    n = kk.size
    size = n if chunk_size is None else max(1, int(chunk_size))
    vals, jacs = [], []
    for start in range(0, n, size):
        stop = min(n, start + size)
        index = np.minimum(np.arange(start, start + size), n - 1)  # the last chunk padded with its last design
        v, j = f(params, jax.tree_util.tree_map(lambda a, i=index: a[i], designs), x[index], settings)
        vals.append(np.asarray(v)[: stop - start])
        jacs.append(np.asarray(j)[: stop - start])
    shape = kk.shape
    return SensitivityMap(stiffness=jnp.asarray(ks), residual_preload=jnp.asarray(ts),
                          values=jnp.asarray(np.concatenate(vals).reshape(*shape, len(INDEX_NAMES))),
                          jacobian=jnp.asarray(np.concatenate(jacs).reshape(*shape, len(INDEX_NAMES), len(names))),
                          wrt=names)


def compare_with_surrogate(sweep_result, designs: Sequence[tuple[float, float]] | None = None, *,
                           names: Sequence[str] = INDEX_NAMES, params: Params | None = None,
                           config: Config | None = None, mode: Mode = "forward", **kwargs) -> list[dict]:
    """Simulated vs RBF-surrogate gradients at ``designs`` [(K [N m/rad], theta_r [rad]), ...].

    The surrogates are :func:`jaxarray.surrogate.fit_indices` of the sweep (plain indices, fitted on
    x = (K, theta_r / pi), so d/dtheta_r = grad[1] / pi); the simulation uses the sweep's params and
    config (or those given) and the smooth indices. Default designs: the four points at 1/3 and 2/3
    of the sweep's K and theta_r ranges (between the grid nodes). Returns one row per (design, index):
    design, index, value_sim, value_surrogate, d_dK_sim, d_dK_surrogate, d_dtheta_r_sim,
    d_dtheta_r_surrogate, and the relative differences (surrogate - sim) / |sim|.
    """
    from .surrogate import fit_indices

    params = sweep_result.params if params is None else params
    config = sweep_result.config if config is None else config
    k_all = np.asarray(sweep_result.designs["stiffness"], float)
    t_all = np.asarray(sweep_result.designs["residual_preload"], float)
    if designs is None:
        fr = (1.0 / 3.0, 2.0 / 3.0)
        designs = [(k_all.min() + a * np.ptp(k_all), t_all.min() + b * np.ptp(t_all)) for a in fr for b in fr]
    surrogates = fit_indices(sweep_result, names=tuple(names))
    rows = []
    for k, th in designs:
        sens = sensitivity(params, Design(float(k), float(th)), config, wrt=DESIGN_NAMES, mode=mode, **kwargs)
        vals, jac = np.asarray(sens.values), np.asarray(sens.jacobian)
        x = jnp.array([float(k), float(th) / math.pi])
        for name in names:
            i = INDEX_NAMES.index(name)
            s = surrogates[name]
            g = np.asarray(jax.grad(s)(x))
            row = {"stiffness": float(k), "residual_preload": float(th), "index": name,
                   "value_sim": _num(vals[i]), "value_surrogate": _num(s(x)),
                   "d_dK_sim": _num(jac[i, 0]), "d_dK_surrogate": _num(g[0]),
                   "d_dtheta_r_sim": _num(jac[i, 1]), "d_dtheta_r_surrogate": _num(g[1] / math.pi)}
            for key in ("d_dK", "d_dtheta_r"):
                a, b = row[f"{key}_sim"], row[f"{key}_surrogate"]
                ok = a is not None and b is not None and a != 0
                row[f"{key}_relative_difference"] = _num((b - a) / abs(a)) if ok else None
            rows.append(row)
    return rows
