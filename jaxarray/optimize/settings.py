"""Settings of the hierarchical optimization (:class:`HierarchicalSettings`), importable without the
optimizers: this module imports neither evosax nor anything that starts a JAX backend, so that the
command line can show their defaults before ``jax.distributed.initialize()`` (``jaxarray sweep`` over
several processes)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..design import ENSEMBLE_PERTURBATIONS, LATCH_RANGE
from ..indices import INDEX_NAMES

__all__ = ["OBJECTIVES", "CHECKED", "HierarchicalSettings"]

#: The layer-2 objectives, in this order, all minimized.
OBJECTIVES = ("max_contact_force", "stabilization_time", "impulse_sum")
#: Indices the verification checks (the latch-time constraint and the objectives).
CHECKED = ("latch_time",) + OBJECTIVES


@dataclasses.dataclass(frozen=True)
class HierarchicalSettings:
    """Settings of :func:`optimize_design` (units: s for times; weights are relative).

    latch_range: the expected latch time [T_lo, T_hi] [s]. Default (1.5, 3.5) s: it removes the fastest
        deployments of the seed's box (T_l < 1.5 s, the largest drive torques, whose lock torques are the
        largest; finding 4) and the slowest (T_l > 3.5 s, residual spring torque K theta_r at latching
        only 0.22-0.31 N m, where deployment is most sensitive to the resistive torques), and leaves a
        band across the (K, theta_r) box rather than a corner (README, Optimization).
    objectives: the layer-2 indices, all minimized (default the seed's F_max, T_s, I_sum; any of
        :data:`jaxarray.results.INDEX_NAMES`). weights: their weights in the weighted choice.
        ts_weight_factors: multipliers of the T_s weight for the redesign (Table 4); 1 is the base choice.
    asa_chains, asa_evaluations: layer-1 ASA chains and evaluations per chain. population_size,
        generations: NSGA-II (seed: 60, 100). n_verify: Pareto designs re-simulated besides the chosen
        ones. tolerance: largest accepted verification error (seed accepts 15 %). max_rounds: rounds of
        refinement at most. outlier_z, outlier_rel: gross-error rejection thresholds. seed: PRNG seed.
    verify_members: runs per verified design, K scaled by ``1 + eps`` for the first ``verify_members`` entries of
        :data:`jaxarray.design.ENSEMBLE_PERTURBATIONS` (1, the default: the design alone); the verification
        judges, and the refinement trains on, each index's median over them. The rigid system's impact peaks are
        chaotic: a 1e-12 change of K moves a single run's F_max, T_s and I_sum by up to 7.9 %, 0.02 s and 1.3 %
        (``benchmarks/results/impact_floor.json``), which a single verification run passes on to the next round.
    """

    latch_range: tuple[float, float] = LATCH_RANGE
    objectives: tuple[str, ...] = OBJECTIVES
    weights: tuple[float, ...] = (1.0, 1.0, 1.0)
    ts_weight_factors: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0)
    asa_chains: int = 16
    asa_evaluations: int = 1500
    population_size: int = 60
    generations: int = 100
    n_verify: int = 10
    tolerance: float = 0.15
    max_rounds: int = 3
    outlier_z: float = 3.5
    outlier_rel: float = 0.10
    seed: int = 0
    verify_members: int = 1

    def __post_init__(self):
        lo, hi = (float(v) for v in self.latch_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise ValueError(f"latch_range must be 0 <= T_lo < T_hi (finite), got {self.latch_range}")
        unknown = [k for k in self.objectives if k not in INDEX_NAMES]
        if not self.objectives or unknown or len(set(self.objectives)) != len(self.objectives):
            raise ValueError(f"objectives must be distinct names from {INDEX_NAMES}, got {self.objectives}")
        n = len(self.objectives)
        if len(self.weights) != n or any(not (w >= 0) for w in self.weights) or sum(self.weights) <= 0:
            raise ValueError(f"weights must be {n} non-negative numbers (one per objective), not all 0, "
                             f"got {self.weights}")
        if "stabilization_time" not in self.objectives and tuple(self.ts_weight_factors) != (1.0,):
            raise ValueError("ts_weight_factors need stabilization_time among the objectives; use (1.0,)")
        if not self.ts_weight_factors or any(not (f > 0) for f in self.ts_weight_factors):
            raise ValueError(f"ts_weight_factors must be positive, got {self.ts_weight_factors}")
        for name in ("asa_chains", "asa_evaluations", "population_size", "max_rounds"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.population_size % 2:
            raise ValueError(f"population_size must be even (NSGA-II pairs parents), got {self.population_size}")
        for name in ("generations", "n_verify"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 1 <= int(self.verify_members) <= len(ENSEMBLE_PERTURBATIONS):
            raise ValueError(f"verify_members must be 1-{len(ENSEMBLE_PERTURBATIONS)}, got {self.verify_members}")
        for name in ("tolerance", "outlier_z", "outlier_rel"):
            if not (float(getattr(self, name)) > 0):
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HierarchicalSettings:
        """The settings :meth:`as_dict` wrote (lists back to tuples; unknown keys refused)."""
        names = {f.name for f in dataclasses.fields(cls)}
        if unknown := set(data) - names:
            raise ValueError(f"unknown optimization settings {sorted(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
