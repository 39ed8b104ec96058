"""Verification of the rigid NCF bodies (jaxarray.bodies.ncf) against rigid-body mechanics.

References: kinetic energy of planar rigid motion, T = 1/2 m |V_G|^2 + 1/2 I_G omega^2 (Koenig),
the centroidal inertia of a slender bar m L^2 / 12, and the rotation matrix.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray  # noqa: F401  (enables float64)
from jaxarray.bodies.ncf import NCFHub, NCFPanel, ncf_mass_matrix
from jaxarray.params import Params

HUB_MASS, HUB_INERTIA, HUB_SIDE = 100.0, 16.667, 1.0  # MODEL.md §2
PANEL_MASS, PANEL_LENGTH = 2.0, 1.0  # rho b h L = 400 * 0.5 * 0.01 * 1
R90 = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


@pytest.fixture(scope="module")
def params():
    return Params()


def _rigid_rates(points, centre, vel, omega):
    """Velocities of points of a body translating with ``vel`` and turning at ``omega`` about centre."""
    return np.concatenate([vel + omega * R90 @ (p - centre) for p in points])


def test_hub_defaults_match_model(params):
    assert float(params.hub_mass) == HUB_MASS
    assert abs(float(params.hub_inertia) - HUB_INERTIA) < 1e-3
    # A uniform square plate: I = m a^2 / 6.
    assert abs(float(params.hub_inertia) - HUB_MASS * HUB_SIDE**2 / 6.0) < 1e-12


@pytest.mark.parametrize("angle", [0.0, 0.7, -2.9])
def test_hub_kinetic_energy(params, angle):
    m = np.asarray(NCFHub.mass_matrix(params))
    centre = np.array([0.3, -0.2])
    q = np.asarray(NCFHub.initial_coords(params, jnp.asarray(centre), angle))
    points = q.reshape(2, 2)
    vel, omega = np.array([0.25, -0.4]), 1.3
    qd = _rigid_rates(points, centre, vel, omega)
    t = 0.5 * qd @ m @ qd
    inertia = float(params.hub_inertia)
    ref = 0.5 * HUB_MASS * vel @ vel + 0.5 * inertia * omega**2
    assert abs(t / ref - 1.0) < 1e-13
    # Pure translation and pure rotation separately.
    qd = _rigid_rates(points, centre, vel, 0.0)
    assert abs(0.5 * qd @ m @ qd / (0.5 * HUB_MASS * vel @ vel) - 1.0) < 1e-13
    qd = _rigid_rates(points, centre, np.zeros(2), omega)
    assert abs(0.5 * qd @ m @ qd / (0.5 * inertia * omega**2) - 1.0) < 1e-13


def test_hub_constraint_and_geometry(params):
    q = NCFHub.initial_coords(params, jnp.array([0.0, 0.0]), 0.0)
    assert abs(float(NCFHub.constraints(q, params)[0])) < 1e-15
    np.testing.assert_allclose(np.asarray(NCFHub.axis(q)), [HUB_SIDE / 2, 0.0], atol=1e-15)
    # Joint 1's bearing at the hub's upper right corner (0.5, 0.5) in the initial pose.
    np.testing.assert_allclose(np.asarray(NCFHub.point(q, jnp.array([0.5, 0.5]), params)),
                               [0.5, 0.5], atol=1e-15)


@pytest.mark.parametrize("angle", [0.3, 1.2, math.pi, -2.0])
def test_hub_point_after_rotation(params, angle):
    centre = np.array([0.4, -1.1])
    q = NCFHub.initial_coords(params, jnp.asarray(centre), angle)
    assert abs(float(NCFHub.constraints(q, params)[0])) < 1e-14
    for local in ([0.5, 0.5], [-0.5, 0.5], [0.2, -0.35], [0.0, 0.0]):
        got = np.asarray(NCFHub.point(q, jnp.asarray(local), params))
        ref = centre + _rot(angle) @ np.asarray(local)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 0.9, -2.4])
def test_panel_kinetic_energy(params, angle):
    panel = NCFPanel()
    m = np.asarray(panel.mass_matrix(params))
    root = np.array([0.5, 0.5])
    direction = _rot(angle) @ np.array([1.0, 0.0])
    q = np.asarray(panel.initial_coords(jnp.asarray(root), jnp.asarray(direction), params))
    assert abs(float(panel.constraints(jnp.asarray(q), params)[0])) < 1e-14
    points = q.reshape(2, 2)
    centre = root + 0.5 * PANEL_LENGTH * direction
    omega = -0.8
    qd = _rigid_rates(points, centre, np.zeros(2), omega)
    ref = 0.5 * (PANEL_MASS * PANEL_LENGTH**2 / 12.0) * omega**2
    assert abs(0.5 * qd @ m @ qd / ref - 1.0) < 1e-13
    # Rotation about the root: m L^2 / 3; translation: m.
    qd = _rigid_rates(points, root, np.zeros(2), omega)
    assert abs(0.5 * qd @ m @ qd / (0.5 * PANEL_MASS * PANEL_LENGTH**2 / 3.0 * omega**2) - 1.0) < 1e-13
    vel = np.array([0.1, 0.7])
    qd = _rigid_rates(points, centre, vel, omega)
    ref = 0.5 * PANEL_MASS * vel @ vel + 0.5 * (PANEL_MASS * PANEL_LENGTH**2 / 12.0) * omega**2
    assert abs(0.5 * qd @ m @ qd / ref - 1.0) < 1e-13
    # The NCF panel has no internal force or strain energy.
    assert float(panel.elastic_energy(jnp.asarray(q), params)) == 0.0


def test_ncf_mass_matrix_generic():
    """An arbitrary body (point i at its centre of mass): T = 1/2 m V^2 + 1/2 I omega^2."""
    mass, polar, d = 3.5, 0.42, 0.8
    m = np.asarray(ncf_mass_matrix(mass, polar, d))
    assert np.allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    angle = 0.6
    ri = np.array([1.0, 2.0])
    rj = ri + d * _rot(angle) @ np.array([1.0, 0.0])
    vel, omega = np.array([-0.3, 0.2]), 2.1
    qd = _rigid_rates([ri, rj], ri, vel, omega)
    ref = 0.5 * mass * vel @ vel + 0.5 * polar * omega**2
    assert abs(0.5 * qd @ m @ qd / ref - 1.0) < 1e-13
