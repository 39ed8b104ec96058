"""Revolute joints: the clearance joint (contact force law) and the ideal (pinned) joint."""

from .clearance import (
    ContactForce,
    clearance_force,
    clearance_force_jacobian,
    contact_potential,
    friction_ratio,
    penetration,
    slip_force,
    slip_rate,
    update_impact_velocity,
)
from .ideal import ideal_joint_constraint

__all__ = [
    "ContactForce",
    "clearance_force",
    "clearance_force_jacobian",
    "friction_ratio",
    "contact_potential",
    "ideal_joint_constraint",
    "penetration",
    "slip_force",
    "slip_rate",
    "update_impact_velocity",
]
