"""Ideal revolute joint: the journal centre pinned to the bearing centre, ``r_J - r_B = 0``."""

from __future__ import annotations

from jaxtyping import Array, Float


def ideal_joint_constraint(journal: Float[Array, "2"], bearing: Float[Array, "2"]) -> Float[Array, "2"]:
    """Two holonomic constraints of a pinned joint [m]; their multipliers are the reaction force."""
    return journal - bearing
