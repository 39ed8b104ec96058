"""Robust design of the driving spring under parameter uncertainty (clearance, friction, manufacturing).

Design x = (K [N m/rad], theta_r / pi [-]); uncertain parameters u ~ the distributions of an
:class:`~jaxarray.uncertainty.UncertaintySpec`, sampled by QMC. Pipeline (:func:`robust_optimize`):

1. **Batch.** Every grid design crossed with every sample, plus every design at the nominal
   parameters, in one :func:`jaxarray.sweep` (per-design Params fields, design-major).
2. **Statistics** per design and index (:func:`statistics`): mean, standard deviation (ddof 1),
   quantile ``q`` (default 0.95) over the samples where the index exists, and
   P(T_lo <= T_l <= T_hi) (a run that never latches counts as outside). A statistic is NaN where the
   index exists for fewer than half the samples (it would describe a biased subset).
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

Every simulation goes through a ``simulator(params, designs, config) -> (indices, status)`` callable
(default :func:`sweep_simulator`), so the pipeline can run on an analytic stand-in.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.stats
import numpy as np

from .config import Config
from .design import LATCH_RANGE, PRELOAD_RANGE_PI, STIFFNESS_RANGE, design_grid, design_to_x, x_to_design
from .params import Design, Params
from .results import INDEX_NAMES
from .surrogate import RBFSurrogate, fit_rbf
from .uncertainty import UncertaintySpec, apply_samples, first_order_indices, sample

__all__ = ["OBJECTIVES", "BatchSimulator", "sweep_simulator", "batch_id", "NormalChance", "Evaluation", "evaluate",
           "RobustStats", "statistics",
           "RobustIndices", "robust_indices", "convergence", "RobustSettings", "Optimum", "RobustStudy",
           "robust_optimize", "sensitivity", "comparison_rows", "comparison_markdown", "penalty", "study_summary",
           "sensitivity_ranking", "robust_report", "run_robust"]

#: The robust objectives (the seed's layer-2 indices), all minimized.
OBJECTIVES = ("max_contact_force", "stabilization_time", "impulse_sum")

#: ``(params with per-design fields (N,), designs (N,), config) -> ({index: (N,)}, status (N,))``.
BatchSimulator = Callable[[Params, Design, Config], tuple[dict[str, np.ndarray], np.ndarray]]


def sweep_simulator(*, chunk_size: int | None = None, progress: bool = False, out: str | Path | None = None
                    ) -> BatchSimulator:
    """The full model: :func:`jaxarray.sweep` of the batch. With ``out``, each batch is stored (resumable)
    in ``out/<batch id>``, the id a hash of the designs, parameters and config, so a rerun of the same
    study resumes and a changed one simulates anew."""
    from .sweeps import sweep

    def run(params: Params, designs: Design, config: Config) -> tuple[dict[str, np.ndarray], np.ndarray]:
        where = None if out is None else Path(out) / batch_id(params, designs, config)
        r = sweep(params, designs, config, out=where, resume=where is not None, chunk_size=chunk_size,
                  progress=progress)
        return {k: np.asarray(r.indices[k], float) for k in INDEX_NAMES}, np.asarray(r.status, int)

    return run


def batch_id(params: Params, designs: Design, config: Config) -> str:
    """A 12-character hash of a batch (designs, every parameter value, config)."""
    import hashlib
    import json

    h = hashlib.sha256(json.dumps(dataclasses.asdict(config), sort_keys=True).encode())
    for leaf in (designs.stiffness, designs.residual_preload,
                 *(getattr(params, f.name) for f in dataclasses.fields(params))):
        h.update(np.ascontiguousarray(np.asarray(leaf, np.float64)).tobytes())
    return h.hexdigest()[:12]


def _as_batch(design: Design) -> tuple[Design, bool]:
    k = np.atleast_1d(np.asarray(design.stiffness, float))
    t = np.atleast_1d(np.asarray(design.residual_preload, float))
    k, t = np.broadcast_arrays(k, t)
    return Design(stiffness=k.copy(), residual_preload=t.copy()), np.ndim(design.stiffness) == 0


@dataclasses.dataclass
class Evaluation:
    """Designs (m,) crossed with samples (n,): ``values`` index -> (m, n) [index units] and ``status``
    (m, n); ``nominal`` index -> (m,) at the nominal parameters (None if not simulated); ``samples``
    name -> (n,) [parameter units]; ``x`` (m, 2) = (K [N m/rad], theta_r / pi)."""

    x: np.ndarray
    samples: dict[str, np.ndarray]
    values: dict[str, np.ndarray]
    status: np.ndarray
    nominal: dict[str, np.ndarray] | None
    nominal_status: np.ndarray | None
    wall_time_s: float = 0.0


def evaluate(params: Params, designs: Design, samples: Mapping[str, np.ndarray], config: Config, *,
             include_nominal: bool = True, simulator: BatchSimulator | None = None) -> Evaluation:
    """Simulate every design with every sample (and, if ``include_nominal``, at the nominal ``params``)
    in one batch; ``samples`` from :func:`jaxarray.uncertainty.sample`."""
    simulator = sweep_simulator() if simulator is None else simulator
    designs, _ = _as_batch(designs)
    m = designs.stiffness.shape[0]
    samples = {k: np.asarray(v, float) for k, v in samples.items()}
    n = len(next(iter(samples.values())))
    crossed = apply_samples(params, {k: np.tile(v, m) for k, v in samples.items()})
    changed = [f.name for f in dataclasses.fields(crossed)
               if np.ndim(getattr(crossed, f.name)) > np.ndim(getattr(params, f.name))]
    extra = m if include_nominal else 0
    fields = {f: np.concatenate([np.asarray(getattr(crossed, f), float),
                                 np.full(extra, float(np.asarray(getattr(params, f))))]) for f in changed}
    batch_params = params.replace(**fields)
    rep = lambda a: np.concatenate([np.repeat(np.asarray(a, float), n), np.asarray(a, float)[:extra]])  # noqa: E731
    batch = Design(stiffness=rep(designs.stiffness), residual_preload=rep(designs.residual_preload))
    start = time.perf_counter()
    out, status = simulator(batch_params, batch, config)
    wall = time.perf_counter() - start
    status = np.asarray(status, int)
    values = {k: np.asarray(v, float)[: m * n].reshape(m, n) for k, v in out.items()}
    nominal = {k: np.asarray(v, float)[m * n:] for k, v in out.items()} if include_nominal else None
    x = design_to_x(designs.stiffness, designs.residual_preload)
    return Evaluation(x, samples, values, status[: m * n].reshape(m, n), nominal,
                      status[m * n:] if include_nominal else None, wall)


@dataclasses.dataclass
class RobustStats:
    """Per-design statistics over the samples (arrays (m,), index units): mean, std (ddof 1; 0 for one
    sample), quantile at level ``q``, valid (samples where the index exists), n_samples, p_latch =
    P(latch_range[0] <= T_l <= latch_range[1])."""

    mean: dict[str, np.ndarray]
    std: dict[str, np.ndarray]
    quantile: dict[str, np.ndarray]
    valid: dict[str, np.ndarray]
    p_latch: np.ndarray
    q: float
    latch_range: tuple[float, float]
    n_samples: int

    def robust(self, name: str, measure: str = "mean_std", kappa: float = 1.0) -> np.ndarray:
        """The robust objective of index ``name``: ``mean + kappa std`` (measure "mean_std") or the
        quantile (measure "quantile")."""
        if measure == "mean_std":
            return self.mean[name] + kappa * self.std[name]
        if measure == "quantile":
            return self.quantile[name]
        raise ValueError(f"measure = {measure!r} must be 'mean_std' or 'quantile'")

    def row(self, i: int) -> dict[str, float]:
        """Design ``i``'s statistics as a flat dict (``<index>_mean``, ``_std``, ``_q``, ``p_latch``)."""
        out: dict[str, float] = {}
        for k in self.mean:
            out[f"{k}_mean"] = float(self.mean[k][i])
            out[f"{k}_std"] = float(self.std[k][i])
            out[f"{k}_q{round(100 * self.q)}"] = float(self.quantile[k][i])
        out["p_latch"] = float(self.p_latch[i])
        return out


def statistics(values: Mapping[str, np.ndarray], latch_range: tuple[float, float] = LATCH_RANGE,
               q: float = 0.95) -> RobustStats:
    """Statistics (module doc, step 2) of per-sample indices ``values`` index -> (m, n)."""
    if not 0 < q < 1:
        raise ValueError(f"quantile level q = {q} must be in (0, 1)")
    mean, std, qu, valid = {}, {}, {}, {}
    n = 0
    for k, v in values.items():
        v = np.atleast_2d(np.asarray(v, float))
        n = v.shape[1]
        ok = np.isfinite(v)
        cnt = ok.sum(axis=1)
        enough = cnt >= max(1, math.ceil(n / 2))
        with np.errstate(all="ignore"), _quiet():
            w = np.where(ok, v, np.nan)
            shift = np.nanmax(w, axis=1, keepdims=True)  # shifted sums: identical samples give std exactly 0
            shift = np.where(np.isfinite(shift), shift, 0.0)
            mu = shift[:, 0] + np.nanmean(w - shift, axis=1)
            sd = np.nanstd(w - shift, axis=1, ddof=1) if n > 1 else np.zeros(v.shape[0])
            sd = np.where(cnt > 1, sd, 0.0)
            qq = np.nanquantile(w, q, axis=1)
        mean[k], std[k], qu[k] = (np.where(enough, a, np.nan) for a in (mu, sd, qq))
        valid[k] = cnt
    lo, hi = (float(t) for t in latch_range)
    t = np.atleast_2d(np.asarray(values["latch_time"], float))
    with np.errstate(invalid="ignore"):
        p = np.mean((t >= lo) & (t <= hi), axis=1)
    return RobustStats(mean, std, qu, valid, p, float(q), (lo, hi), n)


class _quiet:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        self._w.__exit__(*exc)


def convergence(values: Mapping[str, np.ndarray], sizes: Sequence[int] = (8, 16, 32, 64),
                latch_range: tuple[float, float] = LATCH_RANGE, q: float = 0.95) -> list[dict[str, Any]]:
    """Statistics of design 0 over the first ``s`` samples for each ``s`` in ``sizes`` (at most n): one
    row per size with ``<index>_mean``, ``_std``, ``_q..``, ``p_latch`` and, from the second size on,
    ``change_<stat>``: the change from the previous size relative to the previous value. Nested prefixes
    of one scrambled Sobol sequence are balanced designs at powers of 2."""
    v0 = {k: np.atleast_2d(np.asarray(v, float))[:1] for k, v in values.items()}
    n = next(iter(v0.values())).shape[1]
    rows: list[dict[str, Any]] = []
    prev: dict[str, float] | None = None
    for s in sorted({int(s) for s in sizes if int(s) <= n}):
        st = statistics({k: v[:, :s] for k, v in v0.items()}, latch_range, q).row(0)
        row: dict[str, Any] = {"n_samples": s, **st}
        if prev is not None:
            for k, val in st.items():
                with np.errstate(all="ignore"):
                    d = abs(val - prev[k]) / abs(prev[k]) if prev[k] else abs(val - prev[k])
                row[f"change_{k}"] = float(d)
        rows.append(row)
        prev = st
    return rows


@dataclasses.dataclass
class RobustIndices:
    """:func:`robust_indices` of designs (m,): ``stats``, the raw :class:`Evaluation` and the spec."""

    stats: RobustStats
    evaluation: Evaluation
    spec: UncertaintySpec

    def convergence(self, sizes: Sequence[int] = (8, 16, 32, 64), design: int = 0) -> list[dict[str, Any]]:
        """How design ``design``'s statistics settle as the number of samples grows (:func:`convergence`)."""
        vals = {k: v[design: design + 1] for k, v in self.evaluation.values.items()}
        return convergence(vals, sizes, self.stats.latch_range, self.stats.q)

    def sensitivity(self, design: int = 0) -> dict[str, np.ndarray]:
        """First-order Sobol indices per index of design ``design`` (:func:`sensitivity`)."""
        return sensitivity(self.evaluation, design, method=self.spec.method)


def sensitivity(evaluation: Evaluation, design: int = 0, bins: int | None = None,
                method: str = "sobol") -> dict[str, np.ndarray]:
    """{index: (d,) first-order Sobol indices of the uncertain parameters (in ``evaluation.samples``
    order)} at design ``design``, by :func:`jaxarray.uncertainty.first_order_indices` on its samples
    (bias-corrected when the samples are a Latin hypercube, ``method="lhs"``)."""
    x = np.stack([np.asarray(v, float) for v in evaluation.samples.values()], axis=1)
    return {k: first_order_indices(x, v[design], bins, bias_correction=method == "lhs")
            for k, v in evaluation.values.items()}


def robust_indices(params: Params, design: Design, uncertainty: UncertaintySpec, n_samples: int | None = None,
                   config: Config | None = None, *, quantile: float = 0.95,
                   latch_range: tuple[float, float] = LATCH_RANGE, seed: int | None = None,
                   method: str | None = None, simulator: BatchSimulator | None = None) -> RobustIndices:
    """Each index's mean, std and ``quantile`` and P(T_l in ``latch_range`` [s]) across ``n_samples``
    QMC samples of ``uncertainty`` (default its own n_samples, seed and method), for one or several
    designs, from one batch (the nominal run of each design is included)."""
    config = Config() if config is None else config
    samples = sample(uncertainty, n_samples, seed, method=method, params=params)
    ev = evaluate(params, design, samples, config, simulator=simulator)
    return RobustIndices(statistics(ev.values, latch_range, quantile), ev, uncertainty)


# ---------------------------------------------------------------------------------------------------------
# Robust optimization
# ---------------------------------------------------------------------------------------------------------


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

    def __post_init__(self):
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
        return np.array([self.settings.stiffness_range[0], self.settings.preload_range_pi[0]], float)

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.settings.stiffness_range[1], self.settings.preload_range_pi[1]], float)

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
    from .optimize.hierarchical import padded, weighted_choice
    from .optimize.nsga2 import nsga2_minimize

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
    lower, upper = np.array([s.stiffness_range[0], s.preload_range_pi[0]]), \
        np.array([s.stiffness_range[1], s.preload_range_pi[1]])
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


# ---------------------------------------------------------------------------------------------------------
# Report: tables (Markdown + CSV), convergence and sensitivity (JSON + CSV), figures
# ---------------------------------------------------------------------------------------------------------

_UNITS = {"latch_time": "s", "stabilization_time": "s", "max_contact_force": "N", "impulse_sum": "N s",
          "max_lock_torque": "N m"}
_SHORT = {"latch_time": "T_l", "stabilization_time": "T_s", "max_contact_force": "F_max", "impulse_sum": "I_sum",
          "max_lock_torque": "M_lock"}


def _f(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}g}"


def comparison_rows(study: RobustStudy) -> list[dict[str, Any]]:
    """One row per optimum (robust, nominal): design, nominal-parameter indices (simulated), mean, std and
    quantile over the fresh samples, the robust objective and P(T_l in range)."""
    s = study.settings
    rows = []
    qn = f"q{round(100 * s.q)}"
    for i, opt in enumerate((study.robust, study.nominal)):
        row: dict[str, Any] = {"optimum": opt.kind, "stiffness [N m/rad]": float(opt.x[0]),
                               "residual_preload [pi rad]": float(opt.x[1]),
                               "feasible_on_surrogate": bool(opt.feasible)}
        for k in dict.fromkeys(("latch_time",) + tuple(s.objectives)):
            u = _UNITS[k]
            row[f"{k}_nominal [{u}]"] = float(study.fresh.nominal[k][i])
            row[f"{k}_mean [{u}]"] = float(study.fresh_stats.mean[k][i])
            row[f"{k}_std [{u}]"] = float(study.fresh_stats.std[k][i])
            row[f"{k}_{qn} [{u}]"] = float(study.fresh_stats.quantile[k][i])
            if k in s.objectives:
                row[f"{k}_robust [{u}]"] = study.robust_objective(i, k)
        row["p_latch_in_range"] = float(study.fresh_stats.p_latch[i])
        rows.append(row)
    return rows


def penalty(study: RobustStudy) -> dict[str, dict[str, float]]:
    """How much worse the nominal optimum does across the tolerance band: per objective, the nominal
    optimum's re-simulated robust objective, mean, std and quantile over the robust optimum's (ratio - 1),
    and the difference of P(T_l in range) (robust - nominal)."""
    s = study.settings
    out: dict[str, dict[str, float]] = {}
    st = study.fresh_stats
    for k in s.objectives:
        r, n = study.robust_objective(0, k), study.robust_objective(1, k)
        with np.errstate(all="ignore"):
            out[k] = {"robust_objective": n / r - 1.0, "mean": st.mean[k][1] / st.mean[k][0] - 1.0,
                      "std": st.std[k][1] / st.std[k][0] - 1.0,
                      "quantile": st.quantile[k][1] / st.quantile[k][0] - 1.0}
        out[k] = {a: float(b) for a, b in out[k].items()}
    out["p_latch"] = {"robust_minus_nominal": float(st.p_latch[0] - st.p_latch[1])}
    return out


def comparison_markdown(study: RobustStudy) -> str:
    """The comparison table and the penalty of the nominal optimum, as Markdown."""
    s = study.settings
    spec = study.spec
    qn = f"q{round(100 * s.q)}"
    lines = [f"# Robust vs nominal optimum ({study.config.system}/{study.config.joints}, t_end = "
             f"{study.config.t_end:g} s)", "",
             f"Uncertain parameters ({spec.method}, {spec.n_samples} samples per grid design, seed {spec.seed}): "
             + ", ".join(f"{k} ~ {_describe(d)}" for k, d in spec.parameters.items()) + ".", "",
             f"Robust objectives: {s.label} of {', '.join(_SHORT[k] for k in s.objectives)} over the samples; "
             f"chance constraint P({s.latch_range[0]:g} s <= T_l <= {s.latch_range[1]:g} s) >= {s.p_min:g} "
             f"(P model between grid designs: {s.chance}). "
             f"Nominal optimum: the same surrogates/NSGA-II/weighted choice (weights {s.weights}) on the "
             f"nominal-parameter indices with T_l in range. Grid {s.grid_shape[0]} x {s.grid_shape[1]} over "
             f"K in [{s.stiffness_range[0]:g}, {s.stiffness_range[1]:g}] N m/rad, theta_r in "
             f"[{s.preload_range_pi[0]:g}, {s.preload_range_pi[1]:g}] pi.", "",
             f"Both optima re-simulated with {s.n_fresh} fresh samples (seed {spec.seed + 1}):", "",
             "| quantity | robust optimum | nominal optimum | nominal / robust − 1 |", "|---|---|---|---|"]
    r, n = study.robust, study.nominal
    lines.append(f"| K [N m/rad] | {_f(r.x[0])} | {_f(n.x[0])} | |")
    lines.append(f"| θ_r [π rad] | {_f(r.x[1])} | {_f(n.x[1])} | |")
    st = study.fresh_stats
    for k in dict.fromkeys(("latch_time",) + tuple(s.objectives)):
        u = _UNITS[k]
        nom = study.fresh.nominal[k]
        lines.append(f"| {_SHORT[k]} at nominal parameters [{u}] | {_f(nom[0])} | {_f(nom[1])} | "
                     f"{_pct(nom[1], nom[0])} |")
        for label, arr in (("mean", st.mean[k]), ("std", st.std[k]), (qn, st.quantile[k])):
            lines.append(f"| {_SHORT[k]} {label} [{u}] | {_f(arr[0])} | {_f(arr[1])} | {_pct(arr[1], arr[0])} |")
        if k in s.objectives:
            a, b = study.robust_objective(0, k), study.robust_objective(1, k)
            lines.append(f"| **{_SHORT[k]} {s.label}** [{u}] | **{_f(a)}** | **{_f(b)}** | **{_pct(b, a)}** |")
    lines.append(f"| P(T_l in range) | {st.p_latch[0]:.3f} | {st.p_latch[1]:.3f} | "
                 f"{st.p_latch[1] - st.p_latch[0]:+.3f} (difference) |")
    lines += ["", "Surrogate predictions at the optima (grid samples): robust optimum "
              + ", ".join(f"{k} {_f(v)}" for k, v in r.predicted.items())
              + f" (feasible on the surrogate: {'yes' if r.feasible else 'no'}); nominal optimum "
              + ", ".join(f"{k} {_f(v)}" for k, v in n.predicted.items())
              + f" (feasible: {'yes' if n.feasible else 'no'}).", ""]
    lines += ["## First-order Sobol indices at the optima (given-data correlation ratio, fresh samples)", "",
              "| optimum | index | " + " | ".join(spec.names) + " |", "|---|---|" + "---|" * len(spec.names)]
    for kind in ("robust", "nominal"):
        for k, v in study.sensitivity[kind].items():
            lines.append(f"| {kind} | {_SHORT[k]} | " + " | ".join(_f(float(x), 3) for x in v) + " |")
    lines += ["", "## Convergence of the statistics at the robust optimum (nested Sobol prefixes)", "",
              "| n | " + " | ".join(f"{_SHORT[k]} mean | {_SHORT[k]} std" for k in s.objectives) + " | P |",
              "|---|" + "---|---|" * len(s.objectives) + "---|"]
    for row in study.convergence["robust"]:
        cells = [str(row["n_samples"])]
        for k in s.objectives:
            cells += [_f(row[f"{k}_mean"]) + _chg(row, f"{k}_mean"), _f(row[f"{k}_std"]) + _chg(row, f"{k}_std")]
        cells.append(f"{row['p_latch']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "(in parentheses: relative change from the previous n)", ""]
    t = study.timings
    lines.append("Wall time: " + ", ".join(f"{k.removesuffix('_s').replace('_', ' ')} {v:.0f} s" for k, v in t.items())
                 + ".")
    return "\n".join(lines) + "\n"


def _chg(row: dict, key: str) -> str:
    c = row.get(f"change_{key}")
    return "" if c is None or not math.isfinite(c) else f" ({c:.1%})"


def _pct(a: float, b: float) -> str:
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return "–"
    return f"{a / b - 1:+.1%}"


def _describe(d: Any) -> str:
    from .uncertainty import Normal, Relative, Uniform

    if isinstance(d, Uniform):
        return f"U({d.low:g}, {d.high:g})"
    if isinstance(d, Normal):
        t = f", truncated [{d.low:g}, {d.high:g}]" if d.truncated else ""
        return f"N({d.mean:g}, {d.std:g}{t})"
    if isinstance(d, Relative):
        return f"{d.kind} ±{100 * d.fraction:g} %" + ("" if d.center is None else f" of {d.center:g}")
    return repr(d)


def study_summary(study: RobustStudy) -> dict[str, Any]:
    """A JSON-ready record of the study (settings, spec, optima, re-evaluation, penalty, convergence,
    sensitivity, grid statistics, timings)."""
    from . import __version__
    from .results import jsonable

    s = study.settings
    grid_rows = []
    for i, x in enumerate(study.grid.x):
        grid_rows.append({"stiffness": float(x[0]), "residual_preload_pi": float(x[1]),
                          **{f"nominal_{k}": float(study.grid.nominal[k][i]) for k in INDEX_NAMES},
                          **study.grid_stats.row(i)})
    return jsonable({
        "kind": "jaxarray robust study", "version": __version__, "config": dataclasses.asdict(study.config),
        "settings": s.as_dict(), "uncertainty": study.spec.as_dict(), "robust_measure": s.label,
        "optima": {o.kind: {"x": o.x, "feasible_on_surrogate": o.feasible, "predicted": o.predicted,
                            "pareto_size": len(o.front_x)} for o in (study.robust, study.nominal)},
        "comparison": comparison_rows(study), "nominal_penalty": penalty(study),
        "convergence": study.convergence,
        "sensitivity": {kind: {k: dict(zip(study.spec.names, v.tolist(), strict=True)) for k, v in d.items()}
                        for kind, d in study.sensitivity.items()},
        "sensitivity_ranking": sensitivity_ranking(study),
        "grid": grid_rows, "timings": study.timings,
    })


def sensitivity_ranking(study: RobustStudy) -> dict[str, dict[str, list[str]]]:
    """Per optimum and index, the uncertain parameters by decreasing first-order index (NaN last)."""
    out: dict[str, dict[str, list[str]]] = {}
    for kind, d in study.sensitivity.items():
        out[kind] = {}
        for k, v in d.items():
            order = np.argsort(np.where(np.isfinite(v), -v, np.inf), kind="stable")
            out[kind][k] = [study.spec.names[j] for j in order]
    return out


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> Path:
    from .results import write_table

    header = list(dict.fromkeys(k for r in rows for k in r))
    return write_table(path, header, [[r.get(h) for h in header] for r in rows])


def robust_report(study: RobustStudy, out_dir: str | Path, *, figures: bool = True) -> dict[str, Path]:
    """Write the study to ``out_dir``: ``comparison.md``/``.csv`` (robust vs nominal optimum),
    ``convergence.csv``/``.json``, ``sensitivity.csv``/``.json``, ``grid_statistics.csv``,
    ``summary.json`` and, with ``figures``, ``figures/*.png`` (:mod:`jaxarray.plots_robust`)."""
    import json

    from .results import atomic_open

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = study_summary(study)
    paths: dict[str, Path] = {}
    with atomic_open(out / "summary.json", "w") as fh:
        json.dump(summary, fh, indent=1)
    paths["summary"] = out / "summary.json"
    with atomic_open(out / "comparison.md", "w") as fh:
        fh.write(comparison_markdown(study))
    paths["comparison_md"] = out / "comparison.md"
    paths["comparison_csv"] = _write_csv(out / "comparison.csv", summary["comparison"])
    conv = [{"optimum": kind, **row} for kind, rows in summary["convergence"].items() for row in rows]
    paths["convergence_csv"] = _write_csv(out / "convergence.csv", conv)
    with atomic_open(out / "convergence.json", "w") as fh:
        json.dump(summary["convergence"], fh, indent=1)
    paths["convergence_json"] = out / "convergence.json"
    sens = [{"optimum": kind, "index": k, **v} for kind, d in summary["sensitivity"].items() for k, v in d.items()]
    paths["sensitivity_csv"] = _write_csv(out / "sensitivity.csv", sens)
    with atomic_open(out / "sensitivity.json", "w") as fh:
        json.dump({"estimator": "first-order Sobol index, given-data correlation ratio over equal-count bins "
                                "(jaxarray.uncertainty.first_order_indices)",
                   "indices": summary["sensitivity"], "ranking": summary["sensitivity_ranking"]}, fh, indent=1)
    paths["sensitivity_json"] = out / "sensitivity.json"
    paths["grid_csv"] = _write_csv(out / "grid_statistics.csv", summary["grid"])
    if figures:
        from .plots_robust import save_figures

        paths.update(save_figures(study, out / "figures"))
    return paths


def run_robust(spec: UncertaintySpec | str | Path, system: str = "rigid", out_dir: str | Path | None = None, *,
               params: Params | None = None, config: Config | None = None, settings: RobustSettings | None = None,
               joints: str = "clearance", t_end: float | None = None, chunk_size: int | None = None,
               progress: bool = True, log: Callable[[str], Any] | None = print,
               simulator: BatchSimulator | None = None) -> RobustStudy:
    """The robust study of one system end to end: load the spec (a TOML path or an UncertaintySpec), run
    :func:`robust_optimize` (the simulations stored under ``out_dir/sweeps/``, resumable) and write
    :func:`robust_report` to ``out_dir``. ``config`` overrides system/joints/t_end."""
    from .uncertainty import load_spec

    params = Params() if params is None else params
    if not isinstance(spec, UncertaintySpec):
        spec = load_spec(spec, params)
    if config is None:
        config = Config(system=system, joints=joints, **({} if t_end is None else {"t_end": float(t_end)}))
    out = None if out_dir is None else Path(out_dir)
    if simulator is None:
        grid_sim = sweep_simulator(chunk_size=chunk_size, progress=progress,
                                   out=None if out is None else out / "sweeps" / "grid")
        fresh_sim = sweep_simulator(chunk_size=chunk_size, progress=progress,
                                    out=None if out is None else out / "sweeps" / "fresh")
    else:
        grid_sim = fresh_sim = simulator
    study = robust_optimize(params, config, spec, settings, simulator=grid_sim, fresh_simulator=fresh_sim, log=log)
    if out is not None:
        robust_report(study, out)
    return study
