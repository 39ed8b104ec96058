"""The parameter pytree (MODEL.md §2 defaults), the design variables, and value checks.

Every field is a float or an array so that a sweep can ``jax.vmap`` over any of them.
Units are SI (m, kg, s, N, rad). Tags follow MODEL.md: *seed* (stated in Li et al. 2022),
*standard* (textbook form), *assumed* (our choice where the seed's table was lost).
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

__all__ = ["Params", "Design", "InvalidParameterError", "validate_params", "validate_design", "validate_single",
           "FIELD_NDIM"]


class InvalidParameterError(ValueError):
    """A parameter value is out of its physical range; the message names it and its value."""


class Params(eqx.Module):
    """Physical and numerical parameters of the deployable array (MODEL.md §2).

    Hub (NCF rigid body), assumed:
        hub_side: square side [m]. hub_mass [kg]. hub_inertia: about the centre [kg m^2].
    Panels (planar ANCF beams, or rigid NCF bodies of the same mass and inertia), assumed:
        panel_length L [m], panel_width b (out of plane) [m], panel_thickness h [m],
        panel_density rho [kg/m^3], panel_modulus E [Pa],
        panel_damping: Kelvin-Voigt retardation time eta, stress = E (strain + eta strain_rate) [s].
    Clearance joints (seed radii; steel journal in brass bearing, values assumed):
        journal_radius R_J [m], bearing_radius R_B [m] (clearance c = R_B - R_J),
        journal_modulus, bearing_modulus [Pa], journal_poisson, bearing_poisson [-],
        restitution c_e [-], friction mu [-], friction_v0 / friction_v1: Ambrosio's
        dynamic-correction velocity tolerances [m/s].
    Mechanisms (assumed unless stated):
        spring_ratio: stiffness of each hinge's torsion spring as a multiple of K (seed: 1, 1/2) [-],
        lock_angle: deployment (lock) angle of each hinge (seed: 0.5 pi, pi) [rad],
        ccl_stiffness K_c [N m/rad], ccl_damping C_c [N m s/rad],
        latch_stiffness K_Lk [N m/rad], latch_damping C_Lk [N m s/rad] (the stop's),
        hook_stiffness_ratio, hook_damping_ratio: the hook's as multiples of the stop's [-],
        latch_damping_depth d: the latch damping grows as x / (x + d) with the overlap x [rad]
        (0: full damping at contact), latch_free_play g_L [rad], latch_overtravel delta_e: how far
        past the lock angle the pin drops in [rad], latch_dwell tau_e: how long the hinge must stay
        there first [s] (MODEL.md §7), ccl_pulley_radius r_p [m], ccl_pretension T_0 of each cable
        (negative: slack) [N] and ccl_width (the slack corner's smoothing) [N m] for the tension-only
        cable loop (``Config(ccl="cables")``),
        attitude_kp [N m/rad], attitude_kd [N m s/rad] (hub PD controller).
    Indices:
        settle_tolerance: stabilization band (seed 0.01) [rad]; impulse_window: length of the
        impulse window after latching (assumed 2 s) [s]; settle_window: window of the
        ``Config(settle_measure="window")`` stabilization criterion [s].
    Regularization (smoothed contact; the sharp law is the limit of zero widths):
        contact_width: penetration-onset width [m]; normal_epsilon: eccentricity floor in the
        normal direction [m]; friction_width: width of the friction ramp corners and of the
        sign function [m/s]; latch_width: width of the latch stop/hook corners [rad];
        impact_velocity_floor: lower bound on the remembered approach speed in the
        Lankarani-Nikravesh damping term [m/s]; hysteresis_width: width of the smooth max that
        keeps the Lankarani-Nikravesh damping factor non-negative [-].
    """

    hub_side: Float[ArrayLike, ""] = 1.0
    hub_mass: Float[ArrayLike, ""] = 100.0
    hub_inertia: Float[ArrayLike, ""] = 100.0 / 6.0
    panel_length: Float[ArrayLike, ""] = 1.0
    panel_width: Float[ArrayLike, ""] = 0.5
    panel_thickness: Float[ArrayLike, ""] = 0.01
    panel_density: Float[ArrayLike, ""] = 400.0
    panel_modulus: Float[ArrayLike, ""] = 4.0e9
    panel_damping: Float[ArrayLike, ""] = 3.0e-4
    journal_radius: Float[ArrayLike, ""] = 0.01
    bearing_radius: Float[ArrayLike, ""] = 0.01005
    journal_modulus: Float[ArrayLike, ""] = 207.0e9
    journal_poisson: Float[ArrayLike, ""] = 0.30
    bearing_modulus: Float[ArrayLike, ""] = 105.0e9
    bearing_poisson: Float[ArrayLike, ""] = 0.34
    restitution: Float[ArrayLike, ""] = 0.9
    friction: Float[ArrayLike, ""] = 0.1
    friction_v0: Float[ArrayLike, ""] = 1.0e-4
    friction_v1: Float[ArrayLike, ""] = 1.0e-3
    spring_ratio: Float[ArrayLike, " hinges"] = (1.0, 0.5)
    lock_angle: Float[ArrayLike, " hinges"] = (0.5 * math.pi, math.pi)
    ccl_stiffness: Float[ArrayLike, ""] = 50.0
    ccl_damping: Float[ArrayLike, ""] = 0.5
    latch_stiffness: Float[ArrayLike, ""] = 3.0e3
    latch_damping: Float[ArrayLike, ""] = 80.0
    latch_free_play: Float[ArrayLike, ""] = 0.03
    hook_stiffness_ratio: Float[ArrayLike, ""] = 1.0
    hook_damping_ratio: Float[ArrayLike, ""] = 1.0
    latch_damping_depth: Float[ArrayLike, ""] = 0.015
    latch_overtravel: Float[ArrayLike, ""] = 0.0
    latch_dwell: Float[ArrayLike, ""] = 0.0
    ccl_pulley_radius: Float[ArrayLike, ""] = 0.02
    ccl_pretension: Float[ArrayLike, ""] = 20.0
    ccl_width: Float[ArrayLike, ""] = 1.0e-4
    attitude_kp: Float[ArrayLike, ""] = 200.0
    attitude_kd: Float[ArrayLike, ""] = 100.0
    settle_tolerance: Float[ArrayLike, ""] = 0.01
    impulse_window: Float[ArrayLike, ""] = 2.0
    settle_window: Float[ArrayLike, ""] = 0.5
    contact_width: Float[ArrayLike, ""] = 1.0e-8
    normal_epsilon: Float[ArrayLike, ""] = 1.0e-10
    friction_width: Float[ArrayLike, ""] = 1.0e-5
    latch_width: Float[ArrayLike, ""] = 1.0e-5
    impact_velocity_floor: Float[ArrayLike, ""] = 1.0e-3
    hysteresis_width: Float[ArrayLike, ""] = 1.0e-3

    def replace(self, **changes) -> "Params":
        """A copy with the named fields changed (validated later, before compiling)."""
        return dataclasses.replace(self, **changes)

    @property
    def clearance(self) -> Float[Array, ""]:
        """Radial clearance c = R_B - R_J [m]."""
        return jnp.asarray(self.bearing_radius) - jnp.asarray(self.journal_radius)

    @property
    def contact_stiffness(self) -> Float[Array, ""]:
        """Hertzian stiffness of a journal in a bearing, K = 4/(3(s_J+s_B)) sqrt(R_J R_B/(R_B-R_J))
        [N/m^1.5], s_k = (1-nu_k^2)/E_k (Lankarani-Nikravesh; standard)."""
        sj = (1.0 - jnp.asarray(self.journal_poisson) ** 2) / self.journal_modulus
        sb = (1.0 - jnp.asarray(self.bearing_poisson) ** 2) / self.bearing_modulus
        rj, rb = jnp.asarray(self.journal_radius), jnp.asarray(self.bearing_radius)
        return 4.0 / (3.0 * (sj + sb)) * jnp.sqrt(rj * rb / (rb - rj))

    def as_dict(self) -> dict[str, float | list[float]]:
        """Every field by name, as plain Python numbers (for JSON)."""
        out: dict[str, float | list[float]] = {}
        for f in dataclasses.fields(self):
            v = np.asarray(getattr(self, f.name), dtype=float)
            out[f.name] = v.tolist() if v.ndim else float(v)
        return out

    @classmethod
    def from_dict(cls, values: dict[str, float | list[float]]) -> Params:
        """The inverse of :meth:`as_dict` (lists become tuples); fields not given keep their defaults."""
        return cls(**{k: tuple(float(x) for x in v) if isinstance(v, list) else float(v) for k, v in values.items()})


class Design(eqx.Module):
    """Design variables of the driving torsion spring (seed §3.4).

    stiffness: K of torsion spring 1 [N m/rad] (seed range 0.1-0.5); spring i has K * spring_ratio[i].
    residual_preload: theta_r, the preload angle left after latching [rad] (seed range 0.5-2.5 pi);
        the preload angle of spring i is theta_p,i = lock_angle[i] + theta_r.
    """

    stiffness: Float[ArrayLike, ""] = 0.2
    residual_preload: Float[ArrayLike, ""] = math.pi


_POSITIVE = (
    "hub_side", "hub_mass", "hub_inertia", "panel_length", "panel_width", "panel_thickness",
    "panel_density", "panel_modulus", "journal_radius", "bearing_radius", "journal_modulus",
    "bearing_modulus", "friction_v1", "settle_tolerance", "impulse_window", "contact_width",
    "normal_epsilon", "friction_width", "latch_width", "impact_velocity_floor", "hysteresis_width",
    "ccl_pulley_radius", "ccl_width", "settle_window",
)
_NONNEGATIVE = (
    "panel_damping", "friction", "friction_v0", "ccl_stiffness", "ccl_damping",
    "latch_stiffness", "latch_damping", "latch_free_play", "attitude_kp", "attitude_kd",
    "spring_ratio", "hook_stiffness_ratio", "hook_damping_ratio", "latch_damping_depth", "latch_overtravel",
    "latch_dwell",
)


def _check(name: str, value, ok, requirement: str) -> None:
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "iuf":  # not a string ("0.1"), None, a bool or an object, which float() would take
            raise TypeError
        v = raw.astype(float)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} = {value!r} is not a number (a {type(value).__name__})") from None
    if v.size == 0:
        raise InvalidParameterError(f"{name} = {value!r} holds no value")
    if not np.all(np.isfinite(v)):
        raise InvalidParameterError(f"{name} = {_fmt(v)} is not finite")
    if not np.all(ok(v)):
        raise InvalidParameterError(f"{name} = {_fmt(v)} must be {requirement}")


def _fmt(v: np.ndarray) -> str:
    return f"{float(v):g}" if v.ndim == 0 else np.array2string(v, precision=6)


def validate_params(params: Params, n_hinges: int | None = None) -> None:
    """Reject non-physical values with the parameter's name and value (runs before any compile).

    Works on batched fields too (every element is checked).
    """
    for f in dataclasses.fields(params):
        _check(f.name, getattr(params, f.name), lambda v: np.ones_like(v, bool), "finite")
    for name in _POSITIVE:
        _check(name, getattr(params, name), lambda v: v > 0, "> 0")
    for name in _NONNEGATIVE:
        _check(name, getattr(params, name), lambda v: v >= 0, ">= 0")
    for name in ("journal_poisson", "bearing_poisson"):
        _check(name, getattr(params, name), lambda v: (v >= 0) & (v < 0.5), "in [0, 0.5)")
    _check("restitution", params.restitution, lambda v: (v > 0) & (v <= 1), "in (0, 1]")
    rj = np.asarray(params.journal_radius, float)
    rb = np.asarray(params.bearing_radius, float)
    if not np.all(rb > rj):
        raise InvalidParameterError(
            f"bearing_radius = {_fmt(rb)} must exceed journal_radius = {_fmt(rj)} "
            "(the radial clearance R_B - R_J must be > 0)"
        )
    v0, v1 = np.asarray(params.friction_v0, float), np.asarray(params.friction_v1, float)
    if not np.all(v1 > v0):
        raise InvalidParameterError(
            f"friction_v1 = {_fmt(v1)} must exceed friction_v0 = {_fmt(v0)}"
        )
    if n_hinges is not None:
        for name in ("spring_ratio", "lock_angle"):
            shape = np.shape(getattr(params, name))
            if not shape or shape[-1] != n_hinges:
                raise InvalidParameterError(
                    f"{name} = {_fmt(np.asarray(getattr(params, name), float))} has shape {shape}; the "
                    f"configuration has {n_hinges} hinge{'s' if n_hinges != 1 else ''}, one value each"
                )
    _check("lock_angle", params.lock_angle, lambda v: v > 0, "> 0")
    # A hinge angle is measured within pi of half its lock angle (ArraySystem.hinge_angles), so the folded hinge (0)
    # and the furthest latched one (lock angle + overtravel + free play) must both lie inside that window.
    reach = np.asarray(params.latch_overtravel, float) + np.asarray(params.latch_free_play, float)
    reach = reach[..., None] if reach.ndim else reach  # a batch of scalars against the batch's per-hinge rows
    _check("lock_angle", params.lock_angle, lambda v: 0.5 * v + reach < math.pi,
           f"< 2 pi - 2 (latch_overtravel + latch_free_play) = {_fmt(2 * math.pi - 2 * reach)} rad (hinge angles "
           "are measured within pi of half the lock angle: a larger one would read the folded hinge as a turn)")


def validate_design(design: Design) -> None:
    """Reject non-positive stiffness or a negative or non-finite residual preload."""
    _check("stiffness", design.stiffness, lambda v: v > 0, "> 0")
    _check("residual_preload", design.residual_preload, lambda v: v >= 0, ">= 0")


#: Dimensions of one design's value of each field (0 for scalars, 1 for the per-hinge vectors).
FIELD_NDIM = {f.name: np.ndim(f.default) for f in dataclasses.fields(Params)}


def validate_single(params: Params, design: Design) -> None:
    """Refuse batched values where one design is simulated (outside ``vmap``): each design field a scalar,
    each Params field its own shape (a scalar, or one value per hinge), naming the field."""
    for name in ("stiffness", "residual_preload"):
        shape = np.shape(getattr(design, name))
        if shape != ():
            raise InvalidParameterError(f"design {name} has shape {shape}; one run takes a scalar (use jax.vmap, "
                                        "or jaxarray.sweep, for several designs)")
    for name, ndim in FIELD_NDIM.items():
        shape = np.shape(getattr(params, name))
        if len(shape) != ndim:
            want = "a scalar" if ndim == 0 else "one value per hinge"
            raise InvalidParameterError(f"{name} has shape {shape}; one run takes {want} (use jax.vmap, or "
                                        "jaxarray.sweep, to batch)")
