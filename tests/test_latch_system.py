"""The post-latch forms in the assembled system (issue 8): a flexible design with latch free play
runs through both latches and the impulse window; the pin engages by overtravel and dwell exactly
when the hinge angle series says it should; a slack cable loop lets the hinges drift apart by the
dead band; the stabilization-time definitions against a brute-force evaluation of their text."""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray as ja
from jaxarray.indices import compute_indices
from jaxarray.simulate import simulate_unchecked

LOCK = np.array([0.5 * math.pi, math.pi])


def test_flexible_free_play_runs_through_both_latches_and_the_impulse_window():
    """Issue 8's bug: the flexible system diverged one step after hinge 2 latched with any free play."""
    params = ja.Params().replace(latch_free_play=0.03)
    config = ja.Config(system="flexible", t_end=3.2)
    r = simulate_unchecked(params, ja.Design(0.5, 2.5 * math.pi), config)
    ind = compute_indices(r, params, config)
    assert not bool(r.failed)
    assert np.all(np.isfinite(np.asarray(r.latch_time)))
    assert float(ind.latch_time) + 2.0 <= 3.2 and np.isfinite(float(ind.impulse_sum))
    # The panels rattle in the play: the hinge angles leave the stop by more than half the play.
    after = np.asarray(r.t) > float(ind.latch_time)
    assert np.min(np.asarray(r.theta)[after] - LOCK) < -0.015


@pytest.fixture(scope="module")
def fine_rigid():
    """Rigid, ideal joints, outputs at every step, a little past the latches."""
    config = ja.Config(system="rigid", joints="ideal", t_end=1.4, dt=5e-5, output_interval=5e-5)
    design = ja.Design(0.5, 2.5 * math.pi)
    return config, design


@pytest.mark.parametrize("overtravel, dwell", [(0.0, 0.0), (2e-3, 0.0), (0.0, 4e-3), (1e-3, 2e-3)])
def test_pin_engages_by_overtravel_and_dwell(fine_rigid, overtravel, dwell):
    config, design = fine_rigid
    params = ja.Params().replace(latch_overtravel=overtravel, latch_dwell=dwell, latch_free_play=0.02)
    r = simulate_unchecked(params, design, config)
    t, theta = np.asarray(r.t), np.asarray(r.theta)
    for i in range(2):
        past = theta[:, i] >= LOCK[i] + overtravel
        # The first sample ending a run of samples past the angle lasting >= dwell (to half a step).
        run = 0.0
        expected = np.nan
        for k in range(1, len(t)):
            run = run + config.dt if past[k] else 0.0
            if past[k] and run >= dwell - 0.5 * config.dt:
                expected = t[k]
                break
        assert float(r.latch_time[i]) == pytest.approx(expected, abs=1e-9), (i, overtravel, dwell)
        # The stop acts from the first touch on, so the hinge never gets far past it.
        assert np.max(theta[:, i] - LOCK[i]) < 0.05


def test_slack_cable_loop_lets_the_hinges_drift_by_the_dead_band():
    """Rigid, ideal joints, no latch yet: a loop with initial slack (T_0 < 0) synchronizes less than
    a taut one; both cables slack (dead band wider than the drift) is the loop removed."""
    config = ja.Config(system="rigid", joints="ideal", t_end=0.6, ccl="cables")
    design = ja.Design(0.3, 1.5 * math.pi)

    def mismatch(p, cfg):
        r = simulate_unchecked(p, design, cfg)
        th = np.asarray(r.theta)
        return np.max(np.abs(th[:, 0] - th[:, 1] / 2))

    taut = mismatch(ja.Params(), config)
    linear = mismatch(ja.Params(), config.replace(ccl="linear"))
    none = mismatch(ja.Params().replace(ccl_stiffness=0.0, ccl_damping=0.0), config.replace(ccl="linear"))
    wide = mismatch(ja.Params().replace(ccl_pretension=-1.0e4), config)  # dead band |m| < 8 rad
    assert taut == pytest.approx(linear, rel=1e-6)
    assert wide == pytest.approx(none, rel=1e-6)
    assert none > 3 * taut


def _brute_settle(t, dev, tol, latch, window=None):
    """Earliest t_k >= latch after which the criterion holds at every later sample (text of Config)."""
    n = len(t)
    if window is None:
        bad = np.max(np.abs(dev), axis=1) > tol
    else:
        dt = t[1] - t[0]
        w = int(math.floor(window / dt + 1e-9)) + 1
        bad = np.array([np.max(np.ptp(dev[k:k + w], axis=0)) > tol for k in range(n)])
    bad &= t >= latch
    idx = np.nonzero(bad)[0]
    if len(idx) == 0:
        return 0.0
    if idx[-1] == n - 1:
        return np.nan
    return max(t[idx[-1] + 1], latch) - latch


def test_stabilization_time_definitions():
    config = ja.Config(system="rigid", joints="ideal", t_end=0.4)
    params = ja.Params().replace(settle_tolerance=0.02, settle_window=0.05)
    r = simulate_unchecked(params, ja.Design(0.3, 1.5 * math.pi), config)
    t = np.asarray(r.t)
    rng = np.random.default_rng(3)
    decay = np.exp(-t / 0.08)[:, None]
    psi = LOCK + 0.1 * decay * np.sin(60 * t)[:, None] + np.array([0.004, -0.003])
    theta = LOCK + 0.08 * decay * np.cos(45 * t)[:, None]
    phi = 0.03 * np.exp(-t / 0.1) * np.sin(20 * t) + 1e-3 * rng.normal(size=t.shape)
    r = eqx.tree_at(lambda x: (x.psi, x.theta, x.phi, x.latch_time), r,
                    (jnp.asarray(psi), jnp.asarray(theta), jnp.asarray(phi), jnp.array([0.05, 0.03])))
    sign = np.array([1.0, -1.0])
    devs = {"chord": psi - LOCK, "hinge": theta - LOCK,
            "absolute": phi[:, None] + np.cumsum(sign * (psi - LOCK), axis=1)}
    for angle, dev in devs.items():
        for measure in ("lock", "final", "window"):
            d = dev - dev[-1] if measure == "final" else dev
            ref = _brute_settle(t, d, 0.02, 0.05, 0.05 if measure == "window" else None)
            got = float(compute_indices(r, params, config.replace(settle_angle=angle,
                                                                   settle_measure=measure)).stabilization_time)
            assert got == pytest.approx(ref, abs=1e-12) or (np.isnan(got) and np.isnan(ref)), (angle, measure)
