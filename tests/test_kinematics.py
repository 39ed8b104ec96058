"""Positions and eccentricities from ``Result.q`` (jaxarray.kinematics) and the motion figures
(jaxarray.plots.kinematics), against the folded geometry of MODEL.md §2, rigid-body invariants,
a circular arc, and positions recomputed by hand from the NCF coordinates; the bodies' angular momenta of a
rigid spin against their inertias by hand."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

import jaxarray as ja
from jaxarray import kinematics as kin
from jaxarray.plots import animate_deployment, frame_indices, plot_journal_orbit
from jaxarray.results import load_run, save_run

PARAMS = ja.Params()
#: A stiff design that latches at ~1.42 s (hinge 2 at ~1.31 s): the run covers the whole deployment.
STIFF = ja.Design(0.4, 2.0 * math.pi)
CLEARANCE = ja.Config(system="rigid", joints="clearance", t_end=1.6)
#: The same short ideal-joint run as tests/test_system.py (one compile shared through the cache).
IDEAL = ja.Config(system="rigid", joints="ideal", t_end=0.5)


@pytest.fixture(scope="module")
def clearance_run():
    return ja.simulate(PARAMS, STIFF, CLEARANCE)


@pytest.fixture(scope="module")
def ideal_run():
    return ja.simulate(PARAMS, ja.Design(0.3, 1.5 * math.pi), IDEAL)


def _folded(params: ja.Params) -> dict[str, np.ndarray]:
    """MODEL.md §2 by hand: the hub centred at the origin, unrotated; panel 1 hangs from the hub's corner
    (s/2, s/2) straight down, panel 2 folds back up from its tip."""
    h, L = float(params.hub_side) / 2, float(params.panel_length)
    return {"hub": np.array([[-h, -h], [h, -h], [h, h], [-h, h]]),
            "roots": np.array([[h, h], [h, h - L]]), "tips": np.array([[h, h - L], [h, h]])}


@pytest.mark.parametrize("system", ["rigid", "flexible"])
@pytest.mark.parametrize("params", [PARAMS, ja.Params(hub_side=1.4, panel_length=0.8)], ids=["default", "other"])
def test_folded_geometry_at_t0(system, params):
    config = ja.Config(system=system)
    q0 = ja.ArraySystem(config).initial_coords(params)
    geo = {k: np.asarray(v) for k, v in kin.body_outlines(config, q0, params).items()}
    ref = _folded(params)
    np.testing.assert_allclose(geo["hub"], ref["hub"], atol=1e-14)
    np.testing.assert_allclose(geo["panels"][:, 0], ref["roots"], atol=1e-14)
    np.testing.assert_allclose(geo["panels"][:, -1], ref["tips"], atol=1e-14)
    np.testing.assert_allclose(geo["bearings"], ref["roots"], atol=1e-14)
    np.testing.assert_allclose(geo["journals"], ref["roots"], atol=1e-14)
    # every centreline point lies on the hub's right side x = s/2, within the panel's span
    np.testing.assert_allclose(geo["panels"][..., 0], float(params.hub_side) / 2, atol=1e-14)
    n_points = 2 if system == "rigid" else 5 * 8 + 1
    assert geo["panels"].shape == (2, n_points, 2)
    np.testing.assert_allclose(kin.centreline_length(geo["panels"]), float(params.panel_length), rtol=1e-12)
    np.testing.assert_allclose(kin.journal_eccentricity(config, q0, params), 0.0, atol=1e-15)


def test_result_q_starts_folded_and_round_trips(clearance_run, tmp_path):
    r = clearance_run
    n = CLEARANCE.n_outputs + 1
    assert r.q.shape == (n, ja.ArraySystem(CLEARANCE).n_coords) == (n, 12)
    np.testing.assert_array_equal(r.q[0], ja.ArraySystem(CLEARANCE).initial_coords(PARAMS))
    path = save_run(tmp_path / "run.npz", r, None, PARAMS, STIFF, CLEARANCE)
    np.testing.assert_array_equal(load_run(path)["q"], np.asarray(r.q))


def test_ancf_centreline_of_a_circular_arc():
    """Nodes on an arc of radius R with unit tangent slopes: the interpolated centreline stays on the
    circle (cubic Hermite error ~ (l/R)^4 R) and its polyline length is the arc length L less the chord
    deficit, L (1 - (L / (R m))^2 / 24) for m segments (1.3e-5 relative here)."""
    config = ja.Config(system="flexible")
    system = ja.ArraySystem(config)
    L, R = float(PARAMS.panel_length), 0.7
    s = np.linspace(0.0, L, config.n_elements + 1)
    a = s / R
    nodes = np.stack([R * np.sin(a), R * (1 - np.cos(a)), np.cos(a), np.sin(a)], 1).reshape(-1)
    q = np.asarray(system.initial_coords(PARAMS)).copy()
    q[system.offsets[1]:system.offsets[2]] = nodes
    line = np.asarray(kin.panel_centrelines(system, q, PARAMS, points_per_element=16))[1]
    assert line.shape == (5 * 16 + 1, 2)
    np.testing.assert_allclose(np.linalg.norm(line - [0.0, R], axis=1), R, atol=2e-5)
    length = float(kin.centreline_length(line))
    assert L * (1 - 5e-5) < length < L
    # the centreline hits each node's position exactly
    np.testing.assert_allclose(line[::16], nodes.reshape(-1, 4)[:, :2], atol=1e-15)


def test_rigid_panel_lengths_are_preserved(clearance_run):
    lines = np.asarray(kin.body_outlines_series(CLEARANCE, clearance_run.q, PARAMS)["panels"])
    lengths = np.linalg.norm(lines[:, :, -1] - lines[:, :, 0], axis=-1)
    np.testing.assert_allclose(lengths, float(PARAMS.panel_length), atol=1e-7)
    side = np.linalg.norm(np.diff(np.asarray(kin.body_outlines_series(CLEARANCE, clearance_run.q, PARAMS)["hub"]),
                                  axis=1), axis=-1)
    np.testing.assert_allclose(side, float(PARAMS.hub_side), atol=1e-7)


def test_ideal_joints_have_no_eccentricity(ideal_run):
    e = np.asarray(kin.journal_eccentricity_series(IDEAL, ideal_run.q, PARAMS))
    assert e.shape == (IDEAL.n_outputs + 1, 2, 2)
    assert float(ideal_run.theta[-1, 0]) > 0.05  # the panels moved
    assert np.max(np.linalg.norm(e, axis=-1)) <= 1e-9


def _eccentricity_by_hand(q: np.ndarray, params: ja.Params) -> np.ndarray:
    """e = r_J - r_B from the rigid system's NCF coordinates [hub r_i, r_j | panel 1 root, tip | panel 2
    root, tip]: bearing 1 is the hub point at local (s/2, s/2) = r_j + R90 (r_j - r_i), bearing 2 panel 1's tip."""
    ri, rj = q[:, 0:2], q[:, 2:4]
    u = rj - ri
    corner = rj + np.stack([-u[:, 1], u[:, 0]], 1)
    return np.stack([q[:, 4:6] - corner, q[:, 8:10] - q[:, 6:8]], 1)


def test_clearance_eccentricity_stays_within_the_clearance(clearance_run):
    q = np.asarray(clearance_run.q)
    e = np.asarray(kin.journal_eccentricity_series(CLEARANCE, q, PARAMS))
    np.testing.assert_allclose(e, _eccentricity_by_hand(q, PARAMS), atol=1e-15)
    radius = np.linalg.norm(e, axis=-1)
    c = float(PARAMS.clearance)
    assert radius.max() <= c + 5e-6          # at most a few µm of contact penetration
    assert np.all(radius.max(axis=0) > 0.9 * c)  # each journal reaches the bearing wall
    # in contact exactly when the recorded normal force is non-zero (well inside: no force)
    force = np.asarray(clearance_run.contact_force)
    assert np.all(force[radius < c - 1e-7] < 1e-6)
    assert np.all(force[radius > c + 1e-7] > 0)


def test_hinge_angles_from_positions_match_result(clearance_run):
    """theta_1: angle from the hub's x axis turned by -pi/2 to panel 1 (counter-clockwise); theta_2: angle
    from panel 1 reversed to panel 2, clockwise (MODEL.md §2-3); both from the drawn geometry."""
    geo = {k: np.asarray(v) for k, v in kin.body_outlines_series(CLEARANCE, clearance_run.q, PARAMS).items()}
    hub_x = geo["hub"][:, 1] - geo["hub"][:, 0]
    d1 = geo["panels"][:, 0, -1] - geo["panels"][:, 0, 0]
    d2 = geo["panels"][:, 1, -1] - geo["panels"][:, 1, 0]

    def ccw(a, b):
        return np.unwrap(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1)))

    ref1 = np.stack([hub_x[:, 1], -hub_x[:, 0]], 1)  # hub x axis rotated by -pi/2
    theta = np.stack([ccw(ref1, d1), -ccw(-d1, d2)], 1)
    np.testing.assert_allclose(theta, np.asarray(clearance_run.theta), atol=1e-9)
    assert theta[-1, 1] > 0.9 * math.pi  # the check spans the whole deployment


def test_frame_indices():
    np.testing.assert_array_equal(frame_indices(11, 3), [0, 5, 10])
    np.testing.assert_array_equal(frame_indices(3, 10), [0, 1, 2])
    np.testing.assert_array_equal(frame_indices(5, 1), [4])
    with pytest.raises(ValueError):
        frame_indices(5, 0)


def test_gif_and_orbit_figure_are_written(clearance_run, tmp_path):
    gif = animate_deployment(clearance_run, PARAMS, CLEARANCE, tmp_path / "sub" / "deploy.gif", frames=7, fps=5,
                             dpi=40)
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == 7
    png = plot_journal_orbit(clearance_run, PARAMS, CLEARANCE, tmp_path / "orbit.png")
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > im.size[1]


def test_flexible_panels_animate(tmp_path):
    """ANCF panels: the GIF of a synthetic motion (the folded array turned rigidly about the origin)."""
    config = ja.Config(system="flexible")
    system = ja.ArraySystem(config)
    q0 = np.asarray(system.initial_coords(PARAMS)).reshape(-1, 2)  # every coordinate pair turns alike
    t = np.linspace(0.0, 1.0, 6)
    rot = np.stack([np.stack([np.cos(t), -np.sin(t)], -1), np.stack([np.sin(t), np.cos(t)], -1)], -2)
    q = np.einsum("nij,pj->npi", rot, q0).reshape(len(t), -1)
    run = SimpleNamespace(t=t, q=q, latch_time=np.full(2, np.nan), failure_time=np.nan)
    lines = np.asarray(kin.body_outlines_series(config, q, PARAMS)["panels"])
    np.testing.assert_allclose(kin.centreline_length(lines), float(PARAMS.panel_length), rtol=1e-12)
    gif = animate_deployment(run, PARAMS, config, tmp_path / "flex.gif", frames=4, dpi=30)
    with Image.open(gif) as im:
        assert im.n_frames == 4


@pytest.mark.parametrize("system", ["rigid", "flexible"])
def test_body_angular_momenta_of_a_rigid_spin_are_the_inertias_about_the_origin(system):
    """The folded array spun rigidly about the origin at omega (every coordinate pair's velocity omega R90 x):
    each body's angular momentum is omega times its inertia about the origin, by hand: the hub's I (centred at the
    origin), each panel a slender rod, m (|r_mid|^2 + L^2 / 12) with its midpoint at (s/2, s/2 - L/2)."""
    arr = ja.ArraySystem(ja.Config(system=system))
    q = np.asarray(arr.initial_coords(PARAMS))
    omega = 0.7
    pairs = q.reshape(-1, 2)
    v = omega * np.stack([-pairs[:, 1], pairs[:, 0]], axis=-1).reshape(-1)
    got = np.asarray(arr.body_angular_momenta(q, v, PARAMS))
    h, length = float(PARAMS.hub_side) / 2, float(PARAMS.panel_length)
    m = float(PARAMS.panel_density * PARAMS.panel_width * PARAMS.panel_thickness) * length
    rod = m * (h**2 + (h - length / 2) ** 2 + length**2 / 12)
    # measured 4.4e-16 (both systems): round-off; the ANCF consistent mass integrates a straight rod exactly
    np.testing.assert_allclose(got, omega * np.array([float(PARAMS.hub_inertia), rod, rod]), rtol=2e-15)
    assert float(arr.angular_momentum(q, v, PARAMS)) == pytest.approx(float(np.sum(got)), rel=1e-15)
