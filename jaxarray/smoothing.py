"""Regularized corners used by the force laws; each tends to its sharp form as ``width -> 0``."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def ramp(x, width):
    """Smooth ``max(x, 0)``: ``width * softplus(x / width)`` (error at most ``width * ln 2``)."""
    return width * jax.nn.softplus(x / width)


def step(x, width):
    """Smooth Heaviside step, the derivative of :func:`ramp`: ``sigmoid(x / width)``."""
    return jax.nn.sigmoid(x / width)


def smooth_abs(x, width):
    """Smooth ``|x|``: ``sqrt(x^2 + width^2)`` (never below ``width``)."""
    return jnp.sqrt(x * x + width * width)


def smooth_positive(x, width):
    """Algebraic smooth ``max(x, 0)``: ``(x + sqrt(x^2 + width^2)) / 2``."""
    return 0.5 * (x + jnp.sqrt(x * x + width * width))


def angle_between(ref, d):
    """Counter-clockwise angle from vector ``ref`` to vector ``d`` in (-pi, pi] [rad]."""
    cross = ref[0] * d[1] - ref[1] * d[0]
    return jnp.arctan2(cross, ref @ d)


def direction_angle(d):
    """Absolute angle of vector ``d`` [rad]; only its derivative is smooth across +-pi."""
    return jnp.arctan2(d[1], d[0])


def rotate(d, angle):
    """Rotate the 2-vector ``d`` counter-clockwise by ``angle`` [rad]."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * d[0] - s * d[1], s * d[0] + c * d[1]])
