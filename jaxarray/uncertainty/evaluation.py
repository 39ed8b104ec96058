"""Robust statistics of spring designs under parameter uncertainty, from batched simulations.

Design x = (K [N m/rad], theta_r / pi [-]); uncertain parameters u ~ the distributions of an
:class:`~jaxarray.uncertainty.UncertaintySpec`, sampled by QMC (:func:`jaxarray.uncertainty.sample`).

- **Batch** (:func:`evaluate`): every design crossed with every sample, plus every design at the nominal
  parameters, in one :func:`jaxarray.sweep` (per-design Params fields, design-major).
- **Statistics** per design and index (:func:`statistics`): mean, standard deviation (ddof 1),
  quantile ``q`` (default 0.95) over the samples where the index exists, and
  P(T_lo <= T_l <= T_hi) (a run that never latches counts as outside). A statistic is NaN where the
  index exists for fewer than half the samples (it would describe a biased subset).
- **Convergence** (:func:`convergence`) of the statistics over nested Sobol prefixes, and first-order
  Sobol indices of every index at a design (:func:`sensitivity`: the given-data estimator
  :func:`jaxarray.uncertainty.first_order_indices` on the samples already simulated).

Every simulation goes through a ``simulator(params, designs, config) -> (indices, status)`` callable
(default :func:`sweep_simulator`), so the pipeline can run on an analytic stand-in.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..design import LATCH_RANGE, design_to_x
from ..params import Design, Params
from .sobol import first_order_indices
from .spec import UncertaintySpec, apply_samples, sample

__all__ = ["BatchSimulator", "sweep_simulator", "batch_id", "Evaluation", "evaluate", "RobustStats", "statistics",
           "convergence", "RobustIndices", "robust_indices", "sensitivity"]

#: ``(params with per-design fields (N,), designs (N,), config) -> ({index: (N,)}, status (N,))``.
BatchSimulator = Callable[[Params, Design, Config], tuple[dict[str, np.ndarray], np.ndarray]]


def sweep_simulator(*, chunk_size: int | None = None, progress: bool = False, out: str | Path | None = None
                    ) -> BatchSimulator:
    """The full model: :func:`jaxarray.sweep` of the batch. With ``out``, each batch is stored (resumable)
    in ``out/<batch id>``, the id a hash of the designs, parameters and config, so a rerun of the same
    study resumes and a changed one simulates anew."""
    from ..sweeps import sweep_indices

    def run(params: Params, designs: Design, config: Config) -> tuple[dict[str, np.ndarray], np.ndarray]:
        where = None if out is None else Path(out) / batch_id(params, designs, config)
        return sweep_indices(params, designs, config, out=where, chunk_size=chunk_size, progress=progress)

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


@contextmanager
def _quiet() -> Iterator[None]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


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
