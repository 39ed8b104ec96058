"""Test-only reference functions with known answers (pytest puts ``tests/`` on sys.path:
``from helpers import ishigami``), and the round-off spread of chaotic indices, the reference for comparing
two compiled programs' results.

The Ishigami function (T. Ishigami & T. Homma 1990) and its analytic Sobol indices (I. M. Sobol' &
Y. L. Levitan 1999; A. Saltelli et al., Global Sensitivity Analysis: The Primer, 2008, §4.6), the
reference for the estimators of :mod:`jaxarray.uncertainty.sobol`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ishigami", "ishigami_variances", "ISHIGAMI_FIRST_ORDER", "ISHIGAMI_TOTAL", "ROUNDOFF_PERTURBATIONS",
           "roundoff_spread", "separate_runs", "assert_within_roundoff", "dopri8_hinge_angles", "LOSSLESS",
           "chain_params", "momentum_scale"]

#: No dissipation of any kind and the attitude controller off (every force internal): for energy and angular
#: momentum conservation checks.
LOSSLESS = dict(panel_damping=0.0, ccl_damping=0.0, latch_damping=0.0, restitution=1.0, friction=0.0,
                attitude_kp=0.0, attitude_kd=0.0)


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami function sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi) (Ishigami & Homma 1990)."""
    x = np.asarray(x, float)
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_variances(a: float = 7.0, b: float = 0.1) -> tuple[float, float, float, float]:
    """Analytic partial variances V_1, V_2, V_13 and V of :func:`ishigami` (Sobol' & Levitan 1999;
    Saltelli et al., Global Sensitivity Analysis: The Primer, 2008, §4.6)."""
    v1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
    return v1, v2, v13, v1 + v2 + v13


_V1, _V2, _V13, _V = ishigami_variances()
#: Analytic first-order Sobol indices of the Ishigami function with a = 7, b = 0.1.
ISHIGAMI_FIRST_ORDER: tuple[float, float, float] = (_V1 / _V, _V2 / _V, 0.0)
#: Analytic total-effect Sobol indices of the Ishigami function with a = 7, b = 0.1.
ISHIGAMI_TOTAL: tuple[float, float, float] = ((_V1 + _V13) / _V, _V2 / _V, _V13 / _V)


#: Relative changes of K whose runs span the round-off spread of a chaotic index (a 1e-14 change of K moves
#: the rigid clearance-joint F_max by ~1e-4 to a few %, test_sweep.py::test_peaks_are_roundoff_sensitive).
ROUNDOFF_PERTURBATIONS = (0.0, 1e-14, -1e-14, 2e-14, -2e-14, 3e-14)


def stack_params(*params):
    """Several Params as one, every leaf stacked on a new leading axis (for ``jax.vmap``): any set of that many
    parameter sets, whichever fields differ, batches into the same compiled program."""
    import jax
    import jax.numpy as jnp

    return jax.tree_util.tree_map(lambda *leaves: jnp.stack([jnp.asarray(x) for x in leaves]), *params)


def roundoff_spread(params, designs, config, chunk_size: int) -> dict[str, np.ndarray]:
    """Per design and index, the range (max - min) over runs with K scaled by ``1 + e`` for each e in
    ROUNDOFF_PERTURBATIONS, from one :func:`jaxarray.sweep`: how far round-off alone moves each index, the
    noise-aware reference for comparing results of different compiled programs (batched vs separate runs,
    other batch sizes or devices, another XLA code generator). ``chunk_size``: pass the one of the sweep being
    checked so that its compiled program is reused."""
    return roundoff_reference(params, designs, config, chunk_size)[1]


def roundoff_reference(params, designs, config, chunk_size: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(indices of the unperturbed designs, their :func:`roundoff_spread`) from the same sweep: a reference run by
    a program of its own (K-batched) with the spread to compare another program's run against."""
    from jaxarray import Design, sweep

    k = np.asarray(designs.stiffness, float)
    m = len(ROUNDOFF_PERTURBATIONS)
    ks = (k[:, None] * (1.0 + np.asarray(ROUNDOFF_PERTURBATIONS))[None, :]).reshape(-1)
    thetas = np.repeat(np.asarray(designs.residual_preload, float), m)
    r = sweep(params, Design(stiffness=ks, residual_preload=thetas), config, chunk_size=chunk_size, progress=False)
    rows = {name: np.asarray(v).reshape(len(k), m) for name, v in r.indices.items()}
    assert ROUNDOFF_PERTURBATIONS[0] == 0.0
    return {name: v[:, 0] for name, v in rows.items()}, {name: np.ptp(v, axis=1) for name, v in rows.items()}


def dopri8_hinge_angles(config, params, design, t_end: float) -> np.ndarray:
    """Hinge angles at ``t_end`` [rad] of the same equations as an index-1 ODE, M a + G^T lam = Q,
    G a = -(G v)_q v, by diffrax's Dopri8 at rtol 1e-12: the reference for the generalized-alpha integrator
    (smooth, constrained systems: rigid panels with ideal joints)."""
    import diffrax
    import jax
    import jax.numpy as jnp

    from jaxarray.integrators import GeneralizedAlpha
    from jaxarray.simulate import step_problem
    from jaxarray.system import ArraySystem

    system = ArraySystem(config)
    mech = system.initial_mechanism_state(params)
    problem = step_problem(system, params, design, mech)
    n = system.n_coords

    def rhs(t, y, args):
        q, v = y[:n], y[n:]
        g = jax.jacrev(problem.constraints)(q)
        m = g.shape[0]
        gamma = jax.jvp(lambda x: jax.jvp(problem.constraints, (x,), (v,))[1], (q,), (v,))[1]
        kkt = jnp.block([[problem.mass, g.T], [g, jnp.zeros((m, m))]])
        force = GeneralizedAlpha.force(problem, q, v)
        a = jnp.linalg.solve(kkt, jnp.concatenate([force, -gamma]))[:n]
        return jnp.concatenate([v, a])

    q0 = system.initial_coords(params)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rhs), diffrax.Dopri8(), 0.0, t_end, 1e-4, jnp.concatenate([q0, 0 * q0]),
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-14), max_steps=100_000,
    )
    return np.asarray(system.hinge_angles(sol.ys[-1, :n], params))


def separate_runs(params, designs, config) -> dict[str, np.ndarray]:
    """Index name -> (N,): each design simulated on its own (:func:`jaxarray.simulate`, one unbatched program),
    the other side of a batched-against-separate comparison."""
    from jaxarray import Design, compute_indices, simulate
    from jaxarray.results import INDEX_NAMES

    out: dict[str, list[float]] = {name: [] for name in INDEX_NAMES}
    for k, theta in zip(np.asarray(designs.stiffness, float), np.asarray(designs.residual_preload, float),
                        strict=True):
        ind = compute_indices(simulate(params, Design(float(k), float(theta)), config), params)
        for name in INDEX_NAMES:
            out[name].append(float(getattr(ind, name)))
    return {k: np.array(v) for k, v in out.items()}


def assert_within_roundoff(actual, desired, spread, name: str = "", factor: float = 3.0, rtol: float = 1e-10):
    """``|actual - desired| <= factor * spread + rtol |desired|`` elementwise (NaN where and only where the
    other is NaN): two runs of one design by different programs agree as closely as round-off lets them."""
    actual, desired, spread = (np.asarray(x, float) for x in (actual, desired, spread))
    assert np.array_equal(np.isnan(actual), np.isnan(desired)), name
    ok = ~np.isnan(desired)
    err = np.abs(actual - desired)[ok]
    bound = factor * np.nan_to_num(spread[ok]) + rtol * np.abs(desired[ok]) + 1e-12
    assert np.all(err <= bound), (name, err.tolist(), bound.tolist())


def chain_params(n_panels: int):
    """Default parameters for a chain of ``n_panels`` with the attitude controller off: every per-hinge field
    repeated to one entry per hinge, lock angles 0.05 pi, 0.1 pi, ..."""
    from jaxarray import Params
    from jaxarray.params import FIELD_NDIM

    params = Params(attitude_kp=0.0, attitude_kd=0.0)
    per_hinge = {f: np.resize(np.asarray(getattr(params, f)), n_panels) for f, nd in FIELD_NDIM.items() if nd == 1}
    per_hinge["lock_angle"] = tuple(0.05 * math.pi * (i + 1) for i in range(n_panels))
    return params.replace(**per_hinge)


def momentum_scale(config, t, q, params) -> float:
    """Largest sum over the bodies of |each body's own angular momentum about the origin| [kg m^2/s] along one run's
    samples ``t`` (n,), ``q`` (n, c) (:func:`jaxarray.kinematics.body_angular_momenta_series`): the size of the
    momenta the internal forces exchange, against which a non-zero total is judged."""
    from jaxarray import kinematics

    per_body = np.asarray(kinematics.body_angular_momenta_series(config, t, q, params))
    return float(np.max(np.sum(np.abs(per_body), axis=1)))
