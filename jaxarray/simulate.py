"""``simulate(params, design, config)``: one deployment, a pure function of arrays.

Nested ``lax.scan``: the outermost over refreshes of the iteration matrix (every
``config.outputs_per_refresh`` output samples), the middle one over output samples, the inner over
time steps. Peak contact force, peak lock torque and the contact impulse are accumulated at every
step, so indices computed from the samples do not miss short impacts. A run whose state turns
non-finite or whose Newton correction stays above ``config.newton_tol`` is frozen and flagged with
the time it failed.

For the smooth indices (:func:`jaxarray.indices.smooth_indices`), when a ``softmax_temperature`` is
given, the steps also accumulate a soft maximum of the contact force and of |lock torque| (the
p-norm over all steps, p = 1 / ``softmax_temperature``, kept as a running log-sum-exp of
``log(F) / temperature``) and the latch crossing times interpolated linearly within the crossing
step (without one, the hot path does none of this and those outputs are NaN). ``checkpoint=True``
rematerializes each refresh interval (``jax.checkpoint`` around the outermost scan's body), so
reverse-mode differentiation stores only the carries at the refreshes.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .config import Config, warn_undamped_contact
from .integrators import AlphaState, GeneralizedAlpha, IterationMatrix
from .integrators.generalized_alpha import StepProblem
from .params import Design, InvalidParameterError, Params, validate_design, validate_params, validate_single
from .system import ArraySystem, MechanismState

__all__ = ["Result", "simulate", "simulate_unchecked", "step_problem"]


class Result(eqx.Module):
    """Sampled outputs of one run (leading axis: samples, ``n_outputs + 1`` including t = 0).

    t [s]; theta: hinge angles (n, h) [rad]; psi: chord angles (n, h) [rad]; phi: hub angle [rad];
    contact_force: normal contact force at each joint (n, j) [N] (the reaction force for ideal
    joints); contact_force_peak: its maximum over the preceding output interval [N];
    impulse: cumulative integral of contact_force from t = 0 (n, j) [N s];
    lock_torque (n, h) [N m] and lock_torque_peak (max |.| over the interval); ccl_torque:
    cable-loop torque (n, h - 1) [N m]; energy: total mechanical energy [J]; angular_momentum: total angular
    momentum about the origin [kg m^2/s] (:meth:`jaxarray.ArraySystem.angular_momentum`).
    latch_time: time each latch engaged [s] (NaN if never); failed: the run diverged;
    failure_time [s] (NaN if not failed); newton_correction: largest final Newton correction [m];
    newton_iterations: mean Newton iterations per step.
    Smooth-index inputs: contact_force_softmax (n, j) [N] and lock_torque_softmax (n, h) [N m]:
    the p-norm ``(sum_k x_k^p)^(1/p)`` over every step up to the sample (p = 1 / softmax_temperature;
    it lies in [max_k x_k, N^(1/p) max_k x_k] for N steps); latch_time_interpolated (h,) [s]: the
    time theta_i crosses its lock angle, linear within the crossing step (NaN if never);
    softmax_temperature [-]. All four are NaN unless ``simulate`` was given a softmax_temperature.
    q: the generalized coordinates at each sample (n, c), c = ``ArraySystem(config).n_coords``, laid out
    as :meth:`jaxarray.ArraySystem.initial_coords`: the hub's NCF points r_i (centre), r_j [m] (4), then
    each panel's own coordinates: an ANCF panel's nodes (position [m], slope dr/dx [-]; 4 per node), a
    rigid NCF panel's root and tip points [m] (4). Positions and eccentricities follow from it
    (:mod:`jaxarray.kinematics`).
    """

    t: Float[Array, " n"]
    theta: Float[Array, "n h"]
    psi: Float[Array, "n h"]
    phi: Float[Array, " n"]
    contact_force: Float[Array, "n j"]
    contact_force_peak: Float[Array, "n j"]
    impulse: Float[Array, "n j"]
    lock_torque: Float[Array, "n h"]
    lock_torque_peak: Float[Array, "n h"]
    ccl_torque: Float[Array, "n l"]
    energy: Float[Array, " n"]
    angular_momentum: Float[Array, " n"]
    latch_time: Float[Array, " h"]
    failed: Bool[Array, ""]
    failure_time: Float[Array, ""]
    newton_correction: Float[Array, ""]
    newton_iterations: Float[Array, ""]
    contact_force_softmax: Float[Array, "n j"]
    lock_torque_softmax: Float[Array, "n h"]
    latch_time_interpolated: Float[Array, " h"]
    softmax_temperature: Float[Array, ""]
    q: Float[Array, "n c"]


class _Carry(eqx.Module):
    alpha: AlphaState
    mech: MechanismState
    failed: Bool[Array, ""]
    failure_time: Float[Array, ""]
    newton: Float[Array, ""]
    iterations: Float[Array, ""]
    force: Float[Array, " j"]
    peak_force: Float[Array, " j"]
    impulse: Float[Array, " j"]
    lock: Float[Array, " h"]
    peak_lock: Float[Array, " h"]
    ccl: Float[Array, " l"]
    theta: Float[Array, " h"]
    latch_cross: Float[Array, " h"]
    force_lse: Float[Array, " j"]
    lock_lse: Float[Array, " h"]


_LOG_FLOOR = 1e-300


def _log_power(x, temperature):
    """``log(x) / temperature`` with x floored at 1e-300 (so a zero force has a finite log)."""
    return jnp.log(jnp.maximum(x, _LOG_FLOOR)) / temperature


def _is_concrete(tree) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def simulate(params: Params, design: Design, config: Config | None = None, *, checkpoint: bool = False,
             softmax_temperature: float | None = None) -> Result:
    """Simulate one deployment. Values are validated first when they are concrete (not traced).

    Compiles once per ``config`` (default: ``Config()``) and ``checkpoint``; vmap over any field of
    ``params`` or ``design``. checkpoint: rematerialize each refresh interval in reverse mode (memory
    ~ one carry per refresh instead of every step's residuals). softmax_temperature: 1/p of
    the p-norm soft maxima in the Result [-] (> 0; e.g. 1e-3); None (default): no smooth outputs.
    """
    config = Config() if config is None else config
    if _is_concrete((params, design)):
        validate_params(params, n_hinges=config.n_panels)
        validate_design(design)
        validate_single(params, design)
        warn_undamped_contact(config, params)
    if softmax_temperature is not None and _is_concrete(softmax_temperature):
        t = float(softmax_temperature)
        if not (t > 0 and t == t and t != float("inf")):
            raise InvalidParameterError(f"softmax_temperature = {t!r} must be a finite number > 0")
    return simulate_unchecked(params, design, config, checkpoint=checkpoint, softmax_temperature=softmax_temperature)


def step_problem(system: ArraySystem, params: Params, design: Design, mech: MechanismState) -> StepProblem:
    """The integrator's view of one step: mass matrix, forces, constraints and the mechanism interface,
    with the mechanism state ``mech`` frozen over the step."""
    return StepProblem(
        mass=system.mass_matrix(params),
        internal_force=lambda q, v: system.internal_force(q, v, params),
        constraints=lambda q: system.constraints(q, params),
        interface=lambda q: system.interface(q, params),
        interface_force=lambda s, sd: system.mechanism_forces(s, sd, mech, params, design).f,
        interface_jacobians=lambda s, sd: system.mechanism_jacobians(s, sd, mech, params, design),
        fast_jacobians=lambda s, sd: system.joint_jacobians(s, sd, mech, params, design),
        fast=system.n_fast,
        internal_jacobians=lambda q, v: system.internal_jacobians(q, v, params),
        mass_product=lambda a: system.mass_product(a, params),
        blocks=system.kkt_blocks,
        coordinate_blocks=system.body_blocks,
    )


def _joint_forces(system: ArraySystem, out, lam) -> Array:
    """Normal contact force per joint, or the reaction-force magnitude of ideal joints."""
    if system.clearance:
        return out.contact_normal
    pairs = lam[system.n_constraints - 2 * system.n_hinges:].reshape(system.n_hinges, 2)
    return jnp.sqrt(jnp.sum(pairs**2, axis=-1))


@functools.partial(jax.jit, static_argnums=2, static_argnames="checkpoint")
def simulate_unchecked(params: Params, design: Design, config: Config, checkpoint: bool = False,
                       softmax_temperature: float | None = None) -> Result:
    """:func:`simulate` without the validation of concrete values: the jitted program itself, for callers
    that validate a whole batch once (sweeps, sensitivities, benchmarks) and vmap this function."""
    system = ArraySystem(config)
    integ = GeneralizedAlpha(h=config.dt, rho_inf=config.rho_inf, iterations=config.newton_iterations,
                             max_iterations=config.newton_max_iterations, tol=config.newton_stop_tol,
                             stop=config.newton_stop, start=config.newton_start)
    h, nsub = config.dt, config.steps_per_output
    dtype = jnp.result_type(float)

    q0 = system.initial_coords(params)
    v0 = jnp.zeros_like(q0)
    mech0 = system.initial_mechanism_state(params)
    alpha0 = integ.init(step_problem(system, params, design, mech0), q0, v0)
    out0 = system.mechanism_output(q0, v0, mech0, params, design)
    f0 = _joint_forces(system, out0, alpha0.lam)
    zeros_j = jnp.zeros_like(f0)
    smooth = softmax_temperature is not None
    temp = jnp.asarray(softmax_temperature if smooth else jnp.nan, dtype)
    hinge = lambda x: system.hinge_angles(x, params)  # noqa: E731
    lock_angle = jnp.asarray(params.lock_angle)
    carry0 = _Carry(alpha=alpha0, mech=mech0, failed=jnp.array(False), failure_time=jnp.array(jnp.nan, dtype),
                    newton=jnp.zeros((), dtype), iterations=jnp.zeros((), dtype), force=f0, peak_force=f0,
                    impulse=zeros_j,
                    lock=out0.lock_torque, peak_lock=jnp.abs(out0.lock_torque), ccl=out0.ccl_torque,
                    theta=hinge(q0), latch_cross=mech0.latch_time, force_lse=_log_power(f0, temp),
                    lock_lse=_log_power(jnp.abs(out0.lock_torque), temp))

    def one_step(matrix, carry: _Carry, step_index):
        t_new = (step_index + 1) * h
        problem = step_problem(system, params, design, carry.mech)
        alpha, dq, taken = integ.step(problem, carry.alpha, matrix, active=~carry.failed)
        mech = system.update_mechanism_state(carry.mech, alpha.q, alpha.v, t_new, params, h)
        out = system.mechanism_output(alpha.q, alpha.v, mech, params, design)
        force = _joint_forces(system, out, alpha.lam)
        finite = jnp.all(jnp.isfinite(alpha.q) & jnp.isfinite(alpha.v)) & jnp.all(jnp.isfinite(force))
        ok = finite & (dq <= config.newton_tol) & ~carry.failed
        keep = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new, old)  # noqa: E731
        if smooth:
            theta = hinge(alpha.q)
            crossed = ok & mech.hooked & ~carry.mech.hooked
            rise = theta - carry.theta
            safe = jnp.where(jnp.abs(rise) > 0, rise, 1.0)
            frac = jnp.clip((lock_angle - carry.theta) / safe, 0.0, 1.0)
            smooth_carry = dict(
                theta=jnp.where(ok, theta, carry.theta),
                latch_cross=jnp.where(crossed, t_new - h + frac * h, carry.latch_cross),
                force_lse=jnp.where(ok, jnp.logaddexp(carry.force_lse, _log_power(force, temp)), carry.force_lse),
                lock_lse=jnp.where(ok, jnp.logaddexp(carry.lock_lse, _log_power(jnp.abs(out.lock_torque), temp)),
                                   carry.lock_lse))
        else:
            smooth_carry = dict(theta=carry.theta, latch_cross=carry.latch_cross, force_lse=carry.force_lse,
                                lock_lse=carry.lock_lse)
        return _Carry(
            alpha=keep(alpha, carry.alpha),
            mech=keep(mech, carry.mech),
            failed=carry.failed | ~ok,
            failure_time=jnp.where(carry.failed | ok, carry.failure_time, t_new),
            newton=jnp.where(ok, jnp.maximum(carry.newton, dq), carry.newton),
            iterations=carry.iterations + taken,
            force=jnp.where(ok, force, carry.force),
            peak_force=jnp.where(ok, jnp.maximum(carry.peak_force, force), carry.peak_force),
            impulse=carry.impulse + jnp.where(ok, 0.5 * h * (force + carry.force), 0.0),
            lock=jnp.where(ok, out.lock_torque, carry.lock),
            peak_lock=jnp.where(ok, jnp.maximum(carry.peak_lock, jnp.abs(out.lock_torque)), carry.peak_lock),
            ccl=jnp.where(ok, out.ccl_torque, carry.ccl),
            **smooth_carry,
        )

    def sample(carry: _Carry):
        a = carry.alpha
        return dict(
            theta=system.hinge_angles(a.q, params), psi=system.chord_angles(a.q, params),
            phi=system.hub_angle(a.q), contact_force=carry.force, contact_force_peak=carry.peak_force,
            impulse=carry.impulse, lock_torque=carry.lock, lock_torque_peak=carry.peak_lock,
            ccl_torque=carry.ccl, energy=system.energy(a.q, a.v, carry.mech, params, design),
            angular_momentum=system.angular_momentum(a.q, a.v, params),
            contact_force_softmax=jnp.exp(temp * carry.force_lse),
            lock_torque_softmax=jnp.exp(temp * carry.lock_lse),
            q=a.q,
        )

    def one_output(matrix: IterationMatrix, carry: _Carry, k):
        carry = eqx.tree_at(lambda c: (c.peak_force, c.peak_lock), carry, (carry.force, jnp.abs(carry.lock)))
        carry, _ = jax.lax.scan(lambda c, i: (one_step(matrix, c, i), None), carry,
                                k * nsub + jnp.arange(nsub))
        return carry, sample(carry)

    every = config.outputs_per_refresh

    def one_refresh(carry: _Carry, g):
        matrix = integ.iteration_matrix(step_problem(system, params, design, carry.mech), carry.alpha)
        return jax.lax.scan(lambda c, k: one_output(matrix, c, k), carry, g * every + jnp.arange(every))

    # Every carry leaf takes the batch axis of the design from the start (select(p, x, x) is x; XLA drops it), so
    # under vmap the scans' batching fixpoint converges in one pass instead of re-batching the bodies.
    # Likewise every floating carry leaf takes a tangent under forward-mode AD with respect to K from the start
    # (x + 0 K K is x), so the scans' and loops' nonzero-tangent fixpoints also converge in one pass; its tangent
    # 0 (2 K dK) is batched like the designs too (that of 0 K, 0 dK, is not: vmap over jacfwd re-batched every scan).
    ref = jnp.asarray(design.stiffness)
    def batched(x):
        x = jnp.where(ref == ref, x, x)
        return x + 0.0 * ref * ref if jnp.issubdtype(x.dtype, jnp.floating) else x

    carry0 = jax.tree_util.tree_map(batched, carry0)
    first = sample(carry0)
    body = jax.checkpoint(one_refresh) if checkpoint else one_refresh
    final, samples = jax.lax.scan(body, carry0, jnp.arange(config.n_outputs // every))
    # (refreshes, outputs per refresh, ...) -> (outputs, ...); sizes spelt out, as a series can be empty (one panel
    # has no cable loop: ccl_torque is (outputs, 0)) and reshape cannot infer -1 from an empty array
    samples = jax.tree_util.tree_map(lambda x: x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:]), samples)
    series = {key: jnp.concatenate([first[key][None], samples[key]]) for key in first}
    return Result(
        t=jnp.arange(config.n_outputs + 1) * (nsub * h),
        latch_time=final.mech.latch_time,
        failed=final.failed,
        failure_time=final.failure_time,
        newton_correction=final.newton,
        newton_iterations=final.iterations / config.n_steps,
        latch_time_interpolated=final.latch_cross if smooth else jnp.full_like(final.latch_cross, jnp.nan),
        softmax_temperature=temp,
        **series,
    )
