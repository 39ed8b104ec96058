"""Robust design of the driving spring under parameter uncertainty (clearance, friction, manufacturing).

Design x = (K [N m/rad], theta_r / pi [-]); uncertain parameters u ~ the distributions of an
:class:`~jaxarray.uncertainty.UncertaintySpec`, sampled by QMC. Pipeline (:func:`robust_optimize`):

1. **Batch.** Every grid design crossed with every sample, plus every design at the nominal
   parameters, in one :func:`jaxarray.sweep` (:func:`jaxarray.uncertainty.evaluate`).
2. **Statistics** per design and index (:func:`jaxarray.uncertainty.statistics`): mean, std, quantile
   and P(T_lo <= T_l <= T_hi) over the samples.
3. **Surrogates.** RBF networks (:func:`jaxarray.surrogate.fit_rbf`) of the robust objectives
   ``mean + kappa std`` (or the quantile) of F_max, T_s, I_sum, and of P(T_l in range): by default
   (``chance="normal"``) P comes from RBF surrogates of the latch time's mean and std through a normal
   CDF (:class:`NormalChance`), because T_l varies by < 1 ms across the samples, so the sampled
   fraction is a 0/1 step that an RBF on a coarse grid blurs (on the rigid 4 x 4 study the blurred
   step excluded the best region); ``chance="empirical"`` fits the sampled fraction directly.
4. **NSGA-II** (:func:`jaxarray.optimize.nsga2_minimize`) on the robust objectives under the chance
   constraint P(T_l in range) >= p_min; a weighted choice
   (:func:`jaxarray.optimize.hierarchical.weighted_choice`) picks the robust optimum. The nominal
   optimum comes from the same pipeline on the nominal-parameter indices with the deterministic latch
   constraint T_lo <= T_l(x) <= T_hi (the formulation of :mod:`jaxarray.optimize.hierarchical`).
5. **Re-evaluation** of both optima by simulation with fresh samples (another seed), the statistics'
   convergence over nested Sobol prefixes, and first-order Sobol indices of every index at both optima
   (:func:`jaxarray.uncertainty.first_order_indices`, given-data estimator on the fresh samples).

:func:`jaxarray.uncertainty.run_robust` (module ``runner``) runs the study of one system end to end and writes
its report (:func:`jaxarray.uncertainty.robust_report`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.stats
import numpy as np

from ..config import Config
from ..design import LATCH_RANGE, PRELOAD_RANGE_PI, STIFFNESS_RANGE, design_grid, x_to_design
from ..indices import INDEX_NAMES
from ..params import Params
from ..surrogate import RBFSurrogate, fit_rbf
from .evaluation import (
    BatchSimulator,
    Evaluation,
    RobustStats,
    convergence,
    evaluate,
    sensitivity,
    statistics,
    sweep_simulator,
)
from .spec import UncertaintySpec, sample

__all__ = ["OBJECTIVES", "RobustSettings", "Optimum", "RobustStudy", "NormalChance", "robust_optimize"]

#: The robust objectives (the seed's layer-2 indices), all minimized.
OBJECTIVES = ("max_contact_force", "stabilization_time", "impulse_sum")


@dataclasses.dataclass(frozen=True)
class RobustSettings:
    """Settings of :func:`robust_optimize`.

    grid_shape: (n_K, n_theta) training designs over stiffness_range [N m/rad] x preload_range_pi
    [pi rad] (seed box). objectives: indices minimized (default F_max, T_s, I_sum); weights: their
    weights in the weighted choice. measure: "mean_std" (mean + kappa std) or "quantile" (level q).
    latch_range: [T_lo, T_hi] [s] (default of HierarchicalSettings); p_min: chance constraint
    P(T_l in range) >= p_min. chance: how P(x) is modelled between the grid designs: "normal"
    (:class:`NormalChance`: Phi((T_hi - m(x)) / s(x)) - Phi((T_lo - m(x)) / s(x)) from RBF surrogates m, s
    of the latch time's mean and std, s floored at chance_floor [s]) or "empirical" (an RBF surrogate of
    the sampled fraction itself; a step where T_l barely varies, which an RBF on a coarse grid blurs).
    population_size, generations: NSGA-II. n_fresh: fresh samples for the
    re-evaluation of both optima (seed + 1); convergence_sizes: prefixes of those reported. seed:
    NSGA-II key (the sampling seed is the spec's).
    """

    grid_shape: tuple[int, int] = (5, 5)
    stiffness_range: tuple[float, float] = STIFFNESS_RANGE
    preload_range_pi: tuple[float, float] = PRELOAD_RANGE_PI
    objectives: tuple[str, ...] = OBJECTIVES
    weights: tuple[float, ...] = (1.0, 1.0, 1.0)
    measure: str = "mean_std"
    kappa: float = 1.0
    q: float = 0.95
    latch_range: tuple[float, float] = LATCH_RANGE
    p_min: float = 0.9
    chance: str = "normal"
    chance_floor: float = 1.0e-3
    population_size: int = 60
    generations: int = 100
    n_fresh: int = 32
    convergence_sizes: tuple[int, ...] = (8, 16, 32, 64)
    seed: int = 0

    def __post_init__(self) -> None:
        if any(k not in INDEX_NAMES for k in self.objectives) or not self.objectives:
            raise ValueError(f"objectives must be names from {INDEX_NAMES}, got {self.objectives}")
        if len(self.weights) != len(self.objectives) or any(not w >= 0 for w in self.weights) \
                or sum(self.weights) <= 0:
            raise ValueError(f"weights must be {len(self.objectives)} non-negative numbers, got {self.weights}")
        if self.measure not in ("mean_std", "quantile"):
            raise ValueError(f"measure = {self.measure!r} must be 'mean_std' or 'quantile'")
        if not 0 < self.q < 1 or not 0 <= self.p_min <= 1 or not self.kappa >= 0:
            raise ValueError("need 0 < q < 1, 0 <= p_min <= 1 and kappa >= 0")
        lo, hi = self.latch_range
        if not 0 <= lo < hi:
            raise ValueError(f"latch_range must be 0 <= T_lo < T_hi, got {self.latch_range}")
        if min(self.grid_shape) < 2 or self.population_size % 2 or self.population_size < 2:
            raise ValueError("grid_shape needs >= 2 points per axis and population_size an even number >= 2")
        if self.chance not in ("normal", "empirical") or not self.chance_floor > 0:
            raise ValueError(f"chance = {self.chance!r} must be 'normal' or 'empirical' (chance_floor > 0)")
        if self.n_fresh < 2:
            raise ValueError(f"n_fresh = {self.n_fresh} must be >= 2")

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def label(self) -> str:
        """The robust measure in words, e.g. 'mean + 1 std'."""
        return f"mean + {self.kappa:g} std" if self.measure == "mean_std" else f"q{round(100 * self.q)}"

    @property
    def lower(self) -> np.ndarray:
        """The design box's lower corner in x = (K [N m/rad], theta_r / pi)."""
        return np.array([self.stiffness_range[0], self.preload_range_pi[0]], float)

    @property
    def upper(self) -> np.ndarray:
        """The design box's upper corner in x = (K [N m/rad], theta_r / pi)."""
        return np.array([self.stiffness_range[1], self.preload_range_pi[1]], float)


@dataclasses.dataclass
class Optimum:
    """One optimum: its design x = (K [N m/rad], theta_r / pi), whether it satisfies its constraint on the
    surrogates, the surrogate predictions there (robust objectives and P, or nominal indices), and the
    Pareto front it was chosen from (x (p, 2), f (p, m))."""

    kind: str
    x: np.ndarray
    feasible: bool
    predicted: dict[str, float]
    front_x: np.ndarray
    front_f: np.ndarray


@dataclasses.dataclass
class RobustStudy:
    """Outcome of :func:`robust_optimize`: the grid evaluation and its statistics, the surrogates, both
    optima, their re-evaluation with fresh samples (``fresh``: Evaluation of [robust, nominal] designs;
    ``fresh_stats``), the statistics' convergence and the sensitivity indices at each optimum."""

    settings: RobustSettings
    spec: UncertaintySpec
    config: Config
    grid: Evaluation
    grid_stats: RobustStats
    surrogates: dict[str, Callable]
    robust: Optimum
    nominal: Optimum
    fresh: Evaluation
    fresh_stats: RobustStats
    convergence: dict[str, list[dict[str, Any]]]
    sensitivity: dict[str, dict[str, np.ndarray]]
    timings: dict[str, float]

    @property
    def lower(self) -> np.ndarray:
        return self.settings.lower

    @property
    def upper(self) -> np.ndarray:
        return self.settings.upper

    def robust_objective(self, which: int, name: str) -> float:
        """Re-simulated robust objective of index ``name`` at optimum ``which`` (0 robust, 1 nominal)."""
        s = self.settings
        return float(self.fresh_stats.robust(name, s.measure, s.kappa)[which])


class NormalChance(eqx.Module):
    """P(lo <= T_l <= hi) at design x for a normal T_l with mean ``mean(x)`` and standard deviation
    sqrt(max(std(x), 0)^2 + floor^2) [s] (RBF surrogates of the sampled latch time's statistics)."""

    mean: RBFSurrogate
    std: RBFSurrogate
    lo: jax.Array
    hi: jax.Array
    floor: jax.Array

    def __call__(self, x: jax.Array) -> jax.Array:
        m = self.mean(x)
        s = jnp.sqrt(jnp.maximum(self.std(x), 0.0) ** 2 + self.floor**2)
        return jax.scipy.stats.norm.cdf((self.hi - m) / s) - jax.scipy.stats.norm.cdf((self.lo - m) / s)


def _objectives(x: jax.Array, surrogates: tuple, extra: tuple) -> jax.Array:
    return jnp.stack([s(x) for s in surrogates])


def _chance_constraint(x: jax.Array, surrogates: tuple, extra: tuple) -> jax.Array:
    p_surrogate, p_min = extra
    return jnp.stack([p_min - p_surrogate(x)])


def _latch_constraint(x: jax.Array, surrogates: tuple, extra: tuple) -> jax.Array:
    latch, lo, hi = extra
    t = latch(x)
    return jnp.stack([lo - t, t - hi])


def _optimum(kind: str, objectives: tuple, constraint: Callable, extra: tuple, predictors: dict[str, Callable],
             settings: RobustSettings, lower: np.ndarray, upper: np.ndarray, key: jax.Array) -> Optimum:
    from ..optimize.hierarchical import padded, weighted_choice
    from ..optimize.nsga2 import nsga2_minimize

    def pad(s: Any) -> Any:
        if isinstance(s, NormalChance):
            return NormalChance(pad(s.mean), pad(s.std), s.lo, s.hi, s.floor)
        return padded(s, 64 * -(-s.centers.shape[0] // 64)) if isinstance(s, RBFSurrogate) else s

    objectives = tuple(pad(s) for s in objectives)
    extra = tuple(pad(e) for e in extra)
    res = nsga2_minimize(_objectives, lower, upper, key=key, population_size=settings.population_size,
                         generations=settings.generations, constraints=constraint, args=(objectives, extra))
    fx, ff = np.asarray(res.pareto_x), np.asarray(res.pareto_f)
    feasible = len(fx) > 0
    if not feasible:  # nothing satisfies the constraint: the least-violating design
        i = int(np.argmin(np.asarray(res.violation)))
        fx, ff = np.asarray(res.x)[i: i + 1], np.asarray(res.f)[i: i + 1]
    row = weighted_choice(ff, settings.weights)
    x = fx[row].copy()
    pred = {k: float(p(jnp.asarray(x))) for k, p in predictors.items()}
    return Optimum(kind, x, feasible, pred, fx, ff)


def robust_optimize(params: Params, config: Config, uncertainty: UncertaintySpec,
                    settings: RobustSettings | None = None, *, simulator: BatchSimulator | None = None,
                    fresh_simulator: BatchSimulator | None = None,
                    log: Callable[[str], Any] | None = None) -> RobustStudy:
    """The robust optimization (module doc) of the spring design under ``uncertainty`` (its n_samples
    samples per grid design; ``settings.n_fresh`` fresh ones for the re-evaluation). ``simulator``
    runs the grid batch, ``fresh_simulator`` the re-evaluation (default: the same)."""
    settings = RobustSettings() if settings is None else settings
    simulator = sweep_simulator() if simulator is None else simulator
    fresh_simulator = simulator if fresh_simulator is None else fresh_simulator
    say = log or (lambda s: None)
    s = settings
    timings: dict[str, float] = {}
    designs = design_grid(s.stiffness_range, tuple(v * math.pi for v in s.preload_range_pi), s.grid_shape)
    samples = sample(uncertainty, params=params)
    say(f"grid: {len(designs.stiffness)} designs x {uncertainty.n_samples} samples "
        f"({uncertainty.method}, seed {uncertainty.seed}) + nominal runs")
    grid = evaluate(params, designs, samples, config, simulator=simulator)
    timings["grid_simulation_s"] = grid.wall_time_s
    stats = statistics(grid.values, s.latch_range, s.q)
    lower, upper = s.lower, s.upper
    fit = lambda y, name: fit_rbf(grid.x, y, lower=lower, upper=upper, name=name)  # noqa: E731
    sur = {f"robust_{k}": fit(stats.robust(k, s.measure, s.kappa), f"robust {k}") for k in s.objectives}
    sur["p_latch_empirical"] = fit(stats.p_latch, "P(latch time in range)")
    if s.chance == "normal":
        sur["latch_time_mean"] = fit(stats.mean["latch_time"], "latch time mean")
        sur["latch_time_std"] = fit(stats.std["latch_time"], "latch time std")
        sur["p_latch"] = NormalChance(sur["latch_time_mean"], sur["latch_time_std"],
                                      *(jnp.asarray(v, float) for v in (*s.latch_range, s.chance_floor)))
    else:
        sur["p_latch"] = sur["p_latch_empirical"]
    for k in dict.fromkeys(("latch_time",) + tuple(s.objectives)):
        sur[f"nominal_{k}"] = fit(grid.nominal[k], f"nominal {k}")
    t0 = time.perf_counter()
    key_r, key_n = jax.random.split(jax.random.PRNGKey(s.seed))
    p_min = jnp.asarray(s.p_min, float)
    rob_pred = {**{k: sur[f"robust_{k}"] for k in s.objectives}, "p_latch": sur["p_latch"]}
    robust = _optimum("robust", tuple(sur[f"robust_{k}"] for k in s.objectives), _chance_constraint,
                      (sur["p_latch"], p_min), rob_pred, s, lower, upper, key_r)
    lo, hi = (jnp.asarray(v, float) for v in s.latch_range)
    nom_pred = {k: sur[f"nominal_{k}"] for k in dict.fromkeys(("latch_time",) + tuple(s.objectives))}
    nominal = _optimum("nominal", tuple(sur[f"nominal_{k}"] for k in s.objectives), _latch_constraint,
                       (sur["nominal_latch_time"], lo, hi), nom_pred, s, lower, upper, key_n)
    timings["optimization_s"] = time.perf_counter() - t0
    say(f"robust optimum K = {robust.x[0]:.4g} N m/rad, theta_r = {robust.x[1]:.4g} pi; nominal optimum "
        f"K = {nominal.x[0]:.4g}, theta_r = {nominal.x[1]:.4g} pi")

    fresh_samples = sample(uncertainty, s.n_fresh, uncertainty.seed + 1, params=params)
    fresh = evaluate(params, x_to_design(np.stack([robust.x, nominal.x])), fresh_samples, config,
                     simulator=fresh_simulator)
    timings["fresh_simulation_s"] = fresh.wall_time_s
    fresh_stats = statistics(fresh.values, s.latch_range, s.q)
    conv = {kind: convergence({k: v[i: i + 1] for k, v in fresh.values.items()}, s.convergence_sizes,
                              s.latch_range, s.q) for i, kind in enumerate(("robust", "nominal"))}
    sens = {kind: sensitivity(fresh, i, method=uncertainty.method) for i, kind in enumerate(("robust", "nominal"))}
    return RobustStudy(s, uncertainty, config, grid, stats, sur, robust, nominal, fresh, fresh_stats, conv, sens,
                       timings)
