"""Revolute joints: the clearance joint (contact force law) and the ideal (pinned) joint."""

from .clearance import (
    ContactForce,
    clearance_force,
    contact_potential,
    penetration,
    update_impact_velocity,
)
from .ideal import ideal_joint_constraint

__all__ = [
    "ContactForce",
    "clearance_force",
    "contact_potential",
    "ideal_joint_constraint",
    "penetration",
    "update_impact_velocity",
]
