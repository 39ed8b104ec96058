"""Evaluation indices of a run (MODEL.md §4; seed §4.1), as JAX functions that vmap.

- latch time T_l: when the last latch engaged [s];
- stabilization time T_s = t_s - T_l, t_s the earliest sample time >= T_l after which every chord
  angle psi_i stays within ``settle_tolerance`` of its lock angle to the end of the run [s]
  (``Config.settle_angle`` and ``Config.settle_measure`` choose other angles and "changes");
- F_max: peak normal contact force at either joint over the whole run [N];
- impulse sum: ``sum_k int_{T_l}^{T_l + window} F_Nk dt`` [N s] (window = ``impulse_window``);
- maximum lock torque: peak |latch torque| over the run [N m].

A value that does not exist is NaN and its reason is a bit of ``status``: a failed (diverged)
run gives NaN everywhere. One bit is a warning only (the indices stay): ``ENERGY_ROSE``, the total mechanical
energy rose above its initial value by more than :data:`ENERGY_RISE_TOLERANCE` of it at some sample. The model
only stores or dissipates energy (springs, cable loop, latches, contact and the controller's K_p term are
potentials; every damping, friction and the LN hysteresis dissipate), so such a rise is numerical: an impact
under-resolved by the time step (e.g. rigid panels, clearance joints, no dissipation, dt 1e-4 s: 11 E0 in 0.2 s,
``tests/test_integrator.py``), which no Newton test sees; rerun with a smaller ``dt``. The one modelled source is
a latch engaging with a very wide corner (see the tolerance).

:func:`smooth_indices` gives the same five indices as differentiable functions of the trajectory
(for :mod:`jaxarray.sensitivity`): interpolated crossing and exit times, p-norm soft maxima and a
sigmoid impulse window; see its docstring for each form and its bound against the plain index.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .config import Config
from .params import Params
from .simulate import Result

__all__ = ["Indices", "compute_indices", "settle_angles", "settle_excursion", "smooth_indices", "soft_max",
           "FAILED", "NOT_LATCHED", "NOT_SETTLED", "WINDOW_TRUNCATED", "ENERGY_ROSE", "ENERGY_RISE_TOLERANCE",
           "describe_status", "INDEX_NAMES",
           "INDEX_UNITS", "INDEX_LABELS", "INDEX_SYMBOLS", "INDEX_TEX", "UNIT_TEXT", "index_label", "STATUS_MESSAGES"]

#: The evaluation indices stored per design, in table order, with their SI units, labels and symbols.
INDEX_NAMES = ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum", "max_lock_torque")
INDEX_UNITS = {"latch_time": "s", "stabilization_time": "s", "max_contact_force": "N", "impulse_sum": "N s",
               "max_lock_torque": "N m"}
INDEX_LABELS = {"latch_time": "latch time", "stabilization_time": "stabilization time",
                "max_contact_force": "max contact force", "impulse_sum": "impulse sum",
                "max_lock_torque": "max lock torque"}
#: Plain-text symbols (tables, reports) and their matplotlib math forms (figures).
INDEX_SYMBOLS = {"latch_time": "T_l", "stabilization_time": "T_s", "max_contact_force": "F_max",
                 "impulse_sum": "I_sum", "max_lock_torque": "M_lock"}
INDEX_TEX = {"latch_time": "$T_l$", "stabilization_time": "$T_s$", "max_contact_force": "$F_{max}$",
             "impulse_sum": r"$I_\Sigma$", "max_lock_torque": r"$M_{lock}$"}
#: Units as figures print them.
UNIT_TEXT = {"N m": "N·m", "N s": "N·s", "N m/rad": "N·m/rad"}


def index_label(name: str, symbol: bool = False) -> str:
    """``"latch time [s]"`` (with ``symbol``: ``"latch time $T_l$ [s]"``): the index name with its unit."""
    unit = INDEX_UNITS[name]
    text = INDEX_LABELS.get(name, name.replace("_", " "))
    if symbol and name in INDEX_TEX:
        text += " " + INDEX_TEX[name]
    return f"{text} [{UNIT_TEXT.get(unit, unit)}]"

FAILED = 1
NOT_LATCHED = 2
NOT_SETTLED = 4
WINDOW_TRUNCATED = 8
ENERGY_ROSE = 16
#: Share of the initial energy by which the sampled total energy may exceed it before ENERGY_ROSE is set. The
#: dissipative runs of the study's test preset never exceeded their start (a probe); lossless runs with rho_inf = 1
#: drift by 4e-4-6e-4 at the contact step (two regenerations of benchmarks/results/verification.json). A latch
#: engaging switches its stop's potential on at once, 1/2 K_L (w ln 2)^2 for a corner width w = latch_width: nothing
#: at the default 1e-5 rad, 1.0 % of E0 per latch in the sensitivity tests' widest smoothing (1e-2 rad, measured),
#: which the tolerance leaves alone.
ENERGY_RISE_TOLERANCE = 0.1

STATUS_MESSAGES = {
    FAILED: "the run diverged",
    NOT_LATCHED: "not every latch engaged",
    NOT_SETTLED: "the panels did not settle before the end of the run",
    WINDOW_TRUNCATED: "the impulse window extends past the end of the run",
    ENERGY_ROSE: f"the total energy rose by more than {ENERGY_RISE_TOLERANCE:.0%} of its initial value (numerical, "
                 "an under-resolved impact: try a smaller dt; or a latch_width so wide that engaging adds energy)",
}


class Indices(eqx.Module):
    """The four indices of the seed plus the conventional lock torque, and a status bit set."""

    latch_time: Float[Array, ""]
    stabilization_time: Float[Array, ""]
    max_contact_force: Float[Array, ""]
    impulse_sum: Float[Array, ""]
    max_lock_torque: Float[Array, ""]
    status: Int[Array, ""]

    def as_dict(self) -> dict:
        """Plain Python values; NaN becomes None (JSON null)."""
        out = {}
        for name in ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum",
                     "max_lock_torque"):
            v = float(getattr(self, name))
            out[name] = None if v != v else v
        out["status"] = int(self.status)
        out["status_text"] = describe_status(int(self.status))
        return out


def describe_status(status: int) -> list[str]:
    """The reasons encoded in a status bit set."""
    return [msg for bit, msg in STATUS_MESSAGES.items() if status & bit]


def _interp_columns(t, x, tq):
    return jnp.stack([jnp.interp(tq, t, x[:, k]) for k in range(x.shape[1])], -1)


def settle_angles(result: Result, params: Params, angle: str = "chord") -> Float[Array, "n h"]:
    """Deviation of the watched angle from its deployed value per sample and panel [rad]:
    ``"chord"`` psi_i - theta_L,i; ``"hinge"`` theta_i - theta_L,i; ``"absolute"``: panel i's chord
    direction in space minus its deployed direction, ``phi + sum_{k<=i} s_k (psi_k - theta_L,k)`` with
    s_k = +1, -1, ... the hinges' deployment senses (accordion fold)."""
    lock = jnp.asarray(params.lock_angle)
    if angle == "hinge":
        return result.theta - lock
    dev = result.psi - lock
    if angle == "chord":
        return dev
    sign = jnp.where(jnp.arange(dev.shape[-1]) % 2 == 0, 1.0, -1.0)
    return result.phi[:, None] + jnp.cumsum(sign * dev, axis=-1)


def settle_excursion(result: Result, params: Params, angle: str = "chord",
                     measure: str = "lock") -> Float[Array, " n"]:
    """Per sample, the largest "angle change" over the panels that the stabilization band bounds
    [rad]: ``"lock"`` |deviation from the deployed value|, ``"final"`` |change from the run's last
    sample|, ``"window"`` the range (max - min) over the window ``[t, t + settle_window]`` (truncated
    at the end of the run)."""
    dev = settle_angles(result, params, angle)
    if measure == "lock":
        return jnp.max(jnp.abs(dev), axis=-1)
    if measure == "final":
        return jnp.max(jnp.abs(dev - dev[-1]), axis=-1)
    dt = result.t[1] - result.t[0]
    n = dev.shape[0]
    span = jnp.clip(jnp.floor(jnp.asarray(params.settle_window) / dt + 1e-9).astype(jnp.int32) + 1, 1, n)
    hi, lo = _sparse_table(dev, jnp.maximum), _sparse_table(dev, jnp.minimum)
    return jnp.max(_range_query(hi, span, jnp.maximum) - _range_query(lo, span, jnp.minimum), axis=-1)


def _sparse_table(x, op):
    """Levels ``T[j, k] = op(x[k : k + 2^j])`` (windows cut at the end) for j = 0 .. ceil(log2 n)."""
    n = x.shape[0]
    levels = [x]
    width = 1
    while width < n:
        prev = levels[-1]
        shifted = jnp.concatenate([prev[width:], prev[-1:].repeat(width, axis=0)])
        levels.append(op(prev, shifted))
        width *= 2
    return jnp.stack(levels)


def _range_query(table, span, op):
    """``op`` over the ``span`` samples from each sample on (cut at the end), from a sparse table."""
    n = table.shape[1]
    level = jnp.floor(jnp.log2(span.astype(float)) + 1e-9).astype(jnp.int32)
    tab = table[level]
    k = jnp.arange(n)
    right = jnp.clip(k + span - 2**level, 0, n - 1)
    return op(tab, tab[right])


@functools.partial(jax.jit, static_argnames="config")
def compute_indices(result: Result, params: Params, config: Config | None = None) -> Indices:
    """Indices of one run (vmap for a batch); ``config`` supplies the stabilization criterion
    (``settle_angle``, ``settle_measure``; default MODEL.md §4's chord deviation from the lock angle)."""
    config = Config() if config is None else config
    nan = jnp.nan
    t = result.t
    t_end = t[-1]
    latch = jnp.max(result.latch_time)
    latched = jnp.all(~jnp.isnan(result.latch_time))
    failed = result.failed

    excursion = settle_excursion(result, params, config.settle_angle, config.settle_measure)
    outside = (excursion > params.settle_tolerance) & (t >= latch)
    idx = jnp.arange(t.shape[0])
    last_out = jnp.max(jnp.where(outside, idx, -1))
    settled = last_out < t.shape[0] - 1
    t_s = jnp.where(last_out >= 0, t[jnp.clip(last_out + 1, 0, t.shape[0] - 1)], latch)
    t_s = jnp.maximum(t_s, latch)
    stab = jnp.where(settled & latched, t_s - latch, nan)

    f_max = jnp.max(result.contact_force_peak)
    window_end = latch + params.impulse_window
    truncated = window_end > t_end + 1e-12
    c = _interp_columns(t, result.impulse, jnp.stack([latch, jnp.minimum(window_end, t_end)]))
    impulse = jnp.where(latched & ~truncated, jnp.sum(c[1] - c[0]), nan)
    lock_max = jnp.max(result.lock_torque_peak)

    rose = jnp.max(result.energy - result.energy[0]) > ENERGY_RISE_TOLERANCE * jnp.abs(result.energy[0])
    status = (jnp.where(failed, FAILED, 0) | jnp.where(latched, 0, NOT_LATCHED)
              | jnp.where(settled | ~latched, 0, NOT_SETTLED)
              | jnp.where(truncated & latched, WINDOW_TRUNCATED, 0)
              | jnp.where(rose & ~failed, ENERGY_ROSE, 0))
    bad = failed
    return Indices(
        latch_time=jnp.where(bad | ~latched, nan, latch),
        stabilization_time=jnp.where(bad, nan, stab),
        max_contact_force=jnp.where(bad, nan, f_max),
        impulse_sum=jnp.where(bad, nan, impulse),
        max_lock_torque=jnp.where(bad, nan, lock_max),
        status=status.astype(jnp.int32),
    )


def soft_max(x: Float[Array, " n"], temperature: float) -> Float[Array, ""]:
    """Log-sum-exp soft maximum ``T log sum_i exp(x_i / T)``; lies in [max x, max x + T ln n]."""
    return temperature * jax.nn.logsumexp(jnp.asarray(x) / temperature)


def _soft_max_positive(x, temperature):
    """p-norm ``(sum_i x_i^p)^(1/p)``, p = 1 / temperature, of positive x (log-sum-exp of log x)."""
    return jnp.exp(soft_max(jnp.log(jnp.maximum(x, 1e-300)), temperature))


def _window_weights(t, start, length, width):
    """Mean over each output interval [t_k-1, t_k] of the window ``sigmoid((t - start) / width) -
    sigmoid((t - start - length) / width)`` (exact: the integral of a sigmoid is a softplus)."""
    def integral(u):
        return width * (jax.nn.softplus((u - start) / width) - jax.nn.softplus((u - start - length) / width))
    return (integral(t[1:]) - integral(t[:-1])) / (t[1:] - t[:-1])


@functools.partial(jax.jit, static_argnames="config")
def smooth_indices(result: Result, params: Params, latch_temperature: float = 1.0e-4,
                   window_width: float = 1.0e-3, config: Config | None = None) -> Indices:
    """Indices of one run as differentiable (piecewise smooth) functions of the trajectory.

    - latch time: soft maximum (log-sum-exp, temperature ``latch_temperature`` [s]) over hinges of
      the crossing times interpolated within the crossing step (``Result.latch_time_interpolated``);
      it exceeds the plain index by at most ``latch_temperature * ln(n_hinges)`` and is below it by
      less than one time step ``dt``.
    - stabilization time: last exit of the settling excursion (``config``'s criterion, as
      :func:`compute_indices`; default max_i |psi_i - lock_i|) from the band ``settle_tolerance``,
      interpolated linearly between the samples around it, minus the smooth latch time; it is below
      the plain index (which takes the sample after the exit) by less than one output interval.
      Piecewise only: it jumps where an oscillation peak crosses the band.
    - F_max and max lock torque: p-norm over every step and joint/hinge (p = 1 /
      ``result.softmax_temperature``, Result.contact_force_softmax / lock_torque_softmax); between
      the plain peak and ``(n_steps + 1)^(1/p) n_j^(1/p)`` times it.
    - impulse sum: ``sum_k int w(t) F_Nk dt`` with the window ``w = sigmoid((t - T_l) / s) -
      sigmoid((t - T_l - window) / s)``, s = ``window_width`` [s], the force taken constant over each
      output interval (as the plain index's interpolation of the cumulative impulse does); it tends
      to the plain index as s -> 0 and T_l -> the plain latch time.
    The status bits and NaNs are those of :func:`compute_indices`.
    """
    config = Config() if config is None else config
    plain = compute_indices(result, params, config)
    nan = jnp.nan
    t = result.t
    latch = soft_max(result.latch_time_interpolated, latch_temperature)
    latched = jnp.all(~jnp.isnan(result.latch_time_interpolated))
    latch_ok = jnp.where(latched, latch, 0.0)

    dev = settle_excursion(result, params, config.settle_angle, config.settle_measure)
    outside = (dev > params.settle_tolerance) & (t >= latch_ok)
    idx = jnp.arange(t.shape[0])
    last_out = jnp.max(jnp.where(outside, idx, -1))
    k = jnp.clip(last_out, 0, t.shape[0] - 2)
    drop = dev[k] - dev[k + 1]
    frac = jnp.clip((dev[k] - params.settle_tolerance) / jnp.where(drop > 0, drop, 1.0), 0.0, 1.0)
    t_exit = jnp.where(last_out >= 0, t[k] + frac * (t[k + 1] - t[k]), latch_ok)
    stab = jnp.maximum(t_exit, latch_ok) - latch_ok

    f_max = _soft_max_positive(result.contact_force_softmax[-1], result.softmax_temperature)
    lock_max = _soft_max_positive(result.lock_torque_softmax[-1], result.softmax_temperature)
    weights = _window_weights(t, latch_ok, params.impulse_window, window_width)
    interval_impulse = jnp.sum(result.impulse[1:] - result.impulse[:-1], axis=-1)
    impulse = jnp.sum(weights * interval_impulse)

    def keep(value, plain_value):
        return jnp.where(jnp.isnan(plain_value), nan, value)

    def peak(value, plain_value):  # every step's value 0 (e.g. no latch engaged): the p-norm is 0, not the log floor
        return keep(jnp.where(plain_value == 0, 0.0, value), plain_value)

    return Indices(
        latch_time=jnp.where(latched & ~result.failed, latch, nan),
        stabilization_time=keep(stab, plain.stabilization_time),
        max_contact_force=peak(f_max, plain.max_contact_force),
        impulse_sum=keep(impulse, plain.impulse_sum),
        max_lock_torque=peak(lock_max, plain.max_lock_torque),
        status=plain.status,
    )
