"""Hierarchical optimization of the spring design (seed section 4.4; MODEL.md section 5).

Design variables x = (K [N m/rad], theta_r / pi [-]) inside the sweep's box. Each round:

1. **Surrogates.** One RBF network per index (:mod:`jaxarray.surrogate`) fitted to the simulated
   designs. *Gross-error designs* of the sweep are rejected first (once, in round 1): a failed run, or
   a design whose leave-one-out residual of any checked index is an outlier (modified z-score
   |0.6745 (e - median e) / MAD| above ``outlier_z``, Iglewicz & Hoaglin 1993) **and** larger than
   ``outlier_rel`` of its value. Designs added by verification are never rejected: they cluster near
   the front, where leave-one-out residuals are not comparable with those of the sparse grid.
2. **Layer 1: feasible region.** ASA chains (:func:`jaxarray.optimize.asa_minimize`) minimize the
   latch-range violation ``v(x) = [max(0, T_lo - T_l(x)) + max(0, T_l(x) - T_hi)] / (T_hi - T_lo)``
   of the latch-time surrogate. ``v = 0`` on the whole feasible region, where annealing accepts every
   move, so once a chain is inside it random-walks over it: the feasible points it visits sample the
   region, and their latch times give its distribution (seed Figs 18, 19). The seed's layer-1 equation
   is lost from the text; this is our reading of "find the feasible region of latch time".
3. **Layer 2: NSGA-II** (:func:`jaxarray.optimize.nsga2_minimize`) on (F_max, T_s, I_sum) of the
   surrogates over the design box, the feasible region imposed by the latch range as two constraints
   ``T_lo - T_l(x) <= 0``, ``T_l(x) - T_hi <= 0`` (Deb's constraint domination), starting from
   feasible layer-1 designs spread over the region. (Restricting the search to the bounding box of
   the ASA samples instead would cut off the thin tips of the region that the chains did not reach.)
4. **Weighted choice** on the Pareto front: each objective min-max normalized over the front, the
   design with the smallest weighted sum (seed Tables 2, 3). Raising the weight of T_s re-chooses on
   the same front (seed Table 4).
5. **Verification** (not in the seed): the chosen designs and ``n_verify`` Pareto designs spread over
   the front (topped up with feasible layer-1 designs spread over the region when the front is smaller)
   are simulated with the full model; if any surrogate error exceeds ``tolerance``, they join
   the training set and the round repeats, up to ``max_rounds`` rounds.

The error used for the verification test is ``|s - y| / max(|y|, 0.1 * span)``, span the range of the
index over the training designs, so that indices that can be ~0 (the rigid system's stabilization
time) are judged on the scale of their variation; the plain relative errors are reported too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..design import ENSEMBLE_PERTURBATIONS, distance_between, ensemble_designs, ensemble_median, x_to_design
from ..indices import FAILED, INDEX_NAMES
from ..results import SweepResult
from ..surrogate import RBFSurrogate, design_inputs, fit_rbf
from .asa import asa_minimize
from .nsga2 import nsga2_minimize
from .settings import CHECKED, OBJECTIVES, HierarchicalSettings

__all__ = ["OBJECTIVES", "HierarchicalSettings", "TrainingSet", "FeasibleRegion", "ParetoFront", "Choice",
           "Verification", "Round", "Optimization", "training_set", "gross_errors", "fit_surrogates",
           "feasible_region", "pareto_front", "weighted_choice", "spread_indices", "verification_errors",
           "optimize_design", "distance_between", "padded"]


@dataclasses.dataclass
class TrainingSet:
    """Simulated designs for the surrogates: x (n, 2) = (K [N m/rad], theta_r / pi); y: index -> (n,);
    status (n,) as in the sweep; source (n,): 0 for the sweep, r for designs added by verification round r."""

    x: np.ndarray
    y: dict[str, np.ndarray]
    status: np.ndarray
    source: np.ndarray

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def extend(self, x: np.ndarray, y: dict[str, np.ndarray], status: np.ndarray, source: int) -> TrainingSet:
        """Add designs, skipping any that repeat a design already held (1e-9 in the normalized box)."""
        scale = np.ptp(self.x, axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        d = np.abs((x[:, None, :] - self.x[None, :, :]) / scale).max(axis=-1).min(axis=1)
        new = d > 1e-9
        x, status, y = x[new], status[new], {k: v[new] for k, v in y.items()}
        return TrainingSet(np.concatenate([self.x, x]), {k: np.concatenate([v, y[k]]) for k, v in self.y.items()},
                           np.concatenate([self.status, status]),
                           np.concatenate([self.source, np.full(len(x), source, int)]))


def training_set(result: SweepResult) -> TrainingSet:
    """The sweep's designs and indices as a :class:`TrainingSet`. Refuses sweeps that vary Params fields
    other than the design (the surrogates are over (K, theta_r) only)."""
    if result.varied:
        raise ValueError(f"the sweep varies {sorted(result.varied)} besides (K, theta_r); optimize needs a sweep "
                         "over the design only")
    x = design_inputs(result)
    return TrainingSet(x, {k: np.asarray(result.indices[k], float) for k in INDEX_NAMES},
                       np.asarray(result.status, int), np.zeros(len(x), int))


def gross_errors(data: TrainingSet, surrogates: dict[str, RBFSurrogate], settings: HierarchicalSettings,
                 names: Sequence[str] = CHECKED) -> dict[int, list[str]]:
    """Designs to reject: {row: reasons}. A failed run, or an index whose leave-one-out residual is an
    outlier among the residuals (modified z > ``outlier_z``) and above ``outlier_rel`` of its value."""
    bad: dict[int, list[str]] = {}
    for i in np.flatnonzero(data.status & 1):
        bad.setdefault(int(i), []).append("run failed")
    for name in names:
        y = data.y[name]
        rows = np.flatnonzero(np.isfinite(y) & ((data.status & 1) == 0))
        e = np.asarray(surrogates[name].loo_errors)
        if e.shape[0] != rows.shape[0] or rows.size < 4:
            continue
        mad = np.median(np.abs(e - np.median(e)))
        if mad <= 0:
            continue
        z = 0.6745 * (e - np.median(e)) / mad
        rel = np.abs(e) / np.maximum(np.abs(y[rows]), 1e-300)
        for j in np.flatnonzero((np.abs(z) > settings.outlier_z) & (rel > settings.outlier_rel)):
            bad.setdefault(int(rows[j]), []).append(f"{name}: leave-one-out error {rel[j]:.0%} (z = {z[j]:.1f})")
    return bad


def fit_surrogates(data: TrainingSet, lower: np.ndarray, upper: np.ndarray, keep: np.ndarray | None = None,
                   names: Sequence[str] = INDEX_NAMES) -> dict[str, RBFSurrogate]:
    """One RBF surrogate per index over the rows ``keep`` (default: all not failed)."""
    keep = (data.status & 1) == 0 if keep is None else keep
    return {k: fit_rbf(data.x[keep], data.y[k][keep], lower=lower, upper=upper, name=k) for k in names}


@dataclasses.dataclass
class FeasibleRegion:
    """Layer 1. samples (s, 2) every design the ASA chains evaluated, latch_time (s,) its surrogate latch
    time [s], feasible (s,) inside the latch range; lower/upper (2,) the bounding box of the feasible
    samples; grid_fraction: feasible share of the design box on a 101 x 101 grid of the surrogate;
    coverage: share of the feasible cells of a 20 x 20 grid that hold an ASA feasible sample;
    grid (2, 101) the grid's K and theta_r/pi values and grid_latch_time (101, 101) the surrogate there [s]."""

    samples: np.ndarray
    latch_time: np.ndarray
    feasible: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    grid_fraction: float
    coverage: float
    latch_range: tuple[float, float]
    grid: np.ndarray
    grid_latch_time: np.ndarray


def _violation(x: jax.Array, latch: Callable, lo: jax.Array, hi: jax.Array) -> jax.Array:
    """Latch-range violation of design ``x`` (module doc, step 2) [-]."""
    t = latch(x)
    return (jnp.maximum(lo - t, 0.0) + jnp.maximum(t - hi, 0.0)) / (hi - lo)


@eqx.filter_jit
def _asa_chains(keys: jax.Array, latch: Callable, lo: jax.Array, hi: jax.Array, evaluations: int,
                lower: tuple[float, ...], upper: tuple[float, ...]) -> tuple[jax.Array, jax.Array]:
    """Every (x, cost) the ASA chains (one per key) evaluate; one compile per surrogate shape."""
    lo_b, hi_b = np.asarray(lower), np.asarray(upper)

    def chain(key: jax.Array):
        return asa_minimize(_violation, lo_b, hi_b, key=key, max_evaluations=evaluations, record=True,
                            args=(latch, lo, hi)).history

    return jax.vmap(chain)(keys)


@eqx.filter_jit
def _on_grid(f: Callable, x: jax.Array) -> jax.Array:
    return jax.vmap(f)(x)


def feasible_region(latch: RBFSurrogate, lower: np.ndarray, upper: np.ndarray, settings: HierarchicalSettings,
                    key: jax.Array) -> FeasibleRegion:
    """Layer 1: ASA chains over the latch-range violation of the surrogate ``latch`` (see module doc).
    Raises ValueError if no chain finds a feasible design."""
    lo, hi = (float(v) for v in settings.latch_range)
    latch = _padded_all({"latch_time": latch})["latch_time"]
    keys = jax.random.split(key, settings.asa_chains)
    hx, hf = _asa_chains(keys, latch, jnp.asarray(lo), jnp.asarray(hi), int(settings.asa_evaluations),
                         tuple(float(v) for v in lower), tuple(float(v) for v in upper))
    samples = np.asarray(hx).reshape(-1, len(lower))
    v = np.asarray(hf).reshape(-1)
    t = np.asarray(_on_grid(latch, jnp.asarray(samples)))
    feasible = v <= 0.0

    g = [np.linspace(lower[i], upper[i], 101) for i in range(2)]
    gg = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 2)
    tg = np.asarray(_on_grid(latch, jnp.asarray(gg)))
    grid_ok = (tg >= lo) & (tg <= hi)
    if not feasible.any():
        raise ValueError(f"no design reaches the latch range [{lo}, {hi}] s: the latch-time surrogate spans "
                         f"[{tg.min():.3g}, {tg.max():.3g}] s over the design box")
    cells = np.floor((gg - lower) / (upper - lower) * 20).clip(0, 19).astype(int)
    sample_cells = np.floor((samples[feasible] - lower) / (upper - lower) * 20).clip(0, 19).astype(int)
    feasible_cells = {tuple(c) for c in cells[grid_ok]}
    visited = {tuple(c) for c in sample_cells}
    coverage = len(feasible_cells & visited) / max(len(feasible_cells), 1)
    fx = samples[feasible]
    return FeasibleRegion(samples, t, feasible, fx.min(axis=0), fx.max(axis=0), float(grid_ok.mean()),
                          float(coverage), (lo, hi), np.stack(g), tg.reshape(101, 101))


@dataclasses.dataclass
class ParetoFront:
    """Layer 2: x (p, 2) the non-dominated feasible designs, f (p, 3) their surrogate objectives
    (the settings' objectives), latch_time (p,) [s]; history: NSGA-II per-generation metrics."""

    x: np.ndarray
    f: np.ndarray
    latch_time: np.ndarray
    history: dict[str, np.ndarray]


def padded(surrogate: RBFSurrogate, capacity: int) -> RBFSurrogate:
    """The same function with its centers padded to ``capacity`` (zero weights) and no LOO record, so
    that surrogates fitted to different numbers of designs share one compiled optimizer."""
    n = surrogate.centers.shape[0]
    if capacity < n:
        raise ValueError(f"capacity {capacity} < {n} centers")
    far = jnp.full((capacity - n, surrogate.centers.shape[1]), 0.5)
    return eqx.tree_at(lambda s: (s.centers, s.weights, s.loo_errors), surrogate,
                       (jnp.concatenate([surrogate.centers, far]),
                        jnp.concatenate([surrogate.weights, jnp.zeros(capacity - n)]), jnp.zeros(0)))


def _padded_all(surrogates: dict[str, Callable], bucket: int = 64) -> dict[str, Callable]:
    """Every :class:`RBFSurrogate` padded to one capacity, a multiple of ``bucket``; other callables kept."""
    sizes = [s.centers.shape[0] for s in surrogates.values() if isinstance(s, RBFSurrogate)]
    if not sizes:
        return dict(surrogates)
    cap = bucket * -(-max(sizes) // bucket)
    return {k: padded(s, cap) if isinstance(s, RBFSurrogate) else s for k, s in surrogates.items()}


def _objective_values(x: jax.Array, objectives: tuple, latch: Callable, lo: jax.Array, hi: jax.Array) -> jax.Array:
    return jnp.stack([s(x) for s in objectives])


def _latch_constraints(x: jax.Array, objectives: tuple, latch: Callable, lo: jax.Array, hi: jax.Array) -> jax.Array:
    t = latch(x)
    return jnp.stack([lo - t, t - hi])


def pareto_front(surrogates: dict[str, RBFSurrogate], region: FeasibleRegion, lower: np.ndarray, upper: np.ndarray,
                 settings: HierarchicalSettings, key: jax.Array,
                 progress: Callable[[int], Any] | None = None) -> ParetoFront:
    """Layer 2: NSGA-II on the surrogate objectives in the box ``lower``..``upper`` under the latch-range
    constraints, from feasible layer-1 samples (module doc, step 3). Repeated designs of the final
    population (NSGA-II keeps copies) are reported once."""
    surrogates = _padded_all(surrogates)
    objectives = tuple(surrogates[k] for k in settings.objectives)
    latch = surrogates["latch_time"]
    lo, hi = (jnp.asarray(v, float) for v in region.latch_range)
    pool = region.samples[region.feasible]
    x0 = pool[spread_indices(pool, settings.population_size)]
    if len(x0) < settings.population_size:
        x0 = pool[np.resize(np.arange(len(pool)), settings.population_size)]
    res = nsga2_minimize(_objective_values, lower, upper, key=key, population_size=settings.population_size,
                         generations=settings.generations, constraints=_latch_constraints, progress=progress,
                         initial_population=x0, args=(objectives, latch, lo, hi))
    x, fx = res.pareto_x, res.pareto_f
    _, first = np.unique(np.round((x - lower) / np.maximum(upper - lower, 1e-300), 9), axis=0, return_index=True)
    x, fx = x[np.sort(first)], fx[np.sort(first)]
    order = np.lexsort(fx.T[::-1])
    x, fx = x[order], fx[order]
    return ParetoFront(x, fx, np.asarray(_on_grid(latch, jnp.asarray(x))),
                       {k: np.asarray(v) for k, v in res.history.items()})


def weighted_choice(f: np.ndarray, weights: Sequence[float]) -> int:
    """Row of ``f`` (p, m) with the smallest weighted sum of min-max normalized objectives."""
    f = np.asarray(f, float)
    span = np.ptp(f, axis=0)
    u = (f - f.min(axis=0)) / np.where(span > 0, span, 1.0)
    w = np.asarray(weights, float) / np.sum(weights)
    return int(np.argmin(u @ w))


def spread_indices(f: np.ndarray, n: int, start: Sequence[int] = ()) -> list[int]:
    """``n`` rows of ``f`` (p, m) spread over the front: greedy farthest-point selection in min-max
    normalized objective space, seeded with the rows ``start`` (not counted in ``n``)."""
    f = np.asarray(f, float)
    span = np.ptp(f, axis=0)
    u = (f - f.min(axis=0)) / np.where(span > 0, span, 1.0)
    chosen = list(dict.fromkeys(int(i) for i in start))
    picked: list[int] = []
    d = np.full(len(f), np.inf)
    for i in chosen:
        d = np.minimum(d, np.linalg.norm(u - u[i], axis=1))
    while len(picked) < min(n, len(f) - len(chosen)):
        i = int(np.argmax(d)) if chosen or picked else int(np.argmin(u.sum(axis=1)))
        picked.append(i)
        d = np.minimum(d, np.linalg.norm(u - u[i], axis=1))
        d[i] = -np.inf
    return picked


@dataclasses.dataclass
class Choice:
    """A weighted choice: weights of (F_max, T_s, I_sum), the T_s factor, the front row, the design x
    = (K, theta_r/pi) and the surrogate's indices there."""

    weights: tuple[float, ...]
    ts_factor: float
    row: int
    x: np.ndarray
    predicted: dict[str, float]


@dataclasses.dataclass
class Verification:
    """Full-model check of one round: x (v, 2); role (v,) 'choice', 'pareto' or 'region' (feasible ASA
    samples spread over the region, filling in when the front has fewer than ``n_verify`` designs);
    predicted / simulated: index -> (v,); relative: |s - y| / |y|; scaled: the acceptance error (module
    doc); status (v,); checked: the indices the acceptance looks at (latch time and the objectives)."""

    x: np.ndarray
    role: list[str]
    predicted: dict[str, np.ndarray]
    simulated: dict[str, np.ndarray]
    relative: dict[str, np.ndarray]
    scaled: dict[str, np.ndarray]
    status: np.ndarray
    checked: tuple[str, ...] = CHECKED

    @property
    def max_error(self) -> float:
        """Largest acceptance error over the checked indices (inf if a run failed or an index is missing)."""
        vals = np.concatenate([self.scaled[k] for k in self.checked])
        return float(np.max(np.where(np.isfinite(vals), vals, np.inf))) if vals.size else 0.0


def verification_errors(predicted: dict[str, np.ndarray], simulated: dict[str, np.ndarray],
                        span: dict[str, float]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(relative, scaled) errors per index: |s - y| / |y| and |s - y| / max(|y|, 0.1 span)."""
    rel, scaled = {}, {}
    for k in predicted:
        s, y = np.asarray(predicted[k], float), np.asarray(simulated[k], float)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel[k] = np.abs(s - y) / np.abs(y)
            scaled[k] = np.abs(s - y) / np.maximum(np.abs(y), 0.1 * span[k])
    return rel, scaled


@dataclasses.dataclass
class Round:
    """One round of :func:`optimize_design`: the training data and rejected rows, the surrogates, both
    layers, the choices (the first is the base weights) and the verification (None if not simulated)."""

    number: int
    data: TrainingSet
    rejected: dict[int, list[str]]
    surrogates: dict[str, RBFSurrogate]
    region: FeasibleRegion
    front: ParetoFront
    choices: list[Choice]
    verification: Verification | None


@dataclasses.dataclass
class Optimization:
    """The outcome of :func:`optimize_design` for one system. ``rounds[-1]`` is final; ``converged``: its
    verification error is within the tolerance."""

    system: str
    joints: str
    settings: HierarchicalSettings
    lower: np.ndarray
    upper: np.ndarray
    rounds: list[Round]
    converged: bool

    @property
    def final(self) -> Round:
        return self.rounds[-1]

    @property
    def choice(self) -> Choice:
        """The base weighted choice of the final round."""
        return self.final.choices[0]


def _predict(surrogates: dict[str, RBFSurrogate], x: np.ndarray) -> dict[str, np.ndarray]:
    xs = jnp.asarray(np.atleast_2d(x), float)
    return {k: np.asarray(_on_grid(s, xs)) for k, s in _padded_all(surrogates).items()}


def _choices(front: ParetoFront, surrogates: dict[str, RBFSurrogate], settings: HierarchicalSettings) -> list[Choice]:
    out = []
    for factor in settings.ts_weight_factors:
        w = np.asarray(settings.weights, float).copy()
        if factor != 1.0:
            w[settings.objectives.index("stabilization_time")] *= factor
        w = w / w.sum()
        row = weighted_choice(front.f, w)
        pred = {k: float(v[0]) for k, v in _predict(surrogates, front.x[row]).items()}
        out.append(Choice(tuple(float(v) for v in w), float(factor), row, front.x[row].copy(), pred))
    return out


Simulator = Callable[[np.ndarray, int], tuple[dict[str, np.ndarray], np.ndarray]]


def verification_simulator(result: SweepResult, out: str | Path | None, progress: bool = True,
                           chunk_size: int | None = None) -> Simulator:
    """Simulate designs x (v, 2) = (K, theta_r/pi) with the sweep's params and config; round r's runs are
    stored in ``out/round_r`` (resumable) when ``out`` is given. chunk_size: pad every round to this many
    designs, so that all rounds run one compiled program (None: each round compiles its own size).
    Returns (indices, status)."""
    from ..sweeps import sweep_indices

    def simulate(x: np.ndarray, number: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
        where = None if out is None else Path(out) / f"round_{number}"
        return sweep_indices(result.params, x_to_design(x), result.config, out=where,
                             chunk_size=len(x) if chunk_size is None else chunk_size, pad=chunk_size is not None,
                             progress=progress)

    return simulate


def optimize_design(result: SweepResult, settings: HierarchicalSettings | None = None, *,
                    simulate: Simulator | None | bool = True, verify_dir: str | Path | None = None,
                    progress: bool = True, log: Callable[[str], Any] | None = None) -> Optimization:
    """The hierarchical optimization of one system from its sweep (module doc).

    ``simulate``: True re-simulates with the sweep's model (runs stored under ``verify_dir``, resumable);
    False skips verification (one round); or a callable ``(x (v, 2), round) -> (indices, status)``.
    ``progress`` shows a bar over NSGA-II generations; ``log`` receives one line per stage.
    """
    settings = HierarchicalSettings() if settings is None else settings
    say = log or (lambda s: None)
    data = training_set(result)
    lower, upper = data.x.min(axis=0), data.x.max(axis=0)
    if np.any(upper <= lower):
        raise ValueError("the sweep must vary both K and theta_r to fit the design-space surrogates")
    if simulate is True:
        simulate = verification_simulator(result, verify_dir, progress)
    elif simulate is False:
        simulate = None
    key = jax.random.PRNGKey(settings.seed)
    rounds: list[Round] = []
    for number in range(1, settings.max_rounds + 1):
        key, k1, k2 = jax.random.split(key, 3)
        if number == 1:
            names = tuple(dict.fromkeys(("latch_time",) + tuple(settings.objectives)))
            rejected = gross_errors(data, fit_surrogates(data, lower, upper), settings, names=names)
        keep = (data.status & 1) == 0
        keep[list(rejected)] = False
        surrogates = fit_surrogates(data, lower, upper, keep)
        say(f"round {number}: {int(keep.sum())} designs fit the surrogates, {len(rejected)} rejected as gross errors")
        region = feasible_region(surrogates["latch_time"], lower, upper, settings, k1)
        say(f"round {number}: layer 1 (ASA) feasible region covers {region.grid_fraction:.0%} of the box; "
            f"{int(region.feasible.sum())} of {len(region.feasible)} ASA samples feasible")
        front = _run_layer2(surrogates, region, lower, upper, settings, k2, progress, number)
        choices = _choices(front, surrogates, settings)
        say(f"round {number}: {len(front.x)} Pareto designs; choice K = {choices[0].x[0]:.4g} N m/rad, "
            f"theta_r = {choices[0].x[1]:.4g} pi")
        verification = None
        if simulate is not None:
            verification = _verify(surrogates, front, region, choices, data, settings, simulate, number)
            say(f"round {number}: verification error (largest, scaled) {verification.max_error:.1%}")
        rounds.append(Round(number, data, rejected, surrogates, region, front, choices, verification))
        if verification is None or verification.max_error <= settings.tolerance:
            break
        data = data.extend(verification.x, verification.simulated, verification.status, number)
    last = rounds[-1].verification
    return Optimization(result.config.system, result.config.joints, settings, lower, upper, rounds,
                        converged=last is not None and last.max_error <= settings.tolerance)


def _run_layer2(surrogates, region, lower, upper, settings, key, progress, number) -> ParetoFront:
    if not progress:
        return pareto_front(surrogates, region, lower, upper, settings, key)
    from tqdm.auto import tqdm

    with tqdm(total=settings.generations, desc=f"NSGA-II round {number}", unit="gen", leave=False) as bar:
        return pareto_front(surrogates, region, lower, upper, settings, key, progress=bar.update)


def _verify(surrogates, front, region, choices, data, settings, simulate, number) -> Verification:
    rows = list(dict.fromkeys(c.row for c in choices))
    pareto = spread_indices(front.f, settings.n_verify, start=rows)
    x = front.x[rows + pareto]
    roles = ["choice"] * len(rows) + ["pareto"] * len(pareto)
    missing = settings.n_verify - len(pareto)
    if missing > 0:
        fx = region.samples[region.feasible]
        extra = spread_indices(np.concatenate([x, fx]), missing, start=range(len(x)))
        x = np.concatenate([x, np.concatenate([x, fx])[extra]])
        roles += ["region"] * len(extra)
    simulated, status = _simulate_members(simulate, x, number, settings.verify_members)
    predicted = _predict(surrogates, x)
    ok = (data.status & 1) == 0
    span = {k: float(np.nanmax(data.y[k][ok]) - np.nanmin(data.y[k][ok])) for k in predicted}
    rel, scaled = verification_errors(predicted, simulated, span)
    checked = tuple(dict.fromkeys(("latch_time",) + tuple(settings.objectives)))
    return Verification(x, roles, predicted, simulated, rel, scaled, status, checked)


def _simulate_members(simulate: Simulator, x: np.ndarray, number: int,
                      members: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """``simulate(x, number)``, or with ``members > 1`` every design run ``members`` times, K scaled by the round-off
    perturbations of :data:`jaxarray.design.ENSEMBLE_PERTURBATIONS`, and each index the median over its runs (NaN
    runs left out). Status: a design failed only where all its runs failed; the other bits of any run are kept."""
    if members == 1:
        return simulate(x, number)
    k, t = ensemble_designs(x[:, 0], x[:, 1], ENSEMBLE_PERTURBATIONS[:members])
    runs, status = simulate(np.stack([k, t], axis=1), number)
    status = np.asarray(status).astype(np.int64).reshape(-1, members)
    failed = np.bitwise_and.reduce(status & FAILED, axis=1)
    others = np.bitwise_or.reduce(status & ~FAILED, axis=1)
    return {name: ensemble_median(v, members) for name, v in runs.items()}, failed | others
