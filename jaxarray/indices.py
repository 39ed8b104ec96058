"""Evaluation indices of a run (MODEL.md §4; seed §4.1), as JAX functions that vmap.

- latch time T_l: when the last latch engaged [s];
- stabilization time T_s = t_s - T_l, t_s the earliest sample time >= T_l after which every chord
  angle psi_i stays within ``settle_tolerance`` of its lock angle to the end of the run [s];
- F_max: peak normal contact force at either joint over the whole run [N];
- impulse sum: ``sum_k int_{T_l}^{T_l + window} F_Nk dt`` [N s] (window = ``impulse_window``);
- maximum lock torque: peak |latch torque| over the run [N m].

A value that does not exist is NaN and its reason is a bit of ``status``: a failed (diverged)
run gives NaN everywhere.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .params import Params
from .simulate import Result

__all__ = ["Indices", "compute_indices", "FAILED", "NOT_LATCHED", "NOT_SETTLED", "WINDOW_TRUNCATED",
           "describe_status"]

FAILED = 1
NOT_LATCHED = 2
NOT_SETTLED = 4
WINDOW_TRUNCATED = 8

_MESSAGES = {
    FAILED: "the run diverged",
    NOT_LATCHED: "not every latch engaged",
    NOT_SETTLED: "the panels did not settle before the end of the run",
    WINDOW_TRUNCATED: "the impulse window extends past the end of the run",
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
    return [msg for bit, msg in _MESSAGES.items() if status & bit]


def _interp_columns(t, x, tq):
    return jnp.stack([jnp.interp(tq, t, x[:, k]) for k in range(x.shape[1])], -1)


@jax.jit
def compute_indices(result: Result, params: Params) -> Indices:
    """Indices of one run (vmap for a batch)."""
    nan = jnp.nan
    t = result.t
    t_end = t[-1]
    latch = jnp.max(result.latch_time)
    latched = jnp.all(~jnp.isnan(result.latch_time))
    failed = result.failed

    lock = jnp.asarray(params.lock_angle)
    outside = jnp.any(jnp.abs(result.psi - lock) > params.settle_tolerance, axis=-1) & (t >= latch)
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

    status = (jnp.where(failed, FAILED, 0) | jnp.where(latched, 0, NOT_LATCHED)
              | jnp.where(settled | ~latched, 0, NOT_SETTLED)
              | jnp.where(truncated & latched, WINDOW_TRUNCATED, 0))
    bad = failed
    return Indices(
        latch_time=jnp.where(bad | ~latched, nan, latch),
        stabilization_time=jnp.where(bad, nan, stab),
        max_contact_force=jnp.where(bad, nan, f_max),
        impulse_sum=jnp.where(bad, nan, impulse),
        max_lock_torque=jnp.where(bad, nan, lock_max),
        status=status.astype(jnp.int32),
    )
