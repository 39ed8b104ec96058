"""Verification of the planar ANCF beam (jaxarray.bodies.ancf) against independent references.

References: Euler-Bernoulli cantilever (static tip deflection P L^3 / (3 E I); clamped-free modal
eigenvalues beta_n L = 1.875104, 4.694091), rigid-body invariance of the strain measures, the mass
and centroidal inertia of a slender uniform bar (m, m L^2 / 12), and the Green-strain bar energy
of a uniform stretch (the measure ancf.py documents).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import jaxarray  # noqa: F401  (enables float64)
from jaxarray.bodies.ancf import ANCFPanel
from jaxarray.params_file import load_params

# Default panel (MODEL.md §2), written out independently of Params.
L, B, H, E, RHO = 1.0, 0.5, 0.01, 4.0e9, 400.0
AREA = B * H
EI = E * B * H**3 / 12.0  # 166.67 N m^2
EA = E * AREA  # 2.0e7 N
MASS = RHO * AREA * L  # 2.0 kg
N_EL = 5
N_COORDS = 4 * (N_EL + 1)
FREE = np.arange(4, N_COORDS)  # node 0 clamped: its 4 coordinates removed
TIP_Y = N_COORDS - 3  # y of the last node
# Rounding floor of the internal force at coordinates of size ~1: the Green strain carries an
# absolute error ~ machine eps, so the force carries ~ EA * eps_mach (4.4e-9 N); the tolerance
# for "zero" is 10 times that, scaled by the size of the coordinates.
ROUNDING = 10.0 * EA * np.finfo(float).eps


def _rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


@pytest.fixture(scope="module")
def params():
    return load_params("model")[0]  # MODEL.md §2 (the defaults carry the issue-8 calibration)


@pytest.fixture(scope="module")
def panel():
    return ANCFPanel(n_elements=N_EL, n_gauss=5)


@pytest.fixture(scope="module")
def q0(panel, params):
    """Undeformed beam from the origin along +x."""
    return panel.initial_coords(jnp.zeros(2), jnp.array([1.0, 0.0]), params)


@pytest.fixture(scope="module")
def force_fn(panel, params):
    return jax.jit(lambda q, v: panel.internal_force(q, v, params))


@pytest.fixture(scope="module")
def jac_fn(panel, params):
    return jax.jit(lambda q, v: panel.internal_jacobians(q, v, params))


@pytest.fixture(scope="module")
def energy_fn(panel, params):
    return jax.jit(lambda q: panel.elastic_energy(q, params))


@pytest.fixture(scope="module")
def mass(panel, params):
    return np.asarray(panel.mass_matrix(params))


@pytest.fixture(scope="module")
def k0(jac_fn, q0):
    k, _ = jac_fn(q0, jnp.zeros(N_COORDS))
    return np.asarray(k)


def test_initial_coords_layout(q0):
    nodes = np.asarray(q0).reshape(N_EL + 1, 4)
    np.testing.assert_allclose(nodes[:, 0], np.linspace(0.0, L, N_EL + 1), atol=1e-15)
    np.testing.assert_allclose(nodes[:, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(nodes[:, 2:], np.tile([1.0, 0.0], (N_EL + 1, 1)), atol=1e-15)


def test_static_tip_deflection_linear(k0):
    """K delta = f with the tangent stiffness at the undeformed state vs P L^3 / (3 E I)."""
    p = 1.0
    f = np.zeros(N_COORDS)
    f[TIP_Y] = p
    kff = k0[np.ix_(FREE, FREE)]
    delta = np.linalg.solve(kff, f[FREE])
    tip = delta[TIP_Y - 4]
    ref = p * L**3 / (3.0 * EI)
    assert abs(tip / ref - 1.0) < 1e-2
    # Cubic Hermite elements are nodally exact for a tip-loaded Euler-Bernoulli cantilever.
    assert abs(tip / ref - 1.0) < 1e-9
    # Tip slope P L^2 / (2 E I) (also exact).
    assert abs(delta[N_COORDS - 1 - 4] / (p * L**2 / (2 * EI)) - 1.0) < 1e-9


def test_static_tip_deflection_newton(force_fn, jac_fn, q0):
    """A few Newton iterations on F_int(q) + f = 0 for a small load (tip deflection 1e-4 L)."""
    p = 3.0 * EI * 1e-4 / L**3
    f = np.zeros(N_COORDS)
    f[TIP_Y] = p
    q = np.asarray(q0).copy()
    zero = jnp.zeros(N_COORDS)
    for _ in range(8):
        r = np.asarray(force_fn(jnp.asarray(q), zero)) + f
        k, _ = jac_fn(jnp.asarray(q), zero)
        dq = np.linalg.solve(np.asarray(k)[np.ix_(FREE, FREE)], r[FREE])
        q[FREE] += dq
    residual = np.asarray(force_fn(jnp.asarray(q), zero)) + f
    # Converged to the rounding floor of the internal force (see ROUNDING below).
    assert np.max(np.abs(residual[FREE])) < ROUNDING
    tip = q[TIP_Y]
    ref = p * L**3 / (3.0 * EI)
    # Geometric nonlinearity enters at O((tip/L)^2) = 1e-8.
    assert abs(tip / ref - 1.0) < 1e-6


@pytest.fixture(scope="module")
def clamped_modes(k0, mass):
    kff = k0[np.ix_(FREE, FREE)]
    mff = mass[np.ix_(FREE, FREE)]
    lam, vec = scipy.linalg.eigh(kff, mff)
    return lam, vec


def _beam_frequency(beta_l):
    return beta_l**2 / (2.0 * math.pi) * math.sqrt(EI / (RHO * AREA * L**4))


def test_first_bending_frequency(clamped_modes):
    lam, vec = clamped_modes
    f1 = math.sqrt(lam[0]) / (2.0 * math.pi)
    ref = _beam_frequency(1.875104)
    assert abs(ref - 5.109) < 1e-3  # the 5.11 Hz of MODEL.md §2
    assert abs(f1 / ref - 1.0) < 5e-5  # measured 1.4e-5 (5 elements)
    # The mode is transverse: the y positions and y slopes carry it.
    y_part = np.linalg.norm(vec[1::2, 0]) / np.linalg.norm(vec[:, 0])
    assert y_part > 0.999999


def test_second_bending_frequency(clamped_modes):
    lam, vec = clamped_modes
    f2 = math.sqrt(lam[1]) / (2.0 * math.pi)
    ref = _beam_frequency(4.694091)
    assert abs(f2 / ref - 1.0) < 2e-3  # measured 5e-4 (5 elements)
    y_part = np.linalg.norm(vec[1::2, 1]) / np.linalg.norm(vec[:, 1])
    assert y_part > 0.999999


def _rigid_motion(q0, angle, shift):
    """Rotate the nodal positions and slopes of q0 by ``angle`` and translate by ``shift``."""
    rot = _rot(angle)
    nodes = np.asarray(q0).reshape(-1, 4)
    pos = nodes[:, :2] @ rot.T + shift
    slope = nodes[:, 2:] @ rot.T
    return np.concatenate([pos, slope], axis=1).reshape(-1)


@pytest.mark.parametrize(
    "angle, shift", [(1.2, (0.0, 0.0)), (1.2, (0.7, -2.3)), (math.pi, (1.0, 1.0)), (-2.5, (-3.0, 0.5))]
)
def test_rigid_motion_stores_no_energy(force_fn, energy_fn, q0, angle, shift):
    """Large rigid rotation + translation: zero force and energy (to rounding).

    Against the force of a 1e-6 strain, EA * 1e-6 = 20 N, the tolerance is ~2e-9 (pure rotation)
    to ~1e-8 (coordinates of size 3); the measured forces are 0.3e-9 to 1.7e-9 of it.
    """
    q = _rigid_motion(q0, angle, np.array(shift))
    size = max(1.0, np.max(np.abs(q)))
    f = np.asarray(force_fn(jnp.asarray(q), jnp.zeros(N_COORDS)))
    assert np.max(np.abs(f)) < ROUNDING * size
    assert np.max(np.abs(f)) < 1e-8 * EA * 1e-6
    # Energy of a 1e-6 strain is 1/2 EA L 1e-12 = 1e-5 J.
    assert abs(float(energy_fn(jnp.asarray(q)))) < 1e-12 * 0.5 * EA * L * 1e-12


def _rigid_velocity(q, omega, vel):
    """Velocity field of a rigid motion (angular rate omega about the origin, translation vel)."""
    nodes = np.asarray(q).reshape(-1, 4)
    r90 = np.array([[0.0, -1.0], [1.0, 0.0]])
    vpos = omega * nodes[:, :2] @ r90.T + vel
    vslope = omega * nodes[:, 2:] @ r90.T
    return np.concatenate([vpos, vslope], axis=1).reshape(-1)


def test_rigid_velocity_no_damping(force_fn, q0):
    scale = EA * 1e-6
    rng = np.random.default_rng(0)
    # Undeformed beam.
    v = _rigid_velocity(q0, 3.0, np.array([0.4, -0.2]))
    f = np.asarray(force_fn(q0, jnp.asarray(v)))
    assert np.max(np.abs(f)) < 1e-9 * scale
    # A deformed beam: a rigid velocity of the deformed shape adds no damping force.
    q = np.asarray(q0) + 1e-3 * rng.standard_normal(N_COORDS)
    v = _rigid_velocity(q, -2.0, np.array([0.1, 0.3]))
    f_still = np.asarray(force_fn(jnp.asarray(q), jnp.zeros(N_COORDS)))
    f_moving = np.asarray(force_fn(jnp.asarray(q), jnp.asarray(v)))
    assert np.max(np.abs(f_moving - f_still)) < 1e-9 * scale
    # While a straining velocity does damp (the check above is not vacuous).
    v_strain = 1e-3 * rng.standard_normal(N_COORDS)
    f_strain = np.asarray(force_fn(jnp.asarray(q), jnp.asarray(v_strain)))
    assert np.max(np.abs(f_strain - f_still)) > 1e3 * scale * 1e-3


def test_mass_matrix_total_mass_and_inertia(mass, q0):
    assert np.allclose(mass, mass.T, rtol=0, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(mass) > 0)
    for direction in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([0.6, 0.8])):
        u = np.zeros(N_COORDS).reshape(-1, 4)
        u[:, :2] = direction
        u = u.reshape(-1)
        assert abs(u @ mass @ u / MASS - 1.0) < 1e-13
    # Rigid rotation about the centre (L/2, 0) at unit rate: 2 T = I_c = m L^2 / 12.
    centre = np.array([L / 2, 0.0])
    v = _rigid_velocity(np.asarray(q0) - np.tile(np.r_[centre, 0.0, 0.0], N_EL + 1), 1.0, np.zeros(2))
    assert abs(v @ mass @ v / (MASS * L**2 / 12.0) - 1.0) < 1e-13
    # About the root: m L^2 / 3.
    v = _rigid_velocity(q0, 1.0, np.zeros(2))
    assert abs(v @ mass @ v / (MASS * L**2 / 3.0) - 1.0) < 1e-13


def test_uniform_stretch_green_strain(force_fn, energy_fn, q0):
    eps0 = 1e-3
    nodes = np.asarray(q0).reshape(-1, 4) * (1.0 + eps0)  # positions and slopes stretched
    q = nodes.reshape(-1)
    green = ((1.0 + eps0) ** 2 - 1.0) / 2.0
    u = float(energy_fn(jnp.asarray(q)))
    assert abs(u / (0.5 * EA * L * green**2) - 1.0) < 1e-10
    # The small-strain bar energy 1/2 EA L eps0^2 differs by O(eps0) (Green strain = eps0 + eps0^2/2).
    assert abs(u / (0.5 * EA * L * eps0**2) - 1.0) < 1.5 * eps0
    # Nodal forces: only the end x-positions, +-N with N = EA * green * (1 + eps0) (nominal force).
    f = np.asarray(force_fn(jnp.asarray(q), jnp.zeros(N_COORDS)))
    n_force = EA * green * (1.0 + eps0)
    expected = np.zeros(N_COORDS)
    expected[0] = n_force
    expected[N_COORDS - 4] = -n_force
    assert np.max(np.abs(f - expected)) < 1e-9 * n_force


def test_damping_of_uniform_stretch_rate(force_fn, q0, params):
    """Kelvin-Voigt: a uniform strain rate at the undeformed state gives N = EA eta eps_dot."""
    eps_dot = 1e-2
    v = np.asarray(q0).reshape(-1, 4) * eps_dot
    v[:, 2:] = eps_dot * np.array([1.0, 0.0])
    f = np.asarray(force_fn(q0, jnp.asarray(v.reshape(-1))))
    n_force = EA * float(params.panel_damping) * eps_dot
    assert abs(-f[N_COORDS - 4] / n_force - 1.0) < 1e-10
    assert abs(f[0] / n_force - 1.0) < 1e-10


def test_jacobians_match_finite_difference(force_fn, jac_fn, q0):
    rng = np.random.default_rng(1)
    # A deformed, moving state: a bent shape plus noise, with a non-rigid velocity.
    nodes = np.asarray(q0).reshape(-1, 4).copy()
    s = nodes[:, 0]
    nodes[:, 1] = 0.05 * s**2
    nodes[:, 3] = 0.1 * s
    q = nodes.reshape(-1) + 1e-4 * rng.standard_normal(N_COORDS)
    v = 0.1 * rng.standard_normal(N_COORDS)
    k, c = (np.asarray(a) for a in jac_fn(jnp.asarray(q), jnp.asarray(v)))
    h = 1e-6
    k_fd = np.zeros_like(k)
    c_fd = np.zeros_like(c)
    for j in range(N_COORDS):
        dq = np.zeros(N_COORDS)
        dq[j] = h
        k_fd[:, j] = -(np.asarray(force_fn(jnp.asarray(q + dq), jnp.asarray(v)))
                       - np.asarray(force_fn(jnp.asarray(q - dq), jnp.asarray(v)))) / (2 * h)
        c_fd[:, j] = -(np.asarray(force_fn(jnp.asarray(q), jnp.asarray(v + dq)))
                       - np.asarray(force_fn(jnp.asarray(q), jnp.asarray(v - dq)))) / (2 * h)
    assert np.max(np.abs(k - k_fd)) / np.max(np.abs(k)) < 1e-6
    assert np.max(np.abs(c - c_fd)) / np.max(np.abs(c)) < 1e-6
    # Entry-wise on the entries that matter (the bending ones are 1e4 times smaller than axial).
    big = np.abs(k) > 1e-6 * np.max(np.abs(k))
    assert np.max(np.abs(k - k_fd)[big] / np.abs(k)[big]) < 1e-4
    # Kelvin-Voigt is stiffness proportional: C = eta K at the undeformed state at rest.
    k0, c0 = (np.asarray(a) for a in jac_fn(q0, jnp.zeros(N_COORDS)))
    assert np.max(np.abs(c0 - 1e-3 * k0)) < 1e-12 * np.max(np.abs(k0))
